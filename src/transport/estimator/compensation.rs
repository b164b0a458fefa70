//! Kollig-Keller bias compensation (2004) of the clamped VPL sum `vpl --glimit G --compensate`
//! (docs/design.md section 12).
//!
//! The clamped sum estimates `int f_x min(G, b) V L_r(y -> x) dA_y`. What it clips is
//! `int f_x (G - b)^+ V L_r dA_y = int_Omega f_x cos_x (1 - b / G(x, x'(w)))^+ L_r(x'(w) -> x) dw`,
//! estimated here by sampling `w` from the BSDF at `x`: a ray that finds `x'` within
//! `sqrt(cos_x / b)` (beyond it `G <= cos_x / d^2 < b`) weighs `f cos / pdf (1 - b/G)` by the
//! radiance *reflected* at `x'` towards `x`. The caller estimates that radiance with the same
//! clamped estimator at `x'` and its own compensation, recursively; `x'`'s emission is never part
//! of it, since a VPL at `y` carries only reflected light (counting it is pbrt-v2's bug).

use crate::accel::Ray;
use crate::geometry::offset_ray_origin;
use crate::material::VplPart;
use crate::scene::SurfacePoint;
use crate::transport::receiver::Receiver;
use crate::transport::{Context, Worker};
use glam::Vec3;

/// Compensation vertices a camera sample may chain before the recursion is cut (and counted).
/// Each level needs a BSDF sample that lands within `sqrt(cos / b)`, so deep chains are rare
/// everywhere but in creases, where the bound is what keeps the recursion finite.
pub const MAX_COMPENSATION_DEPTH: u32 = 8;

/// The compensation of one VPL method: the bound on `G` and the BSDF samples at the camera
/// vertex (one at each deeper vertex, as pbrt-v2 does).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Compensation {
    pub bound: f32,
    pub rays: u32,
}

/// A compensation sample that found a surface where `G` exceeds the bound.
pub struct CompensationHit {
    /// The point `x'` whose reflected radiance is needed.
    pub x: SurfacePoint,
    /// The direction from `x'` back to `x`.
    pub wo: Vec3,
    /// `f_vpl cos_x / pdf * (1 - b / G(x, x'))`.
    pub weight: Vec3,
}

/// One BSDF sample of the compensation at `x`; `None` when it cannot contribute (a Dirac
/// sample, which the VPL sum never clamped; a miss within the bound's reach; a Dirac `x'`, which
/// holds no VPLs; or `G` below the bound).
pub fn sample(
    ctx: &Context,
    x: &Receiver,
    bound: f32,
    worker: &mut Worker,
) -> Option<CompensationHit> {
    let s = worker.sample_bsdf(x.bsdf, x.ns, x.wo)?;
    let cos_x = x.n.dot(s.wi);
    // The VPL sum connects only to the side of x it faces (cosine culling): so does this.
    if s.dirac || !(cos_x > 0.0) {
        return None;
    }
    // The VPL sum clipped the VPL-carried lobe only.
    let weight = x.bsdf.eval_vpl(x.ns, s.wi, x.wo) * (x.ns.dot(s.wi).abs() / s.pdf);
    if weight == Vec3::ZERO {
        return None;
    }
    let reach = (cos_x / bound).sqrt();
    worker.counters.rays.compensation += 1;
    let ray = Ray::new(offset_ray_origin(x.p, x.n, s.wi), s.wi, reach);
    let (_, y) = ctx.trace(&ray)?;
    if ctx.scene.base_lobe(y.material).vpl_part() == VplPart::Nothing {
        return None;
    }
    // G as the VPL sum would compute it for a VPL at y: from the points, not the offset ray.
    let d = y.p - x.p;
    let dist2 = d.length_squared();
    let w = d / dist2.sqrt();
    let g = x.n.dot(w).max(0.0) * y.n.dot(w).abs() / dist2;
    let share = clipped_share(g, bound);
    (share > 0.0).then(|| CompensationHit {
        x: y,
        wo: -w,
        weight: weight * share,
    })
}

/// The share of a connection's `G` that the bound clips: `(1 - b / G)^+` (0 for a `G` that is
/// not finite, where `x'` is `x` itself).
#[inline]
pub fn clipped_share(g: f32, bound: f32) -> f32 {
    if g.is_finite() && g > bound {
        1.0 - bound / g
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::clipped_share;

    /// `min(G, b) + G (1 - b/G) = G`: the clamp and the compensation together are the whole
    /// geometry term, whichever side of the bound `G` lies.
    #[test]
    fn clamp_and_clipped_share_make_the_whole_g() {
        for (g, b) in [
            (0.5f32, 1.0),
            (1.0, 1.0),
            (3.0, 1.0),
            (1e6, 2.5),
            (0.0, 1.0),
        ] {
            let whole = g.min(b) + g * clipped_share(g, b);
            assert!(
                (whole - g).abs() <= 1e-6 * g.max(1.0),
                "G {g} b {b}: {whole}"
            );
        }
        assert_eq!(clipped_share(f32::INFINITY, 1.0), 0.0);
    }
}
