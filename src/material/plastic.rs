//! Smooth plastic: a diffuse base under a smooth dielectric coating, Mitsuba 3's `plastic`
//! (`src/bsdfs/plastic.cpp`). A Dirac specular reflection with the dielectric Fresnel
//! reflectance `F(cos θo)`, plus the diffuse light that enters, scatters, and leaves:
//!
//! `f_d = ρ / (1 - Fdr_int) / π * (1 / eta²) (1 - F(cos θi)) (1 - F(cos θo))`, with `ρ`
//! replaced by `ρ / (1 - ρ Fdr_int)` when `nonlinear` (internal scattering tints the colour).
//!
//! The renderer's samples carry one `dirac` flag, so `eval` and `pdf` hold only the diffuse
//! part; `sample` chooses the specular lobe with probability `F w_s / (F w_s + (1 - F)(1 - w_s))`
//! (`w_s` the specular sampling weight) and returns it as a Dirac sample whose pdf is that
//! probability, or a cosine-weighted diffuse sample whose pdf is the diffuse density times
//! the diffuse probability. One-sided.

use super::fresnel::{fresnel_dielectric, fresnel_diffuse_reflectance};
use super::microfacet::gauss_legendre;
use super::{Bsdf, BsdfSample};
use crate::geometry::reflect;
use crate::sampling::{cosine_hemisphere, Frame};
use glam::{Vec2, Vec3};
use std::f32::consts::FRAC_1_PI;

/// A smooth coated diffuse material.
#[derive(Clone, Debug, PartialEq)]
pub struct Plastic {
    /// Relative index `int_ior / ext_ior` (Mitsuba's default: polypropylene 1.49 in air).
    pub eta: f32,
    pub diffuse_reflectance: Vec3,
    pub specular_reflectance: Vec3,
    /// Whether internal scattering changes the diffuse colour (Mitsuba's `nonlinear`).
    pub nonlinear: bool,
    /// Mitsuba's `m_fdr_int`: the fitted diffuse reflectance of the interface from inside.
    pub fdr_int: f32,
    /// Mitsuba's `m_specular_sampling_weight`: mean specular over mean specular plus diffuse.
    pub specular_sampling_weight: f32,
    /// `1 - 2 ∫ F(μ) μ dμ` from outside (by 64-point Gauss–Legendre): the share of diffusely
    /// leaving light that gets out, for `albedo` only.
    pub diffuse_exit: f32,
}

/// Mean of the three channels, as Mitsuba's `Texture::mean` of an RGB constant.
pub(crate) fn mean(c: Vec3) -> f32 {
    (c.x + c.y + c.z) / 3.0
}

impl Plastic {
    /// Precomputes the internal reflectance and sampling weight as Mitsuba's
    /// `parameters_changed`.
    pub fn new(
        eta: f32,
        diffuse_reflectance: Vec3,
        specular_reflectance: Vec3,
        nonlinear: bool,
    ) -> Plastic {
        let (d_mean, s_mean) = (mean(diffuse_reflectance), mean(specular_reflectance));
        let (x, w) = gauss_legendre(64);
        let mut reflected = 0.0f64;
        for (x, w) in x.iter().zip(&w) {
            let mu = 0.5 * x + 0.5;
            reflected += w * mu * fresnel_dielectric(mu as f32, eta).r as f64;
        }
        Plastic {
            eta,
            diffuse_reflectance,
            specular_reflectance,
            nonlinear,
            fdr_int: fresnel_diffuse_reflectance(1.0 / eta),
            specular_sampling_weight: s_mean / (d_mean + s_mean),
            diffuse_exit: (1.0 - reflected) as f32,
        }
    }

    /// Probability of choosing the specular lobe given `cos θo` (Fresnel `f_o` there).
    fn specular_probability(&self, f_o: f32) -> f32 {
        let ps = f_o * self.specular_sampling_weight;
        let pd = (1.0 - f_o) * (1.0 - self.specular_sampling_weight);
        ps / (ps + pd)
    }

    /// `ρ / (1 - Fdr)` or `ρ / (1 - ρ Fdr)`.
    fn diffuse_albedo_under_coat(&self) -> Vec3 {
        let rho = self.diffuse_reflectance;
        let denom = if self.nonlinear {
            Vec3::ONE - rho * self.fdr_int
        } else {
            Vec3::splat(1.0 - self.fdr_int)
        };
        rho / denom
    }

    fn diffuse(&self, cos_i: f32, cos_o: f32) -> Vec3 {
        let f_i = fresnel_dielectric(cos_i, self.eta).r;
        let f_o = fresnel_dielectric(cos_o, self.eta).r;
        self.diffuse_albedo_under_coat()
            * (FRAC_1_PI / (self.eta * self.eta) * (1.0 - f_i) * (1.0 - f_o))
    }
}

impl Bsdf for Plastic {
    fn eval(&self, n: Vec3, wi: Vec3, wo: Vec3) -> Vec3 {
        let (cos_i, cos_o) = (n.dot(wi), n.dot(wo));
        if cos_i <= 0.0 || cos_o <= 0.0 {
            return Vec3::ZERO;
        }
        self.diffuse(cos_i, cos_o)
    }

