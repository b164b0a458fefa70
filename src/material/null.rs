//! The null BSDF: light passes straight through, as through the cut-out part of Mitsuba's
//! `mask` (a Dirac transmission `wi = -wo` of weight 1).

use super::{Bsdf, BsdfSample};
use glam::{Vec2, Vec3};

/// An invisible interface: scattering continues in the direction it came from.
#[derive(Clone, Debug, PartialEq)]
pub struct Null;

impl Bsdf for Null {
    fn eval(&self, _n: Vec3, _wi: Vec3, _wo: Vec3) -> Vec3 {
        Vec3::ZERO
    }

    fn pdf(&self, _n: Vec3, _wi: Vec3, _wo: Vec3) -> f32 {
        0.0
    }

    fn sample(&self, _n: Vec3, wo: Vec3, _u: Vec2, _u_lobe: f32) -> Option<BsdfSample> {
        Some(BsdfSample {
            wi: -wo,
            weight: Vec3::ONE,
            pdf: 1.0,
            dirac: true,
        })
    }

    fn albedo(&self, _n: Vec3, _wo: Vec3) -> Vec3 {
        Vec3::ONE
    }
}
