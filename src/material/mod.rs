//! Materials of docs/design.md section 3, one file each, behind one enum.
//!
//! Conventions: directions point away from the surface; `wi` is towards the light side, `wo`
//! towards the eye side; `n` is the unit shading normal. The lobes of wisp's own OBJ scenes
//! (Lambert, modified Phong, mirror) are two-sided: the side of `wo` is the front. A Mitsuba
//! material is one-sided unless wrapped in `twosided`: the scene hands out an [`Absorber`]
//! for its back ([`crate::scene::Scene::bsdf`]). Non-Dirac materials reflect only (`wi` on the
//! side of `wo`), except [`RoughDielectric`], which also refracts and is seen from both sides;
//! they provide `eval`, `pdf` (solid angle, normalised over the whole sphere: samples that fall
//! below the surface are rejected, not renormalised), `sample` and `albedo`. A `wo` exactly in the
//! tangent plane (`n.dot(wo) == 0`) is on neither side: there `eval` and `pdf` are zero and
//! `sample` gives `None`. Dirac materials only `sample`.

pub mod absorber;
pub mod conductor;
pub mod dielectric;
pub mod fresnel;
pub mod lambert;
pub mod mask;
pub mod microfacet;
pub mod mirror;
#[cfg(test)]
pub mod mitsuba_reference;
pub mod null;
pub mod perturbed;
pub mod phong;
pub mod plastic;
pub mod rough_conductor;
pub mod rough_dielectric;
pub mod rough_diffuse;
pub mod rough_plastic;
#[cfg(test)]
pub mod testing;
pub mod thin_dielectric;

pub use absorber::Absorber;
pub use conductor::Conductor;
pub use dielectric::Dielectric;
pub use fresnel::{conductor_preset, fresnel_conductor};
pub use lambert::Lambert;
pub use mask::Mask;
pub use microfacet::{Microfacet, MicrofacetKind};
pub use mirror::Mirror;
pub use null::Null;
pub use perturbed::Perturbed;
pub use phong::Phong;
pub use plastic::Plastic;
pub use rough_conductor::RoughConductor;
pub use rough_dielectric::RoughDielectric;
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

/// How much of a lobe the VPL methods carry ([`Material::vpl_part`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VplPart {
    /// All of `eval` (diffuse lobes, and the paper's Phong).
    Whole,
    /// A diffuse part of `eval`, the rest path traced (a rough plastic's base).
    Diffuse,
    /// None: glossy and Dirac lobes are path traced.
    Nothing,
}

/// Which lobes of a material a path vertex may scatter with: a vertex reached through the
/// VPL-carried part of the one before it may not use its own (a VPL gather already counts
/// that pair of scatterings).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Lobes {
    All,
    /// `f - f_vpl` and any Dirac part.
    PathTraced,
    /// `f_vpl` alone (the radiance a VPL gather clipped, which compensation restores).
    Vpl,
}

/// A material parameter that a texture may drive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Param {
    /// Mitsuba's `reflectance` (diffuse lobes).
    Reflectance,
    /// `diffuse_reflectance` (plastics).
    DiffuseReflectance,
    /// `specular_reflectance` (conductors, plastics).
    SpecularReflectance,
    /// A mask's `opacity` (one value).
    Opacity,
    /// An area emitter's `radiance`: bound to the emitting material, not to its lobe
    /// ([`crate::scene::Scene::emission_at`] looks it up).
    Radiance,
}

impl Param {
    /// Whether the parameter is one value (looked up with `eval_1`) rather than a colour.
    pub fn is_scalar(self) -> bool {
        match self {
            Param::Opacity => true,
            Param::Reflectance
            | Param::DiffuseReflectance
            | Param::SpecularReflectance
            | Param::Radiance => false,
        }
    }
}

/// The scattering part of a material. Every method matches every variant by name: a lobe
/// added here does not compile until each of them says what it is.
#[derive(Clone, Debug, PartialEq)]
pub enum Material {
    Lambert(Lambert),
    Phong(Phong),
    Mirror(Mirror),
    Dielectric(Dielectric),
    Absorber(Absorber),
    Null(Null),
    Conductor(Conductor),
    RoughConductor(RoughConductor),
    RoughDielectric(RoughDielectric),
    Plastic(Plastic),
    RoughPlastic(RoughPlastic),
    RoughDiffuse(RoughDiffuse),
    ThinDielectric(ThinDielectric),
    Mask(Mask),
    Perturbed(Perturbed),
}

