//! Importance bounds of clusters of lights at a shading point, shared by the light trees over
//! the VPLs (`transport::light_tree`) and over the emitters (`scene::emitter_tree`): four
//! sibling nodes stored field by field and bounded in one pass of 4-lane arithmetic
//! (docs/design.md section 13).
//!
//! A node's importance at a receiver `x` is
//!
//! `I(node, x) = Phi * cos_x^bound * cos_y^bound * f_x^bound / max(d^2, r^2)`,
//!
//! (`d` the distance to the centre of the node's sphere, `r` its radius): the cosine and lobe
//! bounds hold for every point of the sphere and every normal in the node's cone, so `I` is 0
//! only where none of the node's lights can reach `x`.

use crate::geometry::cos_minus;
use glam::Vec3;
use wide::f32x4;

/// Children of an internal node.
pub const ARITY: usize = 4;

/// The payload of a lane that leads nowhere (an empty lane, or a leaf of the VPL tree).
pub const LEAF: u32 = u32::MAX;

/// A node is far from `x` when `r^2 < FAR_RADIUS2 d^2` (it subtends a cone of half-angle
/// under 5.7 degrees) and its normals lie within `acos(FAR_CONE)` (18 degrees) of their axis:
/// the cosines and the distance then vary little over its lights, and drawing among them by
/// power alone costs little variance while it saves the descent's lowest levels.
pub const FAR_RADIUS2: f32 = 0.01;
pub const FAR_CONE: f32 = 0.95;

/// One node of a light tree: what the importance bound reads.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Node {
    /// Centre and squared radius of a sphere around the lights' bounding box.
    pub centre: Vec3,
    pub radius2: f32,
    /// Axis, cosine and sine of the half-angle of a cone holding every light's normal below the
    /// node (cosine -1: any direction).
    pub axis: Vec3,
    pub cos_spread: f32,
    pub sin_spread: f32,
    /// Total power of the lights, on a scale common to the tree (the VPL tree's is luminance).
    pub power: f32,
    /// Whether the node is a leaf.
    pub leaf: bool,
}

impl Node {
    /// Whether the node is a leaf.
    #[inline]
    pub fn is_leaf(&self) -> bool {
        self.leaf
    }
}

/// The four children of one node, field by field (176 bytes padded to 192, aligned to a cache
/// line so that a group spans exactly three and [`Group::touch`] reads one word of each), so
/// that a level of a descent reads one run of memory and bounds all four in one pass of 4-lane
/// arithmetic.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(64))]
pub struct Group {
    cx: f32x4,
    cy: f32x4,
    cz: f32x4,
    radius2: f32x4,
    ax: f32x4,
    ay: f32x4,
    az: f32x4,
    cos_spread: f32x4,
    sin_spread: f32x4,
    power: f32x4,
    /// What each lane leads to, as the tree defines it (its children's group, or a light);
    /// [`LEAF`] for a leaf that holds nothing more.
    pub child: [u32; ARITY],
}

impl Group {
    /// The power of lane `k`.
    #[inline]
    pub fn power(&self, k: usize) -> f32 {
        self.power.as_array()[k]
    }

    /// The sum of one number from each cache line of the group: reading it brings the group
    /// into cache (its value means nothing).
    #[inline]
    pub fn touch(&self) -> f32 {
        self.cx.as_array()[0] + self.az.as_array()[0] + self.power.as_array()[0]
    }

    /// The node in lane `k`.
    pub fn node(&self, k: usize) -> Node {
        let at = |v: &f32x4| v.as_array()[k];
        Node {
            centre: Vec3::new(at(&self.cx), at(&self.cy), at(&self.cz)),
            radius2: at(&self.radius2),
            axis: Vec3::new(at(&self.ax), at(&self.ay), at(&self.az)),
            cos_spread: at(&self.cos_spread),
            sin_spread: at(&self.sin_spread),
            power: at(&self.power),
            leaf: self.child[k] == LEAF,
        }
    }

