//! What every VPL method does around its weighting (docs/design.md sections 4 to 6): shoot a
//! fresh VPL set per pass, let the weighting prepare it, measure the object coverage for
//! `--normalize object`; per pixel sample, follow the camera ray to the first non-Dirac vertex
//! `x`, average `Le + L_direct + L_caustic` (plus paths behind a Dirac chain from `x`, path
//! traced) plainly, and gather the VPL part `sum_y c_y` with its denominator `D(x)`.

use super::gather::{gather, Receiver};
use super::Weighting;
use crate::film::PixelSample;
use crate::geometry::facing;
use crate::options::{Normalize, VplOptions};
use crate::stats::Counters;
use crate::transport::classes::{first_vertex, gather_classes, Indirect};
use crate::transport::normalize::{
    escaped_share, object_coverage, visible_points, VisiblePoints, VISIBLE_GRID,
};
use crate::transport::plan::Plan;
use crate::transport::shoot::{shoot, ShootSettings};
use crate::transport::vpl_set::VplSet;
use crate::transport::{Context, PixelEstimator, Worker};
use glam::Vec3;
use std::sync::OnceLock;
use std::time::Instant;

/// A VPL method: its weighting, options and plan.
pub struct VplEstimator<W> {
    pub weighting: W,
    pub options: VplOptions,
    pub plan: Plan,
    pub light_paths: u32,
    /// Camera-visible points per object, found once (`--normalize object`).
    visible: OnceLock<VisiblePoints>,
}

impl<W: Weighting> VplEstimator<W> {
    /// The method of `weighting` with `light_paths` light paths per pass.
    pub fn new(weighting: W, options: VplOptions, plan: Plan, light_paths: u32) -> Self {
        VplEstimator {
            weighting,
            options,
            plan,
            light_paths,
            visible: OnceLock::new(),
        }
    }
}

/// The VPLs of one pass and what the pixels need of them.
pub struct VplPass<'a, W> {
    method: &'a VplEstimator<W>,
    pub vpls: VplSet,
    /// `P_obj` per object (`--normalize object`), else empty.
    coverage: Vec<f64>,
}

impl<W: Weighting> super::Estimator for VplEstimator<W> {
    fn begin_pass<'a>(
        &'a self,
        ctx: &Context,
        seed: u64,
        pass: u32,
        counters: &mut Counters,
    ) -> Box<dyn PixelEstimator + 'a> {
        let t = Instant::now();
        let settings = ShootSettings {
            light_paths: self.light_paths,
            fields: self.plan.vpl_fields,
            model: self.options.gather_model,
            visibility_rays: if self.plan.visibility_rays {
                self.options.visibility_rays
            } else {
                0
            },
        };
        let mut vpls = shoot(ctx, &settings, seed, pass, counters);
        counters.vpls += vpls.len() as u64;
        counters.seconds_shoot += t.elapsed().as_secs_f64();
        self.weighting.prepare(ctx, &mut vpls, seed, pass, counters);
        let coverage = match self.weighting.walk_model(&vpls) {
            Some(model) if self.plan.object_walks => {
                let t = Instant::now();
                let points = self
                    .visible
                    .get_or_init(|| visible_points(ctx, VISIBLE_GRID, seed));
                let walks = self.options.norm_walks;
                let c = object_coverage(ctx, points, walks, model, seed, pass, counters);
                counters.seconds_normalize += t.elapsed().as_secs_f64();
                c
            }
            _ => Vec::new(),
        };
        Box::new(VplPass {
            method: self,
            vpls,
            coverage,
        })
    }
}

impl<W: Weighting> PixelEstimator for VplPass<'_, W> {
    fn sample(&self, ctx: &Context, px: u32, py: u32, worker: &mut Worker) -> PixelSample {
        let m = self.method;
        let ray = ctx.scene.camera.ray(px, py, worker.rng.uniform2());
        let first = first_vertex(ctx, ray, worker);
        let weighted = m.weighting.is_weighted();
        let Some((x, wo, beta)) = first.vertex else {
            return PixelSample {
                direct: first.emission,
                indirect: Vec3::ZERO,
                weight: if weighted { 0.0 } else { 1.0 },
            };
        };
        let t = Instant::now();
        let classes = gather_classes(ctx, &x, wo, Indirect::FromVpls, worker);
        let receiver = Receiver {
            p: x.p,
            n: facing(x.n, wo),
            wo,
            bsdf: &ctx.scene.material(&x).bsdf,
        };
        let t_gather = Instant::now();
        let counters = &mut worker.counters;
        counters.seconds_direct += (t_gather - t).as_secs_f64();
        let g = gather(
            ctx,
            &self.vpls,
            &receiver,
            &m.weighting,
            &mut worker.scratch,
            counters,
        );
        counters.seconds_gather += t_gather.elapsed().as_secs_f64();
        let plain = first.emission + beta * (classes.direct + classes.caustic + classes.indirect);
        if !weighted {
            return PixelSample {
                direct: plain,
                indirect: beta * g.sum,
                weight: 1.0,
            };
        }
        let mut density = g.density;
        worker.counters.density_sum += density;
        worker.counters.gather_points += 1;
        if m.plan.escape_rays {
            let rays = m.options.norm_rays;
            let escaped = escaped_share(ctx, &receiver, rays, m.plan.dirac_chains, worker);
            worker.counters.escaped_sum += escaped;
            if m.options.normalize == Normalize::Escape {
                density += escaped;
            }
        }
        if let Some(&p_obj) = self
            .coverage
            .get(ctx.scene.tri_object[x.prim as usize] as usize)
        {
            if p_obj > 0.0 {
                density /= p_obj;
            }
        }
        if density == 0.0 && g.sum != Vec3::ZERO {
            worker.counters.guards.zero_denominator += 1;
        }
        PixelSample {
            direct: plain,
            indirect: beta * g.sum,
            weight: density,
        }
    }
}
