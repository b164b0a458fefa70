//! What every VPL method does around its weighting (docs/design.md sections 4 to 6): shoot a
//! fresh VPL set per pass, let the weighting prepare it, measure the object coverage for
//! `--normalize object`; per pixel sample, walk the camera path ([`super::camera_walk`]): its
//! emission, direct light and path-traced lobes are averaged plainly, and its first gather's
//! VPL part `sum_y c_y` is divided by its denominator `D(x)` (later gathers are plain sums).
//!
//! With `S` samples per pixel and pass, the pass's VPLs are shuffled and split into `S`
//! interleaved subsets; sample `s` of pixel `p` gathers subset `(s + o_p) mod S`, `o_p` hashed
//! from the pixel and the pass, and scales its sums by `S` (docs/design.md section 11). A
//! pixel's samples together see every VPL once; numerator and denominator are sums over the
//! same subset, so the ratio of their sums over samples and passes keeps its meaning. A pass
//! that gathers through a light tree (`--gather`, docs/design.md section 13) skips the subsets:
//! each sample draws `--tree-samples` VPLs from the whole set.
//!
//! Two remedies of docs/design.md section 12 live here because they need the pixel's structure:
//! the split of `wis-hybrid` (the bounded part of each contribution joins the plain part) and
//! Kollig-Keller compensation, which estimates the radiance reflected at a compensation hit
//! with this same estimator, recursively ([`VplPass::reflected`]).

use super::camera_walk::{walk, Gatherer, WalkState};
use super::compensation::{self, Compensation, MAX_COMPENSATION_DEPTH};
use super::gather::{gather_tree, gather_with, GatherOptions, Gathered};
use super::vpl::Unweighted;
use super::{PassSpec, Weighting};
use crate::accel::Ray;
use crate::film::PixelSample;
use crate::material::Lobes;
use crate::options::{Normalize, VplOptions};
use crate::sampling::{stream_hash, Purpose, Rng};
use crate::scene::SurfacePoint;
use crate::stats::Counters;
use crate::transport::light_tree::LightTree;
use crate::transport::normalize::{
    escaped_share, object_coverage, visible_points, VisiblePoints, VISIBLE_GRID,
};
use crate::transport::plan::Plan;
use crate::transport::receiver::Receiver;
use crate::transport::resample;
use crate::transport::shoot::{shoot, ShootSettings};
use crate::transport::vpl_set::VplSet;
use crate::transport::{Context, PixelEstimator, Worker};
use glam::Vec3;
use std::sync::OnceLock;
use std::time::Instant;

/// The distance bound of the resampling importance, as a share of the scene diagonal.
const RESAMPLE_DISTANCE: f32 = 0.05;

/// A VPL method: its weighting, options and plan.
pub struct VplEstimator<W> {
    pub weighting: W,
    pub options: VplOptions,
    pub plan: Plan,
    /// Kollig-Keller compensation of a `G` bound (`vpl --glimit G --compensate`).
    pub compensation: Option<Compensation>,
    /// Camera-visible points per object, found once (`--normalize object`, resampling).
    visible: OnceLock<VisiblePoints>,
    /// The same points with their normals facing the eye, for resampling.
    probes: OnceLock<Vec<(Vec3, Vec3)>>,
}

impl<W> VplEstimator<W> {
    /// The camera-visible points, found on first use.
    fn visible(&self, ctx: &Context, seed: u64) -> &VisiblePoints {
        self.visible
            .get_or_init(|| visible_points(ctx, VISIBLE_GRID, seed))
    }

    /// Keeps about one VPL in `oversample` of `vpls`, by importance to the camera-visible
    /// points, reweighted ([`resample`]).
    fn resample(
        &self,
        ctx: &Context,
        vpls: &mut VplSet,
        oversample: u32,
        spec: &PassSpec,
        counters: &mut Counters,
    ) {
        let points = self
            .probes
            .get_or_init(|| resample::probe_points(self.visible(ctx, spec.seed)));
        let salt = resample::salt(spec.seed, spec.index);
        let d_min = RESAMPLE_DISTANCE * ctx.scene.diagonal();
        let importance = resample::importance(ctx, vpls, points, d_min, salt);
        counters.rays.resample += (vpls.len() * resample::PROBES) as u64;
        let keep = resample::keep_probabilities(&importance, 1.0 / oversample as f64);
        resample::resample(vpls, &keep, salt);
    }
}

