//! VPLs where the camera looks (docs/design.md section 11): a pass shoots `F` times its light
//! paths and keeps each VPL `y` with a probability `p_y` that follows its estimated
//! contribution to the points the camera sees, dividing the power of a kept VPL by `p_y`.
//!
//! `E[keep_y / p_y] = 1` whatever `p_y` is, so the VPL sum stays unbiased (this is the
//! unbiased form of Mitsuba 0.6's camera-visibility pruning, and the resampling of
//! bidirectional instant radiosity). The importance of `y` is its power times the mean,
//! over `M` camera-visible points `x`, of the visible, distance-bounded geometry term
//! `V(x, y) cos_x cos_y / max(|x - y|^2, d_min^2)`. `p_y` never falls below a floor, so a VPL
//! that lights a pixel the `M` points missed is still kept now and then: the estimate stays
//! unbiased, only noisier there.
//!
//! On a scene lit through a gap (`ajar-door`) most light paths die where the camera cannot
//! see: keeping one VPL in `F` of those and every VPL the camera sees multiplies the useful
//! VPLs per shadow ray.

use super::normalize::VisiblePoints;
use super::vpl_set::VplSet;
use super::Context;
use crate::geometry::{facing, luminance};
use crate::sampling::{stream_hash, Purpose, Rng};
use glam::Vec3;
use rayon::prelude::*;

/// Camera-visible points each VPL's importance is measured against.
pub const PROBES: usize = 64;

/// The smallest keep probability, relative to the share `1/F` that is kept on average: a VPL
/// no probe sees is kept with probability `FLOOR / F`.
pub const FLOOR: f64 = 0.25;

/// The importance of every VPL of `vpls`: power times the mean bounded geometry term to
/// [`PROBES`] random camera-visible points (`V` by one shadow ray each). `d_min` bounds the
/// distance so that a VPL next to one probe does not outweigh the rest.
pub fn importance(
    ctx: &Context,
    vpls: &VplSet,
    points: &[(Vec3, Vec3)],
    d_min: f32,
    salt: u64,
) -> Vec<f64> {
    if points.is_empty() {
        return vec![1.0; vpls.len()];
    }
    (0..vpls.len())
        .into_par_iter()
        .map(|i| {
            let mut rng = Rng::new(salt, 0, i as u64, Purpose::Subsets);
            let (y, n_y) = (vpls.position[i], vpls.normal[i]);
            let mut sum = 0.0f64;
            for _ in 0..PROBES {
                let k = ((rng.uniform() * points.len() as f32) as usize).min(points.len() - 1);
                let (x, n_x) = points[k];
                let d = y - x;
                let dist2 = d.length_squared();
                if !(dist2 > 0.0) {
                    continue;
                }
                let w = d / dist2.sqrt();
                let (cos_x, cos_y) = (n_x.dot(w), -n_y.dot(w));
                if cos_x <= 0.0 || cos_y <= 0.0 {
                    continue;
                }
                if ctx.visible(x, n_x, y, Some(n_y)) {
                    sum += (cos_x * cos_y / dist2.max(d_min * d_min)) as f64;
                }
            }
            luminance(vpls.power[i]) as f64 * sum / PROBES as f64
        })
        .collect()
}

