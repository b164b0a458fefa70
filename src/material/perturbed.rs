//! Mitsuba 3's `normalmap` and `bumpmap`: a lobe evaluated about a perturbed shading normal.
//!
//! As Mitsuba 3.9's `perturbed_bsdf.h` defines them. The perturbation is a normal `n_local`
//! in the coordinates of the unperturbed shading frame `(s, t, ns)`: a normal map's
//! `2 c - 1`, or a bump map's `dp_du' x dp_dv'` ([`bump_normal_local`]). Where the eye
//! direction lies on different sides of `ns` and of the perturbed normal, the normal's
//! tangential part is mirrored ([`flip_invalid`], Schüssler et al. 2017). The scene turns the
//! surface point's `ns` into the perturbed normal and hands out a [`Perturbed`] lobe, which
//! keeps the unperturbed `ns`: a light direction on different sides of the two normals does
//! not scatter, and the response is attenuated by Estevez et al.'s shadowing term
//! ([`shadow_terminator`]), as Mitsuba's defaults do.

use super::{Bsdf, BsdfSample, Material};
use glam::{Vec2, Vec3};

/// A lobe about a perturbed normal (the `n` that `eval`, `pdf` and `sample` receive).
#[derive(Clone, Debug, PartialEq)]
pub struct Perturbed {
    /// The unperturbed shading normal (turned to the side `twosided` evaluates, if it wraps
    /// the perturbation).
    pub ns: Vec3,
    /// Whether the shadowing term applies (Mitsuba's `use_shadowing_function`).
    pub shadowing: bool,
    pub inner: Box<Material>,
}

impl Perturbed {
    /// Whether `wi` lies on the same side of the unperturbed and the perturbed normal `n`.
    #[inline]
    fn same_side(&self, n: Vec3, wi: Vec3) -> bool {
        self.ns.dot(wi) * n.dot(wi) > 0.0
    }

    /// The shadowing factor for light from `wi`.
    #[inline]
    fn shadow(&self, n: Vec3, wi: Vec3) -> f32 {
        if self.shadowing {
            shadow_terminator(self.ns.dot(n), self.ns.dot(wi))
        } else {
            1.0
        }
    }
}

impl Perturbed {
    /// `eval_inner(inner)` (the inner lobe, or a part of it, at the perturbed normal `n`)
    /// where `wi` lies on the same side of both normals, times the shadowing term.
    #[inline]
    pub fn eval_with(&self, n: Vec3, wi: Vec3, eval_inner: impl Fn(&Material) -> Vec3) -> Vec3 {
        if !self.same_side(n, wi) {
            return Vec3::ZERO;
        }
        eval_inner(&self.inner) * self.shadow(n, wi)
    }
}

impl Bsdf for Perturbed {
    fn eval(&self, n: Vec3, wi: Vec3, wo: Vec3) -> Vec3 {
        self.eval_with(n, wi, |inner| inner.eval(n, wi, wo))
    }

    fn pdf(&self, n: Vec3, wi: Vec3, wo: Vec3) -> f32 {
        if !self.same_side(n, wi) {
            return 0.0;
        }
        self.inner.pdf(n, wi, wo)
    }

    fn sample(&self, n: Vec3, wo: Vec3, u: Vec2, u_lobe: f32) -> Option<BsdfSample> {
        let inner = &self.inner;
        let mut s = inner
            .as_bsdf()
            .sample(inner.lobe_normal(n, wo), wo, u, u_lobe)?;
        if !self.same_side(n, s.wi) {
            return None;
        }
        s.weight *= self.shadow(n, s.wi);
        Some(s)
    }

    fn albedo(&self, n: Vec3, wo: Vec3) -> Vec3 {
        self.inner.albedo(n, wo)
    }
}

