//! Materials of docs/design.md section 3, one file each, behind one enum.
//!
//! Conventions: directions point away from the surface; `wi` is towards the light side, `wo`
//! towards the eye side; `n` is the unit geometric normal. Every material is two-sided: the
//! side of `wo` is the front. Non-Dirac materials reflect only (`wi` on the side of `wo`) and
//! provide `eval`, `pdf` (solid angle, normalised over the whole sphere: samples that fall below
//! the surface are rejected, not renormalised), `sample` and `albedo`. A `wo` exactly in the
//! tangent plane (`n.dot(wo) == 0`) is on neither side: there `eval` and `pdf` are zero and
//! `sample` gives `None`. Dirac materials only `sample`.

pub mod conductor;
pub mod dielectric;
pub mod fresnel;
pub mod lambert;
pub mod microfacet;
pub mod mirror;
#[cfg(test)]
pub mod mitsuba_reference;
pub mod phong;
pub mod plastic;
pub mod rough_conductor;
pub mod rough_diffuse;
pub mod rough_plastic;
#[cfg(test)]
pub mod testing;
pub mod thin_dielectric;

pub use conductor::Conductor;
pub use dielectric::Dielectric;
pub use fresnel::{conductor_preset, fresnel_conductor};
pub use lambert::Lambert;
pub use microfacet::{Microfacet, MicrofacetKind};
pub use mirror::Mirror;
pub use phong::Phong;
pub use plastic::Plastic;
pub use rough_conductor::RoughConductor;
pub use rough_diffuse::RoughDiffuse;
pub use rough_plastic::RoughPlastic;
pub use thin_dielectric::ThinDielectric;

use crate::stats::Guards;
use glam::{Vec2, Vec3};

/// A direction sampled from a material.
#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    /// The sampled direction (unit).
    pub wi: Vec3,
    /// `f cos_x(wi) / pdf`: the factor the throughput is multiplied by.
    pub weight: Vec3,
    /// Solid-angle pdf of `wi` (for Dirac samples: the discrete selection probability).
    pub pdf: f32,
    /// Whether `wi` was chosen from a Dirac distribution (mirror, glass).
    pub dirac: bool,
}

/// The interface of a non-Dirac (or Dirac, for `sample`) scattering function.
pub trait Bsdf {
    /// `f(x; wi, wo)`.
    fn eval(&self, n: Vec3, wi: Vec3, wo: Vec3) -> Vec3;
    /// Solid-angle density with which `sample` produces `wi` given `wo`.
    fn pdf(&self, n: Vec3, wi: Vec3, wo: Vec3) -> f32;
    /// Importance-samples `f cos` given `wo`; `u` drives the direction, `u_lobe` the lobe choice.
    /// `None` when the direction falls below the surface; the pdf and weight are checked by
    /// [`Material::sample`], which counts the failures.
    fn sample(&self, n: Vec3, wo: Vec3, u: Vec2, u_lobe: f32) -> Option<BsdfSample>;
    /// Directional albedo `integral f(wi, wo) cos(wi) dwi` per channel.
    fn albedo(&self, n: Vec3, wo: Vec3) -> Vec3;
}

/// The scattering part of a material.
#[derive(Clone, Debug, PartialEq)]
pub enum Material {
    Lambert(Lambert),
    Phong(Phong),
    Mirror(Mirror),
    Dielectric(Dielectric),
}

impl Material {
    /// Whether scattering is a Dirac distribution (mirror, glass): such vertices store no VPL
    /// and cannot be reached by light sampling.
    #[inline]
    pub fn is_dirac(&self) -> bool {
        matches!(self, Material::Mirror(_) | Material::Dielectric(_))
    }

    /// Whether the material has a glossy lobe (its VPLs need `w_in`).
    #[inline]
    pub fn is_glossy(&self) -> bool {
        matches!(self, Material::Phong(_))
    }

    /// Russian-roulette continuation probability `q`: the largest albedo over channels at normal
    /// incidence, clamped to `[0, 1]`. A function of the material only (not of directions), so
    /// shooting and gathering use the same `q` at a vertex, as docs/design.md section 5 requires.
    pub fn continuation(&self) -> f32 {
        let max = |c: Vec3| c.max_element().clamp(0.0, 1.0);
        match self {
            Material::Lambert(m) => max(m.kd),
            Material::Phong(m) => max(m.kd + m.ks),
            Material::Mirror(m) => max(m.ks),
            Material::Dielectric(_) => 1.0,
        }
    }

    fn as_bsdf(&self) -> &dyn Bsdf {
        match self {
            Material::Lambert(m) => m,
            Material::Phong(m) => m,
            Material::Mirror(m) => m,
            Material::Dielectric(m) => m,
        }
    }

    /// `f(x; wi, wo)`; zero for Dirac materials.
    #[inline]
    pub fn eval(&self, n: Vec3, wi: Vec3, wo: Vec3) -> Vec3 {
        match self {
            Material::Lambert(m) => m.eval(n, wi, wo),
            Material::Phong(m) => m.eval(n, wi, wo),
            _ => Vec3::ZERO,
        }
    }

    /// Solid-angle pdf of sampling `wi` from `wo`; zero for Dirac materials.
    #[inline]
    pub fn pdf(&self, n: Vec3, wi: Vec3, wo: Vec3) -> f32 {
        if in_tangent_plane(n, wo) {
            return 0.0;
        }
        match self {
            Material::Lambert(m) => m.pdf(n, wi, wo),
            Material::Phong(m) => m.pdf(n, wi, wo),
            _ => 0.0,
        }
    }

    /// Samples `f cos` given `wo`. A sample whose pdf is not positive and finite (a direction
    /// that is not finite, or a lobe whose `cos^n` underflowed) or whose weight is not finite is
    /// dropped and counted in `guards`: the path ends there, as it would below the surface.
    #[inline]
    pub fn sample(
        &self,
        n: Vec3,
        wo: Vec3,
        u: Vec2,
        u_lobe: f32,
        guards: &mut Guards,
    ) -> Option<BsdfSample> {
        if !self.is_dirac() && in_tangent_plane(n, wo) {
            return None;
        }
        let s = self.as_bsdf().sample(n, wo, u, u_lobe)?;
        if !(s.pdf > 0.0 && s.pdf.is_finite()) {
            guards.zero_pdf += 1;
            return None;
        }
        if !s.weight.is_finite() {
            guards.nonfinite_weight += 1;
            return None;
        }
        Some(s)
    }

    /// Directional albedo given `wo`.
    pub fn albedo(&self, n: Vec3, wo: Vec3) -> Vec3 {
        self.as_bsdf().albedo(n, wo)
    }
}

/// Whether `wo` lies exactly in the tangent plane: on neither side, so a non-Dirac material has
/// no front there (`eval` is zero, and so are `pdf` and `sample`).
#[inline]
fn in_tangent_plane(n: Vec3, wo: Vec3) -> bool {
    n.dot(wo) == 0.0
}