/// Keep probabilities for `importance` that keep `share` of the VPLs on average:
/// `p_y = clamp(importance_y / t, FLOOR share, 1)`, with the threshold `t` found by bisection.
pub fn keep_probabilities(importance: &[f64], share: f64) -> Vec<f64> {
    let n = importance.len();
    let positive = importance.iter().filter(|&&u| u > 0.0).count();
    // Where too few VPLs matter to fill the share, the others are kept more often than the
    // floor: every VPL that matters is kept, and the rest make up the share.
    let target = share * n as f64;
    let floor = if (positive as f64) + FLOOR * share * ((n - positive) as f64) < target {
        ((target - positive as f64) / (n - positive).max(1) as f64).min(1.0)
    } else {
        (FLOOR * share).min(1.0)
    };
    let keep = |u: f64, t: f64| {
        if t > 0.0 {
            (u / t).clamp(floor, 1.0)
        } else {
            1.0
        }
    };
    let p = |t: f64| -> Vec<f64> { importance.iter().map(|&u| keep(u, t)).collect() };
    let kept = |t: f64| importance.iter().map(|&u| keep(u, t)).sum::<f64>();
    let max = importance.iter().copied().fold(0.0, f64::max);
    if n == 0 || share >= 1.0 || max <= 0.0 {
        return p(0.0);
    }
    // kept(t) falls from n (t -> 0) towards floor n (t -> infinity): bisect in log t.
    let (mut lo, mut hi) = (max * 1e-12, max * 1e12);
    if kept(hi) >= target {
        return p(hi);
    }
    for _ in 0..100 {
        let mid = (lo * hi).sqrt();
        if kept(mid) > target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    p(hi)
}

/// Keeps VPL `i` of `vpls` with probability `keep[i]`, dividing its power by it. Returns the
/// number kept.
pub fn resample(vpls: &mut VplSet, keep: &[f64], salt: u64) -> usize {
    let mut rng = Rng::new(salt, 1, 0, Purpose::Subsets);
    let chosen: Vec<usize> = (0..vpls.len())
        .filter(|&i| (rng.uniform() as f64) < keep[i])
        .collect();
    for &i in &chosen {
        vpls.power[i] /= keep[i] as f32;
    }
    vpls.retain(&chosen);
    chosen.len()
}

/// The camera-visible points of `visible` with their normals facing the eye, flattened.
pub fn probe_points(visible: &VisiblePoints) -> Vec<(Vec3, Vec3)> {
    visible
        .per_object
        .iter()
        .flatten()
        .map(|(x, wo)| (x.p, facing(x.n, *wo)))
        .collect()
}

/// The seed of a pass's resampling streams.
pub fn salt(seed: u64, pass: u32) -> u64 {
    stream_hash(seed, pass as u64, 2, Purpose::Subsets)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keep_probabilities_keep_the_share_asked_and_respect_the_floor() {
        let importance: Vec<f64> = (0..1000)
            .map(|i| if i % 10 == 0 { i as f64 } else { 0.0 })
            .collect();
        for share in [0.05, 0.125, 0.5] {
            let p = keep_probabilities(&importance, share);
            let kept: f64 = p.iter().sum();
            assert!((kept - share * 1000.0).abs() < 1.0, "share {share}: {kept}");
            assert!(p.iter().all(|&q| q >= FLOOR * share - 1e-12 && q <= 1.0));
            // Every VPL that matters is kept at least as often as one that does not.
            assert!(p[10] >= p[1]);
            // More important VPLs are kept at least as often.
            assert!(p[990] >= p[10] && p[10] >= p[1]);
        }
        assert!(keep_probabilities(&importance, 1.0)
            .iter()
            .all(|&q| q == 1.0));
    }

    #[test]
    fn resampling_keeps_the_expected_power() {
        // 20,000 VPLs of power 1 kept with probability 0.1 or 0.5: the kept power, divided by
        // the probabilities, equals the shot power in expectation; its standard error is
        // sqrt(sum (1 - p) / p).
        let n = 20_000;
        let mut set = VplSet::new(1, Default::default());
        set.position = vec![Vec3::ZERO; n];
        set.power = vec![Vec3::ONE; n];
        let keep: Vec<f64> = (0..n).map(|i| if i % 2 == 0 { 0.1 } else { 0.5 }).collect();
        let se = keep.iter().map(|p| (1.0 - p) / p).sum::<f64>().sqrt();
        let kept = resample(&mut set, &keep, 7);
        assert_eq!(set.len(), kept);
        assert!(kept > 5000 && kept < 7000, "{kept}");
        let power: f64 = set.power.iter().map(|p| p.x as f64).sum();
        assert!(
            (power - n as f64).abs() < 4.0 * se,
            "{power} vs {n} +- {se}"
        );
    }
}
