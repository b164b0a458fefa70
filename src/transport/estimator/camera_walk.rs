//! The camera side of every VPL method (docs/design.md section 4): a path from the eye that
//! gathers VPLs wherever a vertex has a lobe the VPLs carry, and path traces the rest.
//!
//! A material's lobes split into the part the VPLs carry, `f_vpl` ([`Material::eval_vpl`]:
//! diffuse lobes, a rough plastic's base, the paper's Phong), and the rest, glossy and Dirac,
//! which is path traced ([`Material::vpl_part`]). A VPL gather at `x` counts exactly the paths
//! whose scatterings at `x` and at the next vertex `y` both go through the VPL-carried parts
//! (the VPL at `y` holds all light arriving at `y`). So each vertex may scatter with some of
//! its lobes ([`Lobes`]): the camera's first vertex with all of them; a vertex reached through
//! the previous vertex's `f_vpl` with its path-traced part only (its own `f_vpl` is the gather
//! before it); a vertex reached through `f - f_vpl` or a Dirac lobe with all of them again.
//! At each vertex:
//!
//! - emission found there, weighted against light sampling at the vertex before it (with the
//!   lobes that vertex could scatter with);
//! - next-event estimation with the vertex's allowed lobes;
//! - the VPL gather, if `f_vpl` is allowed and not zero;
//! - one BSDF sample: a Dirac direction continues with all lobes, a non-Dirac one through
//!   `f_vpl` (next vertex: path-traced part only) or through `f - f_vpl` (next vertex: all),
//!   chosen in proportion to the two weights and divided by the choice's probability.
//!
//! A Lambert scene's walk is the first hit's gather and direct light, its BSDF sample traced
//! for the emission it finds, and the Dirac chains behind it; a glossy floor is path traced to
//! the diffuse walls it reflects, which gather there. Every path is counted once, and the walk
//! ends as the path tracer's does (`max_depth`, roulette after the first bounces).

use super::gather::Gathered;
use crate::accel::Ray;
use crate::geometry::facing;
use crate::material::{Lobes, VplPart};
use crate::scene::SurfacePoint;
use crate::transport::direct::{emission_mis_weight, emitted, environment_radiance, sample_light};
use crate::transport::pt::continuation;
use crate::transport::receiver::{max_vpl_depth, Receiver};
use crate::transport::{spawn_ray, Context, Worker, MAX_PATH_LENGTH};
use glam::Vec3;

/// What the walk asks of a VPL pass at each vertex that gathers.
pub trait Gatherer {
    /// The VPL-carried radiance reflected at `x` towards `x.wo` (with its compensation) and,
    /// for the walk's `first` gather of a weighted method, its denominator; `prim` is the
    /// triangle `x` lies on.
    fn gather(
        &self,
        ctx: &Context,
        x: &Receiver,
        prim: u32,
        first: bool,
        worker: &mut Worker,
    ) -> Gathered;
}

/// The state of a walk between two vertices.
#[derive(Clone, Copy, Debug)]
pub struct WalkState {
    /// Throughput from the eye to the next vertex through the lobes the walk chose.
    pub beta: Vec3,
    /// Throughput of emission found at the next vertex: through every lobe the last vertex
    /// could scatter with (emission is direct light there, whatever the walk chose).
    pub beta_emission: Vec3,
    /// The lobes the next vertex may scatter with.
    pub lobes: Lobes,
    /// Whether the last scattering was Dirac (or the ray is the camera's): emission found
    /// next counts in full.
    pub specular: bool,
    /// The last BSDF sample's pdf, and the vertex it left with its normal facing the side it
    /// scattered on (the MIS weight of emission found next).
    pub prev_pdf: f32,
    pub prev_p: Vec3,
    pub prev_n: Vec3,
    /// Vertices already on the path.
    pub depth: u32,
}

impl WalkState {
    /// The state of a camera ray from `origin`.
    pub fn camera(origin: Vec3) -> WalkState {
        WalkState {
            beta: Vec3::ONE,
            beta_emission: Vec3::ONE,
            lobes: Lobes::All,
            specular: true,
            prev_pdf: 0.0,
            prev_p: origin,
            prev_n: Vec3::Z,
            depth: 0,
        }
    }
}

