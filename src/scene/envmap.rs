//! An environment map as Mitsuba 3's `envmap` emitter defines it (`src/emitters/envmap.cpp`):
//! an equirectangular (latitude-longitude) image of radiance arriving from infinitely far.
//!
//! Conventions, all from that file:
//! - in the emitter's local frame +y is up: `v = theta / pi` with `theta = acos(d.y)`, so the
//!   top row of the image is the sky's zenith; `u = atan2(d.x, -d.z) / (2 pi)`, so `u = 0`
//!   faces -z and `u = 1/4` faces +x (the inverse: `d = (sin phi sin theta, cos theta,
//!   -cos phi sin theta)` with `phi = 2 pi u`). World directions are `to_world * local`;
//! - lookups are bilinear with an extra column appended that repeats the first (periodic in
//!   `u`). Horizontally pixel `i`'s centre is at `u = (i + 0.5) / width` (the half-texel
//!   shift); vertically row `j` sits at `v = j / (height - 1)`: the first and last rows lie
//!   on the poles, not half a row inside them;
//! - sampling follows the luminance of those texels times `sin theta` of their row,
//!   interpolated bilinearly between them (Mitsuba's `Hierarchical2D` warp, here
//!   [`Bilinear2D`]), and converts the unit-square density to solid angle by
//!   `pdf_uv / (2 pi^2 sin theta)`. (The piecewise-constant [`Distribution2D`] would give
//!   a different, blockier pdf; we keep Mitsuba's so that MIS weights match its images.)
//!
//! [`Distribution2D`]: crate::sampling::distribution2d::Distribution2D

use crate::sampling::distribution2d::Bilinear2D;
use crate::texture::{luminance, Bitmap};
use anyhow::{bail, Result};
use glam::{Mat3, Vec2, Vec3};
use std::f32::consts::PI;

/// The smallest `sin theta` divided by: Dr.Jit's `Epsilon<float>` (2^-24), as Mitsuba.
const MIN_SIN_THETA: f32 = 5.960_464_5e-8;

/// An equirectangular environment emitter.
#[derive(Clone, Debug)]
pub struct Envmap {
    /// Width of the image (the stored rows hold one more texel, a copy of the first).
    width: usize,
    height: usize,
    /// `(width + 1) * height` texels, row-major from the top row.
    data: Vec<Vec3>,
    scale: f32,
    to_world: Mat3,
    to_local: Mat3,
    /// `None` for a black map: nothing to sample, every pdf zero.
    warp: Option<Bilinear2D>,
}

/// The local direction's `(u, v)`, `u` in `[0, 1)` (Mitsuba's `direction_to_uv`, whose `u`
/// lies in `(-1/2, 1/2]`, wrapped): `u = atan2(d.x, -d.z) / 2 pi`, `v = theta / pi` with
/// `theta = acos(d.y)`. `d` need not be normalised.
#[inline]
pub fn direction_to_uv(d: Vec3) -> Vec2 {
    let u = d.x.atan2(-d.z) * (0.5 / PI);
    // theta = acos(d.y) as Mitsuba writes it, computed as atan2(sin, cos): acos loses f32
    // precision near the poles (1e-2 relative error in the pdf at sin theta ~ 2e-3).
    let v = (d.x * d.x + d.z * d.z).sqrt().atan2(d.y) * (1.0 / PI);
    Vec2::new(u - u.floor(), v)
}

/// The local direction at `(u, v)` and its `sin theta` (Mitsuba's `uv_to_direction`).
#[inline]
pub fn uv_to_direction(uv: Vec2) -> (Vec3, f32) {
    let (sin_theta, cos_theta) = (uv.y * PI).sin_cos();
    let (sin_phi, cos_phi) = (uv.x * 2.0 * PI).sin_cos();
    (
        Vec3::new(sin_phi * sin_theta, cos_theta, -cos_phi * sin_theta),
        sin_theta,
    )
}

