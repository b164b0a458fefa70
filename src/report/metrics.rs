//! Image error metrics against a reference (docs/design.md section 8).

use crate::film::Image;
pub use crate::film::RELMSE_EPSILON;

/// Errors of an image against a reference, over pixels and channels.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Errors {
    pub rmse: f64,
    /// `mean((x - r)^2 / (r^2 + eps))`, `eps` = [`RELMSE_EPSILON`].
    pub relmse: f64,
    /// `mean(|x - r| / (r + eps))`.
    pub mape: f64,
    /// Fraction of pixels whose mean over channels exceeds ten times the reference's.
    pub spikes: f64,
}

/// All metrics of `image` against `reference` (same size).
pub fn errors(image: &Image, reference: &Image) -> Errors {
    let mut e = Errors::default();
    let mut spikes = 0usize;
    for (x, r) in image.pixels.iter().zip(&reference.pixels) {
        for c in 0..3 {
            let (x, r) = (x[c] as f64, r[c] as f64);
            let d = x - r;
            e.rmse += d * d;
            e.relmse += d * d / (r * r + RELMSE_EPSILON);
            e.mape += d.abs() / (r.abs() + RELMSE_EPSILON);
        }
        let (mx, mr) = (x.element_sum() as f64 / 3.0, r.element_sum() as f64 / 3.0);
        if mx > 10.0 * mr && mx > 0.0 {
            spikes += 1;
        }
    }
    let n = (image.pixels.len() * 3).max(1) as f64;
    e.rmse = (e.rmse / n).sqrt();
    e.relmse /= n;
    e.mape /= n;
    e.spikes = spikes as f64 / image.pixels.len().max(1) as f64;
    e
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    #[test]
    fn metrics_by_hand() {
        let mut a = Image::new(2, 1);
        let mut r = Image::new(2, 1);
        a.pixels = vec![Vec3::splat(1.0), Vec3::splat(3.0)];
        r.pixels = vec![Vec3::splat(1.0), Vec3::splat(0.2)];
        let e = errors(&a, &r);
        // Pixel 2: d = 2.8 per channel; relMSE term 7.84 / 0.05, MAPE term 2.8 / 0.21.
        assert!((e.rmse - (7.84f64 * 3.0 / 6.0).sqrt()).abs() < 1e-6);
        assert!((e.relmse - (7.84 / 0.05) * 3.0 / 6.0).abs() < 1e-3);
        assert!((e.mape - (2.8 / 0.21) * 3.0 / 6.0).abs() < 1e-4);
        assert_eq!(e.spikes, 0.5);
        assert_eq!(errors(&r, &r), Errors::default());
    }
}
