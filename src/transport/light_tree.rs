//! A light tree over one pass's VPLs, for gathering `K` VPLs per shading point instead of all of
//! them (stochastic lightcuts, Yuksel 2019; the bounds of Conty and Kulla 2018; docs/design.md
//! section 13).
//!
//! The tree is a binary BVH over the VPL positions, split at the median of the longest axis, with
//! leaves of at most [`LEAF_SIZE`] VPLs. Building it reorders the VPL set so that every node
//! covers a contiguous range. Each node keeps its bounding box, a cone bounding its VPLs'
//! normals and their total power (luminance). A sample descends from the root, choosing a child
//! with probability proportional to an importance bound at the shading point `x`,
//!
//! `I(node, x) = Phi * cos_x^bound * cos_y^bound * f_x^bound / max(d^2, r^2)`,
//!
//! (`d` the distance to the box's centre, `r` its half diagonal), and in the leaf one VPL with
//! probability proportional to its own `lum(Phi) cos_x cos_y f_x / d^2`. The cosine and lobe
//! bounds hold for every point of the box, so a node's importance is 0 only where none of its
//! VPLs can light `x`: `q_y(x) > 0` wherever `c_y(x) > 0`, and `c_y / q_y` is unbiased for the sum
//! over all VPLs.

use crate::geometry::{luminance, reflect};
use crate::material::Material;
use crate::transport::estimator::gather::Receiver;
use crate::transport::vpl_set::VplSet;
use glam::Vec3;

/// Most VPLs in a leaf.
pub const LEAF_SIZE: usize = 4;

/// Below this many VPLs a subtree is built on one thread.
const PARALLEL_BUILD: usize = 16 * 1024;

/// One node: its VPLs are `first .. first + count` of the (reordered) VPL set.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Node {
    pub lo: Vec3,
    pub hi: Vec3,
    /// Axis and cosine of the half-angle of a cone holding every VPL normal below the node
    /// (cosine -1: any direction).
    pub axis: Vec3,
    pub cos_spread: f32,
    /// Total luminance of the VPLs' power.
    pub power: f32,
    pub first: u32,
    pub count: u32,
    /// Index of the right child (the left child follows the node); [`LEAF`] for a leaf.
    pub right: u32,
}

/// [`Node::right`] of a leaf.
pub const LEAF: u32 = u32::MAX;

impl Node {
    /// Whether the node is a leaf.
    #[inline]
    pub fn is_leaf(&self) -> bool {
        self.right == LEAF
    }
}

/// The tree over one VPL set.
#[derive(Clone, Debug, Default)]
pub struct LightTree {
    /// Depth-first: the root first, each left child right after its parent.
    pub nodes: Vec<Node>,
}

impl LightTree {
    /// Builds the tree over `vpls` and reorders `vpls` to the tree's leaf order.
    pub fn build(vpls: &mut VplSet) -> LightTree {
        let n = vpls.len();
        if n == 0 {
            return LightTree::default();
        }
        let lum: Vec<f32> = vpls.power.iter().map(|&p| luminance(p).max(0.0)).collect();
        let mut order: Vec<u32> = (0..n as u32).collect();
        let input = BuildInput {
            position: &vpls.position,
            normal: &vpls.normal,
            lum: &lum,
        };
        let nodes = build_range(&input, &mut order, 0);
        let order: Vec<usize> = order.into_iter().map(|i| i as usize).collect();
        vpls.retain(&order);
        LightTree { nodes }
    }

    /// Bytes the tree takes per VPL of `vpls_len`.
    pub fn bytes_per_vpl(&self, vpls_len: usize) -> f64 {
        (self.nodes.len() * std::mem::size_of::<Node>()) as f64 / vpls_len.max(1) as f64
    }

