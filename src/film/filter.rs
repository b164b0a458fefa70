//! Reconstruction filters (Mitsuba's `rfilter`: `box`, `tent`, `gaussian`) by filter importance
//! sampling: each camera sample's offset from the pixel centre is drawn from the filter itself,
//! and every sample weighs one.
//!
//! Why not splatting, as Mitsuba does: a pixel then stays the plain mean of its own samples, so
//! the per-pixel variance estimates, half buffers, checkpoints and merges of the film keep their
//! meaning, and a sample never touches a neighbour's pixel (no synchronisation between tiles).
//! Both converge to the same image, `∫ f(x) L(x) dx / ∫ f`; filter importance sampling is a
//! little noisier for filters with negative lobes, which these three do not have.
//!
//! The filters are separable, `f(x, y) = f1(x) f1(y)`, as Mitsuba evaluates them; each axis is
//! sampled by inverting the CDF of `f1` tabulated on a fine grid (piecewise constant density
//! in each cell, so the tails keep their exact mass).

use glam::Vec2;

/// Cells of the tabulated CDF over `[-radius, radius]`: 1/2048 of the support each.
const CELLS: usize = 4096;

/// A separable reconstruction filter as the scene defines it.
#[derive(Clone, Debug, PartialEq)]
pub enum FilterKind {
    /// Uniform over the pixel (radius 0.5).
    Box,
    /// `max(0, 1 - |x| / radius)` (Mitsuba's default radius: 1 pixel).
    Tent { radius: f32 },
    /// `max(0, exp(-x² / 2σ²) - exp(-r² / 2σ²))`, Mitsuba's Gaussian: `stddev` 0.5 and radius
    /// `4 stddev` by default.
    Gaussian { stddev: f32 },
}

/// A filter and the CDF of its one-dimensional profile.
#[derive(Clone, PartialEq)]
pub struct PixelFilter {
    pub kind: FilterKind,
    /// `cdf[i]`: the share of the weight below `-radius + i * 2 radius / CELLS`, from 0 to 1.
    /// Empty for the box, whose inverse is `u - 0.5`.
    cdf: Vec<f32>,
}

/// The kind only: the table follows from it (and a scene's content hash formats its camera).
impl std::fmt::Debug for PixelFilter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "PixelFilter({:?})", self.kind)
    }
}

impl Default for PixelFilter {
    fn default() -> PixelFilter {
        PixelFilter::new(FilterKind::Box).expect("the box filter is valid")
    }
}

impl FilterKind {
    /// The radius in pixels beyond which the filter is zero.
    pub fn radius(&self) -> f32 {
        match *self {
            FilterKind::Box => 0.5,
            FilterKind::Tent { radius } => radius,
            FilterKind::Gaussian { stddev } => 4.0 * stddev,
        }
    }

    /// The one-dimensional profile `f1(x)` (not normalised).
    pub fn eval_1d(&self, x: f32) -> f32 {
        let x = x.abs() as f64;
        let r = self.radius() as f64;
        if x > r {
            return 0.0;
        }
        match *self {
            FilterKind::Box => 1.0,
            FilterKind::Tent { radius } => (1.0 - x / radius as f64).max(0.0) as f32,
            FilterKind::Gaussian { stddev } => {
                let g = |x: f64| (-x * x / (2.0 * (stddev as f64).powi(2))).exp();
                (g(x) - g(r)).max(0.0) as f32
            }
        }
    }
}

impl PixelFilter {
    /// The filter with its table; `Err` for a radius that is not positive and finite.
    pub fn new(kind: FilterKind) -> Result<PixelFilter, String> {
        let r = kind.radius();
        if !(r > 0.0 && r.is_finite() && r <= 64.0) {
            return Err(format!(
                "reconstruction filter radius {r} must lie in (0, 64] pixels"
            ));
        }
        let cdf = if kind == FilterKind::Box {
            Vec::new()
        } else {
            tabulate_cdf(&kind)
        };
        Ok(PixelFilter { kind, cdf })
    }

    /// The position of a sample driven by `u` in `[0, 1)^2`, in pixels from the pixel's
    /// top-left corner: the centre `(0.5, 0.5)` plus an offset distributed as `f / ∫ f`.
    /// For the box, `u` itself (the uniform point of the pixel, with no rounding added).
    #[inline]
    pub fn sample(&self, u: Vec2) -> Vec2 {
        if self.cdf.is_empty() {
            return u;
        }
        Vec2::new(0.5 + self.sample_1d(u.x), 0.5 + self.sample_1d(u.y))
    }

