//! Direct light at a non-Dirac vertex: light sampling combined with BSDF sampling by the power
//! heuristic (docs/design.md section 4). Shared by the path tracer and the VPL methods.

use super::{Context, Worker};
use crate::geometry::facing;
use crate::material::{Lobes, Material};
use crate::sampling::power_heuristic;
use crate::scene::SurfacePoint;
use glam::Vec3;

/// The light-sampling half of direct lighting at `x`: one emitter point, one shadow ray, weighted
/// against the BSDF sampling that could have found the same point; `f` restricted to `lobes`.
pub fn sample_light(
    ctx: &Context,
    x: &SurfacePoint,
    bsdf: &Material,
    wo: Vec3,
    lobes: Lobes,
    worker: &mut Worker,
) -> Vec3 {
    let p_env = env_share(ctx);
    if p_env > 0.0 && (p_env == 1.0 || worker.rng.uniform() < p_env) {
        return sample_environment(ctx, x, bsdf, wo, lobes, p_env, worker);
    }
    let u = worker.sample_2d();
    let rng = &mut worker.rng;
    let n_gather = facing(x.n, wo);
    let Some(ls) = ctx
        .lights
        .sample_at(ctx.scene, x.p, n_gather, u, || rng.uniform())
    else {
        return Vec3::ZERO;
    };
    if ls.emission == Vec3::ZERO {
        return Vec3::ZERO; // outside a spot light's cone
    }
    if let Some(wi) = ls.towards {
        return directional(ctx, x, bsdf, wo, lobes, &ls, wi, p_env, worker);
    }
    let to_light = ls.position - x.p;
    let dist2 = to_light.length_squared();
    if !(dist2 > 0.0) {
        return Vec3::ZERO;
    }
    let wi = to_light / dist2.sqrt();
    let f = bsdf.eval_lobes(lobes, x.ns, wi, wo);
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
            let pdf_light = (1.0 - p_env) * ls.pdf * dist2 / cos_l;
            let pdf_bsdf = bsdf.pdf(x.ns, wi, wo);
            (
                ls.emission * f * (cos_x / pdf_light),
                power_heuristic(pdf_light, pdf_bsdf),
            )
        }
        // A point (or spot) light is Dirac in position: BSDF sampling never finds it.
        None => (
            ls.emission * f * (cos_x / (dist2 * ls.pdf * (1.0 - p_env))),
            1.0,
        ),
    };
    worker.counters.rays.shadow_direct += 1;
    if ctx.visible(x.p, x.n, ls.position, ls.normal) {
        contribution * mis
    } else {
        Vec3::ZERO
    }
}

/// Next-event estimation towards a directional light of irradiance `ls.emission` arriving
/// from `wi`: Dirac in direction, so BSDF sampling never finds it (no MIS weight), and its
/// shadow ray goes to infinity.
#[allow(clippy::too_many_arguments)]
fn directional(
    ctx: &Context,
    x: &SurfacePoint,
    bsdf: &Material,
    wo: Vec3,
    lobes: Lobes,
    ls: &crate::scene::LightSample,
    wi: Vec3,
    p_env: f32,
    worker: &mut Worker,
) -> Vec3 {
    let f = bsdf.eval_lobes(lobes, x.ns, wi, wo);
    if f == Vec3::ZERO {
        return Vec3::ZERO;
    }
    let contribution = ls.emission * f * (x.ns.dot(wi).abs() / (ls.pdf * (1.0 - p_env)));
    worker.counters.rays.shadow_direct += 1;
    if ctx.escapes(x.p, x.n, wi) {
        contribution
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
    let pdf_light =
        (1.0 - env_share(ctx)) * ctx.lights.pdf_area_at(ctx.scene, hit.prim, from, from_n) * dist2
            / cos_l;
    power_heuristic(pdf_bsdf, pdf_light)
}

/// The probability that next-event estimation samples the environment: 1 when it is the only
/// light, one half beside other emitters, 0 without one.
#[inline]
pub fn env_share(ctx: &Context) -> f32 {
    match (&ctx.scene.environment, ctx.lights.is_empty()) {
        (None, _) => 0.0,
        (Some(_), true) => 1.0,
        (Some(_), false) => 0.5,
    }
}

/// Next-event estimation towards the environment: a direction by the map's luminance
/// (chosen with probability `p_env`), a shadow ray to infinity, weighted against BSDF
/// sampling.
fn sample_environment(
    ctx: &Context,
    x: &SurfacePoint,
    bsdf: &Material,
    wo: Vec3,
    lobes: Lobes,
    p_env: f32,
    worker: &mut Worker,
) -> Vec3 {
    let env = ctx.scene.environment.as_ref().expect("p_env > 0");
    let Some((wi, le, pdf)) = env.sample(worker.sample_2d()) else {
        return Vec3::ZERO;
    };
    let f = bsdf.eval_lobes(lobes, x.ns, wi, wo);
    if f == Vec3::ZERO {
        return Vec3::ZERO;
    }
    let pdf_light = p_env * pdf;
    let w = power_heuristic(pdf_light, bsdf.pdf(x.ns, wi, wo));
    worker.counters.rays.shadow_direct += 1;
    if ctx.escapes(x.p, x.n, wi) {
        le * f * (x.ns.dot(wi).abs() / pdf_light * w)
    } else {
        Vec3::ZERO
    }
}

/// Radiance from the environment along a ray that left the scene in direction `dir`, with
/// its MIS weight against light sampling when a BSDF sample from a non-Dirac vertex found it
/// (`pdf_bsdf`; `None` after a Dirac bounce or from the eye).
#[inline]
pub fn environment_radiance(ctx: &Context, dir: Vec3, pdf_bsdf: Option<f32>) -> Vec3 {
    let Some(env) = &ctx.scene.environment else {
        return Vec3::ZERO;
    };
    let le = env.eval(dir);
    match pdf_bsdf {
        None => le,
        Some(pdf) => le * power_heuristic(pdf, env_share(ctx) * env.pdf(dir)),
    }
}

/// Emitted radiance of the surface at `sp` towards `wo` (one-sided emitters).
#[inline]
pub fn emitted(ctx: &Context, sp: &SurfacePoint, wo: Vec3) -> Vec3 {
    let le = ctx.scene.emission_at(sp);
    if le != Vec3::ZERO && sp.n.dot(wo) > 0.0 {
        le
    } else {
        Vec3::ZERO
    }
}
