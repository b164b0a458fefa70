//! The receiving shading point `x` of a gather: what the VPL methods, their normalisations and
//! their light trees know of it.

use crate::material::Material;
use glam::Vec3;

/// The receiving shading point `x`.
#[derive(Clone, Copy)]
pub struct Receiver<'a> {
    pub p: Vec3,
    /// Geometric normal flipped to the side of `wo`.
    pub n: Vec3,
    pub wo: Vec3,
    pub bsdf: &'a Material,
}
