//! A material's normal or bump map: the shading normal it makes at a surface point.
//!
//! The lobe side is [`crate::material::perturbed`]; this side needs the surface's
//! parametrisation (`dp_du`, `dp_dv`), which only the scene has.

use crate::material::perturbed::{
    bump_normal_local, flip_invalid, normal_map_local, shading_frame, to_world,
};
use crate::texture::Texture;
use glam::{Vec2, Vec3};

/// What perturbs the shading normal.
#[derive(Clone, Debug, PartialEq)]
pub enum PerturbationMap {
    /// Mitsuba's `normalmap`: an RGB texture of `(n + 1) / 2` in the shading frame.
    Normal(Texture),
    /// Mitsuba's `bumpmap`: a height field whose uv gradient, times `scale`, tilts the normal.
    Bump { height: Texture, scale: f32 },
}

/// A material's shading-normal perturbation, with Mitsuba's options.
#[derive(Clone, Debug, PartialEq)]
pub struct NormalPerturbation {
    pub map: PerturbationMap,
    /// Mirror a normal the eye sees from its back (Mitsuba's `flip_invalid_normals`).
    pub flip_invalid_normals: bool,
    /// Estevez et al.'s shadowing term (Mitsuba's `use_shadowing_function`).
    pub shadowing: bool,
    /// Whether `twosided` wraps the perturbation (it then mirrors the shading frame for the
    /// back before the map tilts it), rather than the perturbation wrapping `twosided`.
    pub inside_twosided: bool,
}

/// The surface's parametrisation and normals at a point, as the perturbation reads them.
#[derive(Clone, Copy, Debug)]
pub struct Differentials {
    /// Geometric normal.
    pub n: Vec3,
    /// Shading normal before the perturbation.
    pub ns: Vec3,
    pub dp_du: Vec3,
    pub dp_dv: Vec3,
    pub uv: Vec2,
}

impl NormalPerturbation {
    /// The perturbed shading normal seen from `wo`, and the unperturbed normal the lobe is
    /// checked against (the shading normal, turned to `wo`'s side when `twosided` wraps the
    /// map, as Mitsuba's `twosided` flips the frame before the nested map reads it).
    pub fn normals(&self, d: &Differentials, wo: Vec3) -> (Vec3, Vec3) {
        let base = if self.inside_twosided && d.ns.dot(wo) < 0.0 {
            -d.ns
        } else {
            d.ns
        };
        let frame = shading_frame(base, d.dp_du);
        let mut n_local = match &self.map {
            PerturbationMap::Normal(t) => normal_map_local(t.eval(d.uv)),
            PerturbationMap::Bump { height, scale } => {
                let grad = *scale * height.eval_1_grad(d.uv).unwrap_or(Vec2::ZERO);
                bump_normal_local(frame, d.n, d.dp_du, d.dp_dv, grad)
            }
        };
        if self.flip_invalid_normals {
            let wo_local = Vec3::new(frame[0].dot(wo), frame[1].dot(wo), frame[2].dot(wo));
            n_local = flip_invalid(n_local, wo_local);
        }
        (to_world(frame, n_local), base)
    }
}