impl<W: Weighting> VplEstimator<W> {
    /// The method of `weighting` with its options and plan.
    pub fn new(weighting: W, options: VplOptions, plan: Plan) -> Self {
        VplEstimator {
            weighting,
            options,
            plan,
            compensation: None,
            visible: OnceLock::new(),
            probes: OnceLock::new(),
        }
    }
}

/// The VPLs of one pass and what the pixels need of them.
pub struct VplPass<'a, W> {
    method: &'a VplEstimator<W>,
    pub vpls: VplSet,
    /// `P_obj` per object (`--normalize object`), else empty.
    coverage: Vec<f64>,
    /// Samples per pixel `S`, and the hash the per-pixel subset offsets `o_p` come from.
    samples: u32,
    offset_salt: u64,
    /// The split bound of the pass (`wis-hybrid`).
    split: Option<f32>,
    /// The light tree over `vpls`, when this pass draws `tree_samples` VPLs per camera sample
    /// through it instead of gathering its subset (docs/design.md section 13).
    tree: Option<LightTree>,
    tree_samples: u32,
}

impl<W> VplPass<'_, W> {
    /// The VPLs that sample `sample` of pixel `(px, py)` gathers.
    fn subset(&self, px: u32, py: u32, sample: u32) -> std::ops::Range<usize> {
        let offset = match self.samples {
            1 => 0,
            s => {
                let pixel = ((py as u64) << 32) | px as u64;
                stream_hash(self.offset_salt, 0, pixel, Purpose::Subsets) % s as u64
            }
        };
        subset(self.vpls.len(), self.samples, offset as u32, sample)
    }
}

/// Subset `(sample + offset) mod samples` of `n` VPLs split into `samples` contiguous ranges of
/// `n / samples` (give or take one): over `samples` consecutive samples, every VPL once.
pub fn subset(n: usize, samples: u32, offset: u32, sample: u32) -> std::ops::Range<usize> {
    let s = samples.max(1) as usize;
    let j = (sample as usize + offset as usize) % s;
    j * n / s..(j + 1) * n / s
}

impl<W: Weighting> super::Estimator for VplEstimator<W> {
    fn begin_pass<'a>(
        &'a self,
        ctx: &Context,
        spec: &PassSpec,
        counters: &mut Counters,
    ) -> Box<dyn PixelEstimator + 'a> {
        let (seed, pass) = (spec.seed, spec.index);
        let t = Instant::now();
        let oversample = if self.plan.resample {
            self.options.oversample
        } else {
            1
        };
        let settings = ShootSettings {
            light_paths: spec.light_paths.saturating_mul(oversample),
            fields: self.plan.vpl_fields,
            model: self.options.gather_model,
            visibility_rays: if self.plan.visibility_rays {
                self.options.visibility_rays
            } else {
                0
            },
            // A tree drops them (and `auto` decides on the VPL count, after shooting).
            targets: !self.options.always_tree(),
        };
        let mut vpls = shoot(ctx, &settings, seed, pass, counters);
        if oversample > 1 {
            self.resample(ctx, &mut vpls, oversample, spec, counters);
        }
        counters.vpls += vpls.len() as u64;
        counters.light_paths += spec.light_paths as u64;
        counters.seconds_shoot += t.elapsed().as_secs_f64();
        self.weighting.prepare(ctx, &mut vpls, seed, pass, counters);
        let coverage = match self.weighting.walk_model(&vpls) {
            Some(model) if self.plan.object_walks => {
                let t = Instant::now();
                let points = self.visible(ctx, seed);
                let walks = self.options.norm_walks;
                let c = object_coverage(ctx, points, walks, model, seed, pass, counters);
                counters.seconds_normalize += t.elapsed().as_secs_f64();
                c
            }
            _ => Vec::new(),
        };
        let samples = spec.samples.max(1);
        let per_sample = vpls.len() as f64 / samples as f64;
        let tree = self.options.gathers_through_tree(per_sample).then(|| {
            let t = Instant::now();
            let tree = LightTree::build(&mut vpls);
            counters.seconds_tree += t.elapsed().as_secs_f64();
            counters.tree_passes += 1;
            tree
        });
        if samples > 1 && tree.is_none() {
            vpls.shuffle(&mut Rng::new(seed, pass as u64, 0, Purpose::Subsets));
        }
        Box::new(VplPass {
            method: self,
            vpls,
            coverage,
            samples,
            offset_salt: stream_hash(seed, pass as u64, 1, Purpose::Subsets),
            split: self.weighting.split(pass),
            tree,
            tree_samples: self.options.tree_samples,
        })
    }
}

