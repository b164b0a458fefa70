//! Smooth conductor: a Dirac mirror reflection weighted by the conductor Fresnel reflectance
//! of the complex index `eta + i k`, times `specular_reflectance`. Mitsuba 3's `conductor`
//! (`src/bsdfs/conductor.cpp`), RGB (unpolarised) mode. One-sided: nothing from below.

use super::fresnel::fresnel_conductor;
use super::{Bsdf, BsdfSample};
use crate::geometry::reflect;
use glam::{Vec2, Vec3};

/// An ideal metal mirror.
#[derive(Clone, Debug, PartialEq)]
pub struct Conductor {
    /// Real part of the relative index of refraction, per channel.
    pub eta: Vec3,
    /// Extinction coefficient (imaginary part), per channel.
    pub k: Vec3,
    /// Extra factor on the reflectance (1 for physical metals).
    pub specular_reflectance: Vec3,
}

impl Bsdf for Conductor {
    fn eval(&self, _n: Vec3, _wi: Vec3, _wo: Vec3) -> Vec3 {
        Vec3::ZERO
    }

    fn pdf(&self, _n: Vec3, _wi: Vec3, _wo: Vec3) -> f32 {
        0.0
    }

    fn sample(&self, n: Vec3, wo: Vec3, _u: Vec2, _u_lobe: f32) -> Option<BsdfSample> {
        let cos_o = n.dot(wo);
        if cos_o <= 0.0 {
            return None;
        }
        Some(BsdfSample {
            wi: reflect(wo, n),
            weight: self.specular_reflectance * fresnel_conductor(cos_o, self.eta, self.k),
            pdf: 1.0,
            dirac: true,
        })
    }

    fn albedo(&self, n: Vec3, wo: Vec3) -> Vec3 {
        let cos_o = n.dot(wo);
        if cos_o <= 0.0 {
            return Vec3::ZERO;
        }
        self.specular_reflectance * fresnel_conductor(cos_o, self.eta, self.k)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::fresnel::conductor_preset;
    use crate::material::testing::{self, Case};

    #[test]
    fn mirror_direction_and_fresnel_weight() {
        let (eta, k) = conductor_preset("Au").unwrap();
        let c = Conductor {
            eta,
            k,
            specular_reflectance: Vec3::ONE,
        };
        let n = testing::tilted_normal();
        for theta in testing::WO_THETAS {
            let wo = testing::wo_at(n, theta);
            let s = c.sample(n, wo, Vec2::ZERO, 0.5).unwrap();
            assert!(s.dirac);
            assert_eq!(s.pdf, 1.0);
            assert!((s.wi - (2.0 * n.dot(wo) * n - wo)).length() < 1e-6);
            let f = fresnel_conductor(n.dot(wo), eta, k);
            assert!((s.weight - f).abs().max_element() < 1e-6);
            assert!((c.albedo(n, wo) - f).abs().max_element() < 1e-6);
        }
        assert!(c.sample(n, -n, Vec2::ZERO, 0.5).is_none(), "one-sided");
    }

    #[test]
    fn statistics() {
        // Only Dirac samples: the pdf integrates to 0 and the furnace is all specular.
        let (eta, k) = conductor_preset("Cu").unwrap();
        let c = Conductor {
            eta,
            k,
            specular_reflectance: Vec3::new(1.0, 0.8, 0.6),
        };
        let n = Vec3::Z;
        let cases: Vec<Case> = testing::WO_THETAS
            .iter()
            .map(|&t| Case {
                name: format!("conductor wo {t}"),
                bsdf: &c,
                n,
                wo: testing::wo_at(n, t),
            })
            .collect();
        testing::check_cases_dirac_only(&cases);
    }
}
