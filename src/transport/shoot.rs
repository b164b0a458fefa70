//! Photon shooting (docs/design.md section 5): light paths that leave VPLs at every non-Dirac hit.
//!
//! `z0` on an emitter (chosen by power, uniform on the triangle), direction cosine-distributed;
//! `Phi = Le cos / (pL pdf(w) N_L)`. At every hit a non-Dirac vertex stores a VPL; the path goes
//! on with Russian roulette `q(z)` (the same function the gathering side uses), sampling `f cos`:
//! `Phi_{j+1} = Phi_j f cos / (pdf q)`. Dirac vertices are passed through.

use super::path_ratio::{PathRatio, PathStart};
use super::vpl_set::{target_of, VplFields, VplSet, OWN_LOBE};
use super::{Context, Worker, MAX_PATH_LENGTH};
use crate::accel::Ray;
use crate::geometry::{facing, offset_ray_origin};
use crate::material::{Material, VplPart};
use crate::options::GatherModel;
use crate::sampling::{Purpose, Rng};
use crate::scene::SurfacePoint;
use crate::stats::Counters;
use glam::Vec3;
use rayon::prelude::*;
use std::borrow::Cow;

/// What a pass's shooting must produce.
#[derive(Clone, Copy, Debug)]
pub struct ShootSettings {
    /// `N_L`, light paths per pass.
    pub light_paths: u32,
    pub fields: VplFields,
    /// The gathering model of the path-ratio terms (when `fields.ratio`).
    pub model: GatherModel,
    /// Shadow rays per stored vertex estimating `v(z)` (0: not needed).
    pub visibility_rays: u32,
    /// Whether to store each VPL's shadow-ray target (a pass known to gather through a light
    /// tree needs none: it computes the few it connects to).
    pub targets: bool,
}

/// Light paths are shot in blocks; each block is one task.
const BLOCK: u32 = 64;

/// Blocks shot together before they join the pass's set (16,384 light paths).
const WAVE: u32 = 256;

/// Shoots the light paths of pass `pass`. Deterministic: path `i` draws from its own stream and
/// the VPLs are stored in path order.
pub fn shoot(
    ctx: &Context,
    settings: &ShootSettings,
    seed: u64,
    pass: u32,
    counters: &mut Counters,
) -> VplSet {
    // Blocks are shot a wave at a time and appended to the set as each wave ends, so that
    // besides the set only one wave's blocks are held: shooting all blocks first held the
    // pass's VPLs about 2.35 times at the peak (render/memory.rs). A wave is appended while
    // the next is shot: the copy is serial, and the other threads would otherwise wait on it.
    let blocks = settings.light_paths.div_ceil(BLOCK);
    let mut set = VplSet::new(settings.light_paths, settings.fields);
    let shoot_wave = |wave: u32, per_path: f64| -> Vec<(VplSet, Counters)> {
        let capacity = (per_path * 1.25 * BLOCK as f64) as usize + 16;
        (wave..(wave + WAVE).min(blocks))
            .into_par_iter()
            .map(|b| {
                let mut set = VplSet::new(settings.light_paths, settings.fields);
                set.reserve(capacity);
                set.objects_with_vpls = vec![false; ctx.scene.objects.len()];
                let mut worker = Worker::new(Rng::new(seed, pass as u64, 0, Purpose::LightPath));
                for i in b * BLOCK..((b + 1) * BLOCK).min(settings.light_paths) {
                    worker.rng = Rng::new(seed, pass as u64, i as u64, Purpose::LightPath);
                    shoot_path(ctx, settings, &mut worker, &mut set);
                }
                (set, worker.counters)
            })
            .collect()
    };
    let append = |set: &mut VplSet, counters: &mut Counters, shot: Vec<(VplSet, Counters)>| {
        set.reserve(shot.iter().map(|(b, _)| b.len()).sum());
        for (mut block, local) in shot {
            set.append(&mut block);
            *counters += local;
        }
    };
    let mut shot: Vec<(VplSet, Counters)> = Vec::new();
    for wave in (0..blocks).step_by(WAVE as usize) {
        // VPLs per light path so far, to size the blocks and the set ahead: a vector that
        // grows by doubling copies itself and touches fresh pages at each step.
        let shot_vpls = set.len() + shot.iter().map(|(b, _)| b.len()).sum::<usize>();
        let per_path = shot_vpls as f64 / (wave * BLOCK).clamp(1, settings.light_paths) as f64;
        if wave == WAVE {
            // After the first wave, the whole set at once, a little over its expected size
            // (pages never written cost no memory).
            let expected = (per_path * 1.1 * settings.light_paths as f64) as usize;
            set.reserve(expected);
        }
        let last = std::mem::take(&mut shot);
        (shot, ()) = rayon::join(
            || shoot_wave(wave, per_path),
            || append(&mut set, counters, last),
        );
    }
    append(&mut set, counters, shot);
    set
}

/// `v(z)`: the share of `rays` light samples visible from `z` (section 6.3).
fn light_visibility(ctx: &Context, z: &SurfacePoint, rays: u32, worker: &mut Worker) -> f64 {
    let Worker { rng, counters, .. } = worker;
    let mut visible = 0u32;
    for _ in 0..rays {
        let u = rng.uniform2();
        let Some(ls) = ctx.lights.sample(ctx.scene, u, || rng.uniform()) else {
            return 0.0;
        };
        let faces = ls.normal.is_none_or(|nl| nl.dot(z.p - ls.position) > 0.0);
        counters.rays.visibility += 1;
        if faces && ctx.visible(z.p, z.n, ls.position, ls.normal) {
            visible += 1;
        }
    }
    visible as f64 / rays.max(1) as f64
}

