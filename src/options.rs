//! What a render is asked to do: the method, its options, and their validation.
//!
//! A leaf module: it imports nothing from the rest of the crate, so every layer (the scene
//! loader, light transport, the render loop, reports and the CLI) can name a method or an
//! option without importing the layer that acts on it. The options' checks live with them
//! ([`VplOptions::validate`]); `render::RenderConfig::validate` is the one entry point that
//! checks a whole request, so the CLI, the library and `compare` refuse the same things.

use anyhow::{bail, Result};
use serde::{Deserialize, Serialize};

/// An option whose values have names: the command line's and the scene files' spelling of
/// them. Each such type parses its names with `FromStr`, so the library needs no command-line
/// parser; the CLI lists [`Named::ALL`] as the flag's possible values.
pub trait Named: Copy + 'static {
    /// Every value, in the order the help lists them.
    const ALL: &'static [Self];
    /// The value's name (kebab-case, as serde writes it too).
    fn name(&self) -> &'static str;
}

/// Implements [`Named`] and `FromStr` for an enum from its variants' names.
macro_rules! named {
    ($t:ident { $($variant:ident => $name:literal),+ $(,)? }) => {
        impl Named for $t {
            const ALL: &'static [$t] = &[$($t::$variant),+];
            fn name(&self) -> &'static str {
                match self {
                    $($t::$variant => $name),+
                }
            }
        }

        impl std::str::FromStr for $t {
            type Err = String;
            fn from_str(s: &str) -> Result<$t, String> {
                let all = <$t as Named>::ALL;
                all.iter().copied().find(|v| Named::name(v) == s).ok_or_else(|| {
                    let names: Vec<&str> = all.iter().map(Named::name).collect();
                    format!("'{s}' is not one of {}", names.join(", "))
                })
            }
        }
    };
}

/// A rendering method (`--method`, or `method` in a scene's `[render]` table).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Reference path tracer (NEE + BSDF sampling with MIS).
    Pt,
    /// Plain VPL sum (optionally clamped with --clamp).
    Vpl,
    /// VPLs with single-step weighted importance sampling (kNN densities).
    WisStep,
    /// VPLs with full-path weighted importance sampling.
    WisPath,
    /// VPLs with single-step weighting of the singular part of each connection only (where
    /// `G` exceeds a bound that grows with the passes); the bounded part is summed plainly.
    WisHybrid,
    /// Virtual spherical lights: each VPL spread over a sphere of its kNN radius (biased).
    Vsl,
    /// Ambient occlusion (debug view).
    Ao,
    /// Geometric normals (debug view).
    Normals,
}

named!(Method {
    Pt => "pt",
    Vpl => "vpl",
    WisStep => "wis-step",
    WisPath => "wis-path",
    WisHybrid => "wis-hybrid",
    Vsl => "vsl",
    Ao => "ao",
    Normals => "normals",
});

impl Method {
    /// The name used on the command line and in scene files.
    pub fn name(&self) -> &'static str {
        Named::name(self)
    }

    /// The method called `name` (as on the command line).
    pub fn from_name(name: &str) -> Option<Method> {
        name.parse().ok()
    }

    /// Whether the method shoots photons and gathers from VPLs.
    pub fn uses_vpls(&self) -> bool {
        matches!(
            self,
            Method::Vpl | Method::WisStep | Method::WisPath | Method::WisHybrid | Method::Vsl
        )
    }

    /// Whether the method divides by a denominator (weighted importance sampling).
    pub fn is_weighted(&self) -> bool {
        matches!(self, Method::WisStep | Method::WisPath | Method::WisHybrid)
    }

    /// Whether the method estimates kNN areas over each pass's VPLs.
    pub fn needs_knn(&self) -> bool {
        matches!(self, Method::WisStep | Method::WisHybrid | Method::Vsl)
    }

    /// Whether the method is a debug view rather than an estimate of radiance.
    pub fn is_debug_view(&self) -> bool {
        matches!(self, Method::Ao | Method::Normals)
    }
}

/// Missing-mass normalisation of the WIS methods (`--normalize`, docs/design.md 6.2a and 6.3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Normalize {
    /// The paper's estimators as they are: too bright by `1/m(x)` where mass is missing.
    None,
    /// Add the escaped share of gathering samples to the denominator (unbiased estimate).
    #[default]
    Escape,
    /// Divide the denominator by the covered share of gathering walks per object (biased).
    Object,
}

named!(Normalize {
    None => "none",
    Escape => "escape",
    Object => "object",
});