/// What a walk found.
#[derive(Clone, Copy, Debug, Default)]
pub struct Walked {
    /// Emission, direct light, path-traced light and every gather but the first.
    pub plain: Vec3,
    /// The first gather and the throughput it is seen with (a weighted method weights it).
    pub first: Option<(Vec3, Gathered)>,
}

/// Walks `ray` from `state`. `first_hit`: the ray's closest hit where the caller traced it;
/// `skip_emission`: leave out the emission of the first vertex (counted by the caller).
pub fn walk(
    ctx: &Context,
    mut ray: Ray,
    mut state: WalkState,
    mut first_hit: Option<Option<SurfacePoint>>,
    mut skip_emission: bool,
    gatherer: &dyn Gatherer,
    worker: &mut Worker,
) -> Walked {
    let mut out = Walked::default();
    let paths = &ctx.scene.paths;
    loop {
        if state.depth >= MAX_PATH_LENGTH {
            worker.counters.depth_cap += 1;
            break;
        }
        let found = match first_hit.take() {
            Some(found) => found,
            None => ctx
                .trace_path(&ray, state.depth, &mut worker.counters)
                .map(|(_, x)| x),
        };
        let hidden = state.depth == 0 && paths.hide_emitters;
        let emission_counts = !std::mem::take(&mut skip_emission) && !hidden;
        let Some(mut x) = found else {
            if emission_counts {
                let pdf_bsdf = (!state.specular).then_some(state.prev_pdf);
                out.plain += state.beta_emission
                    * environment_radiance(ctx, ray.direction().normalize(), pdf_bsdf);
            }
            break;
        };
        let wo = -ray.direction().normalize();
        if emission_counts {
            let le = emitted(ctx, &x, wo);
            if le != Vec3::ZERO {
                let w = if state.specular {
                    1.0
                } else {
                    emission_mis_weight(ctx, state.prev_p, state.prev_n, &x, wo, state.prev_pdf)
                };
                out.plain += state.beta_emission * le * w;
            }
        }
        if state.beta == Vec3::ZERO || !paths.continues_after(state.depth) {
            break;
        }
        let bsdf = ctx.scene.bsdf(&mut x, wo);
        let lobes = state.lobes;
        let part = bsdf.vpl_part();
        let gathers = lobes != Lobes::PathTraced && part != VplPart::Nothing;
        let traces = lobes != Lobes::Vpl && (part != VplPart::Whole || bsdf.has_dirac_part());
        if !gathers && !traces {
            break;
        }
        if !bsdf.is_dirac() {
            out.plain += state.beta * sample_light(ctx, &x, &bsdf, wo, lobes, worker);
        }
        // The BSDF sample is drawn before the gather, so that the camera sample's Sobol pairs
        // go to direct light and the first bounce, as in the path tracer; the gather's own
        // draws (escape samples, compensation) come after.
        let sample = worker.sample_bsdf(&bsdf, x.ns, wo);
        if !bsdf.is_dirac() {
            let max_depth = max_vpl_depth(paths.max_depth, state.depth);
            if gathers && max_depth > 0 {
                let mut receiver = Receiver::new(x.p, x.n, x.ns, wo, &bsdf);
                receiver.depth = state.depth;
                receiver.max_vpl_depth = max_depth;
                let first = out.first.is_none();
                let g = gatherer.gather(ctx, &receiver, x.prim, first, worker);
                match first {
                    true => out.first = Some((state.beta, g)),
                    false => out.plain += state.beta * (g.sum + g.plain),
                }
            }
        }
        let Some(s) = sample else {
            break;
        };
        let (w_emission, w_next, next) = if s.dirac {
            if lobes == Lobes::Vpl {
                break;
            }
            (s.weight, s.weight, Lobes::All)
        } else {
            // `f_vpl cos / pdf` and `(f - f_vpl) cos / pdf`, as far as the vertex may use them.
            let (f_vpl, f_path) = match part {
                VplPart::Whole => (s.weight, Vec3::ZERO),
                VplPart::Nothing => (Vec3::ZERO, s.weight),
                VplPart::Diffuse => {
                    let k = x.ns.dot(s.wi).abs() / s.pdf;
                    let f_vpl = bsdf.eval_vpl(x.ns, s.wi, wo) * k;
                    (f_vpl, (s.weight - f_vpl).max(Vec3::ZERO))
                }
            };
            let (f_vpl, f_path) = match lobes {
                Lobes::All => (f_vpl, f_path),
                Lobes::PathTraced => (Vec3::ZERO, f_path),
                Lobes::Vpl => (f_vpl, Vec3::ZERO),
            };
            let (next_weight, next) = choose_lobe(f_vpl, f_path, || worker.rng.uniform());
            (f_vpl + f_path, next_weight, next)
        };
        let beta = state.beta * w_next;
        let beta_emission = state.beta * w_emission;
        if beta_emission == Vec3::ZERO {
            // Nothing the vertex may scatter with goes this way (a smooth plastic's base
            // sampled where only its coat is allowed): no ray to trace.
            break;
        }
        let q = continuation(state.depth + 1, beta.max(beta_emission));
        if q < 1.0 && !(worker.rng.uniform() < q) {
            break;
        }
        state = WalkState {
            beta: beta / q,
            beta_emission: beta_emission / q,
            lobes: next,
            specular: s.dirac,
            prev_pdf: s.pdf,
            prev_p: x.p,
            prev_n: facing(x.n, wo),
            depth: state.depth + 1,
        };
        ray = spawn_ray(x.p, x.n, s.wi);
    }
    out
}

