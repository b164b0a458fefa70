//! Small geometric helpers shared by the whole renderer.

use glam::Vec3;

/// Offsets a ray origin off the surface at `p` along the geometric normal `n`, on the side of
/// `dir`, by an amount that scales with the magnitude of `p` (Wächter and Binder, "A Fast and
/// Robust Method for Avoiding Self-Intersection", Ray Tracing Gems ch. 6). Works the same for
/// scenes from 1e-3 to 1e5 units, unlike a fixed epsilon.
#[inline]
pub fn offset_ray_origin(p: Vec3, n: Vec3, dir: Vec3) -> Vec3 {
    const ORIGIN: f32 = 1.0 / 32.0;
    const FLOAT_SCALE: f32 = 1.0 / 65536.0;
    const INT_SCALE: f32 = 256.0;
    let n = facing(n, dir);
    let of_i = [
        (INT_SCALE * n.x) as i32,
        (INT_SCALE * n.y) as i32,
        (INT_SCALE * n.z) as i32,
    ];
    let offset_int = |x: f32, o: i32| -> f32 {
        let bits = x.to_bits() as i32;
        f32::from_bits(if x < 0.0 { bits - o } else { bits + o } as u32)
    };
    let p_i = [
        offset_int(p.x, of_i[0]),
        offset_int(p.y, of_i[1]),
        offset_int(p.z, of_i[2]),
    ];
    let pick = |x: f32, xi: f32, nx: f32| {
        if x.abs() < ORIGIN {
            x + FLOAT_SCALE * nx
        } else {
            xi
        }
    };
    Vec3::new(
        pick(p.x, p_i[0], n.x),
        pick(p.y, p_i[1], n.y),
        pick(p.z, p_i[2], n.z),
    )
}

/// The normal `n` flipped to the side of `w` (every surface but an emitter's front is
/// two-sided, so shading uses the side the light or the eye is on).
#[inline]
pub fn facing(n: Vec3, w: Vec3) -> Vec3 {
    if n.dot(w) < 0.0 {
        -n
    } else {
        n
    }
}

/// Reflection of `w` (pointing away from the surface) about the unit normal `n`.
#[inline]
pub fn reflect(w: Vec3, n: Vec3) -> Vec3 {
    2.0 * w.dot(n) * n - w
}

/// Luminance of linear Rec.709 RGB.
#[inline]
pub fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// `cos(max(0, a - b))` from `cos a` and the cosine and sine of `b`, `0 <= b < pi`: 1 when the
/// angle `a` is within `b`.
#[inline]
pub fn cos_minus(cos_a: f32, cos_b: f32, sin_b: f32) -> f32 {
    if cos_a >= cos_b {
        1.0
    } else {
        let sin_a = (1.0 - cos_a * cos_a).max(0.0).sqrt();
        cos_a * cos_b + sin_a * sin_b
    }
}

/// The smallest cone holding two cones `(axis, cos of half-angle)` (pbrt-v4's
/// `DirectionCone::Union`), widened by a thousandth of a radian against rounding.
pub fn cone_union(a: (Vec3, f32), b: (Vec3, f32)) -> (Vec3, f32) {
    const SLACK: f32 = 1e-3;
    let angle = |c: f32| c.clamp(-1.0, 1.0).acos();
    let (mut a, mut b) = (a, b);
    if a.1 <= -1.0 || b.1 <= -1.0 {
        return (a.0, -1.0);
    }
    let (mut ta, mut tb) = (angle(a.1), angle(b.1));
    if tb > ta {
        std::mem::swap(&mut a, &mut b);
        std::mem::swap(&mut ta, &mut tb);
    }
    let td = angle(a.0.dot(b.0));
    if td + tb <= ta {
        return (a.0, (ta + SLACK).min(std::f32::consts::PI).cos());
    }
    let to = 0.5 * (ta + td + tb);
    if to + SLACK >= std::f32::consts::PI {
        return (a.0, -1.0);
    }
    // Rotate a's axis towards b's by to - ta.
    let tr = to - ta;
    let perp = a.0.cross(b.0);
    let axis = if perp.length_squared() < 1e-12 {
        // Parallel axes were handled above; opposite ones leave no direction to rotate about.
        return (a.0, -1.0);
    } else {
        let k = perp.normalize();
        // Rodrigues' rotation of a.0 about k by tr.
        a.0 * tr.cos() + k.cross(a.0) * tr.sin() + k * k.dot(a.0) * (1.0 - tr.cos())
    };
    (axis.normalize(), (to + SLACK).cos())
}

