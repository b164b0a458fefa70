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
use super::microfacet::{eval_reflectance, eval_transmittance, Microfacet};
use super::{Bsdf, BsdfSample};
use crate::sampling::Frame;
use glam::{Vec2, Vec3};

/// A rough glass interface.
#[derive(Clone, Debug, PartialEq)]
pub struct RoughDielectric {
    /// The microfacet distribution (isotropic: wisp's meshes carry no tangents).
    pub distribution: Microfacet,
    /// Index inside over index outside (`int_ior / ext_ior`).
    pub eta: f32,
    /// Factor on the reflected lobe (1 for physical glass).
    pub specular_reflectance: Vec3,
    /// Factor on the refracted lobe (1 for physical glass).
    pub specular_transmittance: Vec3,
}

impl RoughDielectric {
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
        let frame = Frame::from_z(n);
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
        let frame = Frame::from_z(n);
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
        let frame = Frame::from_z(n);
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
        let wo = Frame::from_z(n).to_local(wo);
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