/// Estevez et al.'s shadowing term (Ray Tracing Gems, 2019), from the cosines of the perturbed
/// normal and of the light direction about the unperturbed normal:
/// `2 / (1 + sqrt(1 + a2 tan^2 theta_i))` with `a2 = min(tan^2 theta_n / 8, 1)`.
#[inline]
pub fn shadow_terminator(cos_n: f32, cos_i: f32) -> f32 {
    let tan2 = |c: f32| {
        let c2 = c * c;
        (1.0 - c2).max(0.0) / c2
    };
    let a2 = (0.125 * tan2(cos_n)).min(1.0);
    let g = 2.0 / (1.0 + (1.0 + a2 * tan2(cos_i)).sqrt());
    if g.is_finite() {
        g
    } else {
        0.0
    }
}

/// A normal map's normal in the shading frame: `2 c - 1` (not normalised).
#[inline]
pub fn normal_map_local(c: Vec3) -> Vec3 {
    2.0 * c - Vec3::ONE
}

/// A bump map's normal in the shading frame `(s, t, ns)`: the height field's uv gradient
/// `grad` (times the map's scale) added along `ns` to the surface's `dp_du`, `dp_dv`, their
/// cross product turned to the side of the geometric normal `n` (not normalised).
#[inline]
pub fn bump_normal_local(frame: [Vec3; 3], n: Vec3, dp_du: Vec3, dp_dv: Vec3, grad: Vec2) -> Vec3 {
    let ns = frame[2];
    let du = dp_du + ns * (grad.x - ns.dot(dp_du));
    let dv = dp_dv + ns * (grad.y - ns.dot(dp_dv));
    let mut cr = du.cross(dv);
    if n.dot(cr) < 0.0 {
        cr = -cr;
    }
    Vec3::new(frame[0].dot(cr), frame[1].dot(cr), ns.dot(cr))
}

/// Mirrors the tangential part of `n_local` where the eye direction `wo_local` lies on
/// different sides of the frame's normal and of `n_local` (Mitsuba's `flip_invalid_normals`).
#[inline]
pub fn flip_invalid(n_local: Vec3, wo_local: Vec3) -> Vec3 {
    if wo_local.z * wo_local.dot(n_local) <= 0.0 {
        Vec3::new(-n_local.x, -n_local.y, n_local.z)
    } else {
        n_local
    }
}

/// Mitsuba's shading frame `(s, t, ns)`: `s` is `dp_du` made orthogonal to `ns`.
#[inline]
pub fn shading_frame(ns: Vec3, dp_du: Vec3) -> [Vec3; 3] {
    let s = (dp_du - ns * ns.dot(dp_du))
        .try_normalize()
        .unwrap_or_else(|| ns.any_orthonormal_vector());
    [s, ns.cross(s), ns]
}

