//! Thin dielectric sheet, Mitsuba 3's `thindielectric` (`src/bsdfs/thindielectric.cpp`): a
//! slab of index `eta` so thin that the light leaving it is not displaced. It either reflects
//! about the normal or passes straight through (`wi = -wo`, no refraction), both Dirac.
//!
//! The reflectance sums the internal bounces: with `R = F(|cos θo|, eta)` the Fresnel
//! reflectance of one interface, `R' = R + T² R (1 + R² + R⁴ + ...) = 2R / (1 + R)` and
//! `T' = 1 - R'`. `sample` reflects with probability `R'` (weight `specular_reflectance`, pdf
//! `R'`) and transmits otherwise (weight `specular_transmittance`, pdf `T'`), as Mitsuba does
//! when both lobes are enabled. `eval` and `pdf` are zero.
//!
//! Two-sided, as in Mitsuba (its flags are front and back side): a `wo` below `n` is handled
//! by symmetry (`|cos θo|`), the reflection staying below and the transmission going above.

use super::fresnel::fresnel_dielectric;
use super::{Bsdf, BsdfSample};
use crate::geometry::reflect;
use glam::{Vec2, Vec3};

/// A thin glass sheet (window pane, soap film without interference).
#[derive(Clone, Debug, PartialEq)]
pub struct ThinDielectric {
    /// Relative index `int_ior / ext_ior` (Mitsuba's defaults: bk7 1.5046 in air 1.000277).
    pub eta: f32,
    /// Factor on the reflected part (Mitsuba's `specular_reflectance`, default 1; not physical
    /// unless 1).
    pub specular_reflectance: Vec3,
    /// Factor on the transmitted part (Mitsuba's `specular_transmittance`, default 1).
    pub specular_transmittance: Vec3,
}

impl ThinDielectric {
    /// The reflectance `R' = 2R / (1 + R)` of the slab at `|cos θ|` (Mitsuba's `r *= 2 / (1 + r)`).
    pub fn slab_reflectance(&self, cos_abs: f32) -> f32 {
        let r = fresnel_dielectric(cos_abs, self.eta).r;
        r * 2.0 / (1.0 + r)
    }
}

impl Bsdf for ThinDielectric {
    fn eval(&self, _n: Vec3, _wi: Vec3, _wo: Vec3) -> Vec3 {
        Vec3::ZERO
    }

    fn pdf(&self, _n: Vec3, _wi: Vec3, _wo: Vec3) -> f32 {
        0.0
    }

    fn sample(&self, n: Vec3, wo: Vec3, _u: Vec2, u_lobe: f32) -> Option<BsdfSample> {
        let r = self.slab_reflectance(n.dot(wo).abs());
        let t = 1.0 - r;
        // Mitsuba: `selected_r = sample1 <= r`; `<` here so that `r = 0` never reflects.
        if u_lobe < r {
            Some(BsdfSample {
                wi: reflect(wo, n),
                weight: self.specular_reflectance,
                pdf: r,
                dirac: true,
            })
        } else {
            Some(BsdfSample {
                wi: -wo,
                weight: self.specular_transmittance,
                pdf: t,
                dirac: true,
            })
        }
    }

