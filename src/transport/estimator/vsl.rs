//! `vsl`: virtual spherical lights (Hasan, Krivanek, Walter and Bala 2009), biased
//! (docs/design.md section 12).
//!
//! Each VPL's light is spread over a sphere of radius `r_y`, the distance to its `k`-th nearest
//! VPL of the pass (`--knn`; the paper's radius rule is a kNN distance too). Seen from `x`, the
//! sphere covers the solid angle `Omega = 2 pi (1 - sqrt(1 - r^2/d^2))` (the whole hemisphere
//! once `x` is inside it), so `1/d^2` in `G` becomes `Omega / (pi r^2)`: the same far away,
//! bounded by `2 / r^2` near. Where either end is glossy, the BSDFs and cosines are those of a
//! direction drawn uniformly in the cone (one per connection), which makes `c_y` an unbiased
//! estimate of the paper's integral of `f_x cos_x f_y cos_y` over the sphere's solid angle: a
//! highlight is spread over the cone instead of lighting only where a VPL's mirror direction
//! meets the eye. Between Lambert ends the centre direction is kept (the cone average of the
//! cosines differs from it only within a few radii, and a drawn direction adds noise). Biased
//! all the same: the light is moved from the VPL onto its sphere (docs/performance.md, "Spike remedies").

use super::gather::Connection;
use super::Weighting;
use crate::options::VplOptions;
use crate::sampling::{mix64, Frame};
use crate::stats::Counters;
use crate::transport::density::pass_areas;
use crate::transport::normalize::WalkModel;
use crate::transport::receiver::Receiver;
use crate::transport::vpl_set::VplSet;
use crate::transport::Context;
use glam::{Vec2, Vec3};

/// Virtual spherical lights of kNN radius.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spherical {
    pub knn: usize,
}

impl Spherical {
    /// The lights of `--knn` neighbours.
    pub fn new(options: &VplOptions) -> Spherical {
        Spherical { knn: options.knn }
    }
}

/// `Omega(d, r) / (pi r^2)`, the factor replacing `1/d^2` in `G`, from `d^2` and `r^2`:
/// `2 / (d^2 (1 + sqrt(1 - r^2/d^2)))` outside the sphere (the cancellation-free form of
/// `2 (1 - sqrt(1 - u)) / r^2`, `u = r^2/d^2`), `2 / r^2` inside; `1/d^2` for `r = 0`.
#[inline]
pub fn inverse_square(dist2: f32, r2: f32) -> f32 {
    if r2 >= dist2 {
        2.0 / r2
    } else {
        2.0 / (dist2 * (1.0 + (1.0 - r2 / dist2).sqrt()))
    }
}

/// A direction uniform in the solid angle the sphere of squared radius `r2` around the VPL
/// covers from `x`: the cone of axis `w` and `sin^2 = r2 / dist2`, or, from inside the sphere,
/// the hemisphere around `n` (the light then surrounds `x`; `Omega = 2 pi`, as
/// [`inverse_square`] assumes).
pub fn cone_direction(w: Vec3, dist2: f32, r2: f32, n: Vec3, u: Vec2) -> Vec3 {
    let (axis, cos_max) = if r2 >= dist2 {
        (n, 0.0)
    } else {
        (w, (1.0 - r2 / dist2).sqrt())
    };
    let cos = 1.0 - u.x * (1.0 - cos_max);
    let sin = (1.0 - cos * cos).max(0.0).sqrt();
    let phi = std::f32::consts::TAU * u.y;
    Frame::from_z(axis).to_world(Vec3::new(sin * phi.cos(), sin * phi.sin(), cos))
}

