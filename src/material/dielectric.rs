//! Ideal dielectric (MTL `illum 7`, or 4, 6): Fresnel-weighted choice between mirror reflection
//! and refraction with index `Ni`. A Dirac distribution.
//!
//! The geometric normal points outside (index 1). Radiance is not scaled by `eta^2` on
//! refraction: every path that matters here starts and ends in air, where the factors of the
//! two crossings cancel, and leaving them out keeps shooting (flux) and gathering (radiance)
//! symmetric.

use super::{Bsdf, BsdfSample};
use crate::geometry::reflect;
use glam::{Vec2, Vec3};

/// A smooth glass interface.
#[derive(Clone, Debug, PartialEq)]
pub struct Dielectric {
    /// Index of refraction inside (the back side of the geometric normal).
    pub ior: f32,
}

/// Unpolarised Fresnel reflectance for `cos_i >= 0` on the incident side, relative index
/// `eta = eta_t / eta_i`. Returns `(F, cos_t)`; `F = 1` on total internal reflection.
pub fn fresnel_dielectric(cos_i: f32, eta: f32) -> (f32, f32) {
    let sin2_t = (1.0 - cos_i * cos_i).max(0.0) / (eta * eta);
    if sin2_t >= 1.0 {
        return (1.0, 0.0);
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    let rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    (0.5 * (rs * rs + rp * rp), cos_t)
}

impl Bsdf for Dielectric {
    fn eval(&self, _n: Vec3, _wi: Vec3, _wo: Vec3) -> Vec3 {
        Vec3::ZERO
    }

    fn pdf(&self, _n: Vec3, _wi: Vec3, _wo: Vec3) -> f32 {
        0.0
    }

    fn sample(&self, n: Vec3, wo: Vec3, _u: Vec2, u_lobe: f32) -> Option<BsdfSample> {
        let cos_o = n.dot(wo);
        let (n, eta) = if cos_o >= 0.0 {
            (n, self.ior)
        } else {
            (-n, 1.0 / self.ior)
        };
        let cos_o = cos_o.abs();
        let (fresnel, cos_t) = fresnel_dielectric(cos_o, eta);
        if u_lobe < fresnel {
            Some(BsdfSample {
                wi: reflect(wo, n),
                weight: Vec3::ONE,
                pdf: fresnel,
                dirac: true,
            })
        } else {
            // Snell: wi = -wo/eta + (cos_o/eta - cos_t) n.
            let wi = (-wo / eta + (cos_o / eta - cos_t) * n).normalize();
            Some(BsdfSample {
                wi,
                weight: Vec3::ONE,
                pdf: 1.0 - fresnel,
                dirac: true,
            })
        }
    }

    fn albedo(&self, _n: Vec3, _wo: Vec3) -> Vec3 {
        Vec3::ONE
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fresnel_at_normal_incidence() {
        let (f, cos_t) = fresnel_dielectric(1.0, 1.5);
        assert!((f - 0.04).abs() < 1e-6);
        assert!((cos_t - 1.0).abs() < 1e-6);
    }

    #[test]
    fn total_internal_reflection() {
        // From glass to air beyond the critical angle (41.8 degrees).
        let cos_i = 60f32.to_radians().cos();
        assert_eq!(fresnel_dielectric(cos_i, 1.0 / 1.5).0, 1.0);
    }

    #[test]
    fn refraction_obeys_snell() {
        let g = Dielectric { ior: 1.5 };
        let n = Vec3::Z;
        let wo = Vec3::new(0.5, 0.0, 0.75f32.sqrt());
        let s = g.sample(n, wo, Vec2::ZERO, 0.999).unwrap();
        let sin_t = (1.0 - s.wi.z * s.wi.z).sqrt();
        assert!(s.wi.z < 0.0);
        assert!((sin_t - 0.5 / 1.5).abs() < 1e-5);
        assert!(s.wi.x < 0.0, "refracted ray continues to the other side");
    }
}
