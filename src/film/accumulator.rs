//! Accumulation of passes: per-pixel sums of the plain part and of the weighted part's numerator
//! and denominator, kept for the even and the odd passes apart (docs/design.md section 6.4).
//!
//! The two halves are independent estimates for an unbiased method; their difference gives the
//! noise of the image without a reference ([`Accumulator::noise`]).

use super::{Image, RELMSE_EPSILON};
use anyhow::{bail, Result};
use glam::Vec3;

/// What one pixel sample contributes to the film.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PixelSample {
    /// Averaged over passes.
    pub direct: Vec3,
    /// Weighted part: accumulated as numerator ...
    pub indirect: Vec3,
    /// ... and denominator (1 for unweighted methods).
    pub weight: f64,
}

impl PixelSample {
    /// An unweighted sample.
    pub fn plain(value: Vec3) -> PixelSample {
        PixelSample {
            direct: value,
            indirect: Vec3::ZERO,
            weight: 1.0,
        }
    }

    /// Whether every part of the sample is finite.
    pub fn is_finite(&self) -> bool {
        self.direct.is_finite() && self.indirect.is_finite() && self.weight.is_finite()
    }
}

/// The sums of one half (the even or the odd passes), per pixel in raster order.
#[derive(Clone, Debug, PartialEq)]
pub struct HalfSums {
    /// Sum over passes of the plain part.
    pub direct: Vec<[f64; 3]>,
    /// Sum over passes of the weighted part's numerator.
    pub numerator: Vec<[f64; 3]>,
    /// Sum over passes of the weighted part's denominator.
    pub denominator: Vec<f64>,
    /// Passes summed.
    pub passes: u32,
}

impl HalfSums {
    fn new(n: usize) -> HalfSums {
        HalfSums {
            direct: vec![[0.0; 3]; n],
            numerator: vec![[0.0; 3]; n],
            denominator: vec![0.0; n],
            passes: 0,
        }
    }

    fn add(&mut self, other: &HalfSums) {
        for (a, b) in self.direct.iter_mut().zip(&other.direct) {
            for c in 0..3 {
                a[c] += b[c];
            }
        }
        for (a, b) in self.numerator.iter_mut().zip(&other.numerator) {
            for c in 0..3 {
                a[c] += b[c];
            }
        }
        for (a, b) in self.denominator.iter_mut().zip(&other.denominator) {
            *a += b;
        }
        self.passes += other.passes;
    }
}

/// Noise of an image estimated from its two halves (for an unbiased method; for a biased one
/// the halves share the bias and this measures the noise alone).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Noise {
    /// Standard error of the image mean, per channel.
    pub mean_standard_error: [f64; 3],
    /// Estimated relMSE of the image against its converged value.
    pub relmse: f64,
    /// Root mean squared per-pixel standard error.
    pub pixel_rms_standard_error: f64,
}

/// Per-pixel sums over passes, for all passes and for the even and odd passes separately.
#[derive(Clone, Debug, PartialEq)]
pub struct Accumulator {
    width: u32,
    height: u32,
    halves: [HalfSums; 2],
}

impl Accumulator {
    /// An empty accumulator for `width x height` pixels.
    pub fn new(width: u32, height: u32) -> Accumulator {
        let n = width as usize * height as usize;
        Accumulator {
            width,
            height,
            halves: [HalfSums::new(n), HalfSums::new(n)],
        }
    }

    /// An accumulator holding the given sums (as read back from a partial render).
    pub fn from_halves(width: u32, height: u32, halves: [HalfSums; 2]) -> Result<Accumulator> {
        let n = width as usize * height as usize;
        for h in &halves {
            if h.direct.len() != n || h.numerator.len() != n || h.denominator.len() != n {
                bail!("sums of the wrong size for {width} x {height} pixels");
            }
        }
        Ok(Accumulator {
            width,
            height,
            halves,
        })
    }

    /// Bytes of sums the accumulator keeps per pixel.
    pub fn bytes_per_pixel() -> usize {
        2 * (2 * std::mem::size_of::<[f64; 3]>() + std::mem::size_of::<f64>())
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }

    /// Passes accumulated.
    pub fn passes(&self) -> u32 {
        self.halves[0].passes + self.halves[1].passes
    }

    /// The sums of the even (`0`) or odd (`1`) passes.
    pub fn half(&self, h: usize) -> &HalfSums {
        &self.halves[h]
    }

