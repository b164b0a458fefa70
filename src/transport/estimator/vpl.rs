//! `vpl` and `vpl --clamp c` (docs/design.md section 6.0): the plain VPL sum, optionally with the
//! biased clamping of common VPL renderers, `|x-y|^2 -> max(|x-y|^2, (c diag)^2)` in `G`.

use super::gather::Connection;
use super::Weighting;
use crate::transport::normalize::WalkModel;
use crate::transport::vpl_set::VplSet;

/// The unweighted VPL sum, `L_ind = sum_y c_y`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Unweighted {
    /// `(c * diag)^2` for `--clamp c`, else 0.
    pub clamp2: f32,
}

impl Unweighted {
    /// The sum with `--clamp clamp` (a fraction of the scene diagonal `diagonal`), if any.
    pub fn new(clamp: Option<f32>, diagonal: f32) -> Unweighted {
        Unweighted {
            clamp2: clamp_distance2(clamp, diagonal),
        }
    }
}

impl Weighting for Unweighted {
    fn is_weighted(&self) -> bool {
        false
    }

    /// `G = cos_x cos_y / max(|x-y|^2, clamp2)`.
    #[inline]
    fn g(&self, c: &Connection) -> f32 {
        c.cos_x * c.cos_y / g_distance2(c.dist2, self.clamp2)
    }

    fn walk_model<'a>(&self, _vpls: &'a VplSet) -> Option<WalkModel<'a>> {
        None
    }
}

/// The squared distance used in `G(x, y)`: `max(d2, clamp2)` (`clamp2 = 0` for no clamping).
#[inline]
pub fn g_distance2(dist2: f32, clamp2: f32) -> f32 {
    dist2.max(clamp2)
}

/// `(c * diag)^2`, or 0 without clamping.
pub fn clamp_distance2(clamp: Option<f32>, diagonal: f32) -> f32 {
    clamp.map_or(0.0, |c| (c * diagonal).powi(2))
}
