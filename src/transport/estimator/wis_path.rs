//! `wis-path`: full-path weighting (docs/design.md section 6.2, paper section 3.2).
//!
//! `D2(x) = (1/N_L) sum_paths sum_{y on path} V(x,y) r_y(x)` with `r_y(x) = P_g / P_s`, the
//! density of the reversed path under the gathering walk over its shooting density. The
//! shooting-time part of `r_y` comes from [`crate::transport::path_ratio`]; this file adds the
//! two factors that depend on `x`: `t_k = pdf_x(w_x zk | wo) J(x->zk)` and, for glossy VPLs,
//! the reverse pdf at `zk`.

use super::gather::Connection;
use super::Weighting;
use crate::material::Material;
use crate::options::GatherModel;
use crate::transport::normalize::WalkModel;
use crate::transport::vpl_set::VplSet;

/// Full-path weighting under a gathering model (`--gather-model`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FullPath {
    pub model: GatherModel,
}

impl FullPath {
    /// The weighting of the gathering walk `model`.
    pub fn new(model: GatherModel) -> FullPath {
        FullPath { model }
    }
}

impl Weighting for FullPath {
    fn is_weighted(&self) -> bool {
        true
    }

    #[inline]
    fn density_term(&self, vpls: &VplSet, c: &Connection, pdf_x: f32, vpl_bsdf: &Material) -> f64 {
        let i = c.vpl as usize;
        // pdf_rev(zk) towards z_{k-1} given the direction to x; folded into the stored ratio at
        // shooting time for Lambert VPLs, where it does not depend on x.
        let pdf_rev = if vpl_bsdf.is_glossy() && self.model.needs_reverse_pdf(vpls.bounce[i]) {
            vpl_bsdf.pdf(vpls.normal[i], vpls.w_in[i], -c.w)
        } else {
            1.0
        };
        path_term(pdf_x, c, vpls.ratio[i], pdf_rev, vpls.light_paths)
    }

    fn walk_model<'a>(&self, _vpls: &'a VplSet) -> Option<WalkModel<'a>> {
        Some(WalkModel::Path(self.model))
    }
}

/// One VPL's term of `D2`: `t_k * ratio * pdf_rev / N_L`, `t_k = pdf_x J(x->y)`.
#[inline]
pub fn path_term(pdf_x: f32, c: &Connection, ratio: f64, pdf_rev: f32, light_paths: u32) -> f64 {
    let t_k = pdf_x as f64 * c.jacobian();
    t_k * ratio * pdf_rev as f64 / light_paths as f64
}
