//! Continuous 2D distributions on the unit square, sampled as a marginal over rows and a
//! conditional within the chosen row (Pharr, Jakob and Humphreys, PBRT 3rd ed., section
//! 13.6.7).
//!
//! - [`Distribution2D`] is piecewise constant over a grid of cells (Mitsuba 3's
//!   `DiscreteDistribution2D` made continuous);
//! - [`Bilinear2D`] is piecewise bilinear between values at the vertices of a grid: the pdf
//!   of Mitsuba 3's `Hierarchical2D` (`include/mitsuba/core/distr_2d.h`), which its `envmap`
//!   emitter samples. Mitsuba draws from it by descending a MIP pyramid; we invert the exact
//!   marginal and conditional CDFs instead. The pdf is the same, so estimates agree in
//!   expectation (not sample for sample).
//!
//! Both pdfs are with respect to area on `[0, 1]^2`.

use super::{Distribution1D, ONE_MINUS_EPSILON};
use glam::Vec2;

/// A piecewise-constant density over `width x height` cells of the unit square; cell
/// `(i, j)` covers `[i, i+1) / width x [j, j+1) / height` and row `j` is `y` in that range.
#[derive(Clone, Debug)]
pub struct Distribution2D {
    width: usize,
    height: usize,
    /// Cell weights, row-major.
    values: Vec<f64>,
    /// One distribution per row over its cells (`None` for rows of zero weight).
    conditional: Vec<Option<Distribution1D>>,
    /// Over the rows, by their sums.
    marginal: Distribution1D,
}

impl Distribution2D {
    /// `values` are `width * height` finite non-negative weights, row-major; `None` if they
    /// sum to zero (or the sizes disagree).
    pub fn new(values: &[f32], width: usize, height: usize) -> Option<Distribution2D> {
        if width == 0 || height == 0 || values.len() != width * height {
            return None;
        }
        let values: Vec<f64> = values.iter().map(|&v| v.max(0.0) as f64).collect();
        let conditional: Vec<Option<Distribution1D>> = values
            .chunks_exact(width)
            .map(Distribution1D::new)
            .collect();
        let row_sums: Vec<f64> = conditional
            .iter()
            .map(|c| c.as_ref().map_or(0.0, |d| d.total()))
            .collect();
        let marginal = Distribution1D::new(&row_sums)?;
        Some(Distribution2D {
            width,
            height,
            values,
            conditional,
            marginal,
        })
    }

    /// Cells per row.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Rows.
    pub fn height(&self) -> usize {
        self.height
    }

    /// A point with density proportional to its cell's weight, and that density.
    pub fn sample(&self, u: Vec2) -> (Vec2, f32) {
        let (j, _, ry) = self.marginal.sample_remapped(u.y);
        let Some(row) = &self.conditional[j] else {
            // Unreachable: the marginal never picks a row of zero weight.
            return (Vec2::ZERO, 0.0);
        };
        let (i, _, rx) = row.sample_remapped(u.x);
        let p = Vec2::new(
            (((i as f64 + rx as f64) / self.width as f64) as f32).min(ONE_MINUS_EPSILON),
            (((j as f64 + ry as f64) / self.height as f64) as f32).min(ONE_MINUS_EPSILON),
        );
        // The density where the point landed: rounding can put it on the next cell's edge,
        // and a caller weighing it by MIS must see what `pdf` reports there.
        (p, self.pdf(p))
    }

    #[inline]
    fn cell_pdf(&self, i: usize, j: usize) -> f32 {
        let area = (self.width * self.height) as f64;
        (self.values[j * self.width + i] * area / self.marginal.total()) as f32
    }

