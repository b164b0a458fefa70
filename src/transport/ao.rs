//! `--method ao` (ambient occlusion) and `--method normals`: debug views that need no lights.

use super::{Context, PixelEstimator, Worker};
use crate::film::PixelSample;
use crate::geometry::facing;
use crate::sampling::{cosine_hemisphere, Frame};
use glam::Vec3;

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
        let Worker { rng, counters, .. } = worker;
        let camera = &ctx.scene.camera;
        let ray = camera.ray(px, py, rng.uniform2());
        counters.rays.camera += 1;
        let Some((_, x)) = ctx.trace(&ray) else {
            return PixelSample::plain(Vec3::ZERO);
        };
        let n = facing(x.n, -ray.direction());
        let wi = Frame::from_z(n).to_world(cosine_hemisphere(rng.uniform2()));
        let target = x.p + wi * self.radius;
        counters.rays.shadow_direct += 1;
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
        let Worker { rng, counters, .. } = worker;
        let camera = &ctx.scene.camera;
        let ray = camera.ray(px, py, rng.uniform2());
        counters.rays.camera += 1;
        let value = match ctx.trace(&ray) {
            Some((_, x)) => 0.5 * (facing(x.n, -ray.direction()) + Vec3::ONE),
            None => Vec3::ZERO,
        };
        PixelSample::plain(value)
    }
}
