//! The VPL gather loop shared by every VPL method: one shadow ray per VPL, cosine-culled before
//! the ray and cast as one batch through the backend, then the contribution
//! `c_y = V f(x; w_xy, wo) G(x,y) f(y; w_in, w_yx) Phi_y` (paper eq. 3; eq. 2 for Lambert VPLs)
//! and the method's denominator term, both from the method's [`Weighting`]. [`gather_tree`]
//! casts the same rays to `K` VPLs drawn through a light tree instead, weighted by `1 / (K q)`.

use super::Weighting;
use crate::accel::Ray;
use crate::geometry::{luminance, offset_ray_origin};
use crate::material::Material;
use crate::options::SHADOW_ROULETTE_SURVIVAL;
use crate::sampling::Rng;
use crate::stats::Counters;
use crate::transport::light_tree::{receiver_bound, Drawn, LightTree};
use crate::transport::receiver::Receiver;
use crate::transport::vpl_set::VplSet;
use crate::transport::{Context, SHADOW_TFAR};
use glam::Vec3;
use std::f32::consts::FRAC_1_PI;

/// One connection `x -> y` that survived cosine culling.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Connection {
    /// Index of the VPL `y` in its set.
    pub vpl: u32,
    /// Unit direction from `x` to `y`.
    pub w: Vec3,
    /// `|x - y|^2`, positive.
    pub dist2: f32,
    /// `cos_x(w)` and `cos_y(-w)`, both positive.
    pub cos_x: f32,
    pub cos_y: f32,
}

impl Connection {
    /// The unclamped geometry term `G(x, y) = cos_x cos_y / |x - y|^2`.
    #[inline]
    pub fn g(&self) -> f32 {
        self.cos_x * self.cos_y / self.dist2
    }

    /// `J(x -> y) = cos_y / |x - y|^2`, converting solid angle at `x` to area at `y`, in f64.
    #[inline]
    pub fn jacobian(&self) -> f64 {
        self.cos_y as f64 / self.dist2 as f64
    }
}

/// Buffers reused from pixel to pixel, so the gather loop allocates nothing.
#[derive(Default)]
pub struct Scratch {
    /// Shadow rays of one batch.
    pub rays: Vec<Ray>,
    /// The connection of each ray.
    pub connections: Vec<Connection>,
    /// The weight of each ray's terms (`1/p` of shadow-ray roulette; empty without it).
    pub weights: Vec<f32>,
    /// Shadow-ray roulette's unoccluded terms of each connection (luminance of `c_y`, `D` term).
    pub terms: Vec<(f32, f64)>,
    /// The VPLs a light-tree descent chose.
    pub drawn: Vec<Drawn>,
}

/// The sums of one gather: `sum c_y` and the denominator `D`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Gathered {
    /// The part the method weights by `D` (all of `c_y` but for a split, docs/design.md 12).
    pub sum: Vec3,
    /// The bounded part of a split, `sum_y c_y^b`, summed plainly (zero without a split).
    pub plain: Vec3,
    pub density: f64,
    /// Shadow rays cast (after culling).
    pub rays: u64,
}

/// VPLs per batch of shadow rays: large sets are gathered in batches so that the rays and their
/// geometry stay in cache (measured: with 119k VPLs in one batch a ray cost 1.5 times more).
pub const BATCH: usize = 1024;

/// Fills `scratch` with the shadow rays from `x` to the VPLs of `range` that survive cosine
/// culling (and their connections). Returns the number of rays.
pub fn build_shadow_rays(
    vpls: &VplSet,
    range: std::ops::Range<usize>,
    x: &Receiver,
    scratch: &mut Scratch,
) -> usize {
    scratch.rays.clear();
    scratch.connections.clear();
    // Every ray that survives culling leaves x on the side of x.n and reaches y on the side of
    // n_y, so both offsets are known without looking at the direction: x's once per pixel.
    let origin = offset_ray_origin(x.p, x.n, x.n);
    for i in range {
        if let Some((ray, c)) = connect(vpls, i, vpls.target[i], x, origin) {
            scratch.rays.push(ray);
            scratch.connections.push(c);
        }
    }
    scratch.rays.len()
}

