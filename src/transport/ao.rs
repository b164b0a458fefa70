//! `--method ao` (ambient occlusion) and `--method normals`: debug views that need no lights.

use super::{Context, PixelEstimator, Worker};
use crate::film::PixelSample;
use crate::geometry::facing;
use crate::sampling::{cosine_hemisphere, Frame};
use crate::scene::SurfacePoint;
use glam::Vec3;

/// The surface a jittered camera ray through pixel `(px, py)` hits, and its normal facing the
/// camera.
fn first_hit(ctx: &Context, px: u32, py: u32, worker: &mut Worker) -> Option<(SurfacePoint, Vec3)> {
    let ray = ctx
        .scene
        .camera
        .sample_ray(px, py, worker.sample_2d(), || worker.sample_2d());
    worker.counters.rays.camera += 1;
    let (_, x) = ctx.trace(&ray)?;
    Some((x, facing(x.n, -ray.direction())))
}

/// Ambient occlusion: the cosine-weighted share of the hemisphere unblocked within `radius`.
pub struct AmbientOcclusion {
    /// Occlusion distance (a fraction of the scene diagonal is a good default).
    pub radius: f32,
}

impl PixelEstimator for AmbientOcclusion {
    fn sample(
        &self,
        ctx: &Context,
        px: u32,
        py: u32,
        _sample: u32,
        worker: &mut Worker,
    ) -> PixelSample {
        let Some((x, n)) = first_hit(ctx, px, py, worker) else {
            return PixelSample::plain(Vec3::ZERO);
        };
        let wi = Frame::from_z(n).to_world(cosine_hemisphere(worker.rng.uniform2()));
        let target = x.p + wi * self.radius;
        worker.counters.rays.shadow_direct += 1;
        let open = ctx.visible(x.p, n, target, None);
        PixelSample::plain(if open { Vec3::ONE } else { Vec3::ZERO })
    }
}

/// Geometric normals mapped to colours, `0.5 (n + 1)`, on the side facing the camera.
pub struct Normals;

impl PixelEstimator for Normals {
    fn sample(
        &self,
        ctx: &Context,
        px: u32,
        py: u32,
        _sample: u32,
        worker: &mut Worker,
    ) -> PixelSample {
        let value = match first_hit(ctx, px, py, worker) {
            Some((_, n)) => 0.5 * (n + Vec3::ONE),
            None => Vec3::ZERO,
        };
        PixelSample::plain(value)
    }
}