impl Envmap {
    /// An environment from a linear bitmap (at least 2x3 pixels, as Mitsuba requires), a
    /// radiance `scale` and the emitter-to-world rotation.
    pub fn new(bitmap: &Bitmap, scale: f32, to_world: Mat3) -> Result<Envmap> {
        let (width, height) = (bitmap.width(), bitmap.height());
        if width < 2 || height < 3 {
            bail!("envmap: the resolution must be at least 2x3 pixels, not {width}x{height}");
        }
        if !(to_world.determinant().abs() > 1e-12) {
            bail!("envmap: to_world is singular");
        }
        let mut data = Vec::with_capacity((width + 1) * height);
        for y in 0..height {
            data.extend((0..width).map(|x| bitmap.texel(x, y)));
            // The periodic boundary: the extra column repeats the first.
            data.push(bitmap.texel(0, y));
        }
        let theta_step = PI / (height - 1) as f32;
        let weights: Vec<f32> = data
            .iter()
            .enumerate()
            .map(|(k, &c)| {
                let y = k / (width + 1);
                // sin(pi) is slightly negative in f32: clamp.
                let sin_theta = (y as f32 * theta_step).sin().max(0.0);
                luminance(c).max(0.0) * sin_theta
            })
            .collect();
        let warp = Bilinear2D::new(&weights, width + 1, height);
        Ok(Envmap {
            width,
            height,
            data,
            scale,
            to_world,
            to_local: to_world.inverse(),
            warp,
        })
    }

    /// Reads a latitude-longitude image (OpenEXR or Radiance HDR; 8-bit files are
    /// sRGB-decoded as Mitsuba does, alpha is dropped) and builds the emitter. Kept at full
    /// `f32` precision, as Mitsuba's envmap keeps it.
    pub fn load(path: &std::path::Path, scale: f32, to_world: Mat3) -> Result<Envmap> {
        let bitmap = Bitmap::load(path, false)?;
        Envmap::new(&bitmap, scale, to_world)
            .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
    }

    /// Image width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Image height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The radiance scale.
    pub fn scale(&self) -> f32 {
        self.scale
    }

    /// The emitter-to-world rotation.
    pub fn to_world(&self) -> Mat3 {
        self.to_world
    }

    /// The local direction of a world direction (normalised, in case `to_world` scales).
    #[inline]
    fn local(&self, dir_world: Vec3) -> Vec3 {
        (self.to_local * dir_world).normalize_or_zero()
    }

    /// Horizontal texel offset between the warp's grid and the image's pixel centres.
    #[inline]
    fn half_texel(&self) -> f32 {
        0.5 / self.width as f32
    }

    /// `(u, v)` of [`direction_to_uv`] to the warp's unit square (texel grid coordinates).
    #[inline]
    fn uv_to_grid(&self, uv: Vec2) -> Vec2 {
        let u = uv.x - self.half_texel();
        // Mitsuba wraps v too (`uv -= floor(uv)`), which sends the nadir v = 1 to the zenith
        // row; clamping keeps the nadir on the bottom row.
        Vec2::new(u - u.floor(), uv.y.clamp(0.0, 1.0))
    }

    /// Bilinear lookup at a grid point (unscaled).
    #[inline]
    fn lookup_grid(&self, g: Vec2) -> Vec3 {
        let (w, h) = (self.width, self.height);
        let x = g.x * w as f32;
        let y = g.y * (h - 1) as f32;
        let px = (x.max(0.0) as usize).min(w - 1);
        let py = (y.max(0.0) as usize).min(h - 2);
        let (tx, ty) = (x - px as f32, y - py as f32);
        let stride = w + 1;
        let i = py * stride + px;
        let top = self.data[i] * (1.0 - tx) + self.data[i + 1] * tx;
        let bottom = self.data[i + stride] * (1.0 - tx) + self.data[i + stride + 1] * tx;
        top * (1.0 - ty) + bottom * ty
    }

    /// Radiance at image coordinates `(u, v)` as [`direction_to_uv`] gives them.
    #[inline]
    pub fn eval_uv(&self, uv: Vec2) -> Vec3 {
        self.lookup_grid(self.uv_to_grid(uv)) * self.scale
    }

    /// Radiance arriving from `dir_world`, a direction pointing away from the scene: what a
    /// ray escaping along `dir_world` sees.
    #[inline]
    pub fn eval(&self, dir_world: Vec3) -> Vec3 {
        self.eval_uv(direction_to_uv(self.local(dir_world)))
    }

    /// A direction drawn by luminance: `(direction, radiance from it, solid-angle pdf)`;
    /// `None` where the warp lands on zero density.
    pub fn sample(&self, u: Vec2) -> Option<(Vec3, Vec3, f32)> {
        let (g, pdf_uv) = self.warp.as_ref()?.sample(u);
        if !(pdf_uv > 0.0) {
            return None;
        }
        let uv = Vec2::new(g.x + self.half_texel(), g.y);
        let (d, sin_theta) = uv_to_direction(uv);
        let pdf = pdf_uv / (2.0 * PI * PI * sin_theta.max(MIN_SIN_THETA));
        let dir = (self.to_world * d).normalize();
        Some((dir, self.lookup_grid(g) * self.scale, pdf))
    }

