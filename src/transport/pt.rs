//! `--method pt`: the reference path tracer (docs/design.md section 4).
//!
//! Next-event estimation and BSDF sampling combined by the power heuristic, Russian roulette on
//! the throughput after the first bounces ([`continuation`]), emission after Dirac bounces
//! counted in full. Paths end at the scene's `max_depth` as Mitsuba's `path` ends them
//! ([`crate::scene::PathSettings`]); without one, at a safety cap of [`MAX_PATH_LENGTH`]
//! bounces whose hits are counted.

use super::direct::{emission_mis_weight, emitted, environment_radiance, sample_light};
use super::{spawn_ray, Context, PixelEstimator, Worker, MAX_PATH_LENGTH};
use crate::accel::{Hit, Ray};
use crate::film::PixelSample;
use crate::geometry::facing;
use crate::material::Lobes;
use crate::scene::SurfacePoint;
use glam::Vec3;

/// Vertices a path keeps without roulette: the first bounces carry most of the light, and
/// cutting them early costs more variance than their rays cost time (measured on
/// `cornell-box` at equal time: relMSE 12% below roulette from the first bounce, and 5% below
/// starting at 5 as Mitsuba does).
pub const ROULETTE_DEPTH: u32 = 3;

/// The probability that a path with `depth` vertices and throughput `beta` goes on: 1 before
/// [`ROULETTE_DEPTH`], then `min(1, max(beta))` (pbrt-v4's rule). A surviving path's throughput
/// is divided by it, so a path that goes on carries a throughput of at least about 1: a
/// furnace of albedo `a` continues with `a`, and no throughput grows without bound (a fixed
/// cap below the albedo, Mitsuba's 0.95, would give a 0.999 furnace infinite variance).
#[inline]
pub fn continuation(depth: u32, beta: Vec3) -> f32 {
    if depth < ROULETTE_DEPTH {
        1.0
    } else {
        beta.max_element().min(1.0)
    }
}

/// The state of a path between two vertices.
#[derive(Clone, Copy, Debug)]
pub struct PathState {
    /// Throughput from the eye to the next vertex.
    pub beta: Vec3,
    /// Whether the last scattering was Dirac (or the ray is the camera's): emission found next
    /// counts in full, since light sampling cannot produce it.
    pub specular: bool,
    /// Solid-angle pdf of the last BSDF sample, for the MIS weight of emission found next.
    pub prev_pdf: f32,
    /// The vertex the ray leaves from, and its normal facing the side it scattered on (where
    /// light sampling there would have gathered: the MIS weight needs its light-tree pick).
    pub prev_p: Vec3,
    pub prev_n: Vec3,
    /// Number of vertices already on the path.
    pub depth: u32,
}

impl PathState {
    /// The state of a camera ray.
    pub fn camera(origin: Vec3) -> PathState {
        PathState {
            beta: Vec3::ONE,
            specular: true,
            prev_pdf: 0.0,
            prev_p: origin,
            prev_n: Vec3::Z,
            depth: 0,
        }
    }
}

/// Radiance arriving along `ray` in path state `state`. `first` is the ray's closest hit when the
/// caller has already traced it; `skip_first_emission` leaves out the emission of that first
/// vertex (when the caller counts it elsewhere).
pub fn radiance(
    ctx: &Context,
    mut ray: Ray,
    mut state: PathState,
    mut first: Option<Option<(Hit, SurfacePoint)>>,
    skip_first_emission: bool,
    worker: &mut Worker,
) -> Vec3 {
    let mut l = Vec3::ZERO;
    let mut skip_emission = skip_first_emission;
    loop {
        if state.depth >= MAX_PATH_LENGTH {
            worker.counters.depth_cap += 1;
            break;
        }
        let found = match first.take() {
            Some(found) => found,
            None => ctx.trace_path(&ray, state.depth, &mut worker.counters),
        };
        let Some((_, mut x)) = found else {
            let hidden = state.depth == 0 && ctx.scene.paths.hide_emitters;
            if !skip_emission && !hidden {
                let pdf_bsdf = (!state.specular).then_some(state.prev_pdf);
                l += state.beta * environment_radiance(ctx, ray.direction().normalize(), pdf_bsdf);
            }
            break;
        };
        let wo = -ray.direction().normalize();

        let hidden = state.depth == 0 && ctx.scene.paths.hide_emitters;
        if !std::mem::take(&mut skip_emission) && !hidden {
            let le = emitted(ctx, &x, wo);
            if le != Vec3::ZERO {
                let w = if state.specular {
                    1.0
                } else {
                    emission_mis_weight(ctx, state.prev_p, state.prev_n, &x, wo, state.prev_pdf)
                };
                l += state.beta * le * w;
            }
        }

        if !ctx.scene.paths.continues_after(state.depth) {
            break;
        }
        let bsdf = ctx.scene.bsdf(&mut x, wo);
        if !bsdf.is_dirac() {
            l += state.beta * sample_light(ctx, &x, &bsdf, wo, Lobes::All, worker);
        }
        let Some(s) = worker.sample_bsdf(&bsdf, x.ns, wo) else {
            break;
        };
        state.beta *= s.weight;
        let q = continuation(state.depth + 1, state.beta);
        if q < 1.0 {
            if !(worker.rng.uniform() < q) {
                break;
            }
            state.beta /= q;
        }
        state.specular = s.dirac;
        state.prev_pdf = s.pdf;
        state.prev_p = x.p;
        state.prev_n = facing(x.n, wo);
        state.depth += 1;
        ray = spawn_ray(x.p, x.n, s.wi);
    }
    l
}

/// The path tracer as a pixel estimator.
pub struct PathTracer;

impl PixelEstimator for PathTracer {
    fn sample(
        &self,
        ctx: &Context,
        px: u32,
        py: u32,
        _sample: u32,
        worker: &mut Worker,
    ) -> PixelSample {
        let ray = ctx
            .scene
            .camera
            .sample_ray(px, py, worker.sample_2d(), || worker.sample_2d());
        let camera = PathState::camera(ray.origin());
        PixelSample::plain(radiance(ctx, ray, camera, None, false, worker))
    }
}
