//! A surface that scatters nothing: what a one-sided material is from its back (Mitsuba's
//! BSDFs other than `twosided` and the dielectrics are black there).

use super::{Bsdf, BsdfSample};
use glam::{Vec2, Vec3};

/// A perfect absorber: `f = 0`, and no direction can be sampled.
#[derive(Clone, Debug, PartialEq)]
pub struct Absorber;

impl Bsdf for Absorber {
    fn eval(&self, _n: Vec3, _wi: Vec3, _wo: Vec3) -> Vec3 {
        Vec3::ZERO
    }

    fn pdf(&self, _n: Vec3, _wi: Vec3, _wo: Vec3) -> f32 {
        0.0
    }

    fn sample(&self, _n: Vec3, _wo: Vec3, _u: Vec2, _u_lobe: f32) -> Option<BsdfSample> {
        None
    }

    fn albedo(&self, _n: Vec3, _wo: Vec3) -> Vec3 {
        Vec3::ZERO
    }
}