    /// Draws one VPL for `x` by descending the tree with the uniform number `u`: its index in
    /// `vpls` (as reordered by [`LightTree::build`]) and its probability `q_y(x)`. `None`
    /// where no VPL can light `x`.
    pub fn sample(&self, vpls: &VplSet, x: &ReceiverBound, mut u: f64) -> Option<(usize, f64)> {
        let mut at = 0usize;
        let mut q = 1.0f64;
        loop {
            let node = self.nodes.get(at)?;
            if node.is_leaf() {
                let (i, p) = pick_in_leaf(vpls, node, x, u)?;
                return Some((i, q * p));
            }
            let (left, right) = (at + 1, node.right as usize);
            let (il, ir) = (
                x.importance(&self.nodes[left]) as f64,
                x.importance(&self.nodes[right]) as f64,
            );
            let total = il + ir;
            if !(total > 0.0) {
                return None;
            }
            let pl = il / total;
            if u < pl {
                u /= pl;
                q *= pl;
                at = left;
            } else {
                u = ((u - pl) / (1.0 - pl)).min(1.0 - f64::EPSILON);
                q *= 1.0 - pl;
                at = right;
            }
        }
    }

    /// `q_y(x)` of VPL `index`: the probability that [`LightTree::sample`] returns it.
    pub fn probability(&self, vpls: &VplSet, x: &ReceiverBound, index: usize) -> f64 {
        let mut at = 0usize;
        let mut q = 1.0f64;
        loop {
            let Some(node) = self.nodes.get(at) else {
                return 0.0;
            };
            if node.is_leaf() {
                let weights = leaf_weights(vpls, node, x);
                let total: f64 = weights.iter().sum();
                let k = index - node.first as usize;
                return if total > 0.0 {
                    q * weights[k] / total
                } else {
                    0.0
                };
            }
            let (left, right) = (at + 1, node.right as usize);
            let (il, ir) = (
                x.importance(&self.nodes[left]) as f64,
                x.importance(&self.nodes[right]) as f64,
            );
            let total = il + ir;
            if !(total > 0.0) {
                return 0.0;
            }
            let l = &self.nodes[left];
            if index < (l.first + l.count) as usize {
                q *= il / total;
                at = left;
            } else {
                q *= ir / total;
                at = right;
            }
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
    lobe: Option<(Vec3, f32, f32, f32)>,
}

impl ReceiverBound {
    /// The bound of receiver `x`.
    pub fn new(x: &Receiver) -> ReceiverBound {
        let lobe = match x.bsdf {
            Material::Phong(m) => Some((
                reflect(x.wo, x.n),
                m.exponent,
                luminance(m.kd) * std::f32::consts::FRAC_1_PI,
                luminance(m.ks) * (m.exponent + 2.0) * 0.5 * std::f32::consts::FRAC_1_PI,
            )),
            _ => None,
        };
        ReceiverBound {
            p: x.p,
            n: x.n,
            lobe,
        }
    }

    /// An upper bound of `f_x` over the directions within the angle whose cosine and sine are
    /// `(cos_b, sin_b)` of the unit direction `w` (1 for a Lambert receiver, whose `f` is
    /// constant and cancels in the probabilities).
    #[inline]
    fn lobe_bound(&self, w: Vec3, cos_b: f32, sin_b: f32) -> f32 {
        match self.lobe {
            None => 1.0,
            Some((mirror, exponent, diffuse, specular)) => {
                let c = cos_minus(mirror.dot(w), cos_b, sin_b).max(0.0);
                diffuse + specular * c.powf(exponent)
            }
        }
    }

    /// `I(node, x)` (module documentation).
    #[inline]
    pub fn importance(&self, node: &Node) -> f32 {
        if !(node.power > 0.0) {
            return 0.0;
        }
        let centre = 0.5 * (node.lo + node.hi);
        let r2 = 0.25 * (node.hi - node.lo).length_squared();
        let d = centre - self.p;
        let d2 = d.length_squared();
        if d2 <= r2 {
            // x is inside the box: no direction can be excluded.
            return node.power / r2.max(f32::MIN_POSITIVE);
        }
        let dist = d2.sqrt();
        let w = d / dist;
        // The box seen from x subtends a cone of half-angle theta_b, sin = r / d.
        let sin_b = (r2 / d2).sqrt();
        let cos_b = (1.0 - sin_b * sin_b).max(0.0).sqrt();
        let cos_x = cos_minus(self.n.dot(w), cos_b, sin_b);
        if !(cos_x > 0.0) {
            return 0.0;
        }
        let cos_y = if node.cos_spread <= 0.0 {
            1.0
        } else {
            // The normals' cone widened by the box's cone: half-angle theta_n + theta_b < pi.
            let sin_n = (1.0 - node.cos_spread * node.cos_spread).max(0.0).sqrt();
            let cos_t = node.cos_spread * cos_b - sin_n * sin_b;
            let sin_t = sin_n * cos_b + node.cos_spread * sin_b;
            cos_minus(node.axis.dot(-w), cos_t, sin_t)
        };
        if !(cos_y > 0.0) {
            return 0.0;
        }
        node.power * cos_x * cos_y * self.lobe_bound(w, cos_b, sin_b) / d2
    }
}

/// `cos(max(0, a - b))` from `cos a` and the cosine and sine of `b`, `0 <= b < pi`: 1 when the
/// angle `a` is within `b`.
#[inline]
fn cos_minus(cos_a: f32, cos_b: f32, sin_b: f32) -> f32 {
    if cos_a >= cos_b {
        1.0
    } else {
        let sin_a = (1.0 - cos_a * cos_a).max(0.0).sqrt();
        cos_a * cos_b + sin_a * sin_b
    }
}

/// The leaf's VPLs' weights for `x`: `lum(Phi) cos_x cos_y f_x^bound / d^2`, 0 where culled.
fn leaf_weights(vpls: &VplSet, node: &Node, x: &ReceiverBound) -> [f64; LEAF_SIZE] {
    let mut w = [0.0; LEAF_SIZE];
    let first = node.first as usize;
    for (k, slot) in w.iter_mut().enumerate().take(node.count as usize) {
        let i = first + k;
        let d = vpls.position[i] - x.p;
        let d2 = d.length_squared();
        if !(d2 > 0.0) {
            continue;
        }
        let dir = d / d2.sqrt();
        let (cos_x, cos_y) = (x.n.dot(dir), -vpls.normal[i].dot(dir));
        if cos_x <= 0.0 || cos_y <= 0.0 {
            continue;
        }
        let lum = luminance(vpls.power[i]).max(0.0);
        *slot = (lum * cos_x * cos_y * x.lobe_bound(dir, 1.0, 0.0) / d2) as f64;
    }
    w
}

/// One VPL of the leaf by its weight: its index and probability within the leaf.
fn pick_in_leaf(vpls: &VplSet, node: &Node, x: &ReceiverBound, u: f64) -> Option<(usize, f64)> {
    let w = leaf_weights(vpls, node, x);
    let total: f64 = w.iter().sum();
    if !(total > 0.0) {
        return None;
    }
    let target = u * total;
    let mut acc = 0.0;
    let count = node.count as usize;
    // The last VPL of positive weight takes what rounding leaves.
    let last = (0..count).rev().find(|&k| w[k] > 0.0)?;
    for (k, &wk) in w.iter().enumerate().take(count) {
        acc += wk;
        if wk > 0.0 && (target < acc || k == last) {
            return Some((node.first as usize + k, wk / total));
        }
    }
    None
}

/// The VPL fields the build reads.
struct BuildInput<'a> {
    position: &'a [Vec3],
    normal: &'a [Vec3],
    lum: &'a [f32],
}

/// Builds the subtree over `order` (VPL indices; reordered in place), whose first element sits
/// at position `offset` of the final order. Returns its nodes, depth-first.
fn build_range(input: &BuildInput, order: &mut [u32], offset: u32) -> Vec<Node> {
    if order.len() <= LEAF_SIZE {
        return vec![leaf(input, order, offset)];
    }
    let (lo, hi) = bounds(input, order);
    let axis = (hi - lo).max_position();
    let mid = order.len() / 2;
    order.select_nth_unstable_by(mid, |&a, &b| {
        input.position[a as usize][axis].total_cmp(&input.position[b as usize][axis])
    });
    let (left, right) = order.split_at_mut(mid);
    let right_offset = offset + mid as u32;
    let (l, r) = if left.len() + right.len() >= PARALLEL_BUILD {
        rayon::join(
            || build_range(input, left, offset),
            || build_range(input, right, right_offset),
        )
    } else {
        (
            build_range(input, left, offset),
            build_range(input, right, right_offset),
        )
    };
    let (a, b) = (l[0], r[0]);
    let (axis, cos_spread) = cone_union((a.axis, a.cos_spread), (b.axis, b.cos_spread));
    let mut nodes = Vec::with_capacity(1 + l.len() + r.len());
    nodes.push(Node {
        lo: a.lo.min(b.lo),
        hi: a.hi.max(b.hi),
        axis,
        cos_spread,
        power: a.power + b.power,
        first: offset,
        count: (left.len() + right.len()) as u32,
        right: (1 + l.len()) as u32,
    });
    let base = 1u32;
    let right_base = (1 + l.len()) as u32;
    nodes.extend(l.into_iter().map(|n| shift(n, base)));
    nodes.extend(r.into_iter().map(|n| shift(n, right_base)));
    nodes
}

/// A node of a subtree moved `by` places down in its parent's array.
fn shift(mut node: Node, by: u32) -> Node {
    if !node.is_leaf() {
        node.right += by;
    }
    node
}

fn bounds(input: &BuildInput, order: &[u32]) -> (Vec3, Vec3) {
    order.iter().fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), &i| {
            let p = input.position[i as usize];
            (lo.min(p), hi.max(p))
        },
    )
}