    fn albedo(&self, n: Vec3, wo: Vec3) -> Vec3 {
        let r = self.slab_reflectance(n.dot(wo).abs());
        self.specular_reflectance * r + self.specular_transmittance * (1.0 - r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::testing::{self, Case};
    use crate::sampling::{Purpose, Rng};

    /// Mitsuba 3.9.1 `scalar_rgb` `thindielectric` (`int_ior` as given, `ext_ior = 1`):
    /// `bs.pdf` of the reflected sample (`sample1 = 0.01`) at `wo` polar angle (degrees).
    #[allow(clippy::excessive_precision)] // Mitsuba's values as printed.
    const MITSUBA_R: &[(f32, f32, f32)] = &[
        (1.5, 0.0, 7.692308724e-02),
        (1.5, 30.0, 7.973448187e-02),
        (1.5, 60.0, 1.637675166e-01),
        (1.5, 85.0, 7.599203587e-01),
        (1.33, 0.0, 3.932970762e-02),
        (1.33, 30.0, 4.135189205e-02),
        (1.33, 60.0, 1.116498560e-01),
        (1.33, 85.0, 7.363591790e-01),
    ];

    fn sheet(eta: f32) -> ThinDielectric {
        ThinDielectric {
            eta,
            specular_reflectance: Vec3::ONE,
            specular_transmittance: Vec3::ONE,
        }
    }

    #[test]
    fn matches_mitsuba() {
        for &(eta, theta, r_ref) in MITSUBA_R {
            let lobe = sheet(eta);
            let wo = testing::dir_at(theta.to_radians(), 0.7);
            let refl = lobe.sample(Vec3::Z, wo, Vec2::ZERO, 0.01).unwrap();
            assert!(
                (refl.pdf - r_ref).abs() < 1e-6,
                "eta {eta} {theta}: {} vs {r_ref}",
                refl.pdf
            );
            assert!((refl.wi - Vec3::new(-wo.x, -wo.y, wo.z)).length() < 1e-6);
            assert_eq!(refl.weight, Vec3::ONE);
            let trans = lobe.sample(Vec3::Z, wo, Vec2::ZERO, 0.99).unwrap();
            assert!((trans.pdf - (1.0 - r_ref)).abs() < 1e-6);
            assert_eq!(trans.wi, -wo);
            assert_eq!(trans.weight, Vec3::ONE);
        }
    }

    #[test]
    fn slab_reflectance_is_the_sum_of_internal_bounces() {
        let lobe = sheet(1.5);
        for theta in [0.0f32, 45.0, 80.0] {
            let r = fresnel_dielectric(theta.to_radians().cos(), 1.5).r as f64;
            let t = 1.0 - r;
            // R + T^2 R sum_k R^(2k), summed explicitly.
            let mut series = r;
            let mut term = t * t * r;
            for _ in 0..60 {
                series += term;
                term *= r * r;
            }
            let closed = lobe.slab_reflectance(theta.to_radians().cos()) as f64;
            assert!(
                (series - closed).abs() < 1e-6,
                "{theta}: {series} vs {closed}"
            );
        }
    }

    #[test]
    fn lobe_choice_frequency_and_two_sidedness() {
        let lobe = ThinDielectric {
            eta: 1.5,
            specular_reflectance: Vec3::new(0.9, 0.5, 0.2),
            specular_transmittance: Vec3::new(0.3, 0.6, 0.8),
        };
        let n = testing::tilted_normal();
        for theta in testing::WO_THETAS {
            for side in [1.0f32, -1.0] {
                let wo = side * testing::wo_at(n, theta);
                let r = lobe.slab_reflectance(n.dot(wo).abs()) as f64;
                let mut rng = Rng::new(11, 0, 0, Purpose::Test);
                let count = 200_000;
                let (mut reflected, mut mean) = (0usize, [0.0f64; 3]);
                for _ in 0..count {
                    let s = lobe.sample(n, wo, rng.uniform2(), rng.uniform()).unwrap();
                    assert!(s.dirac && s.pdf > 0.0);
                    if n.dot(s.wi) * n.dot(wo) > 0.0 {
                        reflected += 1;
                        assert!((s.wi - reflect(wo, n)).length() < 1e-6);
                        assert_eq!(s.weight, lobe.specular_reflectance);
                        assert!((s.pdf as f64 - r).abs() < 1e-6);
                    } else {
                        assert_eq!(s.wi, -wo);
                        assert_eq!(s.weight, lobe.specular_transmittance);
                        assert!((s.pdf as f64 - (1.0 - r)).abs() < 1e-6);
                    }
                    for (c, m) in mean.iter_mut().enumerate() {
                        *m += s.weight[c] as f64 / count as f64;
                    }
                }
                // The reflected share is binomial: 5 standard errors.
                let share = reflected as f64 / count as f64;
                let se = (r * (1.0 - r) / count as f64).sqrt();
                assert!(
                    (share - r).abs() <= testing::STANDARD_ERRORS * se,
                    "theta {theta} side {side}: {share} vs {r} (se {se:.1e})"
                );
                // The mean weight estimates albedo(); its spread is |ρ - τ| sqrt(r (1 - r) / N).
                let a = lobe.albedo(n, wo);
                for (c, m) in mean.iter().enumerate() {
                    let spread = (lobe.specular_reflectance[c] - lobe.specular_transmittance[c])
                        .abs() as f64
                        * se;
                    assert!(
                        (m - a[c] as f64).abs() <= testing::STANDARD_ERRORS * spread + 1e-6,
                        "albedo {a} vs mean {mean:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn statistics() {
        // White sheet: every weight is 1, the pdf and eval vanish, albedo is 1.
        let lobe = sheet(1.5);
        let n = testing::tilted_normal();
        let cases: Vec<Case> = testing::WO_THETAS
            .iter()
            .map(|&t| Case {
                name: format!("thin dielectric wo {t}"),
                bsdf: &lobe,
                n,
                wo: testing::wo_at(n, t),
            })
            .collect();
        testing::check_cases_dirac_only(&cases);
        for t in testing::WO_THETAS {
            let a = lobe.albedo(n, testing::wo_at(n, t));
            assert!((a - Vec3::ONE).abs().max_element() < 1e-6);
        }
        // Index-matched: everything passes straight through.
        let clear = sheet(1.0);
        let wo = testing::wo_at(n, 40.0);
        let s = clear.sample(n, wo, Vec2::ZERO, 0.0).unwrap();
        assert_eq!(s.wi, -wo);
    }
}