/// The shadow ray from `origin` (the offset `x`) to VPL `i` (at its shadow-ray `target`) and
/// its connection, unless cosine culling removes it: `x` must see the front of `y` and `y`
/// the front of `x`.
#[inline]
fn connect(
    vpls: &VplSet,
    i: usize,
    target: Vec3,
    x: &Receiver,
    origin: Vec3,
) -> Option<(Ray, Connection)> {
    let y = vpls.position[i];
    let d = y - x.p;
    let dist2 = d.length_squared();
    if !(dist2 > 0.0) {
        return None;
    }
    let w = d / dist2.sqrt();
    let cos_x = x.n.dot(w);
    let cos_y = -vpls.normal[i].dot(w);
    if cos_x <= 0.0 || cos_y <= 0.0 {
        return None;
    }
    let ray = Ray::new(origin, target - origin, SHADOW_TFAR);
    let c = Connection {
        vpl: i as u32,
        w,
        dist2,
        cos_x,
        cos_y,
    };
    Some((ray, c))
}

/// Gathers `k` VPLs drawn through `tree` at `x` (stratified, from `rng`), a VPL drawn `n` times
/// weighted by `n / (k q_y(x))` and traced once: numerator, plain part and denominator are
/// unbiased for the sums over every VPL that [`gather`] forms (docs/design.md section 13). A
/// draw that ends where no VPL can light `x` counts as a sample of value 0.
#[allow(clippy::too_many_arguments)]
pub fn gather_tree<W: Weighting + ?Sized>(
    ctx: &Context,
    vpls: &VplSet,
    tree: &LightTree,
    x: &Receiver,
    weighting: &W,
    k: u32,
    split: Option<f32>,
    rng: &mut Rng,
    scratch: &mut Scratch,
    counters: &mut Counters,
) -> Gathered {
    scratch.rays.clear();
    scratch.connections.clear();
    scratch.weights.clear();
    let bound = receiver_bound(x);
    let origin = offset_ray_origin(x.p, x.n, x.n);
    tree.sample_stratified(vpls, &bound, k, rng, &mut scratch.drawn);
    // The drawn records are scattered over the set: load them all before the first is read,
    // so that their misses overlap (a prefetch without `unsafe`).
    let warm: f32 = scratch.drawn.iter().map(|d| vpls.touch(d.index)).sum();
    std::hint::black_box(warm);
    for d in &scratch.drawn {
        // The tree dropped the stored targets; the few drawn VPLs' are computed.
        let target = vpls.shadow_target(d.index);
        if let Some((ray, c)) = connect(vpls, d.index, target, x, origin) {
            scratch.rays.push(ray);
            scratch.connections.push(c);
            scratch
                .weights
                .push((d.count as f64 / (k as f64 * d.q)) as f32);
        }
    }
    ctx.accel.occluded_batch(&mut scratch.rays);
    let mut out = Gathered {
        rays: scratch.rays.len() as u64,
        ..Gathered::default()
    };
    evaluate(ctx, vpls, x, weighting, split, scratch, &mut out);
    counters.rays.shadow_vpl += out.rays;
    out
}

/// How a gather departs from the plain sum of its weighting's terms.
#[derive(Default)]
pub struct GatherOptions<'r> {
    /// Split each contribution at this bound on `G`: `c_y^b` with `min(G, b)` goes to
    /// [`Gathered::plain`], the rest `c_y^s` to [`Gathered::sum`] (`wis-hybrid`).
    pub split: Option<f32>,
    /// Shadow-ray roulette: the threshold `T` (a share of the gather's mean term) and the
    /// stream that decides.
    pub roulette: Option<(f32, &'r mut Rng)>,
}

/// Gathers the VPLs `range` of `vpls` at `x` with the weights of `weighting`.
pub fn gather<W: Weighting + ?Sized>(
    ctx: &Context,
    vpls: &VplSet,
    range: std::ops::Range<usize>,
    x: &Receiver,
    weighting: &W,
    scratch: &mut Scratch,
    counters: &mut Counters,
) -> Gathered {
    let options = GatherOptions::default();
    gather_with(ctx, vpls, range, x, weighting, options, scratch, counters)
}