impl<W: Weighting> VplPass<'_, W> {
    /// The VPLs `range` gathered at `x` with `weighting`, scaled by `S` (each VPL is in a
    /// sample's subset with probability `1/S`).
    fn gather_with<V: Weighting + ?Sized>(
        &self,
        ctx: &Context,
        x: &Receiver,
        range: std::ops::Range<usize>,
        weighting: &V,
        worker: &mut Worker,
    ) -> Gathered {
        let (scratch, counters, rng) = (&mut worker.scratch, &mut worker.counters, &mut worker.rng);
        if let Some(tree) = &self.tree {
            // Each camera sample draws from the whole set: no subset, no scaling by S.
            let (k, split) = (self.tree_samples, self.split);
            return gather_tree(
                ctx, &self.vpls, tree, x, weighting, k, split, rng, scratch, counters,
            );
        }
        let options = GatherOptions {
            split: self.split,
            roulette: self.method.options.shadow_roulette.map(|t| (t, rng)),
        };
        let mut g = gather_with(
            ctx, &self.vpls, range, x, weighting, options, scratch, counters,
        );
        if self.samples > 1 {
            let s = self.samples as f32;
            g.sum *= s;
            g.plain *= s;
            g.density *= self.samples as f64;
        }
        g
    }

    /// Kollig-Keller compensation at `x`, the `depth`-th vertex of a compensation chain (0 at
    /// the camera vertex): what the bound on `G` clipped from the gather of `range`.
    fn compensation(
        &self,
        ctx: &Context,
        x: &Receiver,
        range: std::ops::Range<usize>,
        depth: u32,
        worker: &mut Worker,
    ) -> Vec3 {
        let Some(Compensation { bound, rays }) = self.method.compensation else {
            return Vec3::ZERO;
        };
        let rays = if depth == 0 { rays } else { 1 };
        let mut l = Vec3::ZERO;
        for _ in 0..rays {
            let Some(hit) = compensation::sample(ctx, x, bound, worker) else {
                continue;
            };
            if depth + 1 >= MAX_COMPENSATION_DEPTH {
                worker.counters.compensation_cap += 1;
                continue;
            }
            let lr = self.reflected(ctx, x, hit.x, hit.wo, range.clone(), depth + 1, worker);
            l += hit.weight * lr;
        }
        l / rays as f32
    }

    /// The radiance that the VPL-carried lobe at `y` (found from `x`) reflects towards `wo`,
    /// as the clamped estimator sees it: the camera walk from `y` with `f_vpl` alone, without
    /// emission (a VPL carries reflected light only), its gathers compensated in turn.
    #[allow(clippy::too_many_arguments)]
    fn reflected(
        &self,
        ctx: &Context,
        x: &Receiver,
        y: SurfacePoint,
        wo: Vec3,
        range: std::ops::Range<usize>,
        depth: u32,
        worker: &mut Worker,
    ) -> Vec3 {
        let state = WalkState {
            beta: Vec3::ONE,
            beta_emission: Vec3::ZERO,
            lobes: Lobes::Vpl,
            specular: false,
            prev_pdf: 0.0,
            prev_p: x.p,
            prev_n: x.n,
            depth: x.depth + 1,
        };
        let gather = PixelGather {
            pass: self,
            range,
            compensation_depth: depth,
            weighs_first: false,
        };
        let ray = Ray::new(x.p, -wo, f32::INFINITY);
        let walked = walk(ctx, ray, state, Some(Some(y)), true, &gather, worker);
        walked.plain
            + walked
                .first
                .map_or(Vec3::ZERO, |(b, g)| b * (g.sum + g.plain))
    }

    /// The first gather's denominator with the normalisations of `--normalize`: the escaped
    /// share of `x`'s samples, the object coverage of the triangle `prim` lies on.
    fn normalised_density(
        &self,
        ctx: &Context,
        x: &Receiver,
        prim: u32,
        g: &Gathered,
        worker: &mut Worker,
    ) -> f64 {
        let m = self.method;
        let mut density = g.density;
        worker.counters.density_sum += density;
        worker.counters.gather_points += 1;
        if m.plan.escape_rays {
            let rays = m.options.norm_rays;
            let escaped = escaped_share(ctx, x, rays, m.plan.dirac_chains, worker);
            worker.counters.escaped_sum += escaped;
            if m.options.normalize == Normalize::Escape {
                density += escaped;
            }
        }
        if let Some(&p_obj) = self
            .coverage
            .get(ctx.scene.tri_object[prim as usize] as usize)
        {
            if p_obj > 0.0 {
                density /= p_obj;
            }
        }
        if density == 0.0 && g.sum != Vec3::ZERO {
            worker.counters.guards.zero_denominator += 1;
        }
        density
    }
}

