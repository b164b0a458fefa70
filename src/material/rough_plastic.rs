//! Rough plastic: a diffuse base under a rough dielectric coating, Mitsuba 3's `roughplastic`
//! (`src/bsdfs/roughplastic.cpp`, `sample_visible = true`, isotropic roughness only as there):
//!
//! `f = F(wo·h) D G / (4 cos θi cos θo) * specular_reflectance`
//! `  + ρ' / π * (1 / eta²) T(cos θi) T(cos θo)`,
//!
//! `T` the rough interface's directional transmittance (Mitsuba's `eval_transmittance`,
//! tabulated at 64 cosines and interpolated linearly), `ρ' = ρ / (1 - Fdr)` or, when
//! `nonlinear`, `ρ / (1 - ρ Fdr)`, with `Fdr` the internal reflectance
//! `2 ∫ R_int(μ) μ dμ` (Mitsuba's `m_internal_reflectance`, the mean over the same 64 cosines
//! of `eval_reflectance` with `1 / eta`). The specular lobe is chosen with probability
//! `(1 - T(cos θo)) w_s` against `T(cos θo) (1 - w_s)` (`w_s` the specular sampling weight);
//! `pdf` is the mixture of the visible-normal and cosine densities. One-sided.

use super::fresnel::fresnel_dielectric;
use super::microfacet::{
    eval_reflectance, eval_transmittance, reflection_albedo, Microfacet, MicrofacetKind,
};
use super::plastic::mean;
use super::{Bsdf, BsdfSample};
use crate::sampling::{cosine_hemisphere, Frame};
use glam::{Vec2, Vec3};
use std::f32::consts::FRAC_1_PI;

/// Cosines at which the external transmittance is tabulated (`MI_ROUGH_TRANSMITTANCE_RES`).
pub const TRANSMITTANCE_RES: usize = 64;

/// A rough coated diffuse material.
#[derive(Clone, Debug, PartialEq)]
pub struct RoughPlastic {
    /// Isotropic distribution of the coating (`alpha_u == alpha_v`).
    pub distribution: Microfacet,
    /// Relative index `int_ior / ext_ior`.
    pub eta: f32,
    pub diffuse_reflectance: Vec3,
    pub specular_reflectance: Vec3,
    /// Whether internal scattering changes the diffuse colour (Mitsuba's `nonlinear`).
    pub nonlinear: bool,
    /// Mitsuba's `m_specular_sampling_weight`.
    pub specular_sampling_weight: f32,
    /// Mitsuba's `m_internal_reflectance`.
    pub internal_reflectance: f32,
    /// Mitsuba's `m_external_transmittance`: `T(μ)` at `μ = max(1e-6, i / 63)`.
    /// Shared: a textured plastic is copied at every hit.
    pub external_transmittance: std::sync::Arc<[f32]>,
}

impl RoughPlastic {
    /// Precomputes the transmittance table, internal reflectance and sampling weight as
    /// Mitsuba's `parameters_changed` (64 quadratures of 32² and 64 of 128² normals: a few
    /// milliseconds, once per material).
    pub fn new(
        kind: MicrofacetKind,
        alpha: f32,
        eta: f32,
        diffuse_reflectance: Vec3,
        specular_reflectance: Vec3,
        nonlinear: bool,
    ) -> RoughPlastic {
        let distribution = Microfacet::isotropic(kind, alpha);
        // Each cosine is a 32² and a 128² quadrature: in parallel, a scene's materials load
        // in a fraction of the time.
        use rayon::prelude::*;
        let (external_transmittance, internal): (Vec<f32>, Vec<f64>) = (0..TRANSMITTANCE_RES)
            .into_par_iter()
            .map(|i| {
                let mu = (i as f32 / (TRANSMITTANCE_RES - 1) as f32).max(1e-6);
                let wi = Vec3::new((1.0 - mu * mu).sqrt(), 0.0, mu);
                (
                    eval_transmittance(&distribution, wi, eta),
                    (eval_reflectance(&distribution, wi, 1.0 / eta) * mu) as f64,
                )
            })
            .unzip();
        // Summed in index order, as a sequential loop would: the table is the same for any
        // thread count.
        let internal: f64 = internal.iter().sum();
        let (d_mean, s_mean) = (mean(diffuse_reflectance), mean(specular_reflectance));
        RoughPlastic {
            distribution,
            eta,
            diffuse_reflectance,
            specular_reflectance,
            nonlinear,
            specular_sampling_weight: s_mean / (d_mean + s_mean),
            internal_reflectance: (2.0 * internal / TRANSMITTANCE_RES as f64) as f32,
            external_transmittance: external_transmittance.into(),
        }
    }