fn shoot_path(ctx: &Context, settings: &ShootSettings, worker: &mut Worker, set: &mut VplSet) {
    let (u_pos, u_dir) = (worker.rng.uniform2(), worker.rng.uniform2());
    let Some(e) = ctx
        .lights
        .sample_emission(ctx.scene, u_pos, u_dir, &mut worker.rng)
    else {
        return;
    };
    let mut power = e.power / settings.light_paths as f32;
    let mut ratio = PathRatio::new(
        settings.model,
        PathStart {
            pdf_position: e.pdf_position as f64,
            pdf_direction: e.pdf_direction as f64,
            cos_light: e.normal.map(|n| n.dot(e.direction) as f64),
        },
    );
    let mut origin = match e.normal {
        Some(n) => offset_ray_origin(e.position, n, e.direction),
        None => e.position,
    };
    // The deepest vertex a VPL may lie at: a gathered path has at least its camera vertex
    // and its two end segments besides (`max_depth` counts segments, as Mitsuba does).
    let deepest = ctx
        .scene
        .paths
        .max_depth
        .map_or(u32::MAX, |m| m.saturating_sub(2));
    let mut from = e.position;
    let mut dir = e.direction;
    for depth in 1..=MAX_PATH_LENGTH.min(deepest) {
        worker.counters.rays.shoot += 1;
        let Some((_, mut z)) = ctx.trace(&Ray::new(origin, dir, f32::INFINITY)) else {
            return;
        };
        let w_in = -dir;
        let lobe = ctx.scene.bsdf(&mut z, w_in);
        let bsdf: &Material = &lobe;
        let n = facing(z.n, w_in);
        let cos_here = n.dot(w_in);
        // Shading normals make scattering non-symmetric: the light path carries the adjoint
        // BSDF, `f |ns.w_in| |ng.w_out| / |ng.w_in|` (Veach 1997, section 5.3): the factor of
        // the arrival is folded into the power here (a VPL stores it), that of the departure
        // below.
        let arrival = shading_factor(z.ns, w_in, cos_here);
        power *= arrival;
        let q = bsdf.continuation();
        if bsdf.is_dirac() {
            ratio.pass_dirac();
        } else if bsdf.vpl_part() != VplPart::Nothing {
            let bounce = ratio.bounce();
            if settings.fields.ratio {
                let v = if settings.visibility_rays > 0 {
                    light_visibility(ctx, &z, settings.visibility_rays, worker)
                } else {
                    1.0
                };
                let dist2 = (z.p - from).length_squared() as f64;
                let mut value = ratio
                    .arrive(cos_here as f64, dist2, q as f64, v)
                    .unwrap_or_else(|| {
                        worker.counters.guards.nonfinite_ratio += 1;
                        0.0
                    });
                // Lambert: pdf_rev(zk) = cos(w_in)/pi does not depend on x; fold it in now.
                if settings.model.needs_reverse_pdf(bounce) && !bsdf.is_glossy() {
                    value *= (cos_here / std::f32::consts::PI) as f64;
                }
                set.ratio.push(value);
            }
            set.position.push(z.p);
            set.normal.push(n);
            if settings.targets {
                set.target.push(target_of(z.p, n));
            }
            set.power.push(power);
            set.material.push(match &lobe {
                Cow::Borrowed(_) => z.material,
                Cow::Owned(own) => {
                    set.lobes.push(own.clone());
                    OWN_LOBE | (set.lobes.len() - 1) as u32
                }
            });
            set.bounce.push(bounce);
            if settings.fields.depth {
                set.depth.push(depth.min(u16::MAX as u32) as u16);
            }
            set.objects_with_vpls[ctx.scene.tri_object[z.prim as usize] as usize] = true;
            if settings.fields.w_in {
                set.w_in.push(w_in);
            }
            if settings.fields.shading {
                set.shading.push(z.ns);
            }
        }
        let Some(s) = worker.sample_bsdf(bsdf, z.ns, w_in) else {
            return;
        };
        if !(worker.rng.uniform() < q) {
            return;
        }
        let departure = match shading_factor(z.ns, s.wi, z.n.dot(s.wi).abs()) {
            f if f > 0.0 => 1.0 / f,
            _ => 1.0,
        };
        power *= s.weight * (departure / q);
        if !s.dirac && settings.fields.ratio {
            let pdf_rev = bsdf.pdf(z.ns, w_in, s.wi);
            ratio.depart(
                s.pdf as f64,
                n.dot(s.wi).abs() as f64,
                q as f64,
                pdf_rev as f64,
            );
        }
        if !s.dirac {
            from = z.p;
        }
        origin = offset_ray_origin(z.p, z.n, s.wi);
        dir = s.wi;
    }
    if deepest >= MAX_PATH_LENGTH {
        worker.counters.depth_cap += 1;
    }
}

/// `|ns.w| / |ng.w|` for a direction whose geometric cosine is `cos_g` (1 where the two
/// normals agree, and where the direction grazes the surface).
#[inline]
fn shading_factor(ns: Vec3, w: Vec3, cos_g: f32) -> f32 {
    let cos_s = ns.dot(w).abs();
    if cos_g > 0.0 && cos_s != cos_g {
        cos_s / cos_g
    } else {
        1.0
    }
}