/// Mitsuba's `coordinate_system(n)` (Duff et al. 2017): the tangents a mesh without uvs uses
/// as `dp_du` and `dp_dv`.
pub fn coordinate_system(n: Vec3) -> (Vec3, Vec3) {
    let sign = 1f32.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        Vec3::new(sign * n.x * n.x * a + 1.0, sign * b, -sign * n.x),
        Vec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

/// `dp_du` and `dp_dv` of a triangle from its corners and uvs, as Mitsuba's mesh computes
/// them; `None` where the uvs are degenerate.
pub fn triangle_differentials(p: [Vec3; 3], uv: [Vec2; 3]) -> Option<(Vec3, Vec3)> {
    let (duv0, duv1) = (uv[1] - uv[0], uv[2] - uv[0]);
    let (dp0, dp1) = (p[1] - p[0], p[2] - p[0]);
    let det = duv0.x * duv1.y - duv0.y * duv1.x;
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv = 1.0 / det;
    Some((
        (dp0 * duv1.y - dp1 * duv0.y) * inv,
        (dp1 * duv0.x - dp0 * duv1.x) * inv,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::texture::{Bitmap, BitmapSampling, FilterType, WrapMode};
    use glam::Mat3;
    use std::sync::Arc;

    #[test]
    fn coordinate_system_is_orthonormal() {
        for n in [
            Vec3::Z,
            -Vec3::Z,
            Vec3::new(0.3, -0.5, 0.8).normalize(),
            Vec3::new(0.9, 0.1, -0.2).normalize(),
        ] {
            let (s, t) = coordinate_system(n);
            for (a, b) in [(s, t), (s, n), (t, n)] {
                assert!(a.dot(b).abs() < 1e-6, "{n}");
            }
            assert!((s.length() - 1.0).abs() < 1e-6 && (t.length() - 1.0).abs() < 1e-6);
            assert!((s.cross(t) - n).length() < 1e-5, "right-handed at {n}");
        }
    }

    /// A triangle whose uvs are its xy coordinates scaled by 2 has dp_du = x / 2, dp_dv = y / 2.
    #[test]
    fn triangle_differentials_invert_the_uv_map() {
        let p = [Vec3::ZERO, Vec3::X, Vec3::Y];
        let uv = [Vec2::ZERO, Vec2::new(2.0, 0.0), Vec2::new(0.0, 2.0)];
        let (du, dv) = triangle_differentials(p, uv).unwrap();
        assert!((du - 0.5 * Vec3::X).length() < 1e-6);
        assert!((dv - 0.5 * Vec3::Y).length() < 1e-6);
        assert!(triangle_differentials(p, [Vec2::ZERO; 3]).is_none());
    }

    fn grey(values: &[f32], w: usize) -> Texture {
        let pixels: Vec<Vec3> = values.iter().map(|&v| Vec3::splat(v)).collect();
        let b = Bitmap::from_rgb(w, values.len() / w, &pixels).unwrap();
        Texture::Bitmap(
            Arc::new(b),
            BitmapSampling {
                filter: FilterType::Bilinear,
                wrap: WrapMode::Clamp,
                to_uv: Mat3::IDENTITY,
            },
        )
    }

    /// A height rising along u (bilinear between two texels) tilts the normal towards -u,
    /// by atan(slope) with slope the height change per unit of u (times the scale), on a
    /// surface where u runs along x at unit speed.
    #[test]
    fn a_bump_ramp_tilts_the_normal_by_its_slope() {
        // Two texels 0 and 0.1 across u: between their centres the slope is 0.1 / 0.5 = 0.2.
        let height = grey(&[0.0, 0.1], 2);
        let p = NormalPerturbation {
            map: PerturbationMap::Bump { height, scale: 2.0 },
            flip_invalid_normals: true,
            shadowing: true,
            inside_twosided: false,
        };
        let d = Differentials {
            n: Vec3::Z,
            ns: Vec3::Z,
            dp_du: Vec3::X,
            dp_dv: Vec3::Y,
            uv: Vec2::new(0.5, 0.5),
        };
        let (n, base) = p.normals(&d, Vec3::Z);
        assert_eq!(base, Vec3::Z);
        let expect = Vec3::new(-0.4, 0.0, 1.0).normalize();
        assert!((n - expect).length() < 1e-5, "{n} against {expect}");
    }

    /// A normal map of n = (0.6, 0, 0.8) tilts the normal along s (dp_du's direction).
    #[test]
    fn a_normal_map_tilts_along_dp_du() {
        let c = (Vec3::new(0.6, 0.0, 0.8) + Vec3::ONE) / 2.0;
        let p = NormalPerturbation {
            map: PerturbationMap::Normal(Texture::constant(c)),
            flip_invalid_normals: true,
            shadowing: true,
            inside_twosided: false,
        };
        let d = Differentials {
            n: Vec3::Z,
            ns: Vec3::Z,
            dp_du: Vec3::Y * 3.0,
            dp_dv: -Vec3::X,
            uv: Vec2::ZERO,
        };
        let (n, _) = p.normals(&d, Vec3::Z);
        assert!((n - Vec3::new(0.0, 0.6, 0.8)).length() < 1e-5, "{n}");
        // Seen from a grazing direction behind the tilted normal, its tangential part flips.
        let wo = Vec3::new(0.0, -0.95, 0.1).normalize();
        let (flipped, _) = p.normals(&d, wo);
        assert!(
            (flipped - Vec3::new(0.0, -0.6, 0.8)).length() < 1e-5,
            "{flipped}"
        );
    }
}
