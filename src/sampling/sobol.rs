//! Scrambled Sobol points for camera samples (docs/design.md section 2).
//!
//! A camera sample draws its first 2D samples (the pixel position, then the light point and the
//! BSDF direction at the first vertex) from the first two dimensions of the Sobol sequence, a
//! (0,2)-sequence: every aligned power-of-two block of a pixel's samples puts exactly one point
//! in every elementary interval. Each pair gets its own shuffle of the sample index (nested
//! uniform scrambling, Burley 2020, "Practical Hash-based Owen Scrambling"), which makes the
//! pairs independent of each other, and its own random digit (XOR) scramble of the coordinates,
//! which makes each point uniform; both are hashed from the pixel's seed. So the pairs are
//! stratified over the pixel's whole run of passes and uncorrelated between pixels.
//!
//! Owen-scrambling the coordinates too gave the same error on `cornell-box` (within 1%, measured
//! by hand) for 40% more time per point. The points depend only on `(seed, half, pixel, sample
//! index, pair)`, never on threads or tile order, and are random-access: a point costs about
//! ten nanoseconds.

use super::mix64;
use glam::Vec2;

/// The second Sobol dimension's generator columns, most significant bit first: the rows of
/// Pascal's triangle mod 2 (`v_k = v_(k-1) ^ (v_(k-1) >> 1)`). (The first dimension is the van
/// der Corput sequence: the index's bits reversed.)
const SOBOL_DIM1: [u32; 32] = {
    let mut v = [0u32; 32];
    v[0] = 1 << 31;
    let mut k = 1;
    while k < 32 {
        v[k] = v[k - 1] ^ (v[k - 1] >> 1);
        k += 1;
    }
    v
};

/// The second dimension with its bits reversed, a byte of the index at a time:
/// `BYTES[b][x]` is the XOR of the reversed columns `8b + j` for the set bits `j` of `x`.
const SOBOL_DIM1_REVERSED_BYTES: [[u32; 256]; 4] = {
    let mut t = [[0u32; 256]; 4];
    let mut b = 0;
    while b < 4 {
        let mut x = 0;
        while x < 256 {
            let mut acc = 0u32;
            let mut j = 0;
            while j < 8 {
                if x & (1 << j) != 0 {
                    acc ^= SOBOL_DIM1[8 * b + j].reverse_bits();
                }
                j += 1;
            }
            t[b][x] = acc;
            x += 1;
        }
        b += 1;
    }
    t
};

/// Sample `index` of the second Sobol dimension, bits reversed.
#[inline]
fn sobol_dim1_reversed(index: u32) -> u32 {
    let t = &SOBOL_DIM1_REVERSED_BYTES;
    t[0][(index & 0xff) as usize]
        ^ t[1][((index >> 8) & 0xff) as usize]
        ^ t[2][((index >> 16) & 0xff) as usize]
        ^ t[3][(index >> 24) as usize]
}

/// Sample `index` of the first two Sobol dimensions, as 32-bit fractions (for the tests).
#[cfg(test)]
fn sobol_2d(index: u32) -> [u32; 2] {
    [
        index.reverse_bits(),
        sobol_dim1_reversed(index).reverse_bits(),
    ]
}

/// A hash that permutes `[0, 2^32)` and whose bit `k` depends only on bits `0..=k` of `x`
/// (a Laine-Karras permutation, with the constants of Vegdahl 2021).
#[inline]
fn laine_karras(mut x: u32, seed: u32) -> u32 {
    x ^= x.wrapping_mul(0x3d20_adea);
    x = x.wrapping_add(seed);
    x = x.wrapping_mul((seed >> 16) | 1);
    x ^= x.wrapping_mul(0x0552_6c56);
    x ^= x.wrapping_mul(0x53a2_2864);
    x
}

/// Nested uniform (Owen) scrambling of a 32-bit fraction: each bit is flipped by a hash of the
/// bits above it.
#[inline]
fn owen_scramble(x: u32, seed: u32) -> u32 {
    laine_karras(x.reverse_bits(), seed).reverse_bits()
}