    /// The offset whose CDF is `u`: the cell holding `u`, then linear within it.
    fn sample_1d(&self, u: f32) -> f32 {
        let u = u.clamp(0.0, 1.0);
        let j = self.cdf.partition_point(|&c| c <= u).clamp(1, CELLS);
        let (c0, c1) = (self.cdf[j - 1], self.cdf[j]);
        let f = if c1 > c0 { (u - c0) / (c1 - c0) } else { 0.5 };
        let r = self.kind.radius();
        -r + 2.0 * r * ((j - 1) as f32 + f.clamp(0.0, 1.0)) / CELLS as f32
    }
}

/// The normalised CDF of `kind`'s profile at the `CELLS + 1` cell edges over `[-r, r]`, each
/// cell's mass by a 16-point midpoint rule.
fn tabulate_cdf(kind: &FilterKind) -> Vec<f32> {
    let r = kind.radius() as f64;
    let dx = 2.0 * r / CELLS as f64;
    let mut cdf = Vec::with_capacity(CELLS + 1);
    let mut sum = 0.0f64;
    cdf.push(0.0);
    for i in 0..CELLS {
        let x0 = -r + i as f64 * dx;
        sum += (0..16)
            .map(|k| kind.eval_1d((x0 + (k as f64 + 0.5) * dx / 16.0) as f32) as f64)
            .sum::<f64>()
            * dx
            / 16.0;
        cdf.push(sum);
    }
    cdf.iter().map(|c| (c / sum) as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Rng;

    /// The tent's exact inverse CDF on `[-r, r]`.
    fn tent_inverse(u: f64, r: f64) -> f64 {
        if u < 0.5 {
            r * ((2.0 * u).sqrt() - 1.0)
        } else {
            r * (1.0 - (2.0 - 2.0 * u).sqrt())
        }
    }

    #[test]
    fn tent_table_matches_the_exact_inverse() {
        let f = PixelFilter::new(FilterKind::Tent { radius: 1.0 }).unwrap();
        for k in 0..=1000 {
            let u = k as f64 / 1000.0;
            let got = f.sample_1d(u as f32) as f64;
            assert!(
                (got - tent_inverse(u, 1.0)).abs() < 2e-3,
                "u {u}: {got} against {}",
                tent_inverse(u, 1.0)
            );
        }
    }

    /// Samples binned over the filter's support follow its normalised profile within the
    /// binomial noise of each bin (5 standard errors), for every kind.
    #[test]
    fn samples_follow_the_filter_profile() {
        for kind in [
            FilterKind::Box,
            FilterKind::Tent { radius: 1.0 },
            FilterKind::Tent { radius: 2.5 },
            FilterKind::Gaussian { stddev: 0.5 },
        ] {
            let f = PixelFilter::new(kind.clone()).unwrap();
            let r = kind.radius();
            const BINS: usize = 20;
            const N: usize = 200_000;
            let mut counts = [0usize; BINS];
            let mut rng = Rng::new(7, 0, 0, crate::sampling::Purpose::Test);
            for _ in 0..N {
                let x = f.sample(Vec2::new(rng.uniform(), rng.uniform())).x - 0.5;
                assert!(x.abs() <= r * 1.0001, "{kind:?}: offset {x} beyond radius");
                let b = (((x + r) / (2.0 * r)) * BINS as f32) as usize;
                counts[b.min(BINS - 1)] += 1;
            }
            let integral = |a: f32, b: f32| {
                (0..1000)
                    .map(|i| kind.eval_1d(a + (b - a) * (i as f32 + 0.5) / 1000.0))
                    .sum::<f32>()
                    * (b - a)
                    / 1000.0
            };
            let total = integral(-r, r);
            for (b, &c) in counts.iter().enumerate() {
                let a = -r + 2.0 * r * b as f32 / BINS as f32;
                let p = (integral(a, a + 2.0 * r / BINS as f32) / total) as f64;
                let sigma = (N as f64 * p * (1.0 - p)).sqrt().max(1.0);
                let diff = (c as f64 - N as f64 * p).abs();
                assert!(
                    diff < 5.0 * sigma,
                    "{kind:?} bin {b}: {c} samples, expected {:.0} ± {sigma:.0}",
                    N as f64 * p
                );
            }
        }
    }

    #[test]
    fn mitsuba_gaussian_is_zero_at_its_radius() {
        let g = FilterKind::Gaussian { stddev: 0.5 };
        assert_eq!(g.radius(), 2.0);
        assert!(g.eval_1d(2.0).abs() < 1e-7);
        assert!(g.eval_1d(0.0) > 0.99);
    }

    #[test]
    fn a_bad_radius_is_refused() {
        assert!(PixelFilter::new(FilterKind::Tent { radius: 0.0 }).is_err());
        assert!(PixelFilter::new(FilterKind::Tent { radius: f32::NAN }).is_err());
    }
}
