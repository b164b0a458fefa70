//! What a scene and method need, and what is left out (docs/design.md section 7).
//!
//! The planner runs before rendering; the render's statistics list every part it left out and
//! why, so a profile never shows work that the scene did not need.

use super::vpl_set::{VplFields, VplSet};
use crate::options::{
    GatherMode, GatherModel, LightSelection, Method, Normalize, VplOptions, TREE_MIN_EMITTERS,
};
use crate::scene::Scene;
use serde::Serialize;

/// A part of the renderer that a render does not use.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct LeftOut {
    pub what: String,
    pub why: String,
}

/// What a render builds and computes.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Plan {
    /// Photon shooting and VPL gathering.
    pub vpls: bool,
    /// The fields the VPL records carry.
    pub vpl_fields: VplFields,
    /// Bytes per VPL with those fields.
    pub vpl_bytes: usize,
    /// kNN density estimation over the VPLs (`wis-step`, `wis-hybrid`, `vsl`).
    pub kd_tree: bool,
    /// Dirac chains from the shading point and the caustic class.
    pub dirac_chains: bool,
    /// Light-visibility rays at shooting time (`continue-occluded`).
    pub visibility_rays: bool,
    /// Escape samples at every shading point (statistics; added to `D` with `--normalize escape`).
    pub escape_rays: bool,
    /// Per-object gathering walks (`--normalize object`).
    pub object_walks: bool,
    /// Oversampled light paths whose VPLs are resampled by their importance to the camera
    /// (`vpl --oversample F`, F > 1).
    pub resample: bool,
    /// A light tree over each pass's VPLs (`--gather tree`, or `auto` for a pass whose camera
    /// samples would each gather more than `AUTO_TREE_FACTOR x --tree-samples` VPLs; the
    /// statistics count the passes that used it).
    pub light_tree: bool,
    /// A light tree over the emitters for next-event estimation (`--light-selection`).
    pub emitter_tree: bool,
    pub left_out: Vec<LeftOut>,
}

/// Decides what `method` needs on `scene`, its emitters picked as `selection` says.
pub fn plan(
    scene: &Scene,
    method: Method,
    options: &VplOptions,
    selection: LightSelection,
) -> Plan {
    let emitters = scene.emitter_count();
    let vpls = method.uses_vpls();
    let weighted = method.is_weighted();
    let shading = vpls && scene.has_shading_normals();
    let fields = VplFields {
        w_in: vpls && (scene.has_directional_vpls() || shading),
        ratio: method == Method::WisPath,
        area: method.needs_knn(),
        shading,
        depth: vpls && scene.paths.max_depth.is_some(),
        own_lobes: vpls && scene.has_varying_lobes(),
    };
    let mut plan = Plan {
        vpls,
        vpl_fields: fields,
        vpl_bytes: VplSet::bytes_for(fields),
        kd_tree: method.needs_knn(),
        dirac_chains: scene.has_dirac() || scene.has_surfaces_without_vpls(),
        visibility_rays: method == Method::WisPath
            && options.gather_model == GatherModel::ContinueOccluded,
        escape_rays: weighted,
        object_walks: weighted && options.normalize == Normalize::Object,
        resample: matches!(method, Method::Vpl | Method::WisHybrid | Method::Vsl)
            && options.oversample > 1,
        light_tree: vpls && options.gather != GatherMode::All,
        emitter_tree: selection.uses_tree(emitters),
        left_out: Vec::new(),
    };
    let mut leave = |on: bool, what: &str, why: String| {
        if !on {
            plan.left_out.push(LeftOut {
                what: what.into(),
                why,
            });
        }
    };
    let m = method.name();
    leave(
        vpls,
        "photon shooting and VPLs",
        format!("method {m} does not gather from VPLs"),
    );
    leave(
        plan.kd_tree,
        "kd-tree and kNN VPL densities",
        format!("only wis-step, wis-hybrid and vsl need them (method {m})"),
    );
    if vpls {
        leave(
            fields.w_in,
            "w_in and glossy terms in VPLs",
            "every VPL material is Lambert: eq. 2 path, f(y) = Kd/pi".into(),
        );
        leave(
            fields.shading,
            "shading normals in VPLs",
            "every surface shades with its face normal".into(),
        );
        leave(
            fields.depth,
            "light-path depths in VPLs",
            "the scene sets no max_depth".into(),
        );
        leave(
            fields.own_lobes,
            "a lobe per VPL",
            "no lobe varies over its surface (textures, anisotropy, normal maps)".into(),
        );
    }
    leave(
        fields.ratio,
        "path-ratio terms in VPLs",
        format!("only wis-path needs them (method {m})"),
    );
    leave(
        plan.dirac_chains,
        "Dirac chains and caustic class",
        "the scene has no mirror or glass".into(),
    );
    leave(
        plan.visibility_rays,
        "light-visibility rays at shooting time",
        "only wis-path --gather-model continue-occluded needs them".into(),
    );
    leave(
        plan.escape_rays,
        "escape samples",
        format!("only the WIS methods measure missing mass (method {m})"),
    );
    leave(
        plan.object_walks,
        "per-object gathering walks",
        "only --normalize object needs them".into(),
    );
    leave(
        plan.resample,
        "VPL resampling by importance to the camera",
        "only vpl, wis-hybrid and vsl with --oversample F, F > 1, use it".into(),
    );
    leave(
        plan.emitter_tree,
        "light tree over the emitters",
        match selection {
            LightSelection::Power => "--light-selection power".into(),
            _ if emitters == 0 => "the scene has no emitters".into(),
            _ => format!(
                "{emitters} emitter(s), fewer than {TREE_MIN_EMITTERS}: picked by power, \
                 one stratified number over all of them"
            ),
        },
    );
    if vpls {
        leave(
            plan.light_tree,
            "light tree over the VPLs",
            "--gather all: every camera sample gathers its whole subset".into(),
        );
    }
    plan
}