impl Material {
    /// Whether scattering is a Dirac distribution (mirror, glass): such vertices store no VPL
    /// and cannot be reached by light sampling. An absorber counts as Dirac: nothing reaches
    /// it by light sampling either, and nothing leaves it.
    #[inline]
    pub fn is_dirac(&self) -> bool {
        match self {
            Material::Mirror(_)
            | Material::Dielectric(_)
            | Material::Absorber(_)
            | Material::Null(_)
            | Material::Conductor(_)
            | Material::ThinDielectric(_) => true,
            // A smooth plastic has a Dirac coat over a diffuse base: light sampling reaches
            // the base, BSDF sampling the coat (its samples say so).
            Material::Lambert(_)
            | Material::Phong(_)
            | Material::RoughConductor(_)
            | Material::RoughDielectric(_)
            | Material::Plastic(_)
            | Material::RoughPlastic(_)
            | Material::RoughDiffuse(_) => false,
            // A mask is its inner lobe where it is there.
            Material::Mask(m) => m.inner.is_dirac(),
            Material::Perturbed(m) => m.inner.is_dirac(),
        }
    }

    /// Whether the material has a glossy lobe (its VPLs need `w_in`).
    #[inline]
    pub fn is_glossy(&self) -> bool {
        match self {
            Material::Phong(_)
            | Material::RoughConductor(_)
            | Material::RoughDielectric(_)
            | Material::RoughPlastic(_) => true,
            Material::Lambert(_)
            | Material::Mirror(_)
            | Material::Dielectric(_)
            | Material::Absorber(_)
            | Material::Null(_)
            | Material::Conductor(_)
            | Material::Plastic(_)
            | Material::RoughDiffuse(_)
            | Material::ThinDielectric(_) => false,
            Material::Mask(m) => m.inner.is_glossy(),
            Material::Perturbed(m) => m.inner.is_glossy(),
        }
    }

    /// Whether light can cross the surface: such a material scatters from both sides by
    /// itself, and `twosided` does not apply to it.
    #[inline]
    pub fn is_transmissive(&self) -> bool {
        match self {
            Material::Dielectric(_)
            | Material::RoughDielectric(_)
            | Material::Null(_)
            | Material::ThinDielectric(_)
            | Material::Mask(_) => true,
            Material::Perturbed(m) => m.inner.is_transmissive(),
            Material::Lambert(_)
            | Material::Phong(_)
            | Material::Mirror(_)
            | Material::Absorber(_)
            | Material::Conductor(_)
            | Material::RoughConductor(_)
            | Material::Plastic(_)
            | Material::RoughPlastic(_)
            | Material::RoughDiffuse(_) => false,
        }
    }

    /// Sets parameter `param` (a scalar one from `value.x`); `false` if the lobe has no such
    /// parameter.
    pub fn set_param(&mut self, param: Param, value: Vec3) -> bool {
        match (self, param) {
            (Material::Lambert(m), Param::Reflectance) => m.kd = value,
            (Material::Mirror(m), Param::SpecularReflectance) => m.ks = value,
            (Material::RoughDiffuse(m), Param::Reflectance) => m.reflectance = value,
            (Material::Conductor(m), Param::SpecularReflectance) => m.specular_reflectance = value,
            (Material::RoughConductor(m), Param::SpecularReflectance) => {
                m.specular_reflectance = value
            }
            // Mitsuba keeps a plastic's sampling weight from the textures' means.
            (Material::Plastic(m), Param::DiffuseReflectance) => m.diffuse_reflectance = value,
            (Material::Plastic(m), Param::SpecularReflectance) => m.specular_reflectance = value,
            (Material::RoughPlastic(m), Param::DiffuseReflectance) => m.diffuse_reflectance = value,
            (Material::RoughPlastic(m), Param::SpecularReflectance) => {
                m.specular_reflectance = value
            }
            (Material::Mask(m), Param::Opacity) => m.opacity = value.x.clamp(0.0, 1.0),
            (Material::Mask(m), other) => return m.inner.set_param(other, value),
            (Material::Perturbed(m), param) => return m.inner.set_param(param, value),
            (
                Material::Lambert(_)
                | Material::Phong(_)
                | Material::Mirror(_)
                | Material::Dielectric(_)
                | Material::Absorber(_)
                | Material::Null(_)
                | Material::RoughDiffuse(_)
                | Material::Conductor(_)
                | Material::RoughConductor(_)
                | Material::RoughDielectric(_)
                | Material::Plastic(_)
                | Material::RoughPlastic(_)
                | Material::ThinDielectric(_),
                _,
            ) => return false,
        }
        true
    }

    /// Whether the lobe's roughness depends on the direction in the tangent plane: it then
    /// needs the surface's tangent ([`Material::set_tangent`]).
    pub fn is_anisotropic(&self) -> bool {
        match self {
            Material::RoughConductor(m) => m.distribution.is_anisotropic(),
            Material::RoughDielectric(m) => m.distribution.is_anisotropic(),
            Material::Mask(m) => m.inner.is_anisotropic(),
            Material::Perturbed(m) => m.inner.is_anisotropic(),
            Material::Lambert(_)
            | Material::Phong(_)
            | Material::Mirror(_)
            | Material::Dielectric(_)
            | Material::Absorber(_)
            | Material::Null(_)
            | Material::Conductor(_)
            | Material::Plastic(_)
            | Material::RoughPlastic(_)
            | Material::RoughDiffuse(_)
            | Material::ThinDielectric(_) => false,
        }
    }