    /// `T(μ)` by linear interpolation in the table (Mitsuba's `lerp_gather`).
    pub fn transmittance(&self, mu: f32) -> f32 {
        let x = mu * (TRANSMITTANCE_RES - 1) as f32;
        let i = (x.max(0.0) as usize).min(TRANSMITTANCE_RES - 2);
        let t = x - i as f32;
        let (v0, v1) = (
            self.external_transmittance[i],
            self.external_transmittance[i + 1],
        );
        v0 + (v1 - v0) * t
    }

    fn specular_probability(&self, cos_o: f32) -> f32 {
        let t_o = self.transmittance(cos_o);
        let ps = (1.0 - t_o) * self.specular_sampling_weight;
        let pd = t_o * (1.0 - self.specular_sampling_weight);
        ps / (ps + pd)
    }

    fn diffuse_under_coat(&self) -> Vec3 {
        let rho = self.diffuse_reflectance;
        let denom = if self.nonlinear {
            Vec3::ONE - rho * self.internal_reflectance
        } else {
            Vec3::splat(1.0 - self.internal_reflectance)
        };
        rho / denom
    }

    /// `f` in the local frame, both directions above.
    fn eval_local(&self, wi: Vec3, wo: Vec3) -> Vec3 {
        let h = (wi + wo).normalize();
        let d = self.distribution.d(h);
        let f = fresnel_dielectric(wo.dot(h), self.eta).r;
        let g = self.distribution.g(wi, wo, h);
        let spec = self.specular_reflectance * (f * d * g / (4.0 * wi.z * wo.z));
        spec + self.diffuse_local(wi, wo)
    }

    /// The diffuse base seen through the coat, `rho' T(wi) T(wo) / (pi eta^2)` (local frame,
    /// both directions above the surface).
    fn diffuse_local(&self, wi: Vec3, wo: Vec3) -> Vec3 {
        self.diffuse_under_coat()
            * (FRAC_1_PI / (self.eta * self.eta)
                * self.transmittance(wi.z)
                * self.transmittance(wo.z))
    }

    /// The diffuse part of `eval`: the lobe without its microfacet coat (what the VPL
    /// methods carry; the coat is path traced).
    pub fn eval_diffuse(&self, n: Vec3, wi: Vec3, wo: Vec3) -> Vec3 {
        let frame = Frame::from_z(n);
        let (wi, wo) = (frame.to_local(wi), frame.to_local(wo));
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Vec3::ZERO;
        }
        self.diffuse_local(wi, wo)
    }

    fn pdf_local(&self, wi: Vec3, wo: Vec3) -> f32 {
        let ps = self.specular_probability(wo.z);
        let h = (wi + wo).normalize();
        let spec = self.distribution.d(h) * self.distribution.g1(wo, h) / (4.0 * wo.z);
        ps * spec + (1.0 - ps) * wi.z * FRAC_1_PI
    }
}

