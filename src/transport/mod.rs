//! Light transport. It sees the ray-tracing core only through [`crate::accel::Accel`].
//!
//! Every estimator produces, per pixel and pass, a [`PixelSample`]: a plainly averaged part
//! (emission, direct light, caustics, or everything for the path tracer) and a weighted part
//! `indirect / weight` whose numerator and denominator are accumulated separately over passes
//! (DESIGN.md section 6.4). Unweighted estimators use `weight = 1`.

pub mod ao;
pub mod classes;
pub mod density;
pub mod direct;
pub mod estimator;
pub mod normalize;
pub mod path_ratio;
pub mod pt;
pub mod shoot;
pub mod vpl;

use crate::accel::{Accel, Hit, Ray};
use crate::geometry::offset_ray_origin;
use crate::sampling::Rng;
use crate::scene::{Lights, Scene, SurfacePoint};
use crate::stats::Counters;
use glam::Vec3;

/// Longest chain of Dirac bounces followed from the camera (or from a gathering sample).
pub const MAX_DIRAC_CHAIN: u32 = 16;

/// Safety cap on path length, for camera, light and normalisation walks (hits are counted and
/// reported). Roulette continues with `q` = albedo, so in a closed scene of albedo `a` a path
/// outlives `L` bounces with probability `a^L`: 65536 truncates a white furnace of albedo 0.999
/// by e^-65 (1024 would cut 36% of its paths) and one of 0.9999 by 0.14%. Only scenes whose
/// radiance is infinite (albedo 1, closed) hit the cap routinely.
pub const MAX_PATH_LENGTH: u32 = 1 << 16;

/// End of a shadow segment's parametric interval: its direction spans the whole (offset)
/// segment, so `[0, 1)` less a sliver keeps the target surface out.
pub const SHADOW_TFAR: f32 = 1.0 - 1e-5;

/// What one pixel sample contributes to the film.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PixelSample {
    /// Averaged over passes.
    pub direct: Vec3,
    /// Weighted part: accumulated as numerator ...
    pub indirect: Vec3,
    /// ... and denominator (1 for unweighted methods).
    pub weight: f64,
}

impl PixelSample {
    /// An unweighted sample.
    pub fn plain(value: Vec3) -> PixelSample {
        PixelSample {
            direct: value,
            indirect: Vec3::ZERO,
            weight: 1.0,
        }
    }
}

/// Everything an estimator reads while rendering.
pub struct Context<'a> {
    pub scene: &'a Scene,
    pub accel: &'a dyn Accel,
    pub lights: &'a Lights,
}

impl Context<'_> {
    /// The closest surface along `dir` from `p` (offset off the surface with normal `n`).
    #[inline]
    pub fn trace_from(&self, p: Vec3, n: Vec3, dir: Vec3) -> Option<(Hit, SurfacePoint)> {
        self.trace(&Ray::new(offset_ray_origin(p, n, dir), dir, f32::INFINITY))
    }

    /// The closest surface along a ray.
    #[inline]
    pub fn trace(&self, ray: &Ray) -> Option<(Hit, SurfacePoint)> {
        let hit = self.accel.intersect(ray)?;
        Some((hit, self.scene.surface(&hit)))
    }

    /// A shadow ray between two surface points (`nb = None` for a point light at `b`).
    #[inline]
    pub fn shadow_ray(a: Vec3, na: Vec3, b: Vec3, nb: Option<Vec3>) -> Ray {
        let dir0 = b - a;
        let origin = offset_ray_origin(a, na, dir0);
        let target = match nb {
            Some(nb) => offset_ray_origin(b, nb, -dir0),
            None => b,
        };
        Ray::new(origin, target - origin, SHADOW_TFAR)
    }

    /// Whether `b` is visible from `a`.
    #[inline]
    pub fn visible(&self, a: Vec3, na: Vec3, b: Vec3, nb: Option<Vec3>) -> bool {
        !self.accel.occluded(&Self::shadow_ray(a, na, b, nb))
    }
}

/// Per-thread buffers reused from pixel to pixel, so the gather loop allocates nothing.
#[derive(Default)]
pub struct Scratch {
    /// Shadow rays of one batch.
    pub rays: Vec<Ray>,
    /// Per ray: VPL index, unit direction, squared distance, cosines at x and y.
    pub candidates: Vec<(u32, Vec3, f32, f32, f32)>,
}

/// The per-pass part of an estimator: gives the sample of one pixel.
pub trait PixelEstimator: Sync {
    /// One sample of pixel `(px, py)`; `rng` is the pixel's stream for this pass.
    fn sample(
        &self,
        ctx: &Context,
        px: u32,
        py: u32,
        rng: &mut Rng,
        scratch: &mut Scratch,
        counters: &mut Counters,
    ) -> PixelSample;
}
