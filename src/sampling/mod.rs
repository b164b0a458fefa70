//! Random streams, Sobol points ([`sobol`]), warps from the unit square, discrete distributions
//! and MIS heuristics.
//!
//! Every stream is seeded from `(seed, pass, index, purpose)` by a hash (docs/design.md section 2), so
//! the samples a pixel or light path sees never depend on which thread drew them.

pub mod distribution2d;
pub mod light_bounds;
pub mod sobol;

use glam::{Vec2, Vec3};
use std::f32::consts::PI;

/// What a random stream is used for; part of its seed so that streams never overlap.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Purpose {
    Camera = 1,
    LightPath = 2,
    Normalize = 3,
    Visibility = 4,
    Test = 5,
    Tiles = 6,
    /// The shuffle of a pass's VPLs into interleaved subsets, and the per-pixel offsets.
    Subsets = 7,
    /// A pixel's Sobol scrambles (the same in every pass).
    Sobol = 8,
}

/// SplitMix64 finaliser: a bijective 64-bit mix.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Hash of a stream's coordinates.
#[inline]
pub fn stream_hash(seed: u64, pass: u64, index: u64, purpose: Purpose) -> u64 {
    let mut h = mix64(seed ^ 0x9e37_79b9_7f4a_7c15);
    h = mix64(h ^ pass.wrapping_mul(0x2545_f491_4f6c_dd1d));
    h = mix64(h ^ index.wrapping_mul(0x9e37_79b9_7f4a_7c15));
    mix64(h ^ (purpose as u64).wrapping_mul(0xd6e8_feb8_6659_fd93))
}

/// A PCG32 generator (O'Neill 2014): small state, good statistics, cheap to seed per pixel.
#[derive(Clone, Debug)]
pub struct Rng {
    state: u64,
    inc: u64,
}

impl Rng {
    const MULT: u64 = 6_364_136_223_846_793_005;

    /// The stream for `(seed, pass, index, purpose)`.
    pub fn new(seed: u64, pass: u64, index: u64, purpose: Purpose) -> Rng {
        let h = stream_hash(seed, pass, index, purpose);
        Rng::from_state(h, mix64(h ^ 0x5851_f42d_4c95_7f2d))
    }

    fn from_state(init: u64, seq: u64) -> Rng {
        let mut rng = Rng {
            state: 0,
            inc: (seq << 1) | 1,
        };
        rng.next_u32();
        rng.state = rng.state.wrapping_add(init);
        rng.next_u32();
        rng
    }

    /// The next 32 random bits.
    #[inline]
    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(Self::MULT).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// Uniform in `[0, 1)`.
    #[inline]
    pub fn uniform(&mut self) -> f32 {
        // 24 random bits: exactly representable and strictly below 1.
        (self.next_u32() >> 8) as f32 * (1.0 / 16_777_216.0)
    }

    /// Uniform in `[0, 1)^2`.
    #[inline]
    pub fn uniform2(&mut self) -> Vec2 {
        let x = self.uniform();
        Vec2::new(x, self.uniform())
    }

    /// Uniform in `[0, 1)` with 53 random bits, for long f64 sums in tests.
    #[inline]
    pub fn uniform_f64(&mut self) -> f64 {
        let hi = (self.next_u32() as u64) << 21;
        let lo = (self.next_u32() >> 11) as u64;
        (hi | lo) as f64 * (1.0 / 9_007_199_254_740_992.0)
    }
}

