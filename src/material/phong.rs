//! Modified Phong (Lafortune and Willems 1994), MTL `Kd`, `Ks`, `Ns` with `illum 2`:
//!
//! `f = Kd / pi + Ks (n + 2) / (2 pi) cos^n(alpha)`, `alpha` the angle between `wi` and the mirror
//! of `wo`. Energy-conserving for `max(Kd + Ks) <= 1` and reciprocal. Exponents up to 1e6 are
//! handled: `cos^n` is evaluated as `exp(n ln(1 - d))` with `d = 1 - cos(alpha)` computed from
//! the chord `|wi - r|^2 / 2`, which keeps its relative precision where `cos` rounds to 1.

use super::{Bsdf, BsdfSample};
use crate::geometry::{facing, reflect};
use crate::sampling::{cosine_hemisphere, Frame};
use glam::{Vec2, Vec3};
use std::f32::consts::FRAC_1_PI;

/// A modified Phong reflector.
#[derive(Clone, Debug, PartialEq)]
pub struct Phong {
    pub kd: Vec3,
    pub ks: Vec3,
    /// Phong exponent `n` (MTL `Ns`).
    pub exponent: f32,
}

/// `1 - cos(angle between unit vectors a and b)`, accurate near 0.
#[inline]
fn one_minus_cos(a: Vec3, b: Vec3) -> f64 {
    let chord = (a - b).length_squared() as f64;
    0.5 * chord
}

/// `max(0, cos alpha)^n` from `d = 1 - cos alpha`.
#[inline]
fn cos_pow(d: f64, n: f64) -> f64 {
    if d >= 1.0 {
        0.0
    } else {
        (n * (-d).ln_1p()).exp()
    }
}

impl Phong {
    /// Probability of sampling the diffuse lobe (the rest samples the specular lobe).
    #[inline]
    pub fn diffuse_probability(&self) -> f32 {
        let d = self.kd.max_element();
        let s = self.ks.max_element();
        if d + s <= 0.0 {
            1.0
        } else {
            d / (d + s)
        }
    }

    /// The normalised specular lobe `(n + 1) / (2 pi) cos^n(alpha)`, a pdf over the sphere.
    #[inline]
    fn lobe_pdf(&self, d: f64) -> f64 {
        let n = self.exponent as f64;
        (n + 1.0) / (2.0 * std::f64::consts::PI) * cos_pow(d, n)
    }

    /// Share of the specular lobe's energy `(n+2)/(2 pi) cos^n(alpha) cos(theta_i)` that lies above
    /// the surface, for a mirror direction at angle `theta_r` from the normal (1 at normal
    /// incidence, less towards grazing). Computed by quadrature in `s = cos^(n+1) alpha`, where
    /// the azimuthal integral of `max(0, cos theta_i)` has a closed form; exact to about 1e-6.
    pub fn lobe_energy(cos_theta_r: f32, exponent: f32) -> f64 {
        let n = exponent as f64;
        let c = (cos_theta_r as f64).clamp(-1.0, 1.0).abs();
        let s_r = (1.0 - c * c).max(0.0).sqrt();
        // Integral over phi of max(0, a + b cos phi), b >= 0.
        let azimuthal = |u: f64| -> f64 {
            let a = u * c;
            let b = (1.0 - u * u).max(0.0).sqrt() * s_r;
            if a >= b {
                2.0 * std::f64::consts::PI * a
            } else if a <= -b {
                0.0
            } else {
                let phi0 = (-a / b).acos();
                2.0 * (a * phi0 + b * phi0.sin())
            }
        };
        // s = t^2 smooths the s^(1/(n+1)) end point; composite Simpson in t.
        let intervals = 2048;
        let h = 1.0 / intervals as f64;
        let g = |t: f64| -> f64 {
            let s = t * t;
            let u = if s == 0.0 {
                0.0
            } else {
                (s.ln() / (n + 1.0)).exp()
            };
            azimuthal(u) * 2.0 * t
        };
        let mut sum = g(0.0) + g(1.0);
        for i in 1..intervals {
            let w = if i % 2 == 1 { 4.0 } else { 2.0 };
            sum += w * g(i as f64 * h);
        }
        let integral = sum * h / 3.0;
        (n + 2.0) / (2.0 * std::f64::consts::PI * (n + 1.0)) * integral
    }
}

