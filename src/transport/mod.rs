//! Light transport. It sees the ray-tracing core only through [`crate::accel::Accel`], and
//! knows nothing of the render loop: an [`estimator::Estimator`] is asked for one pass at a
//! time, and its [`PixelEstimator`] for one sample of one pixel.
//!
//! Every estimator produces, per pixel and pass, a [`PixelSample`]: a plainly averaged part
//! (emission, direct light, caustics, or everything for the path tracer) and a weighted part
//! `indirect / weight` whose numerator and denominator are accumulated separately over passes
//! (docs/design.md section 6.4). Unweighted estimators use `weight = 1`.
//!
//! - the pixel structure: [`classes`] (the four path classes), [`direct`] (light sampling with
//!   MIS), [`pt`] (the reference path tracer), [`ao`] (debug views);
//! - the VPL side: [`shoot`] (photon shooting into a [`vpl_set::VplSet`]), [`path_ratio`]
//!   (the full-path weights' recurrence), [`density`] (single-step kNN densities),
//!   [`normalize`] (missing mass);
//! - [`estimator`]: one file per VPL method behind one trait, and the registration of every
//!   method; [`plan`]: what a method needs on a scene, and what it leaves out.

pub mod ao;
pub mod classes;
pub mod density;
pub mod direct;
pub mod estimator;
pub mod light_tree;
pub mod normalize;
pub mod path_ratio;
pub mod plan;
pub mod pt;
pub mod receiver;
pub mod resample;
pub mod shoot;
pub mod vpl_set;

use self::estimator::gather::Scratch;
use crate::accel::{Accel, Hit, Ray};
use crate::film::PixelSample;
use crate::geometry::offset_ray_origin;
use crate::material::{BsdfSample, Material};
use crate::sampling::sobol::{self, SobolPixel};
use crate::sampling::Rng;
use crate::scene::{Lights, Scene, SurfacePoint};
use crate::stats::Counters;
use glam::{Vec2, Vec3};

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
        self.trace(&spawn_ray(p, n, dir))
    }

    /// The closest surface along a ray.
    #[inline]
    pub fn trace(&self, ray: &Ray) -> Option<(Hit, SurfacePoint)> {
        let hit = self.accel.intersect(ray)?;
        Some((hit, self.scene.surface(&hit)))
    }

    /// The closest surface along a path's ray, counted as a camera ray (`depth` 0, the path's
    /// first) or as a bounce.
    #[inline]
    pub fn trace_path(
        &self,
        ray: &Ray,
        depth: u32,
        counters: &mut Counters,
    ) -> Option<(Hit, SurfacePoint)> {
        if depth == 0 {
            counters.rays.camera += 1;
        } else {
            counters.rays.bounce += 1;
        }
        self.trace(ray)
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

    /// Whether a ray from surface point `a` (geometric normal `na`) in direction `dir`
    /// leaves the scene (reaches the environment).
    #[inline]
    pub fn escapes(&self, a: Vec3, na: Vec3, dir: Vec3) -> bool {
        !self.accel.occluded(&spawn_ray(a, na, dir))
    }
}

/// An unbounded ray leaving the surface point `p` (geometric normal `n`) in direction `dir`,
/// its origin offset off the surface to the side of `dir`.
#[inline]
pub fn spawn_ray(p: Vec3, n: Vec3, dir: Vec3) -> Ray {
    Ray::new(offset_ray_origin(p, n, dir), dir, f32::INFINITY)
}

/// The state one worker thread carries from sample to sample: the current random stream, the
/// current camera sample's Sobol points, its reusable buffers and its counters (summed after
/// each pass in a fixed order).
pub struct Worker {
    /// The stream of the pixel (or light path) being sampled.
    pub rng: Rng,
    /// The Sobol points of the pixel being sampled (`None`: everything from `rng`).
    sobol: Option<SobolPixel>,
    /// The number of the camera sample being taken, among the pixel's Sobol points.
    sobol_index: u32,
    /// The next Sobol pair [`Worker::sample_2d`] hands out.
    next_pair: usize,
    pub scratch: Scratch,
    pub counters: Counters,
}

impl Worker {
    /// A worker starting on the stream `rng`, with empty buffers and zero counters.
    pub fn new(rng: Rng) -> Worker {
        Worker {
            rng,
            sobol: None,
            sobol_index: 0,
            next_pair: 0,
            scratch: Scratch::default(),
            counters: Counters::default(),
        }
    }

    /// Starts on a pixel whose camera samples draw from the Sobol points `sobol`.
    pub fn start_pixel(&mut self, sobol: SobolPixel) {
        self.sobol = Some(sobol);
    }

    /// Starts camera sample number `index` of the pixel: its first [`sobol::PAIRS`] 2D samples
    /// come from the pixel's Sobol points.
    #[inline]
    pub fn start_sample(&mut self, index: u32) {
        self.sobol_index = index;
        self.next_pair = 0;
    }

    /// The next 2D sample: a Sobol pair while the camera sample has some left, else two numbers
    /// from the random stream. Every pair is uniform and independent of the others, so which
    /// decision gets which pair (a Dirac vertex draws no light point) costs only stratification.
    #[inline]
    pub fn sample_2d(&mut self) -> Vec2 {
        match &self.sobol {
            Some(sobol) if self.next_pair < sobol::PAIRS => {
                self.next_pair += 1;
                sobol.point(self.sobol_index, self.next_pair - 1)
            }
            _ => self.rng.uniform2(),
        }
    }

    /// Samples `f cos` of `bsdf` at a point with normal `n` seen from `wo`: the lobe choice from
    /// the random stream, the direction from [`Worker::sample_2d`]; `None` (counted in the
    /// guards) where no finite sample exists.
    #[inline]
    pub fn sample_bsdf(&mut self, bsdf: &Material, n: Vec3, wo: Vec3) -> Option<BsdfSample> {
        let u_lobe = self.rng.uniform();
        let u = self.sample_2d();
        bsdf.sample(n, wo, u, u_lobe, &mut self.counters.guards)
    }
}

/// The per-pass part of an estimator: gives the sample of one pixel.
pub trait PixelEstimator: Sync {
    /// Sample number `sample` (of the pass's samples per pixel) of pixel `(px, py)`;
    /// `worker.rng` is the pixel's stream for this pass, shared by its samples.
    fn sample(
        &self,
        ctx: &Context,
        px: u32,
        py: u32,
        sample: u32,
        worker: &mut Worker,
    ) -> PixelSample;
}