/// Which part of a non-Dirac sample the walk goes on with, given the weights `w_vpl` and
/// `w_path` of its VPL-carried and path-traced parts: one of them, chosen in proportion to
/// their sums (drawing `u` only where both are positive), its weight divided by the
/// probability of the choice, and the lobes the next vertex may use.
#[inline]
pub fn choose_lobe(w_vpl: Vec3, w_path: Vec3, u: impl FnOnce() -> f32) -> (Vec3, Lobes) {
    let (a, b) = (w_vpl.element_sum(), w_path.element_sum());
    if !(b > 0.0) {
        return (w_vpl, Lobes::PathTraced);
    }
    if !(a > 0.0) {
        return (w_path, Lobes::All);
    }
    let p_path = b / (a + b);
    if u() < p_path {
        (w_path / p_path, Lobes::All)
    } else {
        (w_vpl / (1.0 - p_path), Lobes::PathTraced)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The choice is unbiased for both parts: over many draws, the mean weight sent on
    /// through each part is that part's weight.
    #[test]
    fn choosing_a_lobe_keeps_each_parts_expectation() {
        let (w_vpl, w_path) = (Vec3::new(0.3, 0.2, 0.1), Vec3::new(0.05, 0.5, 0.2));
        let n = 200_000;
        let (mut vpl, mut path) = (Vec3::ZERO, Vec3::ZERO);
        let mut rng = crate::sampling::Rng::new(9, 0, 0, crate::sampling::Purpose::Test);
        for _ in 0..n {
            match choose_lobe(w_vpl, w_path, || rng.uniform()) {
                (w, Lobes::All) => path += w,
                (w, _) => vpl += w,
            }
        }
        let (vpl, path) = (vpl / n as f32, path / n as f32);
        // Binomial noise of the choice: p = 1.05 / 1.35, s.e. of the mean about 0.002.
        assert!((vpl - w_vpl).abs().max_element() < 0.01, "{vpl} vs {w_vpl}");
        assert!(
            (path - w_path).abs().max_element() < 0.01,
            "{path} vs {w_path}"
        );
        // One part alone is taken without a draw.
        let only = choose_lobe(w_vpl, Vec3::ZERO, || panic!("no draw"));
        assert_eq!(only, (w_vpl, Lobes::PathTraced));
        let only = choose_lobe(Vec3::ZERO, w_path, || panic!("no draw"));
        assert_eq!(only, (w_path, Lobes::All));
    }
}