    /// Adds the sums of `other` (another shard of the same render) to these.
    pub fn merge(&mut self, other: &Accumulator) -> Result<()> {
        if (self.width, self.height) != (other.width, other.height) {
            bail!(
                "partial renders of different sizes: {} x {} and {} x {}",
                self.width,
                self.height,
                other.width,
                other.height
            );
        }
        for (a, b) in self.halves.iter_mut().zip(&other.halves) {
            a.add(b);
        }
        Ok(())
    }

    /// Adds pass number `pass`; `samples` in pixel order.
    pub fn add_pass(&mut self, pass: u32, samples: &[PixelSample]) {
        let half = &mut self.halves[(pass % 2) as usize];
        for (i, s) in samples.iter().enumerate() {
            for c in 0..3 {
                half.direct[i][c] += s.direct[c] as f64;
                half.numerator[i][c] += s.indirect[c] as f64;
            }
            half.denominator[i] += s.weight;
        }
        half.passes += 1;
    }

    /// Pixel `i` of the image of the halves `halves` (`passes` passes between them).
    #[inline]
    fn pixel(&self, i: usize, halves: &[usize], passes: u32) -> Vec3 {
        let mut direct = [0.0; 3];
        let mut num = [0.0; 3];
        let mut den = 0.0;
        for &h in halves {
            let half = &self.halves[h];
            for c in 0..3 {
                direct[c] += half.direct[i][c];
                num[c] += half.numerator[i][c];
            }
            den += half.denominator[i];
        }
        // sum N / sum D (section 6.4); D = 0 means no visible sample: no indirect light.
        let ind = |c: usize| if den > 0.0 { num[c] / den } else { 0.0 };
        Vec3::new(
            (direct[0] / passes as f64 + ind(0)) as f32,
            (direct[1] / passes as f64 + ind(1)) as f32,
            (direct[2] / passes as f64 + ind(2)) as f32,
        )
    }

    fn resolve(&self, halves: &[usize]) -> Image {
        let mut img = Image::new(self.width, self.height);
        let passes: u32 = halves.iter().map(|&h| self.halves[h].passes).sum();
        if passes == 0 {
            return img;
        }
        for (i, p) in img.pixels.iter_mut().enumerate() {
            *p = self.pixel(i, halves, passes);
        }
        img
    }

    /// The weighted (VPL) part alone: `sum N / sum D` per pixel.
    pub fn indirect_image(&self) -> Image {
        let mut img = Image::new(self.width, self.height);
        let [a, b] = &self.halves;
        for (i, p) in img.pixels.iter_mut().enumerate() {
            let den = a.denominator[i] + b.denominator[i];
            if den > 0.0 {
                let num = |c: usize| (a.numerator[i][c] + b.numerator[i][c]) / den;
                *p = Vec3::new(num(0) as f32, num(1) as f32, num(2) as f32);
            }
        }
        img
    }

    /// The image of all passes so far.
    pub fn image(&self) -> Image {
        self.resolve(&[0, 1])
    }

    /// The images of the even and of the odd passes (independent for an unbiased method).
    pub fn halves(&self) -> (Image, Image) {
        (self.resolve(&[0]), self.resolve(&[1]))
    }

    /// The noise of [`Accumulator::image`] from the difference of the halves, `None` before
    /// both halves have a pass.
    ///
    /// Two equal halves `a`, `b` of the image `f = (a + b) / 2` give `Var f ~ (a - b)^2 / 4`
    /// per pixel and channel; relMSE divides it by `f^2 + eps` as the metric does.
    pub fn noise(&self) -> Option<Noise> {
        let [p0, p1] = [self.halves[0].passes, self.halves[1].passes];
        if p0 == 0 || p1 == 0 {
            return None;
        }
        let n = self.halves[0].denominator.len() as f64;
        let mut var_mean = [0.0f64; 3];
        let mut relmse = 0.0;
        let mut sq = 0.0;
        for i in 0..self.halves[0].denominator.len() {
            let f = self.pixel(i, &[0, 1], p0 + p1);
            let (a, b) = (self.pixel(i, &[0], p0), self.pixel(i, &[1], p1));
            for c in 0..3 {
                let v = ((a[c] - b[c]) as f64).powi(2) / 4.0;
                var_mean[c] += v;
                relmse += v / ((f[c] as f64).powi(2) + RELMSE_EPSILON);
                sq += v;
            }
        }
        Some(Noise {
            mean_standard_error: var_mean.map(|v| v.sqrt() / n),
            relmse: relmse / (3.0 * n),
            pixel_rms_standard_error: (sq / (3.0 * n)).sqrt(),
        })
    }

