//! Rough conductor: a Cook–Torrance microfacet reflector with the conductor Fresnel reflectance
//! of `eta + i k`, Mitsuba 3's `roughconductor` (`src/bsdfs/roughconductor.cpp`) with
//! `sample_visible = true`:
//!
//! `f = F(wo·h) D(h) G1(wi, h) G1(wo, h) / (4 cos θi cos θo) * specular_reflectance`,
//! `h = normalize(wi + wo)`, sampled by visible normals of `wo` (pdf `D(h) G1(wo, h) / (4 cos θo)`,
//! weight `F G1(wi, h)`). One-sided: zero unless both directions are above the surface.
//! Anisotropic roughness applies along the axes of `self.frame(n)`.

use super::fresnel::fresnel_conductor;
use super::microfacet::{local_frame, reflection_albedo, Microfacet};
use super::{Bsdf, BsdfSample};
use crate::sampling::Frame;
use glam::{Vec2, Vec3};

/// A rough metal.
#[derive(Clone, Debug, PartialEq)]
pub struct RoughConductor {
    pub distribution: Microfacet,
    /// The world direction along which `alpha_u` applies, made orthogonal to the normal
    /// (the surface's `dp_du`, set per hit by [`crate::scene::Scene::bsdf`]); zero: the axes
    /// of `Frame::from_z(n)`, which suit an isotropic lobe only.
    pub tangent: Vec3,
    /// Real part of the relative index, per channel.
    pub eta: Vec3,
    /// Extinction coefficient, per channel.
    pub k: Vec3,
    /// Extra factor on the reflectance (1 for physical metals).
    pub specular_reflectance: Vec3,
}

impl RoughConductor {
    fn frame(&self, n: Vec3) -> Frame {
        local_frame(n, self.tangent)
    }

    fn fresnel(&self, cos: f32) -> Vec3 {
        self.specular_reflectance * fresnel_conductor(cos, self.eta, self.k)
    }
}

impl Bsdf for RoughConductor {
    fn eval(&self, n: Vec3, wi: Vec3, wo: Vec3) -> Vec3 {
        let frame = self.frame(n);
        let (wi, wo) = (frame.to_local(wi), frame.to_local(wo));
        if wi.z <= 0.0 || wo.z <= 0.0 {
            return Vec3::ZERO;
        }
        let h = (wi + wo).normalize();
        let d = self.distribution.d(h);
        if d == 0.0 {
            return Vec3::ZERO;
        }
        let g = self.distribution.g(wi, wo, h);
        self.fresnel(wo.dot(h)) * (d * g / (4.0 * wi.z * wo.z))
    }

    fn pdf(&self, n: Vec3, wi: Vec3, wo: Vec3) -> f32 {
        let frame = self.frame(n);
        let (wi, wo) = (frame.to_local(wi), frame.to_local(wo));
        let h = (wi + wo).normalize();
        // Mitsuba filters the cases where micro- and macro-surface disagree on the side, as
        // G1 does in eval and sample.
        if wi.z <= 0.0 || wo.z <= 0.0 || wi.dot(h) <= 0.0 || wo.dot(h) <= 0.0 {
            return 0.0;
        }
        // pdf_visible(wo, h) times the Jacobian 1 / (4 wi·h) of the reflection h -> wi.
        self.distribution.pdf_visible(wo, h) / (4.0 * wi.dot(h))
    }

    fn sample(&self, n: Vec3, wo: Vec3, u: Vec2, _u_lobe: f32) -> Option<BsdfSample> {
        let frame = self.frame(n);
        let wo_l = frame.to_local(wo);
        if wo_l.z <= 0.0 {
            return None;
        }
        let (m, pdf_m) = self.distribution.sample_visible(wo_l, u);
        let wi_l = 2.0 * wo_l.dot(m) * m - wo_l;
        if pdf_m == 0.0 || wi_l.z <= 0.0 {
            return None;
        }
        Some(BsdfSample {
            wi: frame.to_world(wi_l),
            weight: self.fresnel(wo_l.dot(m)) * self.distribution.g1(wi_l, m),
            pdf: pdf_m / (4.0 * wi_l.dot(m)),
            dirac: false,
        })
    }