    /// The inverse of [`Distribution2D::sample`]: the `u` that `sample` maps to `p`, or `None`
    /// where the density is zero (or `p` lies outside the unit square). Within a cell the map
    /// is affine, so `sample(invert(p)) == p` up to rounding.
    pub fn invert(&self, p: Vec2) -> Option<Vec2> {
        if !(p.x >= 0.0 && p.x <= 1.0 && p.y >= 0.0 && p.y <= 1.0) {
            return None;
        }
        let x = p.x as f64 * self.width as f64;
        let y = p.y as f64 * self.height as f64;
        let i = (x as usize).min(self.width - 1);
        let j = (y as usize).min(self.height - 1);
        let row = self.conditional[j].as_ref()?;
        let (pi, pj) = (row.pmf(i), self.marginal.pmf(j));
        if !(pi > 0.0 && pj > 0.0) {
            return None;
        }
        let ux = row.cdf_before(i) + (x - i as f64) * pi;
        let uy = self.marginal.cdf_before(j) + (y - j as f64) * pj;
        Some(Vec2::new(ux as f32, uy as f32))
    }

    /// The density at `p` (zero outside the unit square).
    pub fn pdf(&self, p: Vec2) -> f32 {
        if !(p.x >= 0.0 && p.x <= 1.0 && p.y >= 0.0 && p.y <= 1.0) {
            return 0.0;
        }
        let i = ((p.x * self.width as f32) as usize).min(self.width - 1);
        let j = ((p.y * self.height as f32) as usize).min(self.height - 1);
        self.cell_pdf(i, j)
    }
}

/// A density on the unit square that interpolates values given at the `nx x ny` vertices of a
/// grid bilinearly: vertex `(i, j)` sits at `(i / (nx - 1), j / (ny - 1))`.
#[derive(Clone, Debug)]
pub struct Bilinear2D {
    nx: usize,
    ny: usize,
    /// Vertex values, row-major.
    values: Vec<f64>,
    /// Per vertex row, `nx` running integrals along x (in units of one patch width):
    /// `cdf[j * nx + i]` is the integral of row `j`'s piecewise-linear profile up to vertex `i`.
    row_cdf: Vec<f64>,
    /// Over the `ny - 1` bands between vertex rows, by their integrals.
    bands: Distribution1D,
    /// The integral over the unit square.
    integral: f64,
}

/// Inverts the CDF of the linear density `(1 - t) a + t b` on `[0, 1]` at `u`, in the
/// rationalised form that stays accurate when `a` and `b` are close.
#[inline]
fn sample_linear(a: f64, b: f64, u: f64) -> f64 {
    let denom = a + (a * a + u * (b * b - a * a)).max(0.0).sqrt();
    if denom > 0.0 {
        (u * (a + b) / denom).clamp(0.0, 1.0)
    } else {
        u
    }
}

impl Bilinear2D {
    /// `values` are `nx * ny` finite non-negative vertex values, row-major, with `nx, ny >= 2`;
    /// `None` if the interpolant integrates to zero (or the sizes disagree).
    pub fn new(values: &[f32], nx: usize, ny: usize) -> Option<Bilinear2D> {
        if nx < 2 || ny < 2 || values.len() != nx * ny {
            return None;
        }
        let values: Vec<f64> = values.iter().map(|&v| v.max(0.0) as f64).collect();
        let mut row_cdf = vec![0.0; nx * ny];
        for j in 0..ny {
            let row = &values[j * nx..(j + 1) * nx];
            let cdf = &mut row_cdf[j * nx..(j + 1) * nx];
            for i in 1..nx {
                cdf[i] = cdf[i - 1] + 0.5 * (row[i - 1] + row[i]);
            }
        }
        let row_total = |j: usize| row_cdf[j * nx + nx - 1];
        let band_weights: Vec<f64> = (0..ny - 1)
            .map(|k| 0.5 * (row_total(k) + row_total(k + 1)))
            .collect();
        let bands = Distribution1D::new(&band_weights)?;
        let integral = bands.total() / ((nx - 1) * (ny - 1)) as f64;
        Some(Bilinear2D {
            nx,
            ny,
            values,
            row_cdf,
            bands,
            integral,
        })
    }

    /// Vertices per row.
    pub fn nx(&self) -> usize {
        self.nx
    }

    /// Vertex rows.
    pub fn ny(&self) -> usize {
        self.ny
    }