/// The gathers of one camera sample: its VPL subset, how deep in a compensation chain it is,
/// and whether its first gather is the method's weighted one.
struct PixelGather<'p, 'a, W> {
    pass: &'p VplPass<'a, W>,
    range: std::ops::Range<usize>,
    compensation_depth: u32,
    weighs_first: bool,
}

impl<W: Weighting> Gatherer for PixelGather<'_, '_, W> {
    fn gather(
        &self,
        ctx: &Context,
        x: &Receiver,
        prim: u32,
        first: bool,
        worker: &mut Worker,
    ) -> Gathered {
        let t = Instant::now();
        let pass = self.pass;
        let weighting = &pass.method.weighting;
        let weighted = weighting.is_weighted();
        let range = self.range.clone();
        let g = if weighted && !(first && self.weighs_first) {
            // A weighted method divides one sum per camera sample: its later gathers are
            // plain sums.
            let plain = Unweighted::new(None, None, 1.0);
            let g = pass.gather_with(ctx, x, range, &plain, worker);
            Gathered {
                sum: Vec3::ZERO,
                plain: g.sum + g.plain,
                density: 0.0,
                rays: g.rays,
            }
        } else {
            let mut g = pass.gather_with(ctx, x, range.clone(), weighting, worker);
            g.sum += pass.compensation(ctx, x, range, self.compensation_depth, worker);
            if weighted {
                g.density = pass.normalised_density(ctx, x, prim, &g, worker);
            }
            g
        };
        // A compensation chain's gathers are timed by the gather they serve.
        if self.compensation_depth == 0 {
            worker.counters.seconds_gather += t.elapsed().as_secs_f64();
        }
        g
    }
}

impl<W: Weighting> PixelEstimator for VplPass<'_, W> {
    fn sample(
        &self,
        ctx: &Context,
        px: u32,
        py: u32,
        sample: u32,
        worker: &mut Worker,
    ) -> PixelSample {
        let ray = ctx
            .scene
            .camera
            .sample_ray(px, py, worker.sample_2d(), || worker.sample_2d());
        let gather = PixelGather {
            pass: self,
            range: self.subset(px, py, sample),
            compensation_depth: 0,
            weighs_first: true,
        };
        let t = Instant::now();
        let gathering = worker.counters.seconds_gather;
        let state = WalkState::camera(ray.origin());
        let walked = walk(ctx, ray, state, None, false, &gather, worker);
        worker.counters.seconds_direct +=
            t.elapsed().as_secs_f64() - (worker.counters.seconds_gather - gathering);
        let weighted = self.method.weighting.is_weighted();
        match walked.first {
            None => PixelSample {
                direct: walked.plain,
                indirect: Vec3::ZERO,
                weight: if weighted { 0.0 } else { 1.0 },
            },
            Some((beta, g)) => PixelSample {
                direct: walked.plain + beta * g.plain,
                indirect: beta * g.sum,
                weight: if weighted { g.density } else { 1.0 },
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::subset;

    #[test]
    fn a_pixels_samples_see_every_vpl_once() {
        for (n, samples) in [(0, 3), (1, 4), (10, 3), (1000, 7), (64, 64), (5, 1)] {
            for offset in [0, 1, samples - 1] {
                let mut seen = vec![0u32; n];
                for sample in 0..samples {
                    let range = subset(n, samples, offset, sample);
                    // Balanced: every subset holds n / S VPLs, give or take one.
                    assert!(range.len().abs_diff(n / samples as usize) <= 1);
                    for i in range {
                        seen[i] += 1;
                    }
                }
                assert!(
                    seen.iter().all(|&k| k == 1),
                    "n {n}, S {samples}, offset {offset}"
                );
            }
        }
    }
}