    /// By a 32² Gauss–Legendre quadrature of the sampling weight (about 1e-3 absolute).
    fn albedo(&self, n: Vec3, wo: Vec3) -> Vec3 {
        let wo = self.frame(n).to_local(wo);
        reflection_albedo(&self.distribution, wo, &|c| self.fresnel(c))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::fresnel::conductor_preset;
    use crate::material::microfacet::MicrofacetKind;
    use crate::material::testing::{self, Case, Expect};

    fn lobes() -> Vec<(String, RoughConductor)> {
        let mut v = Vec::new();
        for kind in [MicrofacetKind::Beckmann, MicrofacetKind::Ggx] {
            let mut dists: Vec<Microfacet> = [0.05, 0.1, 0.3, 0.7]
                .iter()
                .map(|&a| Microfacet::isotropic(kind, a))
                .collect();
            dists.push(Microfacet::new(kind, 0.05, 0.3));
            dists.push(Microfacet::new(kind, 0.5, 0.1));
            for (i, distribution) in dists.into_iter().enumerate() {
                // Alternate a perfect reflector (the energy bound is tight) and gold.
                let material = if i % 2 == 0 { "none" } else { "Au" };
                let (eta, k) = conductor_preset(material).unwrap();
                v.push((
                    format!(
                        "{kind:?} {}x{} {material}",
                        distribution.alpha_u, distribution.alpha_v
                    ),
                    RoughConductor {
                        distribution,
                        tangent: Vec3::ZERO,
                        eta,
                        k,
                        specular_reflectance: Vec3::ONE,
                    },
                ));
            }
        }
        v
    }

    #[test]
    fn statistics() {
        let lobes = lobes();
        let mut cases = Vec::new();
        for (name, lobe) in &lobes {
            for theta in testing::ROUGH_WO_THETAS {
                let n = Vec3::Z;
                cases.push(Case {
                    name: format!("{name} wo {theta}"),
                    bsdf: lobe,
                    n,
                    wo: testing::wo_at(n, theta),
                });
            }
        }
        let n = testing::tilted_normal();
        cases.push(Case {
            name: "tilted normal".into(),
            bsdf: &lobes[3].1,
            n,
            wo: testing::wo_at(n, 50.0),
        });
        let oriented = anisotropic(0.05, 0.4, oblique_tangent(n));
        cases.push(Case {
            name: "anisotropic along a tangent".into(),
            bsdf: &oriented,
            n,
            wo: testing::wo_at(n, 60.0),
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

    /// A GGX gold lobe of roughness `alpha_u` along `tangent`.
    fn anisotropic(alpha_u: f32, alpha_v: f32, tangent: Vec3) -> RoughConductor {
        let (eta, k) = conductor_preset("Au").unwrap();
        RoughConductor {
            distribution: Microfacet::new(MicrofacetKind::Ggx, alpha_u, alpha_v),
            tangent,
            eta,
            k,
            specular_reflectance: Vec3::ONE,
        }
    }

    /// A tangent that is neither an axis of `Frame::from_z(n)` nor orthogonal to `n`, as a
    /// mesh's `dp_du` is.
    fn oblique_tangent(n: Vec3) -> Vec3 {
        let f = Frame::from_z(n);
        0.8 * f.x + 0.5 * f.y + 0.4 * n
    }

    /// The roughness follows the tangent: a quarter turn of the tangent about the normal is
    /// the lobe with `alpha_u` and `alpha_v` swapped, and it is not the same lobe.
    #[test]
    fn tangent_orients_the_roughness() {
        let n = testing::tilted_normal();
        let t = oblique_tangent(n);
        let lobe = anisotropic(0.05, 0.4, t);
        let swapped = anisotropic(0.4, 0.05, n.cross(t));
        let turned = anisotropic(0.05, 0.4, n.cross(t));
        let frame = Frame::from_z(n);
        let mut largest_change = 0.0f32;
        for (theta_o, phi_o) in [(0.3, 0.1), (0.9, 2.0), (1.2, 4.0)] {
            for (theta_i, phi_i) in [(0.2, 1.0), (0.7, 3.3), (1.1, 5.5)] {
                let wo = frame.to_world(testing::dir_at(theta_o, phi_o));
                let wi = frame.to_world(testing::dir_at(theta_i, phi_i));
                let (f, p) = (lobe.eval(n, wi, wo), lobe.pdf(n, wi, wo));
                let (fs, ps) = (swapped.eval(n, wi, wo), swapped.pdf(n, wi, wo));
                assert!(
                    (f - fs).abs().max_element() <= 1e-4 * f.max_element().max(1e-3),
                    "f {f} vs swapped {fs}"
                );
                assert!((p - ps).abs() <= 1e-4 * p.max(1e-3), "pdf {p} vs {ps}");
                let ft = turned.eval(n, wi, wo).x;
                largest_change = largest_change.max((f.x - ft).abs() / f.x.max(ft));
            }
        }
        assert!(
            largest_change > 0.5,
            "turning the tangent changed the lobe by only {largest_change}"
        );
    }

    #[test]
    fn one_sided() {
        let (_, lobe) = &lobes()[1];
        let n = Vec3::Z;
        let up = testing::wo_at(n, 30.0);
        let down = -up;
        assert_eq!(lobe.eval(n, up, down), Vec3::ZERO);
        assert_eq!(lobe.pdf(n, up, down), 0.0);
        assert!(lobe.sample(n, down, Vec2::splat(0.3), 0.5).is_none());
    }

    /// Against Mitsuba 3.9.1's `roughconductor` (see `mitsuba_reference`).
    #[test]
    fn matches_mitsuba() {
        for (kind, alpha_u, alpha_v, wo, wi, f_cos, pdf) in
            crate::material::mitsuba_reference::ROUGH_CONDUCTOR
        {
            let (eta, k) = conductor_preset("Au").unwrap();
            let lobe = RoughConductor {
                distribution: Microfacet::new(*kind, *alpha_u, *alpha_v),
                tangent: Vec3::ZERO,
                eta,
                k,
                specular_reflectance: Vec3::ONE,
            };
            let (wo, wi) = (Vec3::from(*wo).normalize(), Vec3::from(*wi).normalize());
            let f = lobe.eval(Vec3::Z, wi, wo) * wi.z;
            let p = lobe.pdf(Vec3::Z, wi, wo);
            let f_ref = Vec3::from(*f_cos);
            assert!(
                (f - f_ref).abs().max_element() <= 1e-4 * f_ref.max_element().max(1.0),
                "{kind:?} {alpha_u} {alpha_v}: f cos {f} vs Mitsuba {f_ref}"
            );
            assert!(
                (p - pdf).abs() <= 1e-4 * pdf.max(1.0),
                "pdf {p} vs Mitsuba {pdf}"
            );
        }
    }
}