    /// The integral of the interpolant over the unit square.
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// A point distributed with density proportional to the interpolant, and that density.
    pub fn sample(&self, u: Vec2) -> (Vec2, f32) {
        let nx = self.nx;
        // The band between vertex rows k and k + 1, then the height within it: the band's
        // marginal is linear between the two rows' integrals.
        let (k, _, uy) = self.bands.sample_remapped(u.y);
        let total = |j: usize| self.row_cdf[j * nx + nx - 1];
        let t = sample_linear(total(k), total(k + 1), uy as f64);
        // The profile along x at that height is the rows' blend; so is its running integral.
        let g =
            |i: usize| (1.0 - t) * self.row_cdf[k * nx + i] + t * self.row_cdf[(k + 1) * nx + i];
        let target = u.x as f64 * g(nx - 1);
        // The last vertex i with g(i) <= target, among 0..nx-1 (g is non-decreasing).
        let (mut lo, mut hi) = (0usize, nx - 1);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if g(mid) <= target {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        let i = lo;
        let f = |i: usize, j: usize| self.values[j * nx + i];
        let c0 = (1.0 - t) * f(i, k) + t * f(i, k + 1);
        let c1 = (1.0 - t) * f(i + 1, k) + t * f(i + 1, k + 1);
        let width = g(i + 1) - g(i);
        let ux = if width > 0.0 {
            ((target - g(i)) / width).clamp(0.0, 1.0)
        } else {
            0.5
        };
        let s = sample_linear(c0, c1, ux);
        let p = Vec2::new(
            ((i as f64 + s) / (nx - 1) as f64) as f32,
            ((k as f64 + t) / (self.ny - 1) as f64) as f32,
        );
        let value = (1.0 - s) * c0 + s * c1;
        (p, (value / self.integral) as f32)
    }

    /// The density at `p` (zero outside the unit square).
    pub fn pdf(&self, p: Vec2) -> f32 {
        if !(p.x >= 0.0 && p.x <= 1.0 && p.y >= 0.0 && p.y <= 1.0) {
            return 0.0;
        }
        let (nx, ny) = (self.nx, self.ny);
        let x = p.x as f64 * (nx - 1) as f64;
        let y = p.y as f64 * (ny - 1) as f64;
        let i = (x as usize).min(nx - 2);
        let j = (y as usize).min(ny - 2);
        let (s, t) = (x - i as f64, y - j as f64);
        let f = |i: usize, j: usize| self.values[j * nx + i];
        let v = (1.0 - t) * ((1.0 - s) * f(i, j) + s * f(i + 1, j))
            + t * ((1.0 - s) * f(i, j + 1) + s * f(i + 1, j + 1));
        (v / self.integral) as f32
    }
}

/// Pearson's statistic of `observed` counts against `expected` ones, pooling cells whose
/// expectation is below 5 into one (the usual validity rule); returns (statistic, dof).
#[cfg(test)]
pub(crate) fn chi_square(observed: &[f64], expected: &[f64]) -> (f64, usize) {
    let (mut stat, mut cells) = (0.0, 0usize);
    let (mut pool_o, mut pool_e) = (0.0, 0.0);
    for (&o, &e) in observed.iter().zip(expected) {
        if e < 5.0 {
            pool_o += o;
            pool_e += e;
        } else {
            stat += (o - e) * (o - e) / e;
            cells += 1;
        }
    }
    if pool_e > 0.0 {
        stat += (pool_o - pool_e) * (pool_o - pool_e) / pool_e.max(1e-12);
        cells += 1;
    }
    (stat, cells.saturating_sub(1))
}

/// An upper critical value of chi-square with `dof` degrees of freedom far in the tail
/// (about p = 1e-6, Wilson-Hilferty), so that a fixed-seed test fails only on a real bug.
#[cfg(test)]
pub(crate) fn chi_square_bound(dof: usize) -> f64 {
    let k = dof.max(1) as f64;
    let z = 4.75;
    k * (1.0 - 2.0 / (9.0 * k) + z * (2.0 / (9.0 * k)).sqrt()).powi(3)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{Purpose, Rng};

    fn weights(nx: usize, ny: usize) -> Vec<f32> {
        // Uneven, with zero cells and a zero row, so that skipping is exercised.
        (0..nx * ny)
            .map(|k| {
                let (i, j) = (k % nx, k / nx);
                if j == 1 || (i + j) % 5 == 0 {
                    0.0
                } else {
                    ((i * 7 + j * 3) % 11) as f32 + 0.5
                }
            })
            .collect()
    }

    #[test]
    fn distribution2d_constant_pdf_integrates_to_one() {
        let d = Distribution2D::new(&weights(7, 5), 7, 5).unwrap();
        let n = 400;
        let mut sum = 0.0f64;
        for a in 0..n {
            for b in 0..n {
                let p = Vec2::new((a as f32 + 0.5) / n as f32, (b as f32 + 0.5) / n as f32);
                sum += d.pdf(p) as f64;
            }
        }
        assert!(
            (sum / (n * n) as f64 - 1.0).abs() < 1e-3,
            "{}",
            sum / (n * n) as f64
        );
        assert_eq!(d.pdf(Vec2::new(0.5, 0.3)), 0.0); // row 1 has zero weight
        assert_eq!(d.pdf(Vec2::new(1.5, 0.5)), 0.0);
        assert!(Distribution2D::new(&[0.0; 4], 2, 2).is_none());
    }

    #[test]
    fn distribution2d_constant_samples_match_pdf() {
        let (nx, ny) = (7, 5);
        let d = Distribution2D::new(&weights(nx, ny), nx, ny).unwrap();
        // Bins finer than the cells (3 per cell in x, 2 in y): also tests uniformity within.
        let (bx, by) = (nx * 3, ny * 2);
        let mut observed = vec![0.0; bx * by];
        let mut rng = Rng::new(11, 0, 0, Purpose::Test);
        let n = 200_000;
        for _ in 0..n {
            let (p, pdf) = d.sample(rng.uniform2());
            assert!((0.0..1.0).contains(&p.x) && (0.0..1.0).contains(&p.y));
            assert!(
                (pdf - d.pdf(p)).abs() <= 1e-5 * pdf.max(1.0),
                "{pdf} vs {}",
                d.pdf(p)
            );
            let (i, j) = ((p.x * bx as f32) as usize, (p.y * by as f32) as usize);
            observed[j * bx + i] += 1.0;
        }
        let expected: Vec<f64> = (0..bx * by)
            .map(|k| {
                let c = Vec2::new(
                    ((k % bx) as f32 + 0.5) / bx as f32,
                    ((k / bx) as f32 + 0.5) / by as f32,
                );
                d.pdf(c) as f64 / (bx * by) as f64 * n as f64
            })
            .collect();
        let (stat, dof) = chi_square(&observed, &expected);
        assert!(stat < chi_square_bound(dof), "chi2 {stat} dof {dof}");
    }

    #[test]
    fn distribution2d_constant_sample_and_invert_are_inverse() {
        let (nx, ny) = (7, 5);
        let d = Distribution2D::new(&weights(nx, ny), nx, ny).unwrap();
        let mut rng = Rng::new(13, 0, 0, Purpose::Test);
        for _ in 0..20_000 {
            let u = rng.uniform2();
            let (p, pdf) = d.sample(u);
            assert!(pdf > 0.0);
            let back = d.invert(p).expect("a sampled point has positive density");
            assert!(
                (back - u).abs().max_element() < 1e-5,
                "{u} -> {p} -> {back}"
            );
            // And the other way: a point of positive density survives invert then sample.
            let q = Vec2::new(rng.uniform(), rng.uniform());
            match d.invert(q) {
                Some(v) => {
                    let (again, pq) = d.sample(v);
                    assert!(
                        (again - q).abs().max_element() < 1e-5,
                        "{q} -> {v} -> {again}"
                    );
                    assert!((pq - d.pdf(q)).abs() <= 1e-5 * pq.max(1.0));
                }
                None => assert_eq!(d.pdf(q), 0.0, "invert refused {q} of positive density"),
            }
        }
        // The Jacobian of sample is 1 / pdf: a small square of u maps to an area pdf times
        // smaller.
        let u0 = Vec2::new(0.3, 0.6);
        let h = 1e-4;
        let (p0, pdf0) = d.sample(u0);
        let (px, _) = d.sample(u0 + Vec2::new(h, 0.0));
        let (py, _) = d.sample(u0 + Vec2::new(0.0, h));
        let jac = ((px - p0).x * (py - p0).y - (px - p0).y * (py - p0).x) as f64 / (h * h) as f64;
        assert!(
            (jac * pdf0 as f64 - 1.0).abs() < 1e-2,
            "|J| {jac} pdf {pdf0}"
        );
    }

    #[test]
    fn distribution2d_bilinear_pdf_integrates_to_one_and_interpolates() {
        let (nx, ny) = (6, 4);
        let w = weights(nx, ny);
        let d = Bilinear2D::new(&w, nx, ny).unwrap();
        let n = 600;
        let mut sum = 0.0f64;
        for a in 0..n {
            for b in 0..n {
                let p = Vec2::new((a as f32 + 0.5) / n as f32, (b as f32 + 0.5) / n as f32);
                sum += d.pdf(p) as f64;
            }
        }
        assert!(
            (sum / (n * n) as f64 - 1.0).abs() < 1e-4,
            "{}",
            sum / (n * n) as f64
        );
        // At a vertex the pdf is that vertex's value over the integral.
        let v = Vec2::new(2.0 / 5.0, 2.0 / 3.0);
        let want = w[2 * nx + 2] as f64 / d.integral();
        assert!((d.pdf(v) as f64 - want).abs() < 1e-4 * want.max(1.0));
    }

    #[test]
    fn distribution2d_bilinear_samples_match_pdf() {
        let (nx, ny) = (6, 4);
        let d = Bilinear2D::new(&weights(nx, ny), nx, ny).unwrap();
        let (bx, by) = (25, 15);
        let mut observed = vec![0.0; bx * by];
        let mut rng = Rng::new(12, 0, 0, Purpose::Test);
        let n = 300_000;
        for _ in 0..n {
            let (p, pdf) = d.sample(rng.uniform2());
            assert!((0.0..=1.0).contains(&p.x) && (0.0..=1.0).contains(&p.y));
            let q = d.pdf(p);
            assert!((pdf - q).abs() <= 1e-3 * q.max(1e-3), "{pdf} vs {q} at {p}");
            let i = ((p.x * bx as f32) as usize).min(bx - 1);
            let j = ((p.y * by as f32) as usize).min(by - 1);
            observed[j * bx + i] += 1.0;
        }
        // Expected counts by 8x8 midpoint quadrature of the pdf over each bin.
        let q = 8;
        let expected: Vec<f64> = (0..bx * by)
            .map(|k| {
                let (i, j) = (k % bx, k / bx);
                let mut s = 0.0;
                for a in 0..q {
                    for b in 0..q {
                        let p = Vec2::new(
                            (i as f32 + (a as f32 + 0.5) / q as f32) / bx as f32,
                            (j as f32 + (b as f32 + 0.5) / q as f32) / by as f32,
                        );
                        s += d.pdf(p) as f64;
                    }
                }
                s / (q * q) as f64 / (bx * by) as f64 * n as f64
            })
            .collect();
        let (stat, dof) = chi_square(&observed, &expected);
        assert!(stat < chi_square_bound(dof), "chi2 {stat} dof {dof}");
    }

    #[test]
    fn distribution2d_linear_inversion() {
        // CDF of (1 - t) a + t b, normalised, at the returned t equals u.
        for &(a, b) in &[(1.0, 3.0), (3.0, 1.0), (0.0, 2.0), (2.0, 0.0), (1.0, 1.0)] {
            for k in 0..=10 {
                let u = k as f64 / 10.0;
                let t = sample_linear(a, b, u);
                let cdf = (a * t + 0.5 * (b - a) * t * t) / (0.5 * (a + b));
                assert!((cdf - u).abs() < 1e-12, "a {a} b {b} u {u}: {cdf}");
            }
        }
    }
}