/// The gathering walk whose density full-path weighting divides by (`--gather-model`,
/// docs/design.md 6.2 and 6.3). Its probabilities are in `transport::path_ratio`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum GatherModel {
    /// The paper's: continue with `q`, on termination connect to a light point sampled by `pL`.
    #[default]
    RrConnect,
    /// Terminate at `z` with `(1 - q) v(z)`, continue with `q + (1 - q)(1 - v(z))`; `v(z)` is the
    /// visibility of the lights from `z`, estimated at shooting time.
    ContinueOccluded,
    /// Never terminate by roulette: the walk ends by hitting an emitter through BSDF sampling.
    NoRr,
}

named!(GatherModel {
    RrConnect => "rr-connect",
    ContinueOccluded => "continue-occluded",
    NoRr => "no-rr",
});

/// How a VPL method gathers at a shading point (`--gather`, docs/design.md section 13).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum GatherMode {
    /// `tree` where a camera sample would otherwise gather [`AUTO_TREE_FACTOR`] times
    /// `--tree-samples` VPLs or more (and without shadow-ray roulette), else `all`.
    #[default]
    Auto,
    /// One shadow ray to every VPL of the sample's subset.
    All,
    /// `--tree-samples` VPLs drawn through a light tree, each weighted by its inverse
    /// probability (unbiased for the full sum).
    Tree,
}

named!(GatherMode {
    Auto => "auto",
    All => "all",
    Tree => "tree",
});

/// `--gather auto` draws through the tree once a camera sample's subset holds this many times
/// `--tree-samples` VPLs (131,072 at the default 32): where the full sum costs a second per
/// pass even at 32 x 32. Below, the full sum's lower noise per pass is kept, since the tree's
/// gain at equal time is not measured yet (a pass of 10k VPLs is 21 times faster with it, but
/// noisier; docs/performance.md, "Throughput and scaling").
pub const AUTO_TREE_FACTOR: u32 = 4096;

/// How next-event estimation picks the emitter it samples (`--light-selection`, docs/design.md
/// section 13).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum LightSelection {
    /// `tree` for a scene with at least [`TREE_MIN_EMITTERS`] emitters, else `power`.
    #[default]
    Auto,
    /// By emitted power alone, the same for every shading point.
    Power,
    /// Through a light tree over the emitters, by their importance at the shading point.
    Tree,
}

named!(LightSelection {
    Auto => "auto",
    Power => "power",
    Tree => "tree",
});

/// `--light-selection auto` uses the tree from this many emitters (triangles and point lights)
/// on. Below, the power distribution, whose one stratified number covers all emitters together,
/// is as good: the shipped scenes with a light quad have 2 emitter triangles, the furnaces 12.
pub const TREE_MIN_EMITTERS: usize = 64;

impl LightSelection {
    /// Whether next-event estimation goes through the tree on a scene with `emitters` emitters.
    pub fn uses_tree(self, emitters: usize) -> bool {
        match self {
            LightSelection::Auto => emitters >= TREE_MIN_EMITTERS,
            LightSelection::Power => false,
            LightSelection::Tree => emitters > 0,
        }
    }
}

/// The order in which tiles are handed to the worker threads (`--tile-order`). Every pixel's
/// random numbers depend only on the seed, the pass and the pixel, and per-pass sums are formed
/// per pixel, so the image is bit-identical for every order (tested); the order only changes
/// which part of the image finishes first.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TileOrder {
    /// Rows of tiles from the top.
    #[default]
    Scanline,
    /// Nearest the image centre first.
    CenterOut,
    /// A random permutation drawn from the seed.
    Shuffled,
}

named!(TileOrder {
    Scanline => "scanline",
    CenterOut => "center-out",
    Shuffled => "shuffled",
});

/// Where camera samples take their first 2D samples from (`--sampler`, docs/design.md section
/// 2). Both are unbiased; the choice only changes the noise.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Sampler {
    /// Scrambled Sobol points for the pixel position and the first vertex's light and BSDF
    /// samples, stratified over all of a pixel's passes.
    #[default]
    Sobol,
    /// Everything from the pixel's random stream (for ablations).
    Independent,
}

named!(Sampler {
    Sobol => "sobol",
    Independent => "independent",
});