/// A cone `(axis, cos of half-angle)` holding every cone of `cones`, about the normalized
/// sum of their axes, widened by a thousandth of a radian against rounding: looser than
/// [`cone_union`]'s smallest cone where the cones differ in width, but without a
/// trigonometric call (`cos(a + t) = cos a cos t - sin a sin t`), which the light tree's
/// build over a million VPLs notices.
pub fn cone_about(cones: &[(Vec3, f32)]) -> (Vec3, f32) {
    const SLACK_COS: f32 = 0.999_999_5; // cos(1e-3)
    const SLACK_SIN: f32 = 1e-3;
    let Some(&(first, _)) = cones.first() else {
        return (Vec3::Z, -1.0);
    };
    let sum: Vec3 = cones.iter().map(|c| c.0).sum();
    let axis = if cones.iter().all(|c| c.0 == first) {
        first
    } else if sum.length_squared() > 1e-12 {
        sum.normalize()
    } else {
        return (first, -1.0);
    };
    let mut cos = 1.0f32;
    for &(a, cos_t) in cones {
        let cos_a = axis.dot(a).clamp(-1.0, 1.0);
        let cos_t = cos_t.clamp(-1.0, 1.0);
        // The angle to a's axis plus a's half-angle reaches pi: nothing is excluded.
        if cos_a + cos_t <= 0.0 {
            return (axis, -1.0);
        }
        let sin = |c: f32| (1.0 - c * c).max(0.0).sqrt();
        cos = cos.min(cos_a * cos_t - sin(cos_a) * sin(cos_t));
    }
    if cos <= -SLACK_COS {
        return (axis, -1.0);
    }
    let widened = cos * SLACK_COS - (1.0 - cos * cos).max(0.0).sqrt() * SLACK_SIN;
    (axis, widened.min(cos))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cone_union_holds_both_cones() {
        use crate::sampling::{uniform_sphere, Purpose, Rng};
        let mut rng = Rng::new(4, 0, 0, Purpose::Test);
        for _ in 0..1000 {
            let a = (uniform_sphere(rng.uniform2()), rng.uniform() * 2.0 - 1.0);
            let b = (uniform_sphere(rng.uniform2()), rng.uniform() * 2.0 - 1.0);
            let (axis, cos) = cone_union(a, b);
            for (c, cos_c) in [a, b] {
                // The cone's boundary directions lie inside the union: angle(axis, c) + its
                // half-angle within the union's half-angle.
                let inner = axis.dot(c).clamp(-1.0, 1.0).acos() + cos_c.clamp(-1.0, 1.0).acos();
                assert!(
                    cos <= -1.0 || inner <= cos.clamp(-1.0, 1.0).acos() + 1e-3,
                    "{a:?} {b:?} -> {axis:?} {cos}"
                );
            }
        }
    }

    #[test]
    fn cone_about_holds_every_cone() {
        use crate::sampling::{uniform_sphere, Purpose, Rng};
        let mut rng = Rng::new(5, 0, 0, Purpose::Test);
        for trial in 0..2000 {
            // Narrow cones about nearby axes (a flat cluster's normals) and arbitrary ones.
            let spread = if trial % 2 == 0 { 0.05 } else { 2.0 };
            let centre = uniform_sphere(rng.uniform2());
            let n = 1 + trial % 5;
            let cones: Vec<(Vec3, f32)> = (0..n)
                .map(|_| {
                    let a = (centre + spread * uniform_sphere(rng.uniform2())).normalize();
                    let cos_t = if trial % 3 == 0 {
                        1.0
                    } else {
                        1.0 - rng.uniform() * spread
                    };
                    (a, cos_t)
                })
                .collect();
            let (axis, cos) = cone_about(&cones);
            assert!((axis.length() - 1.0).abs() < 1e-5);
            for &(a, cos_t) in &cones {
                // The cone's farthest direction from the axis lies inside.
                let outer = axis.dot(a).clamp(-1.0, 1.0).acos() + cos_t.clamp(-1.0, 1.0).acos();
                assert!(
                    cos <= -1.0 || outer <= cos.clamp(-1.0, 1.0).acos(),
                    "{cones:?} -> {axis:?} {cos}"
                );
            }
        }
        // Equal normals keep their axis and only the slack.
        let n = Vec3::new(0.0, 1.0, 0.0);
        let (axis, cos) = cone_about(&[(n, 1.0); 4]);
        assert_eq!(axis, n);
        assert!(cos < 1.0 && cos > 0.9999);
        // Opposite normals: any direction.
        assert_eq!(cone_about(&[(n, 1.0), (-n, 1.0)]).1, -1.0);
    }

    #[test]
    fn offset_moves_to_the_side_of_dir_at_every_scale() {
        let n = Vec3::new(0.0, 1.0, 0.0);
        for scale in [1e-3f32, 1.0, 1e4, 1e5] {
            let p = Vec3::new(0.3, 0.7, -0.2) * scale;
            let up = offset_ray_origin(p, n, n);
            let down = offset_ray_origin(p, n, -n);
            assert!(up.y > p.y && down.y < p.y, "scale {scale}");
            // The offset is tiny relative to the coordinates.
            assert!((up - p).length() < 1e-3 * scale.max(1.0));
        }
    }

    #[test]
    fn reflect_about_normal() {
        let n = Vec3::Z;
        let w = Vec3::new(1.0, 0.0, 1.0).normalize();
        let r = reflect(w, n);
        assert!((r - Vec3::new(-1.0, 0.0, 1.0).normalize()).length() < 1e-6);
    }
}