    /// The group of the (up to four) `nodes` with what each leads to, lanes past them empty
    /// (no power).
    pub fn new(nodes: impl IntoIterator<Item = (Node, u32)>) -> Group {
        let mut lanes = [[0.0f32; ARITY]; 10];
        let mut child = [LEAF; ARITY];
        for (k, (n, c)) in nodes.into_iter().enumerate() {
            let fields = [
                n.centre.x,
                n.centre.y,
                n.centre.z,
                n.radius2,
                n.axis.x,
                n.axis.y,
                n.axis.z,
                n.cos_spread,
                n.sin_spread,
                n.power,
            ];
            for (lane, v) in lanes.iter_mut().zip(fields) {
                lane[k] = v;
            }
            child[k] = c;
        }
        let [cx, cy, cz, radius2, ax, ay, az, cos_spread, sin_spread, power] =
            lanes.map(f32x4::from_array);
        Group {
            cx,
            cy,
            cz,
            radius2,
            ax,
            ay,
            az,
            cos_spread,
            sin_spread,
            power,
            child,
        }
    }
}

/// What the importance bounds need of the shading point, computed once per point.
#[derive(Clone, Copy, Debug)]
pub struct ReceiverBound {
    pub p: Vec3,
    pub n: Vec3,
    /// A Phong receiver's lobe: the mirror direction of `wo`, the exponent, and the
    /// luminances of `Kd / pi` and of `Ks (n + 2) / (2 pi)`.
    pub lobe: Option<(Vec3, f32, f32, f32)>,
}

impl ReceiverBound {
    /// The bound of a receiver at `p` with normal `n`, with a Phong `lobe` (the mirror
    /// direction of `wo`, the exponent, and the luminances of `Kd / pi` and of
    /// `Ks (n + 2) / (2 pi)`) or none (Lambert).
    pub fn new(p: Vec3, n: Vec3, lobe: Option<(Vec3, f32, f32, f32)>) -> ReceiverBound {
        ReceiverBound { p, n, lobe }
    }

    /// An upper bound of `f_x` over the directions within the angle whose cosine and sine are
    /// `(cos_b, sin_b)` of the unit direction `w` (1 for a Lambert receiver, whose `f` is
    /// constant and cancels in the probabilities).
    #[inline]
    pub fn lobe_bound(&self, w: Vec3, cos_b: f32, sin_b: f32) -> f32 {
        match self.lobe {
            None => 1.0,
            Some((mirror, exponent, diffuse, specular)) => {
                let c = cos_minus(mirror.dot(w), cos_b, sin_b).max(0.0);
                diffuse + specular * c.powf(exponent)
            }
        }
    }

