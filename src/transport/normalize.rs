//! Measuring and reducing missing mass (docs/design.md sections 6.2a and 6.3).
//!
//! - Escape samples: `--norm-rays` samples of `f cos` at `x`; the share that leaves the scene
//!   (or whose direction falls below the surface, or meets a mirror or glass first: mass no VPL
//!   can cover either) is an unbiased estimate of the escaped mass. It is always measured for the statistics of the WIS methods,
//!   and added to `D` with `--normalize escape`.
//! - Object walks (`--normalize object`, biased): for each object visible in the image,
//!   `--norm-walks` real gathering walks from random visible points of it estimate `P_obj`, the
//!   share of the gathering density the VPLs can cover; `D / P_obj` is used as denominator.

use super::classes::first_vertex;
use super::receiver::Receiver;
use super::{spawn_ray, Context, Worker, MAX_PATH_LENGTH};
use crate::accel::Ray;
use crate::geometry::facing;
use crate::material::VplPart;
use crate::options::GatherModel;
use crate::sampling::{Purpose, Rng};
use crate::scene::SurfacePoint;
use crate::stats::Counters;
use glam::{Vec2, Vec3};

/// Share of `rays` samples of `f cos` at `x` that no VPL can cover: directions that escape the
/// scene, fall below the surface, or (with `dirac`, when the scene has mirrors or glass) first
/// meet a Dirac surface, whose paths the caustic estimator handles instead.
pub fn escaped_share(
    ctx: &Context,
    x: &Receiver,
    rays: u32,
    dirac: bool,
    worker: &mut Worker,
) -> f64 {
    let mut escaped = 0u32;
    for _ in 0..rays {
        match worker.sample_bsdf(x.bsdf, x.ns, x.wo) {
            None => escaped += 1,
            Some(s) => {
                worker.counters.rays.normalize += 1;
                let ray = spawn_ray(x.p, x.n, s.wi);
                let uncovered = if dirac {
                    ctx.trace(&ray).is_none_or(|(_, z)| {
                        ctx.scene.base_lobe(z.material).vpl_part() == VplPart::Nothing
                    })
                } else {
                    !ctx.accel.occluded(&ray)
                };
                if uncovered {
                    escaped += 1;
                }
            }
        }
    }
    escaped as f64 / rays.max(1) as f64
}

/// Points seen by the camera, grouped by object: `(x, wo)` of first non-Dirac vertices.
#[derive(Clone, Debug, Default)]
pub struct VisiblePoints {
    pub per_object: Vec<Vec<(SurfacePoint, Vec3)>>,
}

/// The raster of camera rays whose first vertices sample the visible objects:
/// `VISIBLE_GRID x VISIBLE_GRID` rays, jittered.
pub const VISIBLE_GRID: u32 = 64;

/// Collects visible points through a `grid x grid` raster of camera rays.
pub fn visible_points(ctx: &Context, grid: u32, seed: u64) -> VisiblePoints {
    let mut per_object = vec![Vec::new(); ctx.scene.objects.len()];
    let camera = &ctx.scene.camera;
    let mut worker = Worker::new(Rng::new(seed, u64::MAX, 0, Purpose::Normalize));
    for j in 0..grid {
        for i in 0..grid {
            let raster = Vec2::new(
                (i as f32 + worker.rng.uniform()) / grid as f32 * camera.width as f32,
                (j as f32 + worker.rng.uniform()) / grid as f32 * camera.height as f32,
            );
            let ray = Ray::new(camera.position, camera.direction(raster), f32::INFINITY);
            if let Some((x, wo, _)) = first_vertex(ctx, ray, &mut worker).vertex {
                per_object[ctx.scene.tri_object[x.prim as usize] as usize].push((x, wo));
            }
        }
    }
    VisiblePoints { per_object }
}

/// What a gathering walk must reach to count as covered.
#[derive(Clone, Copy, Debug)]
pub enum WalkModel<'a> {
    /// Single-step weighting: the first hit lies on an object that received VPLs this pass.
    Step { objects_with_vpls: &'a [bool] },
    /// Full-path weighting: the walk's final light connection succeeds under the model.
    Path(GatherModel),
}

/// `P_obj` per object (1 for objects not seen, which keeps their denominator as it is).
pub fn object_coverage(
    ctx: &Context,
    points: &VisiblePoints,
    walks: u32,
    model: WalkModel,
    seed: u64,
    pass: u32,
    counters: &mut Counters,
) -> Vec<f64> {
    points
        .per_object
        .iter()
        .enumerate()
        .map(|(object, pts)| {
            if pts.is_empty() || walks == 0 {
                return 1.0;
            }
            let mut worker = Worker::new(Rng::new(
                seed,
                pass as u64,
                object as u64,
                Purpose::Normalize,
            ));
            let mut covered = 0u32;
            for _ in 0..walks {
                let u = worker.rng.uniform();
                let k = ((u * pts.len() as f32) as usize).min(pts.len() - 1);
                let (x, wo) = pts[k];
                if walk(ctx, &x, wo, model, &mut worker) {
                    covered += 1;
                }
            }
            *counters += worker.counters;
            covered as f64 / walks as f64
        })
        .collect()
}

/// Whether a light point sampled by `pL` connects to `z` (seen from the side of `n`).
fn connects(ctx: &Context, z: &SurfacePoint, n: Vec3, worker: &mut Worker) -> bool {
    let u = worker.rng.uniform2();
    let rng = &mut worker.rng;
    let Some(ls) = ctx.lights.sample(ctx.scene, u, || rng.uniform()) else {
        return false;
    };
    let to_light = ls.position - z.p;
    let faces = ls.normal.is_none_or(|nl| nl.dot(-to_light) > 0.0);
    if !faces || n.dot(to_light) <= 0.0 {
        return false;
    }
    worker.counters.rays.normalize += 1;
    ctx.visible(z.p, n, ls.position, ls.normal)
}

/// One gathering walk from `x`; true when it ends the way shooting could have produced.
fn walk(ctx: &Context, x: &SurfacePoint, wo: Vec3, model: WalkModel, worker: &mut Worker) -> bool {
    let mut at = *x;
    let mut wo = wo;
    let mut bsdf = &ctx.scene.material(x).bsdf;
    for _ in 0..MAX_PATH_LENGTH {
        let Some(s) = worker.sample_bsdf(bsdf, at.n, wo) else {
            return false;
        };
        worker.counters.rays.normalize += 1;
        let Some((_, z)) = ctx.trace_from(at.p, at.n, s.wi) else {
            return false;
        };
        let w_in = -s.wi;
        let material = ctx.scene.material(&z);
        let n = facing(z.n, w_in);
        match model {
            WalkModel::Step { objects_with_vpls } => {
                let object = ctx.scene.tri_object[z.prim as usize] as usize;
                return !material.bsdf.is_dirac() && objects_with_vpls[object];
            }
            WalkModel::Path(gm) => {
                if gm == GatherModel::NoRr && material.is_emitter() && z.n.dot(w_in) > 0.0 {
                    return true;
                }
                if !material.bsdf.is_dirac() {
                    let q = material.bsdf.continuation();
                    let continues = worker.rng.uniform() < q;
                    match gm {
                        GatherModel::RrConnect if !continues => {
                            return connects(ctx, &z, n, worker)
                        }
                        GatherModel::ContinueOccluded
                            if !continues && connects(ctx, &z, n, worker) =>
                        {
                            return true;
                        }
                        _ => {}
                    }
                }
            }
        }
        at = z;
        wo = w_in;
        bsdf = &material.bsdf;
    }
    false
}
