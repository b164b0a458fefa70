//! Lambertian reflection, `f = Kd / pi` (MTL `Kd`).

use super::{Bsdf, BsdfSample};
use crate::geometry::facing;
use crate::sampling::{cosine_hemisphere, Frame};
use glam::{Vec2, Vec3};
use std::f32::consts::FRAC_1_PI;

/// A Lambertian reflector with albedo `kd`.
#[derive(Clone, Debug, PartialEq)]
pub struct Lambert {
    pub kd: Vec3,
}

impl Bsdf for Lambert {
    fn eval(&self, n: Vec3, wi: Vec3, wo: Vec3) -> Vec3 {
        if n.dot(wi) * n.dot(wo) > 0.0 {
            self.kd * FRAC_1_PI
        } else {
            Vec3::ZERO
        }
    }

    fn pdf(&self, n: Vec3, wi: Vec3, wo: Vec3) -> f32 {
        let cos_i = facing(n, wo).dot(wi);
        if cos_i > 0.0 {
            cos_i * FRAC_1_PI
        } else {
            0.0
        }
    }

    fn sample(&self, n: Vec3, wo: Vec3, u: Vec2, _u_lobe: f32) -> Option<BsdfSample> {
        let n = facing(n, wo);
        let local = cosine_hemisphere(u);
        let wi = Frame::from_z(n).to_world(local);
        let pdf = local.z * FRAC_1_PI;
        (n.dot(wi) > 0.0).then_some(BsdfSample {
            wi,
            weight: self.kd,
            pdf,
            dirac: false,
        })
    }

    fn albedo(&self, _n: Vec3, _wo: Vec3) -> Vec3 {
        self.kd
    }
}