/// Cosine-weighted direction on the hemisphere around +z; pdf `cos / pi`.
#[inline]
pub fn cosine_hemisphere(u: Vec2) -> Vec3 {
    let r = u.x.sqrt();
    let phi = 2.0 * PI * u.y;
    let z = (1.0 - u.x).max(0.0).sqrt();
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Uniform direction on the unit sphere; pdf `1 / (4 pi)`.
#[inline]
pub fn uniform_sphere(u: Vec2) -> Vec3 {
    let z = 1.0 - 2.0 * u.x;
    let r = (1.0 - z * z).max(0.0).sqrt();
    let phi = 2.0 * PI * u.y;
    Vec3::new(r * phi.cos(), r * phi.sin(), z)
}

/// Uniform barycentrics `(b1, b2)` on a triangle (the weight of `v0` is `1 - b1 - b2`).
#[inline]
pub fn uniform_triangle(u: Vec2) -> Vec2 {
    let s = u.x.sqrt();
    Vec2::new(1.0 - s, u.y * s)
}

/// An orthonormal frame whose `z` axis is a given unit vector.
#[derive(Clone, Copy, Debug)]
pub struct Frame {
    pub x: Vec3,
    pub y: Vec3,
    pub z: Vec3,
}

impl Frame {
    /// Branchless construction of Duff et al. 2017 ("Building an orthonormal basis, revisited").
    #[inline]
    pub fn from_z(z: Vec3) -> Frame {
        let sign = 1.0f32.copysign(z.z);
        let a = -1.0 / (sign + z.z);
        let b = z.x * z.y * a;
        Frame {
            x: Vec3::new(1.0 + sign * z.x * z.x * a, sign * b, -sign * z.x),
            y: Vec3::new(b, sign + z.y * z.y * a, -z.y),
            z,
        }
    }

    /// Mitsuba's shading frame (`SurfaceInteraction::initialize_sh_frame`): `x` is the part of
    /// `s` (a surface's `dp_du`) orthogonal to the unit `z`, normalised, and `y = z × x`;
    /// [`Frame::from_z`] where `s` has no such part.
    #[inline]
    pub fn from_z_tangent(z: Vec3, s: Vec3) -> Frame {
        let x = s - z * z.dot(s);
        let len2 = x.length_squared();
        if !(len2 > 1e-12 * s.length_squared().max(f32::MIN_POSITIVE)) {
            return Frame::from_z(z);
        }
        let x = x / len2.sqrt();
        Frame {
            x,
            y: z.cross(x),
            z,
        }
    }

    /// Local coordinates to world.
    #[inline]
    pub fn to_world(&self, v: Vec3) -> Vec3 {
        self.x * v.x + self.y * v.y + self.z * v.z
    }

    /// World coordinates to local.
    #[inline]
    pub fn to_local(&self, v: Vec3) -> Vec3 {
        Vec3::new(v.dot(self.x), v.dot(self.y), v.dot(self.z))
    }
}

/// A discrete distribution over `0..n` by weight, sampled by binary search in its CDF.
#[derive(Clone, Debug)]
pub struct Distribution1D {
    cdf: Vec<f64>,
    total: f64,
}

impl Distribution1D {
    /// Weights must be finite and non-negative; `None` if they sum to zero.
    pub fn new(weights: &[f64]) -> Option<Distribution1D> {
        let mut cdf = Vec::with_capacity(weights.len());
        let mut total = 0.0;
        for &w in weights {
            debug_assert!(w.is_finite() && w >= 0.0);
            total += w;
            cdf.push(total);
        }
        (total > 0.0).then_some(Distribution1D { cdf, total })
    }

    /// Number of entries.
    pub fn len(&self) -> usize {
        self.cdf.len()
    }

    /// Whether there are no entries (never true for a constructed distribution).
    pub fn is_empty(&self) -> bool {
        self.cdf.is_empty()
    }

    /// The sum of the weights.
    pub fn total(&self) -> f64 {
        self.total
    }

    /// Probability of picking `i`.
    #[inline]
    pub fn pmf(&self, i: usize) -> f64 {
        let lo = if i == 0 { 0.0 } else { self.cdf[i - 1] };
        (self.cdf[i] - lo) / self.total
    }

    /// The probability of picking an index below `i` (`i` in `0..=len`): the normalised CDF
    /// at the start of entry `i`.
    #[inline]
    pub fn cdf_before(&self, i: usize) -> f64 {
        if i == 0 {
            0.0
        } else {
            self.cdf[i - 1] / self.total
        }
    }

    /// Picks an index with probability proportional to its weight; returns it with its pmf.
    #[inline]
    pub fn sample(&self, u: f32) -> (usize, f64) {
        let target = u as f64 * self.total;
        let i = self
            .cdf
            .partition_point(|&c| c <= target)
            .min(self.cdf.len() - 1);
        (i, self.pmf(i))
    }

    /// As [`Distribution1D::sample`], and also where `u` fell within the picked entry's share
    /// of the CDF, rescaled to `[0, 1)`: a fresh uniform number independent of the pick, which
    /// keeps the stratification of `u` for a second use (`log2(1/pmf)` of its bits are spent).
    #[inline]
    pub fn sample_remapped(&self, u: f32) -> (usize, f64, f32) {
        let (i, pmf) = self.sample(u);
        let lo = if i == 0 { 0.0 } else { self.cdf[i - 1] };
        let rest = (u as f64 * self.total - lo) / (self.cdf[i] - lo);
        (i, pmf, (rest as f32).clamp(0.0, ONE_MINUS_EPSILON))
    }
}

/// The largest `f32` below 1.
pub const ONE_MINUS_EPSILON: f32 = 1.0 - f32::EPSILON / 2.0;

/// The power heuristic (beta = 2) weight of a sample from `pdf_a` against `pdf_b`.
#[inline]
pub fn power_heuristic(pdf_a: f32, pdf_b: f32) -> f32 {
    let (a, b) = (pdf_a * pdf_a, pdf_b * pdf_b);
    if a == 0.0 || !b.is_finite() {
        0.0
    } else if !a.is_finite() {
        1.0
    } else {
        a / (a + b)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tangent_frame_is_orthonormal_along_the_tangent() {
        let z = Vec3::new(0.3, -0.5, 0.8).normalize();
        let s = Vec3::new(1.0, 2.0, 0.5);
        let f = Frame::from_z_tangent(z, s);
        for (a, b) in [(f.x, f.y), (f.y, f.z), (f.z, f.x)] {
            assert!(a.dot(b).abs() < 1e-6);
        }
        for v in [f.x, f.y, f.z] {
            assert!((v.length() - 1.0).abs() < 1e-6);
        }
        // x is s without its normal part; the frame is right-handed as Mitsuba's.
        let projected = (s - z * z.dot(s)).normalize();
        assert!((f.x - projected).length() < 1e-6);
        assert!((f.x.cross(f.y) - z).length() < 1e-6);
        // A tangent along the normal has no direction in the plane.
        let g = Frame::from_z_tangent(z, 3.0 * z);
        assert_eq!(g.x, Frame::from_z(z).x);
    }

    #[test]
    fn streams_differ_by_every_coordinate() {
        let base = Rng::new(1, 2, 3, Purpose::Camera).next_u32();
        assert_ne!(base, Rng::new(2, 2, 3, Purpose::Camera).next_u32());
        assert_ne!(base, Rng::new(1, 3, 3, Purpose::Camera).next_u32());
        assert_ne!(base, Rng::new(1, 2, 4, Purpose::Camera).next_u32());
        assert_ne!(base, Rng::new(1, 2, 3, Purpose::LightPath).next_u32());
        assert_eq!(base, Rng::new(1, 2, 3, Purpose::Camera).next_u32());
    }

    #[test]
    fn uniform_mean_and_range() {
        let mut rng = Rng::new(7, 0, 0, Purpose::Test);
        let n = 200_000;
        let mut sum = 0.0f64;
        for _ in 0..n {
            let u = rng.uniform();
            assert!((0.0..1.0).contains(&u));
            sum += u as f64;
        }
        // Standard error of the mean of U(0,1) is 1/sqrt(12 n); allow five of them.
        let se = 1.0 / (12.0 * n as f64).sqrt();
        assert!((sum / n as f64 - 0.5).abs() < 5.0 * se);
    }

    #[test]
    fn frame_is_orthonormal() {
        let mut rng = Rng::new(3, 0, 0, Purpose::Test);
        for _ in 0..1000 {
            let z = uniform_sphere(rng.uniform2());
            let f = Frame::from_z(z);
            assert!((f.x.length() - 1.0).abs() < 1e-5);
            assert!((f.y.length() - 1.0).abs() < 1e-5);
            assert!(f.x.dot(f.y).abs() < 1e-5 && f.x.dot(z).abs() < 1e-5);
            assert!(f.x.cross(f.y).dot(z) > 0.999);
            let v = uniform_sphere(rng.uniform2());
            assert!((f.to_world(f.to_local(v)) - v).length() < 1e-5);
        }
    }

    #[test]
    fn distribution_pmf_matches_weights() {
        let d = Distribution1D::new(&[1.0, 0.0, 3.0]).unwrap();
        assert!((d.pmf(0) - 0.25).abs() < 1e-12);
        assert_eq!(d.pmf(1), 0.0);
        assert_eq!(d.sample(0.1).0, 0);
        assert_eq!(d.sample(0.25).0, 2);
        assert_eq!(d.sample(0.9999).0, 2);
        assert!(Distribution1D::new(&[0.0, 0.0]).is_none());
    }

    #[test]
    fn power_heuristic_limits() {
        assert_eq!(power_heuristic(0.0, 1.0), 0.0);
        assert!((power_heuristic(1.0, 1.0) - 0.5).abs() < 1e-6);
        assert_eq!(power_heuristic(1.0, f32::INFINITY), 0.0);
    }
}
