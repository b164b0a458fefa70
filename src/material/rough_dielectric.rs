//! Rough dielectric: a microfacet interface between two dielectrics that both reflects and
//! refracts, Mitsuba 3's `roughdielectric` (`src/bsdfs/roughdielectric.cpp`, after Walter et
//! al. 2007) with `sample_visible = true`, in radiance mode.
//!
//! The normal points outside; `eta` is the index inside over the index outside. Seen from `wo`,
//! the relative index across the interface is `η = eta` if `wo` is outside and `1 / eta` if it
//! is inside. With `h` the microfacet normal turned to the side of `n`:
//!
//! * reflection (`wi` on the side of `wo`), `h = normalize(wi + wo)`:
//!   `f = Ks F(wo·h) D(h) G(wi, wo, h) / (4 |cos θi| |cos θo|)`;
//! * refraction, `h = ±normalize(wo + η wi)`:
//!   `f = Kt (1 - F) D G |wo·h| |wi·h| / (|cos θi| |cos θo| (wo·h + η wi·h)²)`.
//!
//! The refraction lobe is Walter's `η² (1 - F) D G ...` times Mitsuba's radiance-mode factor
//! `1 / η²` (radiance is compressed into a smaller solid angle on entering a denser medium),
//! so the two cancel in `f`; they remain apart in `sample`, whose pdf carries the Jacobian's
//! `η²` and whose weight the factor `1 / η²`. Hence `f(wi, wo) / η(wo)² = f(wo, wi) / η(wi)²`,
//! `η(v)` the absolute index on the side of `v`: a pair crossing the interface is not
//! symmetric, and the sample weight from outside into glass is about `1 / eta²`.
//!
//! Unlike wisp's smooth [`super::Dielectric`], which leaves the factor out (paths in air,
//! the VPL methods' symmetry), this lobe has it as Mitsuba has, so that a path that ends
//! inside the medium (a camera under water) is as bright as Mitsuba's; through a closed object
//! in air the two conventions agree, the factors of entering and leaving cancelling.
//!
//! Sampling: a normal visible from `wo` (turned above the surface), then reflection with
//! probability `F(wo·h)` and refraction otherwise, as Mitsuba; a direction that lands on the
//! wrong side of the macro-surface (a zero `G1`) is no sample (Mitsuba gives it weight 0).

use super::fresnel::fresnel_dielectric;
use super::microfacet::{eval_reflectance, eval_transmittance, local_frame, Microfacet};
use super::{Bsdf, BsdfSample};
use crate::sampling::Frame;
use glam::{Vec2, Vec3};

/// A rough glass interface.
#[derive(Clone, Debug, PartialEq)]
pub struct RoughDielectric {
    /// The microfacet distribution.
    pub distribution: Microfacet,
    /// The world direction along which `alpha_u` applies (see [`super::RoughConductor`]).
    pub tangent: Vec3,
    /// Index inside over index outside (`int_ior / ext_ior`).
    pub eta: f32,
    /// Factor on the reflected lobe (1 for physical glass).
    pub specular_reflectance: Vec3,
    /// Factor on the refracted lobe (1 for physical glass).
    pub specular_transmittance: Vec3,
}

impl RoughDielectric {
    fn frame(&self, n: Vec3) -> Frame {
        local_frame(n, self.tangent)
    }

    /// The relative index seen from a direction of cosine `cos` with the normal (`η` above).
    #[inline]
    fn eta_from(&self, cos: f32) -> f32 {
        if cos > 0.0 {
            self.eta
        } else {
            1.0 / self.eta
        }
    }

    /// The microfacet normal that takes `wo` to `wi` (local), turned to the side of the
    /// normal, and whether the pair is a reflection; `None` where it is not defined.
    #[inline]
    fn half_vector(&self, wi: Vec3, wo: Vec3) -> Option<(Vec3, bool)> {
        let reflect = wi.z * wo.z > 0.0;
        let scale = if reflect { 1.0 } else { self.eta_from(wo.z) };
        let h = (wo + wi * scale).normalize();
        if !h.is_finite() {
            return None;
        }
        Some((if h.z < 0.0 { -h } else { h }, reflect))
    }
}