impl Bsdf for RoughPlastic {
    fn eval(&self, n: Vec3, wi: Vec3, wo: Vec3) -> Vec3 {
        let frame = Frame::from_z(n);
        let (wi, wo) = (frame.to_local(wi), frame.to_local(wo));
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Vec3::ZERO;
        }
        self.eval_local(wi, wo)
    }

    fn pdf(&self, n: Vec3, wi: Vec3, wo: Vec3) -> f32 {
        let frame = Frame::from_z(n);
        let (wi, wo) = (frame.to_local(wi), frame.to_local(wo));
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return 0.0;
        }
        self.pdf_local(wi, wo)
    }

    fn sample(&self, n: Vec3, wo: Vec3, u: Vec2, u_lobe: f32) -> Option<BsdfSample> {
        let frame = Frame::from_z(n);
        let wo_l = frame.to_local(wo);
        if wo_l.z <= 0.0 {
            return None;
        }
        let wi_l = if u_lobe < self.specular_probability(wo_l.z) {
            let (m, _) = self.distribution.sample_visible(wo_l, u);
            2.0 * wo_l.dot(m) * m - wo_l
        } else {
            cosine_hemisphere(u)
        };
        if wi_l.z <= 0.0 {
            return None;
        }
        let pdf = self.pdf_local(wi_l, wo_l);
        if pdf <= 0.0 {
            return None;
        }
        Some(BsdfSample {
            wi: frame.to_world(wi_l),
            weight: self.eval_local(wi_l, wo_l) * wi_l.z / pdf,
            pdf,
            dirac: false,
        })
    }

    /// Specular part by [`reflection_albedo`] (about 1e-3), diffuse part exactly for the
    /// piecewise-linear transmittance.
    fn albedo(&self, n: Vec3, wo: Vec3) -> Vec3 {
        let wo = Frame::from_z(n).to_local(wo);
        if wo.z <= 0.0 {
            return Vec3::ZERO;
        }
        let spec = reflection_albedo(&self.distribution, wo, &|c| {
            self.specular_reflectance * fresnel_dielectric(c, self.eta).r
        });
        // ∫ T(μ) 2μ dμ over the linear pieces (exact for linear T times μ: Simpson).
        let mut t_mean = 0.0f64;
        let h = 1.0 / (TRANSMITTANCE_RES - 1) as f64;
        for i in 0..TRANSMITTANCE_RES - 1 {
            let (a, b) = (i as f64 * h, (i + 1) as f64 * h);
            let m = 0.5 * (a + b);
            let g = |mu: f64| 2.0 * mu * self.transmittance(mu as f32) as f64;
            t_mean += (b - a) / 6.0 * (g(a) + 4.0 * g(m) + g(b));
        }
        let diff = self.diffuse_under_coat()
            * (self.transmittance(wo.z) * t_mean as f32 / (self.eta * self.eta));
        spec + diff
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::testing::{self, Case, Expect};

    #[test]
    fn statistics() {
        let mut lobes = Vec::new();
        for kind in [MicrofacetKind::Beckmann, MicrofacetKind::Ggx] {
            for (i, alpha) in [0.05, 0.1, 0.3, 0.7].into_iter().enumerate() {
                let rho = [Vec3::new(0.8, 0.4, 0.1), Vec3::splat(0.95)][i % 2];
                lobes.push((
                    format!("{kind:?} {alpha} nonlinear {}", i % 2 == 1),
                    RoughPlastic::new(kind, alpha, 1.5, rho, Vec3::ONE, i % 2 == 1),
                ));
            }
        }
        let mut cases = Vec::new();
        for (name, lobe) in &lobes {
            for theta in testing::ROUGH_WO_THETAS {
                cases.push(Case {
                    name: format!("{name} wo {theta}"),
                    bsdf: lobe,
                    n: Vec3::Z,
                    wo: testing::wo_at(Vec3::Z, theta),
                });
            }
        }
        let n = testing::tilted_normal();
        cases.push(Case {
            name: "tilted".into(),
            bsdf: &lobes[6].1,
            n,
            wo: testing::wo_at(n, 30.0),
        });
        testing::check_cases(
            &cases,
            Expect {
                reciprocal: true,
                energy_conserving: true,
                albedo_tol: 5e-3,
            },
        );
    }

    #[test]
    fn matches_mitsuba() {
        for (kind, alpha, nonlinear, wo, wi, f_cos, pdf) in
            crate::material::mitsuba_reference::ROUGH_PLASTIC
        {
            let lobe = RoughPlastic::new(
                *kind,
                *alpha,
                1.5,
                Vec3::new(0.8, 0.4, 0.1),
                Vec3::ONE,
                *nonlinear,
            );
            let (wo, wi) = (Vec3::from(*wo).normalize(), Vec3::from(*wi).normalize());
            let f = lobe.eval(Vec3::Z, wi, wo) * wi.z;
            let p = lobe.pdf(Vec3::Z, wi, wo);
            let f_ref = Vec3::from(*f_cos);
            assert!(
                (f - f_ref).abs().max_element() <= 2e-4 * f_ref.max_element().max(1.0),
                "{kind:?} {alpha} {nonlinear}: f cos {f} vs Mitsuba {f_ref}"
            );
            assert!(
                (p - pdf).abs() <= 2e-4 * pdf.max(1.0),
                "pdf {p} vs Mitsuba {pdf}"
            );
        }
    }
}
