//! Mitsuba's `mask`: a surface that is there with probability `opacity` (the inner lobe) and
//! otherwise lets light pass straight through (a Dirac [`super::Null`] transmission).
//!
//! As in Mitsuba 3's `mask.cpp`: `eval` and `pdf` are the inner lobe's times `opacity`, and
//! `sample` picks the inner lobe with probability `opacity` (its pdf scaled by it, so the
//! weight stays the inner lobe's) or the pass-through with probability `1 - opacity` (weight
//! 1). A scene's masks are alpha-tested in the traversal instead ([`crate::scene::cutout`]),
//! and its hits meet the inner lobe alone: this lobe is the mask as Mitsuba defines it, for
//! what has no traversal to decide (the material tests).

use super::{Bsdf, BsdfSample, Material};
use glam::{Vec2, Vec3};

/// A partly transparent surface.
#[derive(Clone, Debug, PartialEq)]
pub struct Mask {
    /// Probability in `[0, 1]` that light meets the inner lobe.
    pub opacity: f32,
    pub inner: Box<Material>,
}

impl Bsdf for Mask {
    fn eval(&self, n: Vec3, wi: Vec3, wo: Vec3) -> Vec3 {
        self.opacity * self.inner.eval(n, wi, wo)
    }

    fn pdf(&self, n: Vec3, wi: Vec3, wo: Vec3) -> f32 {
        self.opacity * self.inner.pdf(n, wi, wo)
    }

    fn sample(&self, n: Vec3, wo: Vec3, u: Vec2, u_lobe: f32) -> Option<BsdfSample> {
        if u_lobe < self.opacity {
            let inner = &self.inner;
            let mut s =
                inner
                    .as_bsdf()
                    .sample(inner.lobe_normal(n, wo), wo, u, u_lobe / self.opacity)?;
            s.pdf *= self.opacity;
            return Some(s);
        }
        Some(BsdfSample {
            wi: -wo,
            weight: Vec3::ONE,
            pdf: 1.0 - self.opacity,
            dirac: true,
        })
    }

    fn albedo(&self, n: Vec3, wo: Vec3) -> Vec3 {
        self.opacity * self.inner.albedo(n, wo) + Vec3::splat(1.0 - self.opacity)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::Lambert;
    use crate::sampling::{Purpose, Rng};

    fn leaf(opacity: f32) -> Mask {
        Mask {
            opacity,
            inner: Box::new(Material::Lambert(Lambert {
                kd: Vec3::splat(0.6),
            })),
        }
    }

    /// The pass-through is taken with probability `1 - opacity` (binomial, 5 standard errors),
    /// and the inner samples keep the inner lobe's weight with their pdf scaled by `opacity`.
    #[test]
    fn sample_splits_by_opacity() {
        let m = leaf(0.3);
        let (n, wo) = (Vec3::Z, Vec3::new(0.3, 0.1, 0.9).normalize());
        let mut rng = Rng::new(3, 0, 0, Purpose::Test);
        const N: usize = 100_000;
        let mut through = 0;
        for _ in 0..N {
            let s = m.sample(n, wo, rng.uniform2(), rng.uniform()).unwrap();
            if s.dirac {
                through += 1;
                assert_eq!(s.wi, -wo);
                assert_eq!(s.weight, Vec3::ONE);
                assert!((s.pdf - 0.7).abs() < 1e-6);
            } else {
                let f = m.eval(n, s.wi, wo);
                let expect = f * n.dot(s.wi) / s.pdf;
                assert!((s.weight - expect).abs().max_element() < 1e-4);
                assert!((s.pdf - m.pdf(n, s.wi, wo)).abs() < 1e-4 * s.pdf);
            }
        }
        let p = 0.7;
        let sigma = (N as f64 * p * (1.0 - p)).sqrt();
        assert!(
            (through as f64 - N as f64 * p).abs() < 5.0 * sigma,
            "{through}"
        );
    }

    #[test]
    fn opaque_and_clear_masks_are_their_parts() {
        let (n, wo, wi) = (Vec3::Z, Vec3::Z, Vec3::new(0.0, 0.6, 0.8));
        assert_eq!(
            leaf(1.0).eval(n, wi, wo),
            Vec3::splat(0.6 / std::f32::consts::PI)
        );
        assert_eq!(leaf(0.0).eval(n, wi, wo), Vec3::ZERO);
        assert_eq!(leaf(0.0).albedo(n, wo), Vec3::ONE);
    }
}