impl Bsdf for RoughDielectric {
    fn eval(&self, n: Vec3, wi: Vec3, wo: Vec3) -> Vec3 {
        let frame = self.frame(n);
        let (wi, wo) = (frame.to_local(wi), frame.to_local(wo));
        if wo.z == 0.0 || wi.z == 0.0 {
            return Vec3::ZERO;
        }
        let Some((h, reflect)) = self.half_vector(wi, wo) else {
            return Vec3::ZERO;
        };
        let d = self.distribution.d(h);
        if d == 0.0 {
            return Vec3::ZERO;
        }
        // G1 is zero where the micro- and macro-surface disagree on a direction's side.
        let g = self.distribution.g(wi, wo, h);
        let fresnel = fresnel_dielectric(wo.dot(h), self.eta).r;
        let cos_io = (wi.z * wo.z).abs();
        if reflect {
            self.specular_reflectance * (fresnel * d * g / (4.0 * cos_io))
        } else {
            let eta = self.eta_from(wo.z);
            let (o_h, i_h) = (wo.dot(h), wi.dot(h));
            let denom = o_h + eta * i_h;
            // Walter's eta² and the radiance-mode 1 / eta², kept apart as in the module
            // documentation (they cancel).
            let radiance_scale = 1.0 / (eta * eta);
            let value = radiance_scale * (1.0 - fresnel) * d * g * eta * eta * (o_h * i_h).abs()
                / (cos_io * denom * denom);
            self.specular_transmittance * value
        }
    }

    fn pdf(&self, n: Vec3, wi: Vec3, wo: Vec3) -> f32 {
        let frame = self.frame(n);
        let (wi, wo) = (frame.to_local(wi), frame.to_local(wo));
        if wo.z == 0.0 {
            return 0.0;
        }
        let Some((h, reflect)) = self.half_vector(wi, wo) else {
            return 0.0;
        };
        let (o_h, i_h) = (wo.dot(h), wi.dot(h));
        // The side filter of G1 in eval and sample, as Mitsuba replicates it here.
        if o_h * wo.z <= 0.0 || i_h * wi.z <= 0.0 {
            return 0.0;
        }
        let fresnel = fresnel_dielectric(o_h, self.eta).r;
        let (lobe, dh_dwi) = if reflect {
            (fresnel, 1.0 / (4.0 * i_h))
        } else {
            let eta = self.eta_from(wo.z);
            let denom = o_h + eta * i_h;
            (1.0 - fresnel, eta * eta * i_h / (denom * denom))
        };
        let wo_up = if wo.z < 0.0 { -wo } else { wo };
        self.distribution.pdf_visible(wo_up, h) * lobe * dh_dwi.abs()
    }

    fn sample(&self, n: Vec3, wo: Vec3, u: Vec2, u_lobe: f32) -> Option<BsdfSample> {
        let frame = self.frame(n);
        let wo_l = frame.to_local(wo);
        if wo_l.z == 0.0 {
            return None;
        }
        let wo_up = if wo_l.z < 0.0 { -wo_l } else { wo_l };
        let (h, pdf_h) = self.distribution.sample_visible(wo_up, u);
        if pdf_h == 0.0 {
            return None;
        }
        let fr = fresnel_dielectric(wo_l.dot(h), self.eta);
        // `<` rather than Mitsuba's `<=`: an index-matched interface (F = 0) never picks the
        // reflection of probability zero.
        let (wi_l, weight, pdf) = if u_lobe < fr.r {
            let wi_l = 2.0 * wo_l.dot(h) * h - wo_l;
            let dh_dwi = 1.0 / (4.0 * wi_l.dot(h));
            (wi_l, self.specular_reflectance, pdf_h * fr.r * dh_dwi.abs())
        } else {
            let wi_l = fr.refract(wo_l, h);
            let eta = fr.eta_it;
            let denom = wo_l.dot(h) + eta * wi_l.dot(h);
            let dh_dwi = eta * eta * wi_l.dot(h) / (denom * denom);
            // Radiance mode: the solid angle compression of the crossing, 1 / eta².
            let scale = fr.eta_ti * fr.eta_ti;
            (
                wi_l,
                self.specular_transmittance * scale,
                pdf_h * (1.0 - fr.r) * dh_dwi.abs(),
            )
        };
        let g1 = self.distribution.g1(wi_l, h);
        if g1 == 0.0 {
            return None;
        }
        Some(BsdfSample {
            wi: frame.to_world(wi_l),
            weight: weight * g1,
            pdf,
            dirac: false,
        })
    }