/// Options of the VPL methods.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct VplOptions {
    /// `--clamp c`: clamp `|x-y|` to at least `c` times the scene diagonal (`vpl` only).
    pub clamp: Option<f32>,
    /// `--glimit G`: the bound `b = G / diag^2` on the geometry term (`vpl`: `min(G, b)`;
    /// `wis-hybrid`: the split between the plain and the weighted part, grown with the passes);
    /// 0 bounds nothing ([`VplOptions::bound`]).
    pub glimit: Option<f32>,
    /// `--compensate`: Kollig-Keller compensation of what `--glimit` clips (`vpl`).
    pub compensate: bool,
    /// `--compensation-rays`: BSDF samples of the compensation at the camera vertex (1 deeper).
    pub compensation_rays: u32,
    /// `--shadow-roulette T`: a connection contributing less than `T` times the mean of its
    /// gather is traced with probability [`SHADOW_ROULETTE_SURVIVAL`] and weighted by its inverse.
    pub shadow_roulette: Option<f32>,
    /// `--knn k` of single-step weighting.
    pub knn: usize,
    /// `--gather-model` of full-path weighting.
    pub gather_model: GatherModel,
    /// `--normalize`: the missing-mass normalisation of the weighted methods.
    pub normalize: Normalize,
    /// `--norm-rays`: escape samples per shading point.
    pub norm_rays: u32,
    /// `--norm-walks`: gathering walks per visible object and pass.
    pub norm_walks: u32,
    /// `--visibility-rays`: light samples estimating `v(z)` per VPL (`continue-occluded`).
    pub visibility_rays: u32,
    /// `--boundary-probes`: probe rays per VPL correcting kNN areas at edges (`wis-step`; 0
    /// gives the paper's plain `A_y = pi r_k^2`).
    pub boundary_probes: u32,
    /// `--oversample F` (`vpl`): shoot `F` times the light paths and keep about one VPL in `F`,
    /// by its importance to what the camera sees, reweighted so the sum stays unbiased (1: off).
    pub oversample: u32,
    /// `--gather`: every VPL of a sample's subset, or `tree_samples` drawn through a light tree.
    pub gather: GatherMode,
    /// `--tree-samples K`: VPLs drawn per camera sample with the tree.
    pub tree_samples: u32,
}

impl Default for VplOptions {
    fn default() -> Self {
        VplOptions {
            clamp: None,
            glimit: None,
            compensate: false,
            compensation_rays: 2,
            shadow_roulette: None,
            knn: 16,
            gather_model: GatherModel::RrConnect,
            normalize: Normalize::Escape,
            norm_rays: 4,
            norm_walks: 64,
            visibility_rays: 4,
            boundary_probes: 16,
            oversample: 1,
            gather: GatherMode::Auto,
            tree_samples: 32,
        }
    }
}

impl VplOptions {
    /// `--glimit`, where it bounds anything (`--glimit 0` turns off a scene's bound).
    pub fn bound(&self) -> Option<f32> {
        self.glimit.filter(|&g| g > 0.0)
    }

    /// Whether a pass whose camera samples would each gather `vpls_per_sample` VPLs draws
    /// through a light tree (`--gather`; `auto`: beyond [`AUTO_TREE_FACTOR`] times
    /// `--tree-samples`, and never with shadow-ray roulette, which thins the full sum instead).
    pub fn gathers_through_tree(&self, vpls_per_sample: f64) -> bool {
        match self.gather {
            GatherMode::All => false,
            GatherMode::Tree => true,
            GatherMode::Auto => {
                self.shadow_roulette.is_none()
                    && vpls_per_sample >= AUTO_TREE_FACTOR as f64 * self.tree_samples as f64
            }
        }
    }

    /// Whether every pass gathers through the light tree, whatever its VPL count.
    pub fn always_tree(&self) -> bool {
        self.gather == GatherMode::Tree
    }

