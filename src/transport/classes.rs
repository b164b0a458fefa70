//! The four path classes of docs/design.md section 4, computed separately at the first non-Dirac
//! vertex `x` reached from the camera:
//!
//! `L(x -> eye) = Le(x) + L_direct(x) + L_indirect(x) + L_caustic(x)`.
//!
//! Here `L_indirect` is estimated by path tracing (the VPL methods replace it by their VPL sum),
//! which makes this estimator the check that every path is counted exactly once: the sum of the
//! classes must equal `pt`. Paths whose last non-Dirac vertex before `x` is reached from `x`
//! through a Dirac chain are gathered at that vertex and counted in `L_indirect`; the emission
//! the chain reaches is `L_caustic`.

use super::direct::{emission_mis_weight, emitted, sample_light};
use super::pt::{radiance, PathState};
use super::{spawn_ray, Context, PixelEstimator, Worker, MAX_DIRAC_CHAIN};
use crate::accel::Ray;
use crate::film::PixelSample;
use crate::geometry::facing;
use crate::material::Lobes;
use crate::scene::SurfacePoint;
use glam::Vec3;

/// A path class of docs/design.md section 4.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PathClass {
    Emission,
    Direct,
    Indirect,
    Caustic,
}

/// The four class estimates of one pixel sample.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Classes {
    pub emission: Vec3,
    pub direct: Vec3,
    pub indirect: Vec3,
    pub caustic: Vec3,
}

impl Classes {
    /// One class.
    pub fn get(&self, class: PathClass) -> Vec3 {
        match class {
            PathClass::Emission => self.emission,
            PathClass::Direct => self.direct,
            PathClass::Indirect => self.indirect,
            PathClass::Caustic => self.caustic,
        }
    }

    /// The sum of all classes.
    pub fn total(&self) -> Vec3 {
        self.emission + self.direct + self.indirect + self.caustic
    }
}

/// The first non-Dirac vertex seen through a pixel.
pub struct FirstVertex {
    /// Emission met by the camera ray and its Dirac chain (class `Le`), throughput applied.
    pub emission: Vec3,
    /// `x`, the direction towards the eye, and the chain's throughput; `None` if the chain
    /// left the scene or was cut.
    pub vertex: Option<(SurfacePoint, Vec3, Vec3)>,
}

/// Follows `ray` through up to [`MAX_DIRAC_CHAIN`] Dirac bounces to the first non-Dirac vertex.
pub fn first_vertex(ctx: &Context, mut ray: Ray, worker: &mut Worker) -> FirstVertex {
    let mut beta = Vec3::ONE;
    let mut emission = Vec3::ZERO;
    for bounce in 0..=MAX_DIRAC_CHAIN {
        worker.counters.rays.camera += 1;
        let Some((_, x)) = ctx.trace(&ray) else { break };
        let wo = -ray.direction().normalize();
        emission += beta * emitted(ctx, &x, wo);
        let bsdf = &ctx.scene.material(&x).bsdf;
        if !bsdf.is_dirac() {
            return FirstVertex {
                emission,
                vertex: Some((x, wo, beta)),
            };
        }
        if bounce == MAX_DIRAC_CHAIN {
            worker.counters.dirac_cap += 1;
            break;
        }
        let Some(s) = worker.sample_bsdf(bsdf, x.n, wo) else {
            break;
        };
        beta *= s.weight;
        ray = spawn_ray(x.p, x.n, s.wi);
    }
    FirstVertex {
        emission,
        vertex: None,
    }
}

/// Where `L_indirect` comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Indirect {
    /// Path tracing from the first vertex of the BSDF sample at `x` (the reference split).
    PathTraced,
    /// The VPL sum, computed by the caller; only paths behind a Dirac chain are path traced.
    FromVpls,
}

/// Direct light, caustics and indirect light at `x`, without `Le(x)`.
pub fn gather_classes(
    ctx: &Context,
    x: &SurfacePoint,
    wo: Vec3,
    indirect: Indirect,
    worker: &mut Worker,
) -> Classes {
    let bsdf = &ctx.scene.material(x).bsdf;
    let mut out = Classes {
        direct: sample_light(ctx, x, bsdf, wo, Lobes::All, worker),
        ..Classes::default()
    };
    let Some(s) = worker.sample_bsdf(bsdf, x.n, wo) else {
        return out;
    };
    let q = bsdf.continuation();
    let continues = worker.rng.uniform() < q;
    let mut beta = s.weight;
    let mut ray = spawn_ray(x.p, x.n, s.wi);
    let mut through_dirac = false;
    for _ in 0..=MAX_DIRAC_CHAIN {
        worker.counters.rays.bounce += 1;
        let found = ctx.trace(&ray);
        let Some((hit, y)) = found else { return out };
        let wo_y = -ray.direction().normalize();
        let le = emitted(ctx, &y, wo_y);
        let bsdf_y = &ctx.scene.material(&y).bsdf;
        if through_dirac {
            // Light sampling at x cannot reach emission behind a Dirac chain: count it in full.
            out.caustic += beta * le;
        } else if le != Vec3::ZERO {
            out.direct +=
                beta * le * emission_mis_weight(ctx, x.p, facing(x.n, wo), &y, wo_y, s.pdf);
        }
        if !bsdf_y.is_dirac() {
            if continues && (through_dirac || indirect == Indirect::PathTraced) {
                let state = PathState {
                    beta: Vec3::ONE,
                    specular: through_dirac,
                    prev_pdf: s.pdf,
                    prev_p: x.p,
                    prev_n: facing(x.n, wo),
                    depth: 1,
                };
                let reflected = radiance(ctx, ray, state, Some(Some((hit, y))), true, worker);
                out.indirect += beta / q * reflected;
            }
            return out;
        }
        let Some(sd) = worker.sample_bsdf(bsdf_y, y.n, wo_y) else {
            return out;
        };
        beta *= sd.weight;
        through_dirac = true;
        ray = spawn_ray(y.p, y.n, sd.wi);
    }
    worker.counters.dirac_cap += 1;
    out
}

/// All four classes of one pixel sample.
pub fn sample_classes(ctx: &Context, px: u32, py: u32, worker: &mut Worker) -> Classes {
    let ray = ctx
        .scene
        .camera
        .sample_ray(px, py, worker.sample_2d(), || worker.sample_2d());
    let first = first_vertex(ctx, ray, worker);
    let mut classes = match first.vertex {
        Some((x, wo, beta)) => {
            let c = gather_classes(ctx, &x, wo, Indirect::PathTraced, worker);
            Classes {
                emission: Vec3::ZERO,
                direct: beta * c.direct,
                indirect: beta * c.indirect,
                caustic: beta * c.caustic,
            }
        }
        None => Classes::default(),
    };
    classes.emission = first.emission;
    classes
}

/// A pixel estimator that renders one class (or, with `None`, their sum).
pub struct ClassEstimator {
    pub only: Option<PathClass>,
}

impl PixelEstimator for ClassEstimator {
    fn sample(
        &self,
        ctx: &Context,
        px: u32,
        py: u32,
        _sample: u32,
        worker: &mut Worker,
    ) -> PixelSample {
        let c = sample_classes(ctx, px, py, worker);
        PixelSample::plain(match self.only {
            Some(class) => c.get(class),
            None => c.total(),
        })
    }
}