    /// `I(node, x)` (module documentation) of the four nodes of `g` at once, in 4-lane
    /// arithmetic without branches, and which of them are far from `x` (bit `k` for lane `k`;
    /// [`FAR_RADIUS2`]).
    #[inline]
    pub fn bound(&self, g: &Group) -> ([f32; ARITY], u32) {
        let (zero, one) = (f32x4::ZERO, f32x4::ONE);
        let dx = g.cx - f32x4::splat(self.p.x);
        let dy = g.cy - f32x4::splat(self.p.y);
        let dz = g.cz - f32x4::splat(self.p.z);
        let d2 = dx * dx + dy * dy + dz * dz;
        let r2 = g.radius2;
        let inv_d2 = one / d2;
        // The box seen from x subtends a cone of half-angle theta_b, sin = r / d.
        let sin2_b = (r2 * inv_d2).fast_min(one);
        let (sin_b, cos_b) = (sin2_b.sqrt(), (one - sin2_b).sqrt());
        let inv_d = inv_d2.sqrt();
        let (wx, wy, wz) = (dx * inv_d, dy * inv_d, dz * inv_d);
        let cos_a =
            f32x4::splat(self.n.x) * wx + f32x4::splat(self.n.y) * wy + f32x4::splat(self.n.z) * wz;
        let cos_x = cos_minus4(cos_a, cos_b, sin_b);
        // The normals' cone widened by the box's cone: half-angle theta_n + theta_b < pi.
        let (cos_n, sin_n) = (g.cos_spread, g.sin_spread);
        let cos_t = cos_n * cos_b - sin_n * sin_b;
        let sin_t = sin_n * cos_b + cos_n * sin_b;
        let axis_dot = zero - (g.ax * wx + g.ay * wy + g.az * wz);
        let cos_y = cos_n
            .simd_le(zero)
            .select(one, cos_minus4(axis_dot, cos_t, sin_t));
        let outside = g.power * cos_x.fast_max(zero) * cos_y.fast_max(zero) * inv_d2;
        // x inside the box: no direction can be excluded.
        let inside = d2.simd_le(r2) & r2.simd_gt(zero);
        let v = inside.select(
            g.power / r2.fast_max(f32x4::splat(f32::MIN_POSITIVE)),
            outside,
        );
        let valid = g.power.simd_gt(zero) & d2.simd_gt(zero);
        let far = (r2.simd_lt(f32x4::splat(FAR_RADIUS2) * d2)
            & cos_n.simd_gt(f32x4::splat(FAR_CONE)))
        .to_bitmask();
        let mut out = valid.select(v, zero).to_array();
        if self.lobe.is_some() {
            // From inside, the lobe is bounded over every direction (a cone of half-angle pi).
            let cos_b = inside.select(f32x4::splat(-1.0), cos_b).to_array();
            let sin_b = inside.select(zero, sin_b).to_array();
            let (wx, wy, wz) = (wx.to_array(), wy.to_array(), wz.to_array());
            for k in 0..ARITY {
                let w = Vec3::new(wx[k], wy[k], wz[k]);
                out[k] *= self.lobe_bound(w, cos_b[k], sin_b[k]);
            }
        }
        (out, far)
    }
}

/// [`cos_minus`] in four lanes.
#[inline]
fn cos_minus4(cos_a: f32x4, cos_b: f32x4, sin_b: f32x4) -> f32x4 {
    let sin_a = (f32x4::ONE - cos_a * cos_a).fast_max(f32x4::ZERO).sqrt();
    cos_a
        .simd_ge(cos_b)
        .select(f32x4::ONE, cos_a * cos_b + sin_a * sin_b)
}

/// The lane of `w` that `u` falls in, by the cumulative weights, its probability, and `u`
/// stretched over the lane's share to `[0, 1)` (for the next level); `None` where every weight
/// is 0.
#[inline]
pub fn choose<const N: usize>(w: &[f32; N], u: f64) -> Option<(usize, f64, f64)> {
    let (w, total) = in_f64(w);
    if !(total > 0.0) {
        return None;
    }
    let target = u * total;
    // The last lane of positive weight takes what rounding leaves.
    let last = (0..N).rev().find(|&k| w[k] > 0.0)?;
    let mut below = 0.0;
    for (k, &wk) in w.iter().enumerate() {
        if wk > 0.0 && (target < below + wk || k == last) {
            let next = ((target - below) / wk).clamp(0.0, 1.0 - f64::EPSILON);
            return Some((k, wk / total, next));
        }
        below += wk;
    }
    None
}

/// The lane weights in f64 and their sum, as [`choose`] forms them (so that a probability
/// recomputed later, [`lane_probability`], is the one the draw used).
#[inline]
fn in_f64<const N: usize>(w: &[f32; N]) -> ([f64; N], f64) {
    let w = w.map(|v| v as f64);
    // Summed left to right from the first lane: ((w0 + w1) + w2) + ...
    let total = w[1..].iter().fold(w[0], |a, &b| a + b);
    (w, total)
}

/// The probability with which [`choose`] takes lane `k` of `w` (0 where it cannot).
#[inline]
pub fn lane_probability<const N: usize>(w: &[f32; N], k: usize) -> f64 {
    let (w, total) = in_f64(w);
    if w[k] > 0.0 {
        w[k] / total
    } else {
        0.0
    }
}