    /// The mean sampling weight, `Ks R + Kt T / η²` with Mitsuba's quadratures of the
    /// interface's reflectance `R` and transmittance `T` over visible normals (32² nodes from
    /// outside, 128² from inside: about 1e-3 absolute).
    fn albedo(&self, n: Vec3, wo: Vec3) -> Vec3 {
        let wo = self.frame(n).to_local(wo);
        if wo.z == 0.0 {
            return Vec3::ZERO;
        }
        let eta = self.eta_from(wo.z);
        let wo_up = if wo.z < 0.0 { -wo } else { wo };
        let r = eval_reflectance(&self.distribution, wo_up, eta);
        let t = eval_transmittance(&self.distribution, wo_up, eta);
        self.specular_reflectance * r + self.specular_transmittance * (t / (eta * eta))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::microfacet::MicrofacetKind;
    use crate::material::testing::{self, Case, Expect, STANDARD_ERRORS};
    use crate::sampling::{Purpose, Rng};

    const ETA: f32 = 1.5;

    fn lobe(kind: MicrofacetKind, alpha: f32) -> RoughDielectric {
        RoughDielectric {
            distribution: Microfacet::isotropic(kind, alpha),
            tangent: Vec3::ZERO,
            eta: ETA,
            specular_reflectance: Vec3::ONE,
            specular_transmittance: Vec3::ONE,
        }
    }

    fn lobes() -> Vec<(String, RoughDielectric)> {
        let mut v = Vec::new();
        for kind in [MicrofacetKind::Beckmann, MicrofacetKind::Ggx] {
            for alpha in [0.1, 0.3, 0.7] {
                v.push((format!("{kind:?} {alpha}"), lobe(kind, alpha)));
            }
        }
        // Coloured lobes, so that a factor on the wrong lobe shows, and an index below 1
        // (glass outside, air inside).
        let mut coloured = lobe(MicrofacetKind::Ggx, 0.2);
        coloured.specular_reflectance = Vec3::new(0.9, 0.6, 0.3);
        coloured.specular_transmittance = Vec3::new(0.2, 0.5, 0.8);
        v.push(("Ggx 0.2 coloured".into(), coloured));
        let mut bubble = lobe(MicrofacetKind::Beckmann, 0.2);
        bubble.eta = 1.0 / ETA;
        v.push(("Beckmann 0.2 eta 1/1.5".into(), bubble));
        v
    }

    /// The absolute index on the side of `v` (air outside, `eta` inside).
    fn index(lobe: &RoughDielectric, n: Vec3, v: Vec3) -> f32 {
        if n.dot(v) > 0.0 {
            1.0
        } else {
            lobe.eta
        }
    }

    /// Chi-square of `sample` against `pdf` over the whole sphere, the pdf's integral against
    /// the share of samples, the mean weight against the quadrature of `f cos` and against
    /// `albedo`, reflection's reciprocity; seen from outside and from inside. From outside the
    /// weights stay below 1 (refraction into glass divides radiance by eta²); from inside
    /// they do not, so energy is checked by `white_furnace` instead.
    #[test]
    fn statistics() {
        let lobes = lobes();
        for kind in [MicrofacetKind::Beckmann, MicrofacetKind::Ggx] {
            // Cases where light enters the denser side (weights below 1), and the others.
            let (mut conserving, mut other) = (Vec::new(), Vec::new());
            for (name, lobe) in lobes.iter().filter(|l| l.1.distribution.kind == kind) {
                for inside in [false, true] {
                    let list = if (lobe.eta > 1.0) != inside {
                        &mut conserving
                    } else {
                        &mut other
                    };
                    let mut push = |name: String, n: Vec3, theta: f32| {
                        let wo = testing::wo_at(n, theta);
                        list.push(Case {
                            name: format!("{name} wo {theta} inside {inside}"),
                            bsdf: lobe,
                            n,
                            wo: if inside { -wo } else { wo },
                        });
                    };
                    for theta in testing::ROUGH_WO_THETAS {
                        push(name.clone(), Vec3::Z, theta);
                    }
                    if name.contains("coloured") {
                        push(format!("{name} tilted"), testing::tilted_normal(), 50.0);
                    }
                }
            }
            // Mitsuba's rational Beckmann G1 is within 0.35 % of the exact one.
            let g1_rel_err = match kind {
                MicrofacetKind::Beckmann => 3.5e-3,
                MicrofacetKind::Ggx => 0.0,
            };
            for (cases, energy_conserving) in [(conserving, true), (other, false)] {
                testing::check_cases_with_g1_error(
                    &cases,
                    Expect {
                        reciprocal: true,
                        energy_conserving,
                        albedo_tol: 5e-3,
                    },
                    g1_rel_err,
                );
            }
        }
    }

    /// `f(wi, wo) / η(wo)² = f(wo, wi) / η(wi)²`, `η(v)` the index on the side of `v`: the
    /// symmetric kernel `(1 - F) D G |wo·h| |wi·h| / (|cos θi| |cos θo| (η_o wo·h + η_i
    /// wi·h)²)` times the radiance-mode `η_o²` (module documentation). For a pair that
    /// crosses the interface the plain symmetry fails by `eta²`, which is checked too, so the
    /// pairs do reach the refraction lobe.
    #[test]
    fn generalized_reciprocity() {
        let mut rng = Rng::new(11, 0, 0, Purpose::Test);
        for (name, lobe) in lobes() {
            let n = Vec3::Z;
            let mut crossing = 0;
            for _ in 0..20_000 {
                let a = testing::dir_at(rng.uniform() * std::f32::consts::PI, rng.uniform() * 6.3);
                let b = testing::dir_at(rng.uniform() * std::f32::consts::PI, rng.uniform() * 6.3);
                if a.z.abs() < 1e-2 || b.z.abs() < 1e-2 {
                    continue;
                }
                let (ea, eb) = (index(&lobe, n, a), index(&lobe, n, b));
                let fab = lobe.eval(n, a, b) / (eb * eb);
                let fba = lobe.eval(n, b, a) / (ea * ea);
                // f32 rounding of the half vector, amplified in the steep tails of D.
                let tol = 2e-3 * fab.abs().max(fba.abs()) + Vec3::splat(1e-5);
                assert!(
                    !(fab - fba).abs().cmpgt(tol).any(),
                    "{name}: f({a}, {b}) / η(b)² = {fab} but f({b}, {a}) / η(a)² = {fba}"
                );
                if a.z * b.z < 0.0 && fab.max_element() > 1e-3 {
                    crossing += 1;
                    let plain = lobe.eval(n, a, b) - lobe.eval(n, b, a);
                    assert!(
                        plain.abs().max_element() > 0.1 * fab.max_element(),
                        "{name}: a crossing pair is plainly symmetric"
                    );
                }
            }
            assert!(crossing > 100, "{name}: {crossing} crossing pairs");
        }
    }

    /// White furnace in energy: with white factors, the energy scattered from `wo`,
    /// `∫ f cos` over reflection plus `∫ f cos (η(wi)/η(wo))²` over refraction (the radiance
    /// factor undone), is at most 1 and, at low roughness, within the loss of single
    /// scattering of 1. The quadrature is compared with the mean of the sampled weights
    /// scaled alike, and with Mitsuba's interface integrals `R + T` (over visible normals).
    #[test]
    fn white_furnace() {
        for kind in [MicrofacetKind::Beckmann, MicrofacetKind::Ggx] {
            for alpha in [0.1, 0.5] {
                let lobe = lobe(kind, alpha);
                for inside in [false, true] {
                    for theta in [0.0, 40.0, 70.0] {
                        let n = Vec3::Z;
                        let wo = testing::wo_at(n, theta);
                        let wo = if inside { -wo } else { wo };
                        let eo = index(&lobe, n, wo);
                        let energy = |wi: Vec3| {
                            let ei = index(&lobe, n, wi);
                            let s = ((ei / eo) * (ei / eo)) as f64;
                            (lobe.eval(n, wi, wo).x * wi.z.abs()) as f64 * s
                        };
                        let quad = testing::integrate_sphere(&|w| [energy(w), 0.0, 0.0, 0.0])[0];
                        let mut rng = Rng::new(5, theta as u64, inside as u64, Purpose::Test);
                        let samples = 200_000;
                        let (mut sum, mut sum2) = (0.0f64, 0.0f64);
                        for _ in 0..samples {
                            if let Some(s) = lobe.sample(n, wo, rng.uniform2(), rng.uniform()) {
                                let ei = index(&lobe, n, s.wi);
                                let e = (s.weight.x * (ei / eo) * (ei / eo)) as f64;
                                sum += e;
                                sum2 += e * e;
                            }
                        }
                        let mean = sum / samples as f64;
                        let se = ((sum2 / samples as f64 - mean * mean).max(0.0) / samples as f64)
                            .sqrt();
                        let name = format!("{kind:?} {alpha} wo {theta} inside {inside}");
                        let tol = testing::QUADRATURE_TOL;
                        assert!(quad <= 1.0 + tol, "{name}: energy {quad} > 1");
                        assert!(
                            (mean - quad).abs() <= STANDARD_ERRORS * se + tol,
                            "{name}: sampled {mean} ± {se} but quadrature {quad}"
                        );
                        let (eta, wo_up) = if inside {
                            (1.0 / lobe.eta, -wo)
                        } else {
                            (lobe.eta, wo)
                        };
                        let rt = (eval_reflectance(&lobe.distribution, wo_up, eta)
                            + eval_transmittance(&lobe.distribution, wo_up, eta))
                            as f64;
                        assert!(
                            (rt - quad).abs() <= 5e-3,
                            "{name}: R + T = {rt} but quadrature {quad}"
                        );
                        // What single scattering loses (G1 < 1) at alpha 0.1, at most: from
                        // outside 0.3 % for Beckmann and 1.9 % for GGX (longer tails); from
                        // inside, where the microfacets' total internal reflection sends light
                        // back into the surface, 0.7 % and 6.1 % (at 70 degrees). At 0.5 the
                        // loss reaches 22 %, so only the bound above applies there.
                        if alpha < 0.2 {
                            let floor = if inside { 0.93 } else { 0.98 };
                            assert!(quad >= floor, "{name}: energy {quad}");
                        }
                    }
                }
            }
        }
    }

    /// Seen from inside beyond the critical angle, a smooth-ish interface reflects nearly
    /// everything: the samples that go out are few.
    #[test]
    fn total_internal_reflection_from_inside() {
        let lobe = lobe(MicrofacetKind::Ggx, 0.05);
        let n = Vec3::Z;
        let wo = -testing::wo_at(n, 60.0);
        let mut rng = Rng::new(3, 0, 0, Purpose::Test);
        let mut out = 0;
        for _ in 0..10_000 {
            if let Some(s) = lobe.sample(n, wo, rng.uniform2(), rng.uniform()) {
                assert!(s.wi.is_finite() && s.pdf > 0.0);
                out += (s.wi.z > 0.0) as u32;
            }
        }
        assert!(
            out < 100,
            "{out} of 10000 samples left through the interface"
        );
    }

    /// Against Mitsuba 3.9.1's `roughdielectric` (see `mitsuba_reference`): reflection,
    /// refraction, from outside and from inside, eta above and below 1.
    #[test]
    fn matches_mitsuba() {
        let rows = crate::material::mitsuba_reference::ROUGH_DIELECTRIC;
        let (mut transmitted, mut inside) = (0, 0);
        for (kind, alpha, int_ior, ext_ior, wo, wi, f_cos, pdf) in rows {
            let lobe = RoughDielectric {
                distribution: Microfacet::isotropic(*kind, *alpha),
                tangent: Vec3::ZERO,
                eta: int_ior / ext_ior,
                specular_reflectance: Vec3::new(0.9, 0.6, 0.3),
                specular_transmittance: Vec3::new(0.2, 0.5, 0.8),
            };
            let (wo, wi) = (Vec3::from(*wo).normalize(), Vec3::from(*wi).normalize());
            let f = lobe.eval(Vec3::Z, wi, wo) * wi.z.abs();
            let p = lobe.pdf(Vec3::Z, wi, wo);
            let f_ref = Vec3::from(*f_cos);
            let what = format!("{kind:?} {alpha} {int_ior}/{ext_ior} wo {wo} wi {wi}");
            assert!(
                (f - f_ref).abs().max_element() <= 1e-4 * f_ref.max_element().max(1.0),
                "{what}: f cos {f} vs Mitsuba {f_ref}"
            );
            assert!(
                (p - pdf).abs() <= 1e-4 * pdf.max(1.0),
                "{what}: pdf {p} vs Mitsuba {pdf}"
            );
            transmitted += (wi.z * wo.z < 0.0 && *pdf > 0.0) as u32;
            inside += (wo.z < 0.0 && *pdf > 0.0) as u32;
        }
        assert!(transmitted >= 8 && inside >= 8, "{transmitted} {inside}");
    }

    /// Through [`crate::material::Material`] the normal is not turned towards `wo` (it is for
    /// the one-sided lobes): from inside, `eval`, `pdf` and `sample` see the transmission out.
    #[test]
    fn material_keeps_the_normal_from_inside() {
        use crate::material::Material;
        let lobe = lobe(MicrofacetKind::Ggx, 0.3);
        let m = Material::RoughDielectric(lobe.clone());
        assert!(
            m.is_transmissive()
                && !m.is_dirac()
                && m.is_glossy()
                && m.vpl_part() == crate::material::VplPart::Nothing
        );
        let n = Vec3::Z;
        let wo = -testing::wo_at(n, 20.0);
        let wi = testing::dir_at(31f32.to_radians(), 0.7);
        let f = m.eval(n, wi, wo);
        assert!(f.x > 0.0, "{f}");
        assert_eq!(f, lobe.eval(n, wi, wo));
        assert_eq!(m.pdf(n, wi, wo), lobe.pdf(n, wi, wo));
        let mut guards = crate::stats::Guards::default();
        let mut out = 0;
        for k in 0..100 {
            let u = Vec2::new((k % 10) as f32 / 10.0 + 0.05, (k / 10) as f32 / 10.0 + 0.05);
            if let Some(s) = m.sample(n, wo, u, 0.99, &mut guards) {
                out += (s.wi.z > 0.0) as u32;
            }
        }
        assert!(out > 50, "{out} of 100 refracted samples left the glass");
    }

    #[test]
    fn grazing_wo_scatters_nothing() {
        let lobe = lobe(MicrofacetKind::Ggx, 0.3);
        let n = Vec3::Z;
        let wo = Vec3::X;
        let wi = testing::wo_at(n, 30.0);
        assert_eq!(lobe.eval(n, wi, wo), Vec3::ZERO);
        assert_eq!(lobe.pdf(n, -wi, wo), 0.0);
        assert!(lobe.sample(n, wo, Vec2::splat(0.3), 0.5).is_none());
    }
}
