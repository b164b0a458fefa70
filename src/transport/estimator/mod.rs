//! The VPL methods of DESIGN.md section 6: `vpl`, `vpl --clamp c`, `wis-step`, `wis-path`.
//!
//! All share the same VPL sets, the same shadow rays and the same pixel structure; they differ
//! only in the weights (one file each). Per pixel sample, from the first non-Dirac vertex `x`:
//! the plainly averaged part `Le + L_direct + L_caustic` (plus paths behind a Dirac chain from
//! `x`, path traced) and the VPL part `sum_y c_y` with its denominator `D(x)` (1 for `vpl`).

pub mod gather;
pub mod vpl;
pub mod wis_path;
pub mod wis_step;

use self::gather::{gather, Denominator, Receiver};
use super::classes::{first_vertex, gather_classes, Indirect};
use super::density::estimate_areas;
use super::normalize::{escaped_share, object_coverage, visible_points, VisiblePoints, WalkModel};
use super::shoot::{shoot, ShootSettings};
use super::vpl::VplSet;
use super::{Context, PixelEstimator, PixelSample, Scratch};
use crate::plan::Plan;
use crate::render::{Estimator, Method, Normalize, VplOptions};
use crate::sampling::Rng;
use crate::stats::Counters;
use glam::Vec3;
use std::sync::OnceLock;
use std::time::Instant;

/// A VPL method with its options and plan.
pub struct VplMethod {
    pub method: Method,
    pub options: VplOptions,
    pub plan: Plan,
    pub light_paths: u32,
    /// `(c * diag)^2` for `--clamp`, else 0.
    clamp2: f32,
    visible: OnceLock<VisiblePoints>,
}

impl VplMethod {
    /// The method `method` (one of the VPL methods) on a scene with bounding-box diagonal `diag`.
    pub fn new(
        method: Method,
        options: VplOptions,
        plan: Plan,
        light_paths: u32,
        diag: f32,
    ) -> VplMethod {
        VplMethod {
            clamp2: vpl::clamp_distance2(options.clamp.filter(|_| method == Method::Vpl), diag),
            method,
            options,
            plan,
            light_paths,
            visible: OnceLock::new(),
        }
    }

    fn denominator(&self) -> Denominator {
        match self.method {
            Method::WisStep => Denominator::Step,
            Method::WisPath => Denominator::Path(self.options.gather_model),
            _ => Denominator::None,
        }
    }
}

/// The VPLs of one pass and what the pixels need of them.
pub struct VplPass<'a> {
    method: &'a VplMethod,
    pub vpls: VplSet,
    /// `P_obj` per object (`--normalize object`), else empty.
    coverage: Vec<f64>,
}

impl Estimator for VplMethod {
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
        if self.plan.kd_tree {
            let t = Instant::now();
            let salt = crate::sampling::stream_hash(
                seed,
                pass as u64,
                0,
                crate::sampling::Purpose::Normalize,
            );
            counters.rays.density += estimate_areas(
                Some(ctx),
                &mut vpls,
                self.options.knn,
                self.options.boundary_probes,
                salt,
            );
            counters.guards.no_density += vpls.area.iter().filter(|&&a| a == 0.0).count() as u64;
            counters.seconds_density += t.elapsed().as_secs_f64();
        }
        let coverage = if self.plan.object_walks {
            let t = Instant::now();
            let points = self.visible.get_or_init(|| visible_points(ctx, 64, seed));
            let model = match self.method {
                Method::WisStep => WalkModel::Step {
                    objects_with_vpls: &vpls.objects_with_vpls,
                },
                _ => WalkModel::Path(self.options.gather_model),
            };
            let c = object_coverage(
                ctx,
                points,
                self.options.norm_walks,
                model,
                seed,
                pass,
                counters,
            );
            counters.seconds_normalize += t.elapsed().as_secs_f64();
            c
        } else {
            Vec::new()
        };
        Box::new(VplPass {
            method: self,
            vpls,
            coverage,
        })
    }
}

impl PixelEstimator for VplPass<'_> {
    fn sample(
        &self,
        ctx: &Context,
        px: u32,
        py: u32,
        rng: &mut Rng,
        scratch: &mut Scratch,
        counters: &mut Counters,
    ) -> PixelSample {
        let m = self.method;
        let ray = ctx.scene.camera.ray(px, py, rng.uniform2());
        let first = first_vertex(ctx, ray, rng, counters);
        let weighted = m.method.is_weighted();
        let Some((x, wo, beta)) = first.vertex else {
            return PixelSample {
                direct: first.emission,
                indirect: Vec3::ZERO,
                weight: if weighted { 0.0 } else { 1.0 },
            };
        };
        let t = Instant::now();
        let classes = gather_classes(ctx, &x, wo, Indirect::FromVpls, rng, counters);
        let bsdf = &ctx.scene.material(&x).bsdf;
        let receiver = Receiver {
            p: x.p,
            n: if x.n.dot(wo) < 0.0 { -x.n } else { x.n },
            wo,
            bsdf,
        };
        let t_gather = Instant::now();
        counters.seconds_direct += (t_gather - t).as_secs_f64();
        let g = gather(
            ctx,
            &self.vpls,
            &receiver,
            m.denominator(),
            m.clamp2,
            scratch,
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
        counters.density_sum += density;
        counters.gather_points += 1;
        if m.plan.escape_rays {
            let escaped = escaped_share(
                ctx,
                &receiver,
                m.options.norm_rays,
                m.plan.dirac_chains,
                rng,
                counters,
            );
            counters.escaped_sum += escaped;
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
            counters.guards.zero_denominator += 1;
        }
        PixelSample {
            direct: plain,
            indirect: beta * g.sum,
            weight: density,
        }
    }
}