/// Two uniform numbers for the connection of VPL `vpl` at `p`: a hash, so that the draw does
/// not depend on the order or the thread in which connections are evaluated.
#[inline]
fn connection_uniforms(vpl: u32, p: Vec3) -> Vec2 {
    let bits =
        (p.x.to_bits() as u64) ^ ((p.y.to_bits() as u64) << 21) ^ ((p.z.to_bits() as u64) << 42);
    let h = mix64(mix64(bits) ^ vpl as u64);
    let unit = |b: u64| (b >> 40) as f32 * (1.0 / (1u64 << 24) as f32);
    Vec2::new(unit(h), unit(h << 24))
}

impl Weighting for Spherical {
    fn is_weighted(&self) -> bool {
        false
    }

    /// Estimates each VPL's kNN radius (stored as `A_y / k = pi r^2 / k`, without boundary
    /// probes: the radius is a distance, not an area).
    fn prepare(
        &self,
        ctx: &Context,
        vpls: &mut VplSet,
        seed: u64,
        pass: u32,
        counters: &mut Counters,
    ) {
        pass_areas(ctx, vpls, self.knn, 0, (seed, pass), counters);
        let k = self.knn as f32 / std::f32::consts::PI;
        for a in &mut vpls.area {
            *a *= k; // now r^2
        }
    }

    /// `G = cos_x cos_y Omega / (pi r^2)`; a VPL without neighbours keeps `r = 0`, a point.
    #[inline]
    fn g(&self, vpls: &VplSet, c: &Connection) -> f32 {
        c.cos_x * c.cos_y * inverse_square(c.dist2, vpls.area[c.vpl as usize])
    }

    /// Where either end is glossy, a direction drawn in the sphere's cone (see the module).
    #[inline]
    fn shading(
        &self,
        vpls: &VplSet,
        x: &Receiver,
        c: &Connection,
        glossy: bool,
    ) -> Option<Connection> {
        let i = c.vpl as usize;
        let r2 = vpls.area[i];
        if !glossy || !(r2 > 0.0) {
            return Some(*c);
        }
        let u = connection_uniforms(c.vpl, x.p);
        let w = cone_direction(c.w, c.dist2, r2, x.n, u);
        let (cos_x, cos_y) = (x.n.dot(w), -vpls.normal[i].dot(w));
        (cos_x > 0.0 && cos_y > 0.0).then_some(Connection {
            w,
            cos_x,
            cos_y,
            ..*c
        })
    }

    fn walk_model<'a>(&self, _vpls: &'a VplSet) -> Option<WalkModel<'a>> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Directions fill the cone uniformly: none outside it, and the mean cosine to the axis
    /// is `(1 + cos_max) / 2`, the uniform cone's (a direction at the centre would give 1).
    #[test]
    fn cone_directions_are_uniform_in_the_cone() {
        let w = Vec3::new(0.3, -0.5, 0.8).normalize();
        let n = Vec3::Z;
        let (dist2, r2) = (4.0f32, 1.0f32);
        let cos_max = (1.0 - r2 / dist2).sqrt();
        let count = 20_000;
        let mut sum = 0.0f64;
        for k in 0..count {
            let u = connection_uniforms(k, Vec3::new(1.0, 2.0, 3.0));
            let d = cone_direction(w, dist2, r2, n, u);
            assert!((d.length() - 1.0).abs() < 1e-5);
            let cos = d.dot(w);
            assert!(cos >= cos_max - 1e-5, "{cos} outside the cone");
            sum += cos as f64;
        }
        let mean = sum / count as f64;
        let expected = (1.0 + cos_max as f64) / 2.0;
        // cos is uniform on [cos_max, 1]: its standard deviation is (1 - cos_max) / sqrt(12).
        let se = (1.0 - cos_max as f64) / 12f64.sqrt() / (count as f64).sqrt();
        assert!((mean - expected).abs() < 4.0 * se, "{mean} vs {expected}");
        // From inside the sphere: the hemisphere around n.
        for k in 0..1000 {
            let d = cone_direction(w, 0.5, 1.0, n, connection_uniforms(k, Vec3::ONE));
            assert!(d.dot(n) >= -1e-6);
        }
    }
}
