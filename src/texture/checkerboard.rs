//! Mitsuba 3's procedural `checkerboard` texture (`src/textures/checkerboard.cpp`).
//!
//! After `to_uv`, a point is classified by whether the fractional parts of `u` and `v` exceed
//! one half. For colour lookups (`eval`), `color0` is where both or neither do (the squares
//! containing uv `(0.25, 0.25)` and `(0.75, 0.75)`), `color1` elsewhere. Mitsuba's scalar
//! lookup (`eval_1`, used for roughness, opacity and the like) tests the opposite condition,
//! so it returns `color1`'s value where `eval` returns `color0`: we reproduce that so that
//! scalar parameters match Mitsuba's images.

use super::bitmap::{luminance, transform_uv};
use glam::{Mat3, Vec2, Vec3};

/// Two colours in alternating squares of side 1/2 in uv.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Checkerboard {
    /// Default 0.4.
    pub color0: Vec3,
    /// Default 0.2.
    pub color1: Vec3,
    /// Affine map applied to `(u, v, 1)` first (identity by default).
    pub to_uv: Mat3,
}

impl Default for Checkerboard {
    fn default() -> Self {
        Checkerboard {
            color0: Vec3::splat(0.4),
            color1: Vec3::splat(0.2),
            to_uv: Mat3::IDENTITY,
        }
    }
}

/// The scalar Mitsuba's `eval_1` gives for a constant colour: the value itself when grey, else
/// its luminance.
#[inline]
pub(crate) fn scalar_of(c: Vec3) -> f32 {
    if c.x == c.y && c.y == c.z {
        c.x
    } else {
        luminance(c)
    }
}

impl Checkerboard {
    /// Whether `uv` (before `to_uv`) lies in a square of the same parity as `(0.25, 0.25)`.
    #[inline]
    fn even(&self, uv: Vec2) -> bool {
        let p = transform_uv(&self.to_uv, uv);
        let hi = p - p.floor();
        (hi.x > 0.5) == (hi.y > 0.5)
    }

    /// The colour at `uv`.
    #[inline]
    pub fn eval(&self, uv: Vec2) -> Vec3 {
        if self.even(uv) {
            self.color0
        } else {
            self.color1
        }
    }

    /// The scalar at `uv`, with Mitsuba's swapped rule (module docs).
    #[inline]
    pub fn eval_1(&self, uv: Vec2) -> f32 {
        scalar_of(if self.even(uv) {
            self.color1
        } else {
            self.color0
        })
    }

    /// The mean over the unit square: half of each colour.
    pub fn mean(&self) -> Vec3 {
        0.5 * (self.color0 + self.color1)
    }

    /// The per-channel maximum.
    pub fn max(&self) -> Vec3 {
        self.color0.max(self.color1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn texture_checkerboard_pattern_at_known_uv() {
        let c = Checkerboard::default();
        let (c0, c1) = (Vec3::splat(0.4), Vec3::splat(0.2));
        assert_eq!(c.eval(Vec2::new(0.25, 0.25)), c0);
        assert_eq!(c.eval(Vec2::new(0.75, 0.75)), c0);
        assert_eq!(c.eval(Vec2::new(0.75, 0.25)), c1);
        assert_eq!(c.eval(Vec2::new(0.25, 0.75)), c1);
        // Periodic with period 1, also for negative coordinates.
        assert_eq!(c.eval(Vec2::new(-0.75, 3.25)), c0);
        assert_eq!(c.eval(Vec2::new(-0.25, 0.25)), c1);
        // Exactly one half is not "above one half".
        assert_eq!(c.eval(Vec2::new(0.5, 0.25)), c0);
        // The scalar lookup is swapped, as in Mitsuba's eval_1.
        assert_eq!(c.eval_1(Vec2::new(0.25, 0.25)), 0.2);
        assert_eq!(c.eval_1(Vec2::new(0.75, 0.25)), 0.4);
        assert!((c.mean() - Vec3::splat(0.3)).abs().max_element() < 1e-7);
    }

    #[test]
    fn texture_checkerboard_to_uv_scales_the_pattern() {
        // to_uv = scale 4: squares of side 1/8 in the surface's uv.
        let c = Checkerboard {
            to_uv: Mat3::from_scale(Vec2::splat(4.0)),
            ..Default::default()
        };
        assert_eq!(c.eval(Vec2::new(0.0625, 0.0625)), c.color0);
        assert_eq!(c.eval(Vec2::new(0.1875, 0.0625)), c.color1);
        // A translation by half a period swaps the colours.
        let t = Checkerboard {
            to_uv: Mat3::from_translation(Vec2::new(0.5, 0.0)),
            ..Default::default()
        };
        assert_eq!(t.eval(Vec2::new(0.25, 0.25)), t.color1);
    }
}
