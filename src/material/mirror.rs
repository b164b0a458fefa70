//! Ideal mirror with reflectance `Ks` (MTL `illum 3` or `5`). A Dirac distribution.

use super::{Bsdf, BsdfSample};
use crate::geometry::{facing, reflect};
use glam::{Vec2, Vec3};

/// An ideal specular reflector.
#[derive(Clone, Debug, PartialEq)]
pub struct Mirror {
    pub ks: Vec3,
}

impl Bsdf for Mirror {
    fn eval(&self, _n: Vec3, _wi: Vec3, _wo: Vec3) -> Vec3 {
        Vec3::ZERO
    }

    fn pdf(&self, _n: Vec3, _wi: Vec3, _wo: Vec3) -> f32 {
        0.0
    }

    fn sample(&self, n: Vec3, wo: Vec3, _u: Vec2, _u_lobe: f32) -> Option<BsdfSample> {
        let wi = reflect(wo, facing(n, wo));
        Some(BsdfSample {
            wi,
            weight: self.ks,
            pdf: 1.0,
            dirac: true,
        })
    }

    fn albedo(&self, _n: Vec3, _wo: Vec3) -> Vec3 {
        self.ks
    }
}