    /// Sets the direction along which an anisotropic lobe's `alpha_u` applies (the surface's
    /// `dp_du` at the hit); the other lobes have no use for it.
    pub fn set_tangent(&mut self, tangent: Vec3) {
        match self {
            Material::RoughConductor(m) => m.tangent = tangent,
            Material::RoughDielectric(m) => m.tangent = tangent,
            Material::Mask(m) => m.inner.set_tangent(tangent),
            Material::Perturbed(m) => m.inner.set_tangent(tangent),
            Material::Lambert(_)
            | Material::Phong(_)
            | Material::Mirror(_)
            | Material::Dielectric(_)
            | Material::Absorber(_)
            | Material::Null(_)
            | Material::Conductor(_)
            | Material::Plastic(_)
            | Material::RoughPlastic(_)
            | Material::RoughDiffuse(_)
            | Material::ThinDielectric(_) => {}
        }
    }

    /// How much of the lobe the VPL methods carry (docs/design.md section 4): VPLs are stored
    /// and gathered with [`Material::eval_vpl`], and the rest of the lobe, `eval - eval_vpl`
    /// with any Dirac part, is path traced from the vertex (the glossy/diffuse split).
    #[inline]
    pub fn vpl_part(&self) -> VplPart {
        match self {
            // A smooth plastic's `eval` is its diffuse base (its coat is Dirac); Phong is
            // the paper's own glossy VPL material.
            Material::Lambert(_)
            | Material::Phong(_)
            | Material::Plastic(_)
            | Material::RoughDiffuse(_) => VplPart::Whole,
            Material::RoughPlastic(_) => VplPart::Diffuse,
            // A microfacet lobe's peak `D ~ 1 / (pi alpha^2)` is what makes VPL sums spike on
            // glossy surfaces: path traced. Dirac lobes hold no VPL.
            Material::RoughConductor(_)
            | Material::RoughDielectric(_)
            | Material::Mirror(_)
            | Material::Dielectric(_)
            | Material::Absorber(_)
            | Material::Null(_)
            | Material::Conductor(_)
            | Material::ThinDielectric(_) => VplPart::Nothing,
            Material::Mask(m) => m.inner.vpl_part(),
            Material::Perturbed(m) => m.inner.vpl_part(),
        }
    }

    /// Whether sampling may give a Dirac direction (a mirror, glass, or a smooth coat).
    #[inline]
    pub fn has_dirac_part(&self) -> bool {
        match self {
            Material::Mirror(_)
            | Material::Dielectric(_)
            | Material::Null(_)
            | Material::Conductor(_)
            | Material::ThinDielectric(_)
            | Material::Plastic(_)
            | Material::Mask(_) => true,
            Material::Lambert(_)
            | Material::Phong(_)
            | Material::Absorber(_)
            | Material::RoughConductor(_)
            | Material::RoughDielectric(_)
            | Material::RoughPlastic(_)
            | Material::RoughDiffuse(_) => false,
            Material::Perturbed(m) => m.inner.has_dirac_part(),
        }
    }

    /// The part of `f(x; wi, wo)` that the VPL methods carry ([`Material::vpl_part`]).
    #[inline]
    pub fn eval_vpl(&self, n: Vec3, wi: Vec3, wo: Vec3) -> Vec3 {
        match self.vpl_part() {
            VplPart::Whole => self.eval(n, wi, wo),
            VplPart::Nothing => Vec3::ZERO,
            VplPart::Diffuse => match self {
                Material::RoughPlastic(m) => m.eval_diffuse(self.lobe_normal(n, wo), wi, wo),
                Material::Mask(m) => m.opacity * m.inner.eval_vpl(n, wi, wo),
                Material::Perturbed(m) => m.eval_with(n, wi, |inner| inner.eval_vpl(n, wi, wo)),
                Material::Lambert(_)
                | Material::Phong(_)
                | Material::Mirror(_)
                | Material::Dielectric(_)
                | Material::Absorber(_)
                | Material::Null(_)
                | Material::Conductor(_)
                | Material::RoughConductor(_)
                | Material::RoughDielectric(_)
                | Material::Plastic(_)
                | Material::RoughDiffuse(_)
                | Material::ThinDielectric(_) => {
                    unreachable!("vpl_part() is Whole or Nothing for these")
                }
            },
        }
    }