/// A 32-bit fraction as a float in `[0, 1)` (24 bits, rounded down so that 1 is never reached).
#[inline]
fn to_unit(x: u32) -> f32 {
    (x >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// 2D samples per camera sample taken from Sobol points, in the order drawn: the pixel position,
/// then at the first vertex the light point and the BSDF direction. Later ones come from the
/// random stream: on `cornell-box` at 64 samples per pixel, eight pairs (three vertices) lowered
/// the relMSE by 1% more than three and cost 10% more time (measured by hand).
pub const PAIRS: usize = 3;

/// The Sobol points of one pixel: per pair, the seeds of its index shuffle and the XOR masks of
/// its two coordinates, hashed once from the pixel's seed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SobolPixel {
    seeds: [[u32; 3]; PAIRS],
}

impl SobolPixel {
    /// The points of the pixel with seed `seed`.
    pub fn new(seed: u32) -> SobolPixel {
        let mut seeds = [[0; 3]; PAIRS];
        for (pair, s) in seeds.iter_mut().enumerate() {
            let h = mix64(((seed as u64) << 32) | pair as u64);
            *s = [h as u32, (h >> 32) as u32, mix64(h) as u32];
        }
        SobolPixel { seeds }
    }

    /// Sample `index` of dimension pair `pair` (below [`PAIRS`]): independent of every other
    /// pair, and over `index = 0, 1, 2, ...` a scrambled (0,2)-sequence.
    #[inline]
    pub fn point(&self, index: u32, pair: usize) -> Vec2 {
        let [shuffle, mask_x, mask_y] = self.seeds[pair];
        let shuffled = owen_scramble(index, shuffle);
        let x = shuffled.reverse_bits() ^ mask_x;
        let y = sobol_dim1_reversed(shuffled).reverse_bits() ^ mask_y;
        Vec2::new(to_unit(x), to_unit(y))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The raw (unscrambled) sequence starts as the textbook Sobol points.
    #[test]
    fn first_points_are_sobols() {
        let unit = |x: u32| x as f64 / 4_294_967_296.0;
        let pts: Vec<(f64, f64)> = (0..4)
            .map(|i| {
                let [x, y] = sobol_2d(i);
                (unit(x), unit(y))
            })
            .collect();
        assert_eq!(pts, [(0.0, 0.0), (0.5, 0.5), (0.25, 0.75), (0.75, 0.25)]);
    }

    /// Every power-of-two prefix of a pair's samples is a (0,m,2)-net: each elementary interval
    /// of area 2^-m (all shapes 2^-j by 2^-(m-j)) holds exactly one point. The shuffle and the
    /// scrambles must preserve this; a wrong bit order in either breaks it.
    #[test]
    fn prefixes_are_nets() {
        for (seed, pair) in [(0, 0), (12345, 1), (u32::MAX, PAIRS - 1)] {
            for m in 0..=10u32 {
                let n = 1u32 << m;
                let pts: Vec<Vec2> = (0..n)
                    .map(|i| SobolPixel::new(seed).point(i, pair))
                    .collect();
                for j in 0..=m {
                    let (cols, rows) = (1u32 << j, 1u32 << (m - j));
                    let mut seen = vec![false; n as usize];
                    for p in &pts {
                        let c = (p.x * cols as f32) as u32;
                        let r = (p.y * rows as f32) as u32;
                        let cell = (r * cols + c) as usize;
                        assert!(
                            !seen[cell],
                            "seed {seed} pair {pair}: 2^{m} points, cell {j}"
                        );
                        seen[cell] = true;
                    }
                }
            }
        }
    }

    /// The net property also holds for the aligned block of samples a later pass draws (a
    /// render of 16 samples per pass sees samples 16..32 in its second pass).
    #[test]
    fn aligned_blocks_are_nets() {
        let n = 16;
        let pts: Vec<Vec2> = (n..2 * n).map(|i| SobolPixel::new(7).point(i, 2)).collect();
        let mut seen = [false; 16];
        for p in &pts {
            let cell = ((p.y * 4.0) as usize) * 4 + (p.x * 4.0) as usize;
            assert!(!seen[cell]);
            seen[cell] = true;
        }
    }

    /// Pairs and pixels are decorrelated: the same sample index gives unrelated points.
    #[test]
    fn pairs_and_seeds_differ() {
        let a = SobolPixel::new(1);
        assert_ne!(a.point(5, 0), a.point(5, 1));
        assert_ne!(a.point(5, 0), SobolPixel::new(2).point(5, 0));
        // The product of two pairs' first coordinates averages 1/4 (independence), to within
        // the standard error of 4096 independent samples (about 0.0034).
        let n = 4096;
        let mean = (0..n)
            .map(|i| {
                let s = SobolPixel::new(99);
                (s.point(i, 0).x * s.point(i, 1).x) as f64
            })
            .sum::<f64>()
            / n as f64;
        assert!((mean - 0.25).abs() < 0.01, "mean {mean}");
    }

    #[test]
    fn points_stay_below_one() {
        for i in 0..10_000 {
            let p = SobolPixel::new(u32::MAX).point(i, i as usize % PAIRS);
            assert!(p.x >= 0.0 && p.x < 1.0 && p.y >= 0.0 && p.y < 1.0);
        }
    }
}
