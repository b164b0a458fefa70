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

#[cfg(test)]
mod tests {
    use super::*;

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