/// [`gather`] with a split or shadow-ray roulette.
#[allow(clippy::too_many_arguments)]
pub fn gather_with<W: Weighting + ?Sized>(
    ctx: &Context,
    vpls: &VplSet,
    range: std::ops::Range<usize>,
    x: &Receiver,
    weighting: &W,
    mut options: GatherOptions,
    scratch: &mut Scratch,
    counters: &mut Counters,
) -> Gathered {
    let mut out = Gathered::default();
    for start in range.clone().step_by(BATCH) {
        let range = start..(start + BATCH).min(range.end);
        build_shadow_rays(vpls, range, x, scratch);
        scratch.weights.clear();
        if let Some((threshold, rng)) = options.roulette.as_mut() {
            counters.roulette_skipped +=
                roulette(ctx, vpls, x, weighting, *threshold, rng, scratch);
        }
        ctx.accel.occluded_batch(&mut scratch.rays);
        out.rays += scratch.rays.len() as u64;
        evaluate(ctx, vpls, x, weighting, options.split, scratch, &mut out);
    }
    counters.rays.shadow_vpl += out.rays;
    out
}

/// Shadow-ray roulette over the connections in `scratch`, before their rays are cast: a
/// connection whose unoccluded terms are all below `threshold` times their means over the
/// batch is kept with probability [`SHADOW_ROULETTE_SURVIVAL`] and weighted by its inverse,
/// so numerator and denominator stay unbiased (the decision never looks at visibility).
/// Returns the number of rays left out.
fn roulette<W: Weighting + ?Sized>(
    ctx: &Context,
    vpls: &VplSet,
    x: &Receiver,
    weighting: &W,
    threshold: f32,
    rng: &mut Rng,
    scratch: &mut Scratch,
) -> u64 {
    let mut terms = std::mem::take(&mut scratch.terms);
    terms.clear();
    terms.extend(scratch.connections.iter().map(|c| {
        let (c_y, d_y) = unoccluded_terms(ctx, vpls, x, weighting, c);
        (luminance(c_y), d_y)
    }));
    let n = terms.len().max(1) as f64;
    let mean_c = terms.iter().map(|t| t.0 as f64).sum::<f64>() / n;
    let mean_d = terms.iter().map(|t| t.1).sum::<f64>() / n;
    let below = |value: f64, mean: f64| value < threshold as f64 * mean || mean == 0.0;
    let (mut kept, mut skipped) = (0, 0);
    for (i, &(c_y, d_y)) in terms.iter().enumerate() {
        let weight = if below(c_y as f64, mean_c) && below(d_y, mean_d) {
            if rng.uniform() >= SHADOW_ROULETTE_SURVIVAL {
                skipped += 1;
                continue;
            }
            1.0 / SHADOW_ROULETTE_SURVIVAL
        } else {
            1.0
        };
        scratch.rays.swap(kept, i);
        scratch.connections.swap(kept, i);
        scratch.weights.push(weight);
        kept += 1;
    }
    scratch.rays.truncate(kept);
    scratch.connections.truncate(kept);
    scratch.terms = terms;
    skipped
}

/// The unoccluded contribution `c_y` of a connection (with the weighting's `G`) and its
/// denominator term (0 for an unweighted method).
fn unoccluded_terms<W: Weighting + ?Sized>(
    ctx: &Context,
    vpls: &VplSet,
    x: &Receiver,
    weighting: &W,
    c: &Connection,
) -> (Vec3, f64) {
    let i = c.vpl as usize;
    if !weighting.is_sample(vpls, i) {
        return (Vec3::ZERO, 0.0);
    }
    let vpl_bsdf = vpls.lobe(ctx.scene, i);
    let (unit, g) = unit_and_g(vpls, x, lambert_f(x), weighting, c, vpl_bsdf);
    let c_y = unit * g;
    let d_y = if weighting.is_weighted() {
        let pdf_x = x.bsdf.pdf(x.ns, c.w, x.wo);
        weighting.density_term(vpls, c, pdf_x, vpl_bsdf)
    } else {
        0.0
    };
    (c_y, d_y)
}