/// `n_local` normalised and taken to world space through `frame`; the frame's normal where
/// `n_local` has no length (as Mitsuba falls back to `(0, 0, 1)`).
#[inline]
pub fn to_world(frame: [Vec3; 3], n_local: Vec3) -> Vec3 {
    let len2 = n_local.length_squared();
    if !(len2 > 0.0 && len2.is_finite()) {
        return frame[2];
    }
    let l = n_local / len2.sqrt();
    (frame[0] * l.x + frame[1] * l.y + frame[2] * l.z).normalize()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::material::Lambert;
    use crate::sampling::{Purpose, Rng};

    fn lambert() -> Box<Material> {
        Box::new(Material::Lambert(Lambert {
            kd: Vec3::splat(0.8),
        }))
    }

    /// Without perturbation the shadowing term is 1 and a lobe is its inner lobe.
    #[test]
    fn an_unperturbed_normal_changes_nothing() {
        assert_eq!(shadow_terminator(1.0, 0.3), 1.0);
        let p = Perturbed {
            ns: Vec3::Z,
            shadowing: true,
            inner: lambert(),
        };
        let (wi, wo) = (Vec3::new(0.6, 0.0, 0.8), Vec3::Z);
        assert_eq!(p.eval(Vec3::Z, wi, wo), p.inner.eval(Vec3::Z, wi, wo));
        assert_eq!(p.pdf(Vec3::Z, wi, wo), p.inner.pdf(Vec3::Z, wi, wo));
    }

    /// The shadowing term against its formula at a few angles, and its limits: 1 at normal
    /// incidence, 0 at grazing light.
    #[test]
    fn shadowing_term_follows_estevez() {
        let (cn, ci) = (30f32.to_radians().cos(), 70f32.to_radians().cos());
        let a2 = (30f32.to_radians().tan().powi(2) / 8.0).min(1.0);
        let expect = 2.0 / (1.0 + (1.0 + a2 * 70f32.to_radians().tan().powi(2)).sqrt());
        assert!((shadow_terminator(cn, ci) - expect).abs() < 1e-6);
        assert_eq!(shadow_terminator(cn, 1.0), 1.0);
        assert_eq!(shadow_terminator(cn, 0.0), 0.0);
        // A normal tilted beyond atan(sqrt 8) saturates a2 at 1.
        assert_eq!(shadow_terminator(0.1, ci), shadow_terminator(0.2, ci));
    }

    /// Light between the two tangent planes does not scatter, in eval, pdf and sample.
    #[test]
    fn light_between_the_two_planes_does_not_scatter() {
        let n = Vec3::new(0.5, 0.0, 1.0).normalize();
        let p = Perturbed {
            ns: Vec3::Z,
            shadowing: false,
            inner: lambert(),
        };
        let wo = Vec3::new(0.0, 0.3, 1.0).normalize();
        // Above n, below ns.
        let wi = Vec3::new(1.0, 0.0, -0.2).normalize();
        assert!(n.dot(wi) > 0.0 && wi.z < 0.0);
        assert_eq!(p.eval(n, wi, wo), Vec3::ZERO);
        assert_eq!(p.pdf(n, wi, wo), 0.0);
        let mut rng = Rng::new(5, 0, 0, Purpose::Test);
        let (mut dropped, total) = (0, 20_000);
        for _ in 0..total {
            match p.sample(n, wo, rng.uniform2(), rng.uniform()) {
                Some(s) => assert!(s.wi.z > 0.0 && n.dot(s.wi) > 0.0),
                None => dropped += 1,
            }
        }
        // A cosine lobe about a normal tilted by t from the plane's puts (1 - cos t) / 2 of
        // its samples below the plane: they are dropped (binomial, 5 standard errors).
        let share = (1.0 - n.z as f64) / 2.0;
        let sigma = (total as f64 * share * (1.0 - share)).sqrt();
        assert!(
            (dropped as f64 - total as f64 * share).abs() < 5.0 * sigma,
            "{dropped} of {total}, expected {share}"
        );
    }

    /// A bump map of zero gradient gives the shading normal itself, and a slope tilts the
    /// normal against it: a height rising along u tips the normal towards -s.
    #[test]
    fn bump_normal_tilts_against_the_slope() {
        let frame = shading_frame(Vec3::Z, Vec3::X);
        let (du, dv) = (Vec3::X, Vec3::Y);
        let flat = bump_normal_local(frame, Vec3::Z, du, dv, Vec2::ZERO);
        assert!((flat - Vec3::Z).length() < 1e-6);
        let tilted = bump_normal_local(frame, Vec3::Z, du, dv, Vec2::new(0.5, 0.0));
        // dp_du' = (1, 0, 0.5), dp_dv' = (0, 1, 0): the cross product is (-0.5, 0, 1).
        assert!((tilted - Vec3::new(-0.5, 0.0, 1.0)).length() < 1e-6);
        assert!((to_world(frame, tilted) - Vec3::new(-0.5, 0.0, 1.0).normalize()).length() < 1e-6);
    }

    /// The flip mirrors the tangential part only where the eye sees the two normals from
    /// different sides.
    #[test]
    fn flip_mirrors_only_invalid_normals() {
        let n = Vec3::new(0.8, 0.0, 0.6);
        assert_eq!(flip_invalid(n, Vec3::new(0.0, 0.0, 1.0)), n);
        let grazing = Vec3::new(-0.9, 0.0, 0.1).normalize();
        assert!(grazing.dot(n) < 0.0);
        assert_eq!(flip_invalid(n, grazing), Vec3::new(-0.8, 0.0, 0.6));
        assert_eq!(normal_map_local(Vec3::new(0.5, 0.5, 1.0)), Vec3::Z);
    }
}