    fn pdf(&self, n: Vec3, wi: Vec3, wo: Vec3) -> f32 {
        let (cos_i, cos_o) = (n.dot(wi), n.dot(wo));
        if cos_i <= 0.0 || cos_o <= 0.0 {
            return 0.0;
        }
        let f_o = fresnel_dielectric(cos_o, self.eta).r;
        cos_i * FRAC_1_PI * (1.0 - self.specular_probability(f_o))
    }

    fn sample(&self, n: Vec3, wo: Vec3, u: Vec2, u_lobe: f32) -> Option<BsdfSample> {
        let cos_o = n.dot(wo);
        if cos_o <= 0.0 {
            return None;
        }
        let f_o = fresnel_dielectric(cos_o, self.eta).r;
        let p_spec = self.specular_probability(f_o);
        if u_lobe < p_spec {
            return Some(BsdfSample {
                wi: reflect(wo, n),
                weight: self.specular_reflectance * (f_o / p_spec),
                pdf: p_spec,
                dirac: true,
            });
        }
        let local = cosine_hemisphere(u);
        if local.z <= 0.0 {
            return None;
        }
        let p_diff = 1.0 - p_spec;
        Some(BsdfSample {
            wi: Frame::from_z(n).to_world(local),
            // f cos / (cos / pi * p_diff): the cosine and 1/pi cancel.
            weight: self.diffuse(local.z, cos_o) / (FRAC_1_PI * p_diff),
            pdf: local.z * FRAC_1_PI * p_diff,
            dirac: false,
        })
    }

    fn albedo(&self, n: Vec3, wo: Vec3) -> Vec3 {
        let cos_o = n.dot(wo);
        if cos_o <= 0.0 {
            return Vec3::ZERO;
        }
        let f_o = fresnel_dielectric(cos_o, self.eta).r;
        self.specular_reflectance * f_o
            + self.diffuse_albedo_under_coat()
                * ((1.0 - f_o) * self.diffuse_exit / (self.eta * self.eta))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::testing::{self, Case, Expect};

    #[test]
    fn statistics() {
        let lobes = [
            Plastic::new(1.5, Vec3::new(0.8, 0.4, 0.1), Vec3::ONE, false),
            Plastic::new(1.49, Vec3::splat(0.5), Vec3::ONE, true),
            Plastic::new(1.9, Vec3::new(0.2, 0.9, 0.6), Vec3::splat(0.5), false),
        ];
        let mut cases = Vec::new();
        for (i, lobe) in lobes.iter().enumerate() {
            for theta in testing::WO_THETAS {
                let n = if i == 2 {
                    testing::tilted_normal()
                } else {
                    Vec3::Z
                };
                cases.push(Case {
                    name: format!("plastic {i} wo {theta}"),
                    bsdf: lobe,
                    n,
                    wo: testing::wo_at(n, theta),
                });
            }
        }
        testing::check_cases(
            &cases,
            Expect {
                reciprocal: true,
                energy_conserving: true,
                albedo_tol: 1e-4,
            },
        );
    }

    #[test]
    fn matches_mitsuba() {
        for (nonlinear, wo, wi, f_cos, pdf) in crate::material::mitsuba_reference::PLASTIC {
            let lobe = Plastic::new(1.5, Vec3::new(0.8, 0.4, 0.1), Vec3::ONE, *nonlinear);
            let (wo, wi) = (Vec3::from(*wo).normalize(), Vec3::from(*wi).normalize());
            let f = lobe.eval(Vec3::Z, wi, wo) * wi.z;
            let p = lobe.pdf(Vec3::Z, wi, wo);
            let f_ref = Vec3::from(*f_cos);
            assert!(
                (f - f_ref).abs().max_element() <= 1e-5 * f_ref.max_element().max(1.0),
                "f cos {f} vs Mitsuba {f_ref}"
            );
            assert!(
                (p - pdf).abs() <= 1e-5 * pdf.max(1.0),
                "pdf {p} vs Mitsuba {pdf}"
            );
        }
    }

    #[test]
    fn specular_sample_is_the_mirror_with_fresnel_weight() {
        let lobe = Plastic::new(1.5, Vec3::splat(0.5), Vec3::ONE, false);
        let wo = testing::wo_at(Vec3::Z, 60.0);
        let s = lobe.sample(Vec3::Z, wo, Vec2::splat(0.5), 0.0).unwrap();
        assert!(s.dirac);
        assert!((s.wi - Vec3::new(-wo.x, -wo.y, wo.z)).length() < 1e-6);
        let f = fresnel_dielectric(wo.z, 1.5).r;
        assert!((s.weight * s.pdf - Vec3::splat(f)).abs().max_element() < 1e-6);
        assert!(lobe.sample(Vec3::Z, -wo, Vec2::splat(0.5), 0.0).is_none());
    }
}