    /// Rejects impossible settings.
    pub fn validate(&self) -> Result<()> {
        if let Some(c) = self.clamp {
            if !(c.is_finite() && c >= 0.0) {
                bail!("--clamp must be a non-negative fraction of the scene diagonal, got {c}");
            }
        }
        if let Some(g) = self.glimit {
            if !(g.is_finite() && g >= 0.0) {
                bail!(
                    "--glimit must be a non-negative bound (relative to the scene diagonal; 0: \
                     none), got {g}"
                );
            }
        }
        if self.compensate && self.bound().is_none() {
            bail!("--compensate recovers what --glimit clips: give --glimit too");
        }
        if self.compensate && self.compensation_rays == 0 {
            bail!("--compensation-rays must be at least 1 with --compensate");
        }
        if let Some(t) = self.shadow_roulette {
            if !(t.is_finite() && t > 0.0) {
                bail!(
                    "--shadow-roulette must be a positive share of the mean contribution, got {t}"
                );
            }
        }
        if self.knn == 0 {
            bail!("--knn must be at least 1");
        }
        if self.norm_rays == 0 {
            bail!("--norm-rays must be at least 1");
        }
        if self.visibility_rays == 0 {
            bail!("--visibility-rays must be at least 1");
        }
        if self.oversample == 0 {
            bail!("--oversample must be at least 1 (1 keeps every VPL)");
        }
        if !(1..=1 << 16).contains(&self.tree_samples) {
            bail!(
                "--tree-samples must be between 1 and 65536 VPLs per camera sample, got {}",
                self.tree_samples
            );
        }
        if self.gather == GatherMode::Tree && self.shadow_roulette.is_some() {
            bail!(
                "--shadow-roulette thins the full sum's rays; --gather tree draws its VPLs \
                 already: use one of them"
            );
        }
        if self.normalize == Normalize::Object && self.norm_walks == 0 {
            bail!("--normalize object needs --norm-walks of at least 1 (0 walks measure nothing)");
        }
        Ok(())
    }
}

/// The probability that a connection below the `--shadow-roulette` threshold is traced
/// (pbrt-v2's value).
pub const SHADOW_ROULETTE_SURVIVAL: f32 = 0.1;

/// A shard of a render (`--shard I/N`): passes `index, index + count, ...`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Shard {
    pub index: u32,
    pub count: u32,
}

impl std::str::FromStr for Shard {
    type Err = String;
    /// Parses `I/N`.
    fn from_str(s: &str) -> Result<Shard, String> {
        let (i, n) = s
            .split_once('/')
            .ok_or_else(|| format!("shard '{s}' is not of the form I/N"))?;
        let index: u32 = i
            .trim()
            .parse()
            .map_err(|_| format!("shard index '{i}' is not a number"))?;
        let count: u32 = n
            .trim()
            .parse()
            .map_err(|_| format!("shard count '{n}' is not a number"))?;
        if count == 0 || index >= count {
            return Err(format!("shard {index}/{count}: need 0 <= I < N"));
        }
        Ok(Shard { index, count })
    }
}

impl Shard {
    /// Whether pass `pass` belongs to this shard.
    pub fn owns(&self, pass: u32) -> bool {
        pass % self.count == self.index
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn object_normalisation_without_walks_is_refused() {
        let options = VplOptions {
            normalize: Normalize::Object,
            norm_walks: 0,
            ..VplOptions::default()
        };
        let e = options.validate().unwrap_err().to_string();
        assert!(e.contains("--norm-walks"), "{e}");
        // Without object normalisation the walk count is unused and 0 is fine.
        let escape = VplOptions {
            norm_walks: 0,
            ..VplOptions::default()
        };
        assert!(escape.validate().is_ok());
    }

    #[test]
    fn shards_parse_and_own_their_passes() {
        let s: Shard = "1/3".parse().unwrap();
        assert_eq!(s, Shard { index: 1, count: 3 });
        assert_eq!((0..7).filter(|&p| s.owns(p)).collect::<Vec<_>>(), [1, 4]);
        for bad in ["3/3", "1", "a/2", "0/0"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }

    #[test]
    fn method_names_round_trip() {
        for m in [
            Method::Pt,
            Method::Vpl,
            Method::WisStep,
            Method::WisPath,
            Method::WisHybrid,
            Method::Vsl,
            Method::Ao,
            Method::Normals,
        ] {
            assert_eq!(Method::from_name(m.name()), Some(m));
        }
        assert_eq!(Method::from_name("photon"), None);
    }

    /// Every named value parses from its name, and its name is the one serde writes.
    fn names_round_trip<T>()
    where
        T: Named + Serialize + std::str::FromStr<Err = String> + PartialEq + std::fmt::Debug,
    {
        for v in T::ALL {
            assert_eq!(v.name().parse::<T>(), Ok(*v));
            assert_eq!(serde_json::to_value(v).unwrap(), v.name());
        }
        assert!("no-such-value".parse::<T>().is_err());
    }

    #[test]
    fn every_option_name_round_trips_and_matches_serde() {
        names_round_trip::<Method>();
        names_round_trip::<Normalize>();
        names_round_trip::<GatherModel>();
        names_round_trip::<GatherMode>();
        names_round_trip::<LightSelection>();
        names_round_trip::<TileOrder>();
        names_round_trip::<Sampler>();
    }
}