/// The VPL-carried part of `f(y; w_in, w_yx)` of VPL `i`, whose lobe is `vpl_bsdf`
/// ([`Material::eval_vpl`]). Lambert VPLs without shading normals need no `w_in` (a set
/// without glossy VPLs does not store it): `f(y) = Kd / pi` (eq. 2).
#[inline]
fn vpl_f(vpls: &VplSet, i: usize, vpl_bsdf: &Material, c: &Connection) -> Vec3 {
    match vpl_bsdf {
        Material::Lambert(l) if vpls.shading.is_empty() => l.kd * FRAC_1_PI,
        other => other.eval_vpl(vpls.lobe_normal(i), vpls.w_in[i], -c.w),
    }
}

/// A Lambert receiver's constant `f = Kd / pi` where it shades with its geometric normal
/// (`None` for any other): it needs no per-ray dispatch, and its pdf is `cos / pi`.
#[inline]
fn lambert_f(x: &Receiver) -> Option<Vec3> {
    match x.bsdf {
        Material::Lambert(l) if x.ns == x.n || x.ns == -x.n => Some(l.kd * FRAC_1_PI),
        _ => None,
    }
}

/// `f(x) f(y) Phi_y` and `G` of connection `c` to a VPL of material `vpl_bsdf`, evaluated along
/// the weighting's shading direction ([`Weighting::shading`]); nothing where that direction
/// falls below a horizon. `lambert_x`: the receiver's constant `f`, if it is Lambert.
#[inline]
fn unit_and_g<W: Weighting + ?Sized>(
    vpls: &VplSet,
    x: &Receiver,
    lambert_x: Option<Vec3>,
    weighting: &W,
    c: &Connection,
    vpl_bsdf: &Material,
) -> (Vec3, f32) {
    let i = c.vpl as usize;
    // A VPL deeper than `max_depth` allows lights nothing here; it still counts as a sample of
    // the gathering density (the denominator normalises over every VPL).
    if vpls
        .depth
        .get(i)
        .is_some_and(|&depth| depth > x.max_vpl_depth)
    {
        return (Vec3::ZERO, 0.0);
    }
    let glossy = lambert_x.is_none() || vpl_bsdf.is_glossy();
    match weighting.shading(vpls, x, c, glossy) {
        Some(s) => {
            let f_x = lambert_x.unwrap_or_else(|| {
                x.bsdf.eval_vpl(x.ns, s.w, x.wo) * x.shading_ratio(s.w, s.cos_x)
            });
            let f_y = vpl_f(vpls, i, vpl_bsdf, &s);
            (f_x * f_y * vpls.power[i], weighting.g(vpls, &s))
        }
        None => (Vec3::ZERO, 0.0),
    }
}

/// Adds the contributions and denominator terms of the unoccluded rays in `scratch`.
fn evaluate<W: Weighting + ?Sized>(
    ctx: &Context,
    vpls: &VplSet,
    x: &Receiver,
    weighting: &W,
    split: Option<f32>,
    scratch: &Scratch,
    out: &mut Gathered,
) {
    let lambert_x = lambert_f(x);
    let weighted = weighting.is_weighted();
    for (k, (ray, c)) in scratch.rays.iter().zip(&scratch.connections).enumerate() {
        if ray.is_occluded() {
            continue;
        }
        let i = c.vpl as usize;
        let sample = weighting.is_sample(vpls, i);
        if !sample && split.is_none() {
            continue;
        }
        let weight = scratch.weights.get(k).copied().unwrap_or(1.0);
        let vpl_bsdf = vpls.lobe(ctx.scene, i);
        let (unit, g) = unit_and_g(vpls, x, lambert_x, weighting, c, vpl_bsdf);
        let unit = unit * weight;
        match split {
            // The bounded part is plain for every VPL; the singular part needs a density.
            Some(b) => {
                out.plain += unit * g.min(b);
                if sample {
                    out.sum += unit * (g - b).max(0.0);
                }
            }
            None => out.sum += unit * g,
        }
        if weighted && sample {
            let pdf_x = match lambert_x {
                Some(_) => c.cos_x * FRAC_1_PI,
                None => x.bsdf.pdf(x.ns, c.w, x.wo),
            };
            out.density += weight as f64 * weighting.density_term(vpls, c, pdf_x, vpl_bsdf);
        }
    }
}