    /// The solid-angle density with which [`Envmap::sample`] draws `dir_world`.
    pub fn pdf(&self, dir_world: Vec3) -> f32 {
        let Some(warp) = &self.warp else {
            return 0.0;
        };
        let d = self.local(dir_world);
        let g = self.uv_to_grid(direction_to_uv(d));
        let sin_theta = (d.x * d.x + d.z * d.z).sqrt().max(MIN_SIN_THETA);
        warp.pdf(g) / (2.0 * PI * PI * sin_theta)
    }

    /// The mean radiance over the sphere, `(1 / 4 pi) ∫ L dω`, by quadrature of the bilinear
    /// interpolant (2x2 Gauss points in each texel cell): for power estimates and for
    /// choosing among lights.
    pub fn mean_radiance(&self) -> Vec3 {
        let (w, h) = (self.width, self.height);
        let gauss = [0.5 - 0.5 / 3f64.sqrt(), 0.5 + 0.5 / 3f64.sqrt()];
        let (du, dv) = (1.0 / w as f64, 1.0 / (h - 1) as f64);
        let mut sum = [0.0f64; 3];
        for j in 0..h - 1 {
            for i in 0..w {
                for &a in &gauss {
                    for &b in &gauss {
                        let g =
                            Vec2::new(((i as f64 + a) * du) as f32, ((j as f64 + b) * dv) as f32);
                        let sin_theta = (std::f64::consts::PI * g.y as f64).sin();
                        let c = self.lookup_grid(g);
                        for k in 0..3 {
                            sum[k] += c[k] as f64 * sin_theta;
                        }
                    }
                }
            }
        }
        // dω = 2 pi^2 sin(theta) du dv; each Gauss point weighs a quarter of the cell.
        let f = 2.0 * std::f64::consts::PI.powi(2) * du * dv * 0.25 / (4.0 * std::f64::consts::PI);
        Vec3::new(sum[0] as f32, sum[1] as f32, sum[2] as f32) * (f as f32) * self.scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{uniform_sphere, Purpose, Rng};
    use std::f64::consts::PI as PI64;

    /// An uneven 8x6 map with a bright spot, so that importance sampling matters.
    fn test_bitmap() -> Bitmap {
        let (w, h) = (8, 6);
        let px: Vec<Vec3> = (0..w * h)
            .map(|k| {
                let (x, y) = (k % w, k / w);
                let base = 0.2 + 0.1 * ((x * 3 + y * 5) % 7) as f32;
                if (x, y) == (5, 2) {
                    Vec3::new(20.0, 15.0, 10.0)
                } else {
                    Vec3::new(base, 0.5 * base, 1.5 * base)
                }
            })
            .collect();
        Bitmap::from_rgb(w, h, &px).unwrap()
    }

    fn env(to_world: Mat3) -> Envmap {
        Envmap::new(&test_bitmap(), 1.5, to_world).unwrap()
    }

    /// `∫ f(d) dω` over the sphere by the midpoint rule in (theta, phi).
    fn sphere_quadrature(n_theta: usize, f: impl Fn(Vec3) -> f64) -> f64 {
        let n_phi = 2 * n_theta;
        let (dt, dp) = (PI64 / n_theta as f64, 2.0 * PI64 / n_phi as f64);
        let mut sum = 0.0;
        for a in 0..n_theta {
            let theta = (a as f64 + 0.5) * dt;
            for b in 0..n_phi {
                let phi = (b as f64 + 0.5) * dp;
                let d = Vec3::new(
                    (theta.sin() * phi.cos()) as f32,
                    (theta.sin() * phi.sin()) as f32,
                    theta.cos() as f32,
                );
                sum += f(d) * theta.sin() * dt * dp;
            }
        }
        sum
    }

    #[test]
    fn envmap_axis_conventions() {
        // u = 0 faces -z, u = 1/4 faces +x, +y is the zenith (v = 0).
        let uv = |d: Vec3| direction_to_uv(d);
        assert!((uv(-Vec3::Z) - Vec2::new(0.0, 0.5)).length() < 1e-6);
        assert!((uv(Vec3::X) - Vec2::new(0.25, 0.5)).length() < 1e-6);
        assert!((uv(Vec3::Z) - Vec2::new(0.5, 0.5)).length() < 1e-6);
        assert!((uv(-Vec3::X) - Vec2::new(0.75, 0.5)).length() < 1e-6);
        assert!(uv(Vec3::Y).y.abs() < 1e-6);
        assert!((uv(-Vec3::Y).y - 1.0).abs() < 1e-6);
        let (d, s) = uv_to_direction(Vec2::new(0.25, 0.5));
        assert!((d - Vec3::X).length() < 1e-6 && (s - 1.0).abs() < 1e-6);
    }

    #[test]
    fn envmap_orientation_top_row_is_up_and_pixel_centres() {
        // 4x3: top row 5, middle row 1 except column 1 (7), bottom row 0.25.
        let (w, h) = (4, 3);
        let px: Vec<Vec3> = (0..w * h)
            .map(|k| match (k % w, k / w) {
                (_, 0) => Vec3::splat(5.0),
                (1, 1) => Vec3::splat(7.0),
                (_, 1) => Vec3::ONE,
                _ => Vec3::splat(0.25),
            })
            .collect();
        let e = Envmap::new(&Bitmap::from_rgb(w, h, &px).unwrap(), 1.0, Mat3::IDENTITY).unwrap();
        assert!((e.eval(Vec3::Y) - Vec3::splat(5.0)).abs().max_element() < 1e-5);
        assert!((e.eval(-Vec3::Y) - Vec3::splat(0.25)).abs().max_element() < 1e-5);
        // The middle row sits at the horizon; column 1's centre at u = 1.5 / 4.
        let (d, _) = uv_to_direction(Vec2::new(1.5 / 4.0, 0.5));
        assert!(
            (e.eval(d) - Vec3::splat(7.0)).abs().max_element() < 1e-4,
            "{}",
            e.eval(d)
        );
        let (d0, _) = uv_to_direction(Vec2::new(3.5 / 4.0, 0.5));
        assert!((e.eval(d0) - Vec3::ONE).abs().max_element() < 1e-4);
        // Between column 3's centre and column 0's (across the seam, u = 0): their mean.
        assert!((e.eval(-Vec3::Z) - Vec3::ONE).abs().max_element() < 1e-4);
        // Half way from the horizon to the zenith: the mean of rows 0 and 1 (rows on poles).
        let (d1, _) = uv_to_direction(Vec2::new(3.5 / 4.0, 0.25));
        assert!((e.eval(d1) - Vec3::splat(3.0)).abs().max_element() < 1e-4);
    }

    #[test]
    fn envmap_direction_round_trip() {
        let mut rng = Rng::new(21, 0, 0, Purpose::Test);
        for _ in 0..10_000 {
            let d = uniform_sphere(rng.uniform2());
            let (back, s) = uv_to_direction(direction_to_uv(d));
            assert!((back - d).length() < 1e-4, "{d} -> {back}");
            assert!((s - (1.0 - d.y * d.y).max(0.0).sqrt()).abs() < 1e-4);
        }
    }

    #[test]
    fn envmap_pdf_integrates_to_one() {
        let e = env(Mat3::IDENTITY);
        let total = sphere_quadrature(400, |d| e.pdf(d) as f64);
        assert!((total - 1.0).abs() < 2e-3, "∫ pdf dω = {total}");
    }

    #[test]
    fn envmap_samples_match_pdf() {
        let e = env(Mat3::IDENTITY);
        // Cells in (phi, theta) of the local frame.
        let (np, nt) = (16, 10);
        let cell = |d: Vec3| {
            let uv = direction_to_uv(d);
            let i = ((uv.x * np as f32) as usize).min(np - 1);
            let j = ((uv.y * nt as f32) as usize).min(nt - 1);
            j * np + i
        };
        let mut observed = vec![0.0; np * nt];
        let mut rng = Rng::new(22, 0, 0, Purpose::Test);
        let n = 300_000;
        for _ in 0..n {
            let (d, radiance, pdf) = e.sample(rng.uniform2()).unwrap();
            // What sample reports agrees with eval and pdf at that direction.
            let q = e.pdf(d);
            assert!((pdf - q).abs() <= 2e-3 * q.max(1e-3), "{pdf} vs {q} at {d}");
            let l = e.eval(d);
            assert!((radiance - l).abs().max_element() <= 1e-3 * l.max_element().max(1.0));
            observed[cell(d)] += 1.0;
        }
        // Expected counts: the pdf integrated over each cell (midpoint rule, 12x12 per cell).
        let q = 12;
        let expected: Vec<f64> = (0..np * nt)
            .map(|k| {
                let (i, j) = (k % np, k / np);
                let mut s = 0.0;
                for a in 0..q {
                    for b in 0..q {
                        let uv = Vec2::new(
                            (i as f32 + (a as f32 + 0.5) / q as f32) / np as f32,
                            (j as f32 + (b as f32 + 0.5) / q as f32) / nt as f32,
                        );
                        let (d, sin_theta) = uv_to_direction(uv);
                        // dω = 2 pi^2 sin(theta) du dv
                        s += e.pdf(d) as f64 * sin_theta as f64;
                    }
                }
                s * 2.0 * PI64 * PI64 / (q * q * np * nt) as f64 * n as f64
            })
            .collect();
        let total: f64 = expected.iter().sum();
        assert!(
            (total / n as f64 - 1.0).abs() < 5e-3,
            "{}",
            total / n as f64
        );
        let (stat, dof) = crate::sampling::distribution2d::chi_square(&observed, &expected);
        let bound = crate::sampling::distribution2d::chi_square_bound(dof);
        assert!(stat < bound, "chi2 {stat} dof {dof} bound {bound}");
    }

    #[test]
    fn envmap_importance_sampled_estimate_matches_quadrature() {
        let e = env(Mat3::IDENTITY);
        let exact = sphere_quadrature(600, |d| luminance(e.eval(d)) as f64);
        let mut rng = Rng::new(23, 0, 0, Purpose::Test);
        let n = 200_000;
        let (mut sum, mut sum2) = (0.0f64, 0.0f64);
        for _ in 0..n {
            let Some((_, radiance, pdf)) = e.sample(rng.uniform2()) else {
                continue;
            };
            let x = luminance(radiance) as f64 / pdf as f64;
            sum += x;
            sum2 += x * x;
        }
        let mean = sum / n as f64;
        let se = ((sum2 / n as f64 - mean * mean) / n as f64).sqrt();
        assert!(
            (mean - exact).abs() < 5.0 * se,
            "MC {mean} ± {se}, quadrature {exact}"
        );
        // Importance sampling by luminance makes the estimator's spread small.
        assert!(se < 0.01 * exact, "se {se} of {exact}");
        // mean_radiance agrees with the quadrature too.
        let m = luminance(e.mean_radiance()) as f64 * 4.0 * PI64;
        assert!((m - exact).abs() < 2e-3 * exact, "{m} vs {exact}");
    }

    #[test]
    fn envmap_rotated_to_world() {
        // Local +y (the image's top) to world +z: a z-up world.
        let r = Mat3::from_rotation_x(std::f32::consts::FRAC_PI_2);
        assert!((r * Vec3::Y - Vec3::Z).length() < 1e-6);
        let (a, b) = (env(Mat3::IDENTITY), env(r));
        let mut rng = Rng::new(24, 0, 0, Purpose::Test);
        for _ in 0..2000 {
            let d = uniform_sphere(rng.uniform2());
            assert!((b.eval(r * d) - a.eval(d)).abs().max_element() < 1e-4);
            let (pa, pb) = (a.pdf(d), b.pdf(r * d));
            assert!((pa - pb).abs() <= 1e-3 * pa.max(1e-3), "{pa} vs {pb}");
            let u = rng.uniform2();
            let (da, la, qa) = a.sample(u).unwrap();
            let (db, lb, qb) = b.sample(u).unwrap();
            assert!((db - r * da).length() < 1e-5);
            assert_eq!((la, qa), (lb, qb));
        }
        // The image's top row now lies towards world +z. (At the pole itself u is undefined
        // and f32 noise in the rotation picks it, so test with a top row that is constant.)
        let (w, h) = (4, 3);
        let px: Vec<Vec3> = (0..w * h)
            .map(|k| {
                if k < w {
                    Vec3::splat(9.0)
                } else {
                    Vec3::splat(k as f32)
                }
            })
            .collect();
        let top = Envmap::new(&Bitmap::from_rgb(w, h, &px).unwrap(), 1.0, r).unwrap();
        assert!((top.eval(Vec3::Z) - Vec3::splat(9.0)).abs().max_element() < 1e-4);
        assert!((top.eval(Vec3::Y) - Vec3::splat(9.0)).abs().max_element() > 1.0);
        let total = sphere_quadrature(300, |d| b.pdf(d) as f64);
        assert!((total - 1.0).abs() < 3e-3, "{total}");
    }

    #[test]
    fn envmap_constant_map_pdf_is_uniform() {
        // A constant map: the density is 1 / 4 pi everywhere, up to the bilinear
        // interpolation of sin(theta) between rows (relative error ~ (pi / rows)^2 / 8).
        let (w, h) = (32, 64);
        let b = Bitmap::from_rgb(w, h, &vec![Vec3::new(0.5, 0.7, 0.9); w * h]).unwrap();
        let e = Envmap::new(&b, 2.0, Mat3::IDENTITY).unwrap();
        let want = 1.0 / (4.0 * std::f32::consts::PI);
        let mut rng = Rng::new(25, 0, 0, Purpose::Test);
        for _ in 0..5_000 {
            let d = uniform_sphere(rng.uniform2());
            // Away from the poles' last rows, where sin(theta) is tiny and f32 rounding rules.
            if d.y.abs() > 0.999 {
                continue;
            }
            let p = e.pdf(d);
            assert!((p / want - 1.0).abs() < 2e-3, "pdf {p} vs {want} at {d}");
            assert!((e.eval(d) - Vec3::new(1.0, 1.4, 1.8)).abs().max_element() < 1e-5);
            let (ds, l, ps) = e.sample(rng.uniform2()).unwrap();
            assert!((ds.length() - 1.0).abs() < 1e-5);
            assert!(
                (ps / want - 1.0).abs() < 5e-3 || ds.y.abs() > 0.999,
                "{ps} at {ds}"
            );
            assert!((l - Vec3::new(1.0, 1.4, 1.8)).abs().max_element() < 1e-5);
        }
        assert!(
            (e.mean_radiance() - Vec3::new(1.0, 1.4, 1.8))
                .abs()
                .max_element()
                < 2e-3
        );
    }

    #[test]
    fn envmap_loads_exr_and_hdr_files() {
        let dir = tempfile::tempdir().unwrap();
        let (w, h) = (4u32, 3u32);
        let px: Vec<Vec3> = (0..w * h).map(|k| Vec3::splat(1.0 + k as f32)).collect();
        let exr = dir.path().join("sky.exr");
        crate::film::Image {
            width: w,
            height: h,
            pixels: px.clone(),
        }
        .write_exr(&exr)
        .unwrap();
        let e = Envmap::load(&exr, 1.0, Mat3::IDENTITY).unwrap();
        assert_eq!((e.width(), e.height()), (4, 3));
        // The zenith is the top row's mean along u at v = 0: its bilinear lookup at any u
        // lies between that row's values.
        assert!((e.eval(Vec3::Y).x - 2.5).abs() < 1.5 + 1e-5);
        let hdr = dir.path().join("sky.hdr");
        let rgb: Vec<image::Rgb<f32>> = px.iter().map(|p| image::Rgb(p.to_array())).collect();
        image::codecs::hdr::HdrEncoder::new(std::fs::File::create(&hdr).unwrap())
            .encode(&rgb, w as usize, h as usize)
            .unwrap();
        let e2 = Envmap::load(&hdr, 1.0, Mat3::IDENTITY).unwrap();
        let (d, _) = uv_to_direction(Vec2::new(1.5 / 4.0, 0.5));
        assert!((e2.eval(d).x - 6.0).abs() < 0.05, "{}", e2.eval(d));
        let bad = dir.path().join("tiny.exr");
        crate::film::Image {
            width: 2,
            height: 2,
            pixels: vec![Vec3::ONE; 4],
        }
        .write_exr(&bad)
        .unwrap();
        let err = format!("{:#}", Envmap::load(&bad, 1.0, Mat3::IDENTITY).unwrap_err());
        assert!(err.contains("tiny.exr"), "{err}");
    }

    #[test]
    fn envmap_rejects_tiny_maps_and_samples_nothing_from_black() {
        let tiny = Bitmap::from_rgb(2, 2, &[Vec3::ONE; 4]).unwrap();
        assert!(Envmap::new(&tiny, 1.0, Mat3::IDENTITY).is_err());
        let black = Bitmap::from_rgb(2, 3, &[Vec3::ZERO; 6]).unwrap();
        let e = Envmap::new(&black, 1.0, Mat3::IDENTITY).unwrap();
        assert!(e.sample(Vec2::splat(0.5)).is_none());
        assert_eq!(e.pdf(Vec3::Y), 0.0);
        assert_eq!(e.eval(Vec3::X), Vec3::ZERO);
    }
}
