//! The VPL gather loop shared by every VPL method: one shadow ray per VPL, cosine-culled before
//! the ray and cast as one batch through the backend, then the contribution
//! `c_y = V f(x; w_xy, wo) G(x,y) f(y; w_in, w_yx) Phi_y` (paper eq. 3; eq. 2 for Lambert VPLs)
//! and the method's denominator term.

use super::vpl::g_distance2;
use super::wis_path::path_term;
use super::wis_step::step_term;
use crate::accel::Ray;
use crate::geometry::offset_ray_origin;
use crate::material::Material;
use crate::stats::Counters;
use crate::transport::path_ratio::GatherModel;
use crate::transport::vpl::VplSet;
use crate::transport::{Context, Scratch, SHADOW_TFAR};
use glam::Vec3;
use std::f32::consts::FRAC_1_PI;

/// The denominator a method accumulates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Denominator {
    /// Unweighted (`vpl`): no denominator.
    None,
    /// `D1` of single-step weighting.
    Step,
    /// `D2` of full-path weighting under a gathering model.
    Path(GatherModel),
}

/// The receiving shading point `x`.
#[derive(Clone, Copy)]
pub struct Receiver<'a> {
    pub p: Vec3,
    /// Geometric normal flipped to the side of `wo`.
    pub n: Vec3,
    pub wo: Vec3,
    pub bsdf: &'a Material,
}

/// The sums of one gather: `sum c_y` and the denominator `D`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Gathered {
    pub sum: Vec3,
    pub density: f64,
    /// Shadow rays cast (after culling).
    pub rays: u64,
}

/// VPLs per batch of shadow rays: large sets are gathered in batches so that the rays and their
/// geometry stay in cache (measured: with 119k VPLs in one batch a ray cost 1.5 times more).
pub const BATCH: usize = 1024;

/// Fills `scratch` with the shadow rays from `x` to the VPLs of `range` that survive cosine
/// culling (and the per-ray geometry the evaluation needs). Returns the number of rays.
pub fn build_shadow_rays(
    vpls: &VplSet,
    range: std::ops::Range<usize>,
    x: &Receiver,
    scratch: &mut Scratch,
) -> usize {
    scratch.rays.clear();
    scratch.candidates.clear();
    // Every ray that survives culling leaves x on the side of x.n and reaches y on the side of
    // n_y, so both offsets are known without looking at the direction: x's once per pixel.
    let origin = offset_ray_origin(x.p, x.n, x.n);
    for i in range {
        let y = vpls.position[i];
        let d = y - x.p;
        let dist2 = d.length_squared();
        if !(dist2 > 0.0) {
            continue;
        }
        let w = d / dist2.sqrt();
        // Cull before the ray: x must see the front of y and y the front of x.
        let cos_x = x.n.dot(w);
        let cos_y = -vpls.normal[i].dot(w);
        if cos_x <= 0.0 || cos_y <= 0.0 {
            continue;
        }
        scratch
            .rays
            .push(Ray::new(origin, vpls.target[i] - origin, SHADOW_TFAR));
        scratch.candidates.push((i as u32, w, dist2, cos_x, cos_y));
    }
    scratch.rays.len()
}

/// Gathers the VPLs of `vpls` at `x`.
pub fn gather(
    ctx: &Context,
    vpls: &VplSet,
    x: &Receiver,
    denominator: Denominator,
    clamp2: f32,
    scratch: &mut Scratch,
    counters: &mut Counters,
) -> Gathered {
    let mut out = Gathered::default();
    for start in (0..vpls.len()).step_by(BATCH) {
        let range = start..(start + BATCH).min(vpls.len());
        build_shadow_rays(vpls, range, x, scratch);
        ctx.accel.occluded_batch(&mut scratch.rays);
        out.rays += scratch.rays.len() as u64;
        evaluate(ctx, vpls, x, denominator, clamp2, scratch, &mut out);
    }
    counters.rays.shadow_vpl += out.rays;
    out
}

/// Adds the contributions and denominator terms of the unoccluded rays in `scratch`.
fn evaluate(
    ctx: &Context,
    vpls: &VplSet,
    x: &Receiver,
    denominator: Denominator,
    clamp2: f32,
    scratch: &Scratch,
    out: &mut Gathered,
) {
    let materials = &ctx.scene.materials;
    // A Lambert receiver has constant f and pdf = cos/pi: no per-ray dispatch.
    let lambert_x = match x.bsdf {
        Material::Lambert(l) => Some(l.kd * FRAC_1_PI),
        _ => None,
    };
    for (ray, &(i, w, dist2, cos_x, cos_y)) in scratch.rays.iter().zip(&scratch.candidates) {
        if ray.is_occluded() {
            continue;
        }
        let i = i as usize;
        // A VPL without a density estimate (no neighbour of agreeing normal: A_y = 0) is no
        // sample of single-step weighting: leave it out of numerator and denominator alike,
        // rather than add its light with no weight against it.
        if denominator == Denominator::Step && vpls.area[i] == 0.0 {
            continue;
        }
        let vpl_bsdf = &materials[vpls.material[i] as usize].bsdf;
        let f_x = lambert_x.unwrap_or_else(|| x.bsdf.eval(x.n, w, x.wo));
        let pdf_x = || match lambert_x {
            Some(_) => cos_x * FRAC_1_PI,
            None => x.bsdf.pdf(x.n, w, x.wo),
        };
        // Lambert VPLs need no w_in: f(y) = Kd / pi (eq. 2).
        let f_y = match vpl_bsdf {
            Material::Lambert(l) => l.kd * FRAC_1_PI,
            other => other.eval(vpls.normal[i], vpls.w_in[i], -w),
        };
        let g = cos_x * cos_y / g_distance2(dist2, clamp2);
        out.sum += f_x * f_y * vpls.power[i] * g;
        out.density += match denominator {
            Denominator::None => 0.0,
            Denominator::Step => step_term(pdf_x(), cos_y, dist2, vpls.area[i]),
            Denominator::Path(model) => {
                let pdf_rev = if vpl_bsdf.is_glossy() && model.needs_reverse_pdf(vpls.bounce[i]) {
                    vpl_bsdf.pdf(vpls.normal[i], vpls.w_in[i], -w)
                } else {
                    1.0
                };
                path_term(
                    pdf_x(),
                    cos_y,
                    dist2,
                    vpls.ratio[i],
                    pdf_rev,
                    vpls.light_paths,
                )
            }
        };
    }
}
