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
    /// Shading normal, as the surface gives it (the lobes' `n`).
    pub ns: Vec3,
    pub wo: Vec3,
    /// The lobe at `x` ([`crate::scene::Scene::bsdf`]).
    pub bsdf: &'a Material,
    /// The vertex's index on its camera path (0 for the first hit).
    pub depth: u32,
    /// The deepest VPL (in surface vertices of its light path) that `x` may connect to
    /// within the scene's `max_depth` ([`max_vpl_depth`]).
    pub max_vpl_depth: u16,
}

/// The deepest VPL a camera vertex of index `depth` may connect to: a path of `d + 1`
/// camera vertices, `j` light vertices and the emitter has `d + j + 2` segments, at most
/// `max_depth` (Mitsuba's count).
#[inline]
pub fn max_vpl_depth(max_depth: Option<u32>, depth: u32) -> u16 {
    match max_depth {
        None => u16::MAX,
        Some(m) => m.saturating_sub(depth + 2).min(u16::MAX as u32) as u16,
    }
}

impl<'a> Receiver<'a> {
    /// The receiver at a surface point with geometric normal `n` and shading normal `ns`,
    /// seen from `wo`, the first vertex of its camera path with no depth limit.
    pub fn new(p: Vec3, n: Vec3, ns: Vec3, wo: Vec3, bsdf: &'a Material) -> Receiver<'a> {
        Receiver {
            p,
            n: if n.dot(wo) < 0.0 { -n } else { n },
            ns,
            wo,
            bsdf,
            depth: 0,
            max_vpl_depth: u16::MAX,
        }
    }

    /// `|ns.w| / cos_x` for a connection along `w` whose geometric cosine is `cos_x > 0`: the
    /// shading cosine that `f cos` takes (1 where the normals agree).
    #[inline]
    pub fn shading_ratio(&self, w: Vec3, cos_x: f32) -> f32 {
        if self.ns == self.n || self.ns == -self.n {
            1.0
        } else {
            self.ns.dot(w).abs() / cos_x
        }
    }
}