    /// The noise of the plain part and of the weighted part apart, as their shares of the
    /// relMSE estimate of [`Accumulator::noise`] (each part's half difference divided by the
    /// whole image's `f^2 + eps`); `None` before both halves have a pass.
    pub fn noise_parts(&self) -> Option<[f64; 2]> {
        let [p0, p1] = [self.halves[0].passes, self.halves[1].passes];
        if p0 == 0 || p1 == 0 {
            return None;
        }
        let [a, b] = &self.halves;
        let weighted = |h: &HalfSums, i: usize, c: usize| {
            let d = h.denominator[i];
            if d > 0.0 {
                h.numerator[i][c] / d
            } else {
                0.0
            }
        };
        let mut parts = [0.0f64; 2];
        let n = a.denominator.len();
        for i in 0..n {
            let f = self.pixel(i, &[0, 1], p0 + p1);
            for c in 0..3 {
                let scale = 4.0 * ((f[c] as f64).powi(2) + RELMSE_EPSILON);
                let plain = a.direct[i][c] / p0 as f64 - b.direct[i][c] / p1 as f64;
                parts[0] += plain * plain / scale;
                let w = weighted(a, i, c) - weighted(b, i, c);
                parts[1] += w * w / scale;
            }
        }
        Some(parts.map(|v| v / (3 * n).max(1) as f64))
    }

    /// The relMSE of the image estimated from its halves ([`Accumulator::noise`]); infinite
    /// before both halves have a pass.
    pub fn relmse_estimate(&self) -> f64 {
        self.noise().map_or(f64::INFINITY, |n| n.relmse)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_by_hand() {
        // One pixel; even passes give 1, odd passes 3: halves 1 and 3, image 2:
        // (1-3)^2 / 4 / (4 + 0.01) per channel.
        let mut acc = Accumulator::new(1, 1);
        assert_eq!(acc.relmse_estimate(), f64::INFINITY);
        for pass in 0..4 {
            let v = if pass % 2 == 0 { 1.0 } else { 3.0 };
            acc.add_pass(pass, &[PixelSample::plain(Vec3::splat(v))]);
        }
        let noise = acc.noise().unwrap();
        assert!((noise.relmse - 1.0 / 4.01).abs() < 1e-12);
        assert!((noise.pixel_rms_standard_error - 1.0).abs() < 1e-12);
        assert_eq!(noise.mean_standard_error, [1.0; 3]);
    }

    #[test]
    fn weighted_part_is_a_ratio_of_sums() {
        let mut acc = Accumulator::new(1, 1);
        let s = |n: f32, d: f64| PixelSample {
            direct: Vec3::ZERO,
            indirect: Vec3::splat(n),
            weight: d,
        };
        acc.add_pass(0, &[s(1.0, 1.0)]);
        acc.add_pass(1, &[s(3.0, 0.5)]);
        // (1 + 3) / (1 + 0.5), not the mean of 1/1 and 3/0.5.
        assert_eq!(acc.image().pixels[0], Vec3::splat(4.0 / 1.5));
        assert_eq!(acc.passes(), 2);
    }

    #[test]
    fn merge_adds_halves_and_refuses_other_sizes() {
        let mut a = Accumulator::new(2, 1);
        let mut b = Accumulator::new(2, 1);
        a.add_pass(0, &[PixelSample::plain(Vec3::ONE); 2]);
        b.add_pass(1, &[PixelSample::plain(Vec3::splat(3.0)); 2]);
        let mut whole = Accumulator::new(2, 1);
        whole.add_pass(0, &[PixelSample::plain(Vec3::ONE); 2]);
        whole.add_pass(1, &[PixelSample::plain(Vec3::splat(3.0)); 2]);
        a.merge(&b).unwrap();
        assert_eq!(a, whole);
        assert!(a.merge(&Accumulator::new(1, 1)).is_err());
        let halves = [a.half(0).clone(), a.half(1).clone()];
        assert_eq!(Accumulator::from_halves(2, 1, halves.clone()).unwrap(), a);
        assert!(Accumulator::from_halves(1, 1, halves).is_err());
    }
}