impl Bsdf for Phong {
    fn eval(&self, n: Vec3, wi: Vec3, wo: Vec3) -> Vec3 {
        if n.dot(wi) * n.dot(wo) <= 0.0 {
            return Vec3::ZERO;
        }
        let r = reflect(wo, facing(n, wo));
        let e = self.exponent as f64;
        let spec = (e + 2.0) / (2.0 * std::f64::consts::PI) * cos_pow(one_minus_cos(wi, r), e);
        self.kd * FRAC_1_PI + self.ks * spec as f32
    }

    fn pdf(&self, n: Vec3, wi: Vec3, wo: Vec3) -> f32 {
        let n = facing(n, wo);
        let cos_i = n.dot(wi);
        if cos_i <= 0.0 {
            return 0.0;
        }
        let pd = self.diffuse_probability();
        let r = reflect(wo, n);
        let spec = self.lobe_pdf(one_minus_cos(wi, r));
        (pd as f64 * (cos_i * FRAC_1_PI) as f64 + (1.0 - pd) as f64 * spec) as f32
    }

    fn sample(&self, n: Vec3, wo: Vec3, u: Vec2, u_lobe: f32) -> Option<BsdfSample> {
        let n = facing(n, wo);
        let wi = if u_lobe < self.diffuse_probability() {
            Frame::from_z(n).to_world(cosine_hemisphere(u))
        } else {
            // cos(alpha) = u^(1/(n+1)), drawn as d = 1 - cos(alpha) to keep precision.
            let e = self.exponent as f64;
            let d = -((1.0 - u.x as f64).ln() / (e + 1.0)).exp_m1();
            let sin_a = (d * (2.0 - d)).max(0.0).sqrt();
            let phi = 2.0 * std::f64::consts::PI * u.y as f64;
            let local = Vec3::new(
                (sin_a * phi.cos()) as f32,
                (sin_a * phi.sin()) as f32,
                (1.0 - d) as f32,
            );
            Frame::from_z(reflect(wo, n)).to_world(local).normalize()
        };
        let cos_i = n.dot(wi);
        if cos_i <= 0.0 {
            return None;
        }
        let pdf = self.pdf(n, wi, wo);
        let f = self.eval(n, wi, wo);
        Some(BsdfSample {
            wi,
            weight: f * cos_i / pdf,
            pdf,
            dirac: false,
        })
    }

    fn albedo(&self, n: Vec3, wo: Vec3) -> Vec3 {
        let cos_o = n.dot(wo).abs();
        self.kd + self.ks * Self::lobe_energy(cos_o, self.exponent) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lobe_energy_is_one_at_normal_incidence() {
        for n in [1.0, 50.0, 1e4, 1e6] {
            let e = Phong::lobe_energy(1.0, n);
            assert!((e - 1.0).abs() < 1e-5, "n = {n}: {e}");
        }
    }

    #[test]
    fn lobe_energy_halves_at_grazing_for_sharp_lobes() {
        // A very sharp lobe around a horizontal mirror direction lies half below the surface,
        // and cos(theta_i) ~ alpha there, so the energy tends to 0.
        let e = Phong::lobe_energy(0.0, 1e6);
        assert!(e < 0.01, "{e}");
        // A cosine lobe (n = 1) around the horizon: (3/2pi) * int max(0,cos a) max(0,cos t) dw.
        let e1 = Phong::lobe_energy(0.0, 1.0);
        assert!(e1 > 0.2 && e1 < 0.6, "{e1}");
    }

    #[test]
    fn pow_survives_huge_exponents() {
        assert_eq!(cos_pow(0.0, 1e6), 1.0);
        let v = cos_pow(1e-6, 1e6);
        assert!((v - (-1.0f64).exp()).abs() < 1e-5);
        assert_eq!(cos_pow(1.0, 1e6), 0.0);
    }
}
