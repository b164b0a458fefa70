//! Direct light at a non-Dirac vertex: light sampling combined with BSDF sampling by the power
//! heuristic (docs/design.md section 4). Shared by the path tracer and the VPL methods.

use super::{Context, Worker};
use crate::geometry::facing;
use crate::material::Material;
use crate::sampling::power_heuristic;
use crate::scene::SurfacePoint;
use glam::Vec3;

/// The light-sampling half of direct lighting at `x`: one emitter point, one shadow ray, weighted
/// against the BSDF sampling that could have found the same point.
pub fn sample_light(
    ctx: &Context,
    x: &SurfacePoint,
    bsdf: &Material,
    wo: Vec3,
    worker: &mut Worker,
) -> Vec3 {
    let u = worker.sample_2d();
    let rng = &mut worker.rng;
    let n_gather = facing(x.n, wo);
    let Some(ls) = ctx
        .lights
        .sample_at(ctx.scene, x.p, n_gather, u, || rng.uniform())
    else {
        return Vec3::ZERO;
    };
    let to_light = ls.position - x.p;
    let dist2 = to_light.length_squared();
    if !(dist2 > 0.0) {
        return Vec3::ZERO;
    }
    let wi = to_light / dist2.sqrt();
    let f = bsdf.eval(x.ns, wi, wo);
    if f == Vec3::ZERO {
        return Vec3::ZERO;
    }
    let cos_x = x.ns.dot(wi).abs();
    let (contribution, mis) = match ls.normal {
        Some(nl) => {
            let cos_l = nl.dot(-wi);
            if cos_l <= 0.0 {
                return Vec3::ZERO; // emitters are one-sided
            }
            // pL converted to solid angle at x.
            let pdf_light = ls.pdf * dist2 / cos_l;
            let pdf_bsdf = bsdf.pdf(x.ns, wi, wo);
            (
                ls.emission * f * (cos_x / pdf_light),
                power_heuristic(pdf_light, pdf_bsdf),
            )
        }
        // A point light is Dirac in position: BSDF sampling never finds it.
        None => (ls.emission * f * (cos_x / (dist2 * ls.pdf)), 1.0),
    };
    worker.counters.rays.shadow_direct += 1;
    if ctx.visible(x.p, x.n, ls.position, ls.normal) {
        contribution * mis
    } else {
        Vec3::ZERO
    }
}

/// MIS weight of emission found by a BSDF sample from `from` (pdf `pdf_bsdf`; `from_n` its
/// normal facing the side it gathers on) at the emitter point `hit`, against light sampling.
#[inline]
pub fn emission_mis_weight(
    ctx: &Context,
    from: Vec3,
    from_n: Vec3,
    hit: &SurfacePoint,
    wo_at_hit: Vec3,
    pdf_bsdf: f32,
) -> f32 {
    let cos_l = hit.n.dot(wo_at_hit);
    if cos_l <= 0.0 {
        return 0.0;
    }
    let dist2 = (hit.p - from).length_squared();
    let pdf_light = ctx.lights.pdf_area_at(ctx.scene, hit.prim, from, from_n) * dist2 / cos_l;
    power_heuristic(pdf_bsdf, pdf_light)
}

/// Emitted radiance of the surface at `sp` towards `wo` (one-sided emitters).
#[inline]
pub fn emitted(ctx: &Context, sp: &SurfacePoint, wo: Vec3) -> Vec3 {
    let le = ctx.scene.material(sp).emission;
    if le != Vec3::ZERO && sp.n.dot(wo) > 0.0 {
        le
    } else {
        Vec3::ZERO
    }
}