fn leaf(input: &BuildInput, order: &[u32], offset: u32) -> Node {
    let (lo, hi) = bounds(input, order);
    let mut cone = (input.normal[order[0] as usize], 1.0);
    for &i in &order[1..] {
        cone = cone_union(cone, (input.normal[i as usize], 1.0));
    }
    Node {
        lo,
        hi,
        axis: cone.0,
        cos_spread: cone.1,
        power: order.iter().map(|&i| input.lum[i as usize]).sum(),
        first: offset,
        count: order.len() as u32,
        right: LEAF,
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
    use crate::sampling::{uniform_sphere, Purpose, Rng};
    use crate::transport::vpl_set::VplFields;

    fn random_set(n: usize, rng: &mut Rng) -> VplSet {
        let mut set = VplSet::new(n as u32, VplFields::default());
        for _ in 0..n {
            let p = Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 10.0;
            set.position.push(p);
            let normal = uniform_sphere(rng.uniform2());
            set.normal.push(normal);
            set.target.push(p);
            set.power
                .push(Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) + 0.01);
            set.material.push(0);
            set.bounce.push(1);
        }
        set
    }

    fn random_receiver(rng: &mut Rng) -> ReceiverBound {
        ReceiverBound {
            p: Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 12.0 - 1.0,
            n: uniform_sphere(rng.uniform2()),
            lobe: None,
        }
    }

    /// Every VPL sits in exactly one leaf, every node's box and cone hold its VPLs, and its
    /// power is theirs.
    #[test]
    fn nodes_bound_their_vpls() {
        let mut rng = Rng::new(1, 0, 0, Purpose::Test);
        for n in [1, 3, 4, 5, 17, 1000] {
            let mut set = random_set(n, &mut rng);
            let tree = LightTree::build(&mut set);
            let mut covered = vec![0; n];
            for node in &tree.nodes {
                let range = node.first as usize..(node.first + node.count) as usize;
                let mut power = 0.0;
                for i in range {
                    let p = set.position[i];
                    assert!(p.cmpge(node.lo).all() && p.cmple(node.hi).all());
                    assert!(set.normal[i].dot(node.axis) >= node.cos_spread - 1e-4);
                    power += luminance(set.power[i]);
                    if node.is_leaf() {
                        covered[i] += 1;
                    }
                }
                assert!((power - node.power).abs() <= 1e-3 * power.max(1.0));
            }
            assert!(covered.iter().all(|&c| c == 1), "n = {n}");
        }
    }

    /// The probability that a draw ends where no VPL below can light `x` (a node whose
    /// children both bound 0, or a leaf whose VPLs all weigh 0).
    fn dead_end_mass(tree: &LightTree, vpls: &VplSet, x: &ReceiverBound, at: usize, q: f64) -> f64 {
        let node = &tree.nodes[at];
        if node.is_leaf() {
            let total: f64 = leaf_weights(vpls, node, x).iter().sum();
            return if total > 0.0 { 0.0 } else { q };
        }
        let (l, r) = (at + 1, node.right as usize);
        let (il, ir) = (
            x.importance(&tree.nodes[l]) as f64,
            x.importance(&tree.nodes[r]) as f64,
        );
        let total = il + ir;
        if !(total > 0.0) {
            return q;
        }
        dead_end_mass(tree, vpls, x, l, q * il / total)
            + dead_end_mass(tree, vpls, x, r, q * ir / total)
    }

    /// At every shading point the selection probabilities of all VPLs and the mass of the
    /// draws that end empty sum to one; a VPL that can light `x` is never left out; a sample
    /// reports its own probability.
    #[test]
    fn probabilities_sum_to_one_and_cover_every_contribution() {
        let mut rng = Rng::new(2, 0, 0, Purpose::Test);
        for trial in 0..20 {
            let mut set = random_set(50 + 37 * trial, &mut rng);
            let tree = LightTree::build(&mut set);
            for _ in 0..20 {
                let x = random_receiver(&mut rng);
                let q: Vec<f64> = (0..set.len())
                    .map(|i| tree.probability(&set, &x, i))
                    .collect();
                let lit = (0..set.len()).filter(|&i| {
                    let d = (set.position[i] - x.p).normalize();
                    x.n.dot(d) > 0.0 && -set.normal[i].dot(d) > 0.0
                });
                let mut any = false;
                for i in lit {
                    assert!(q[i] > 0.0, "VPL {i} can light x but is never drawn");
                    any = true;
                }
                let total: f64 = q.iter().sum();
                let empty = dead_end_mass(&tree, &set, &x, 0, 1.0);
                assert!((total + empty - 1.0).abs() < 1e-9, "{total} + {empty}");
                if !any {
                    assert_eq!(total, 0.0);
                }
                // Dead ends are the exception: most of the mass reaches a VPL.
                if any {
                    assert!(total > 0.0);
                }
                for _ in 0..10 {
                    if let Some((i, p)) = tree.sample(&set, &x, rng.uniform_f64()) {
                        assert!((p - q[i]).abs() <= 1e-9 * q[i], "{p} vs {}", q[i]);
                    }
                }
            }
        }
    }

    /// Drawn often, the VPLs come up as often as their probabilities say (chi-square over the
    /// VPLs of largest probability).
    #[test]
    fn samples_follow_the_probabilities() {
        let mut rng = Rng::new(3, 0, 0, Purpose::Test);
        let mut set = random_set(40, &mut rng);
        let tree = LightTree::build(&mut set);
        let x = ReceiverBound {
            p: Vec3::splat(5.0),
            n: Vec3::Y,
            lobe: None,
        };
        let draws = 200_000;
        let mut counts = vec![0u32; set.len()];
        for _ in 0..draws {
            if let Some((i, _)) = tree.sample(&set, &x, rng.uniform_f64()) {
                counts[i] += 1;
            }
        }
        let mut chi2 = 0.0;
        let mut bins = 0;
        for (i, &c) in counts.iter().enumerate() {
            let expected = tree.probability(&set, &x, i) * draws as f64;
            if expected >= 20.0 {
                chi2 += (c as f64 - expected).powi(2) / expected;
                bins += 1;
            } else if expected == 0.0 {
                assert_eq!(c, 0);
            }
        }
        // Mean `bins`, standard deviation sqrt(2 bins): six deviations is a failure.
        let limit = bins as f64 + 6.0 * (2.0 * bins as f64).sqrt();
        assert!(chi2 < limit, "chi2 {chi2:.1} over {bins} bins");
    }

    #[test]
    fn cone_union_holds_both_cones() {
        let mut rng = Rng::new(4, 0, 0, Purpose::Test);
        for _ in 0..1000 {
            let a = (uniform_sphere(rng.uniform2()), rng.uniform() * 2.0 - 1.0);
            let b = (uniform_sphere(rng.uniform2()), rng.uniform() * 2.0 - 1.0);
            let (axis, cos) = cone_union(a, b);
            for (c, cos_c) in [a, b] {
                // The cone's boundary directions lie inside the union: angle(axis, c) + its
                // half-angle within the union's half-angle.
                let inner = axis.dot(c).clamp(-1.0, 1.0).acos() + cos_c.clamp(-1.0, 1.0).acos();
                assert!(
                    cos <= -1.0 || inner <= cos.clamp(-1.0, 1.0).acos() + 1e-3,
                    "{a:?} {b:?} -> {axis:?} {cos}"
                );
            }
        }
    }
}