    /// `f` restricted to `lobes`: all of it, the path-traced part `f - f_vpl`, or `f_vpl`.
    #[inline]
    pub fn eval_lobes(&self, lobes: Lobes, n: Vec3, wi: Vec3, wo: Vec3) -> Vec3 {
        match (lobes, self.vpl_part()) {
            (Lobes::All, _) | (Lobes::PathTraced, VplPart::Nothing) => self.eval(n, wi, wo),
            (Lobes::Vpl, _) => self.eval_vpl(n, wi, wo),
            (Lobes::PathTraced, VplPart::Whole) => Vec3::ZERO,
            (Lobes::PathTraced, VplPart::Diffuse) => {
                (self.eval(n, wi, wo) - self.eval_vpl(n, wi, wo)).max(Vec3::ZERO)
            }
        }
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
            // Glass passes its light on; a rough one's albedo is in radiance units (below 1
            // from outside by the 1 / eta² of the crossing, above 1 from inside), no energy.
            Material::Dielectric(_)
            | Material::RoughDielectric(_)
            | Material::Null(_)
            | Material::ThinDielectric(_)
            | Material::Mask(_) => 1.0,
            Material::Absorber(_) => 0.0,
            Material::Perturbed(m) => m.inner.continuation(),
            Material::Conductor(_)
            | Material::RoughConductor(_)
            | Material::Plastic(_)
            | Material::RoughPlastic(_)
            | Material::RoughDiffuse(_) => max(self.albedo(glam::Vec3::Z, glam::Vec3::Z)),
        }
    }

    /// Whether the lobe itself scatters only on the side of its normal (Mitsuba's lobes, as
    /// Mitsuba writes them). `eval`, `pdf` and `sample` turn the normal towards `wo` for such
    /// a lobe, which is what `twosided` does; a one-sided material's back never reaches them
    /// ([`crate::scene::Scene::bsdf`] hands out an absorber there). wisp's own lobes are
    /// two-sided by construction, and transmissive ones scatter on both sides.
    #[inline]
    fn one_sided_lobe(&self) -> bool {
        match self {
            Material::Conductor(_)
            | Material::RoughConductor(_)
            | Material::Plastic(_)
            | Material::RoughPlastic(_)
            | Material::RoughDiffuse(_) => true,
            Material::Lambert(_)
            | Material::Phong(_)
            | Material::Mirror(_)
            | Material::Dielectric(_)
            | Material::RoughDielectric(_)
            | Material::Absorber(_)
            | Material::Null(_)
            | Material::ThinDielectric(_)
            | Material::Mask(_)
            | Material::Perturbed(_) => false,
        }
    }

    /// The normal the lobe is evaluated with: `n`, or `n` turned towards `wo` for a
    /// one-sided lobe.
    #[inline]
    fn lobe_normal(&self, n: Vec3, wo: Vec3) -> Vec3 {
        if self.one_sided_lobe() && n.dot(wo) < 0.0 {
            -n
        } else {
            n
        }
    }

    fn as_bsdf(&self) -> &dyn Bsdf {
        match self {
            Material::Lambert(m) => m,
            Material::Phong(m) => m,
            Material::Mirror(m) => m,
            Material::Dielectric(m) => m,
            Material::Absorber(m) => m,
            Material::Null(m) => m,
            Material::Conductor(m) => m,
            Material::RoughConductor(m) => m,
            Material::RoughDielectric(m) => m,
            Material::Plastic(m) => m,
            Material::RoughPlastic(m) => m,
            Material::RoughDiffuse(m) => m,
            Material::ThinDielectric(m) => m,
            Material::Mask(m) => m,
            Material::Perturbed(m) => m,
        }
    }

    /// `f(x; wi, wo)`; zero for Dirac materials.
    #[inline]
    pub fn eval(&self, n: Vec3, wi: Vec3, wo: Vec3) -> Vec3 {
        if self.is_dirac() {
            return Vec3::ZERO;
        }
        self.as_bsdf().eval(self.lobe_normal(n, wo), wi, wo)
    }

    /// Solid-angle pdf of sampling `wi` from `wo`; zero for Dirac materials.
    #[inline]
    pub fn pdf(&self, n: Vec3, wi: Vec3, wo: Vec3) -> f32 {
        if self.is_dirac() || in_tangent_plane(n, wo) {
            return 0.0;
        }
        self.as_bsdf().pdf(self.lobe_normal(n, wo), wi, wo)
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
        let s = self
            .as_bsdf()
            .sample(self.lobe_normal(n, wo), wo, u, u_lobe)?;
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
        self.as_bsdf().albedo(self.lobe_normal(n, wo), wo)
    }
}

/// Whether `wo` lies exactly in the tangent plane: on neither side, so a non-Dirac material has
/// no front there (`eval` is zero, and so are `pdf` and `sample`).
#[inline]
fn in_tangent_plane(n: Vec3, wo: Vec3) -> bool {
    n.dot(wo) == 0.0
}
