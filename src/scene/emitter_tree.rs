//! A light tree over the emitters, for picking the emitter of next-event estimation by its
//! importance at the shading point rather than by power alone (Conty Estevez and Kulla 2018,
//! "Importance Sampling of Many Lights with Adaptive Tree Splitting"; docs/design.md section 13).
//!
//! The tree is 4-wide, built once per scene by splitting the emitters at the median of their
//! centroids along the longest axis, and each half again along its own. Each node bounds its
//! emitters by a sphere around their box, a cone holding their normals and their total power,
//! and four siblings are bounded at once at a receiver ([`crate::sampling::light_bounds`],
//! the same bound as the VPL tree's, without a BSDF lobe: a Lambert receiver's). A leaf is one
//! emitter, bounded by its own triangle's sphere: both cosine bounds then hold for every point
//! of the triangle, so an emitter that can light the receiver always has a positive
//! probability and dividing by it is unbiased. A sample descends from the root choosing a
//! child by its importance; [`EmitterTree::pmf`] retraces the same choices from the emitter's
//! place in the tree, for the MIS weight of emission that BSDF sampling finds. As in the VPL
//! tree, a node far from the receiver (it subtends under 5.7 degrees and its normals lie within
//! 18 degrees) is drawn from by power alone, by a binary search in the prefix sums of the
//! emitters' powers in tree order, which saves the descent's lowest levels where the bound
//! would tell its emitters little apart.

use crate::geometry::cone_union;
use crate::sampling::light_bounds::{choose, lane_probability, Group, Node, ReceiverBound, ARITY};
use glam::Vec3;

/// What the tree needs of one emitter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EmitterBounds {
    /// Corners of the emitter's bounding box (equal for a point light).
    pub lo: Vec3,
    pub hi: Vec3,
    /// Emitted power (any positive scale common to all emitters).
    pub power: f32,
    /// The emitter's normal, and the cosine of the half-angle of its cone: 1 for a one-sided
    /// planar emitter, -1 for an isotropic point light.
    pub axis: Vec3,
    pub cos_spread: f32,
}

/// Marks a lane's payload as an emitter index rather than a group index.
const EMITTER: u32 = 1 << 31;

/// The light tree over a scene's emitters.
#[derive(Clone, Debug)]
pub struct EmitterTree {
    /// The root's group first; a lane leads to another group or (with [`EMITTER`]) to an
    /// emitter.
    groups: Vec<Group>,
    /// Per emitter, the lanes from the root down to it, two bits per level (the root's lowest),
    /// and the number of levels (0 for an emitter without power, which the tree leaves out).
    trail: Vec<(u64, u32)>,
    /// Per group and lane, the lane's emitters as a range of the tree order.
    ranges: Vec<[(u32, u32); ARITY]>,
    /// The emitters in tree order (each node's are contiguous), and the prefix sums of their
    /// powers (one more entry).
    order: Vec<u32>,
    prefix: Vec<f64>,
    /// Per emitter, its place in the tree order.
    place: Vec<u32>,
}

impl EmitterTree {
    /// Builds the tree over `emitters` (`None` if none has power; more than 2^31 emitters are
    /// not supported).
    pub fn build(emitters: &[EmitterBounds]) -> Option<EmitterTree> {
        let order: Vec<u32> = (0..emitters.len() as u32)
            .filter(|&i| emitters[i as usize].power > 0.0)
            .collect();
        if order.is_empty() {
            return None;
        }
        assert!(emitters.len() < EMITTER as usize, "too many emitters");
        let mut tree = EmitterTree {
            groups: Vec::new(),
            trail: vec![(0, 0); emitters.len()],
            ranges: Vec::new(),
            order: Vec::with_capacity(order.len()),
            prefix: vec![0.0],
            place: vec![u32::MAX; emitters.len()],
        };
        tree.build_group(emitters, order, 0, 0);
        for (at, &i) in tree.order.iter().enumerate() {
            tree.place[i as usize] = at as u32;
            let total = tree.prefix[at] + emitters[i as usize].power as f64;
            tree.prefix.push(total);
        }
        Some(tree)
    }

    /// Appends the group over `order`'s emitters, reached by `bits` at `depth`; returns its
    /// index.
    fn build_group(
        &mut self,
        emitters: &[EmitterBounds],
        mut order: Vec<u32>,
        bits: u64,
        depth: u32,
    ) -> u32 {
        let at = self.groups.len();
        self.groups.push(Group::new([]));
        self.ranges.push([(0, 0); ARITY]);
        let parts = quarters(emitters, &mut order);
        let mut lanes = Vec::with_capacity(ARITY);
        for (k, part) in parts.into_iter().enumerate() {
            let lane_bits = bits | (k as u64) << (2 * depth);
            let node = bounds_of(emitters, &part);
            let start = self.order.len() as u32;
            let payload = if part.len() == 1 {
                self.trail[part[0] as usize] = (lane_bits, depth + 1);
                self.order.push(part[0]);
                part[0] | EMITTER
            } else {
                self.build_group(emitters, part, lane_bits, depth + 1)
            };
            self.ranges[at][k] = (start, self.order.len() as u32);
            lanes.push((node, payload));
        }
        self.groups[at] = Group::new(lanes);
        at as u32
    }

    /// Picks an emitter for the receiver at `p` with normal `n` (facing the side light is
    /// gathered on) from the uniform number `u`: returns its index, its probability and where
    /// `u` fell within the choices made, rescaled to `[0, 1)` (a fresh uniform number that
    /// keeps `u`'s stratification). `None` where a descent meets a node none of whose emitters
    /// can light `p`.
    pub fn sample(&self, p: Vec3, n: Vec3, u: f64) -> Option<(usize, f64, f64)> {
        let x = receiver(p, n);
        let (mut g, mut pmf, mut u) = (0usize, 1.0f64, u);
        loop {
            let group = &self.groups[g];
            let (w, far) = x.bound(group);
            let (k, q, rest) = choose(&w, u)?;
            pmf *= q;
            u = rest;
            let payload = group.child[k];
            if payload & EMITTER != 0 {
                return Some(((payload & !EMITTER) as usize, pmf, u));
            }
            if far >> k & 1 != 0 {
                let (at, q, rest) = self.by_power(self.ranges[g][k], u);
                return Some((self.order[at] as usize, pmf * q, rest));
            }
            g = payload as usize;
        }
    }

    /// Draws from the emitters of `range` (tree order) by power: the place drawn, its
    /// probability and `u` rescaled within its share.
    #[inline]
    fn by_power(&self, range: (u32, u32), u: f64) -> (usize, f64, f64) {
        let (start, end) = (range.0 as usize, range.1 as usize);
        let (lo, total) = (self.prefix[start], self.prefix[end] - self.prefix[start]);
        let target = lo + u * total;
        // The first place whose upper prefix exceeds the target.
        let at =
            (start + self.prefix[start + 1..=end].partition_point(|&c| c <= target)).min(end - 1);
        let share = self.prefix[at + 1] - self.prefix[at];
        let rest = ((target - self.prefix[at]) / share).clamp(0.0, 1.0 - f64::EPSILON);
        (at, share / total, rest)
    }

    /// The probability of place `at` when drawing from `range` by power.
    #[inline]
    fn power_share(&self, range: (u32, u32), at: usize) -> f64 {
        let (start, end) = (range.0 as usize, range.1 as usize);
        (self.prefix[at + 1] - self.prefix[at]) / (self.prefix[end] - self.prefix[start])
    }

    /// The probability that [`EmitterTree::sample`] picks emitter `index` at `p` with normal
    /// `n`.
    pub fn pmf(&self, p: Vec3, n: Vec3, index: usize) -> f64 {
        let (bits, depth) = self.trail[index];
        if depth == 0 {
            return 0.0; // Not in the tree: no power.
        }
        let x = receiver(p, n);
        let (mut g, mut pmf) = (0usize, 1.0f64);
        for level in 0..depth {
            let group = &self.groups[g];
            let k = (bits >> (2 * level) & 3) as usize;
            let (w, far) = x.bound(group);
            let q = lane_probability(&w, k);
            if q == 0.0 {
                return 0.0;
            }
            pmf *= q;
            if level + 1 < depth && far >> k & 1 != 0 {
                let at = self.place[index] as usize;
                return pmf * self.power_share(self.ranges[g][k], at);
            }
            g = group.child[k] as usize;
        }
        pmf
    }

    /// Number of groups of four nodes.
    pub fn group_count(&self) -> usize {
        self.groups.len()
    }
}

/// The receiver as the bound sees it: a Lambert one, so that the probabilities depend on the
/// point and its normal alone.
#[inline]
fn receiver(p: Vec3, n: Vec3) -> ReceiverBound {
    ReceiverBound { p, n, lobe: None }
}

/// Splits `order` (two or more emitters) into up to four parts: at the median of the centroids
/// along their longest axis, and each half again along its own (ties broken by index, so the
/// tree does not depend on the sort's internals).
fn quarters(emitters: &[EmitterBounds], order: &mut Vec<u32>) -> Vec<Vec<u32>> {
    let centroid = |i: u32| 0.5 * (emitters[i as usize].lo + emitters[i as usize].hi);
    let halve = |part: &mut Vec<u32>| -> Vec<u32> {
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for &i in part.iter() {
            lo = lo.min(centroid(i));
            hi = hi.max(centroid(i));
        }
        let axis = (hi - lo).max_position();
        let mid = part.len() / 2;
        part.select_nth_unstable_by(mid, |&a, &b| {
            centroid(a)[axis]
                .total_cmp(&centroid(b)[axis])
                .then(a.cmp(&b))
        });
        part.split_off(mid)
    };
    let mut first = std::mem::take(order);
    let mut second = halve(&mut first);
    let mut out = Vec::with_capacity(ARITY);
    for half in [&mut first, &mut second] {
        if half.len() > 1 {
            let upper = halve(half);
            out.push(std::mem::take(half));
            out.push(upper);
        } else if !half.is_empty() {
            out.push(std::mem::take(half));
        }
    }
    out
}

/// The node bounding the emitters `part`: the sphere around their box, the cone of their
/// normals, their power.
fn bounds_of(emitters: &[EmitterBounds], part: &[u32]) -> Node {
    let first = &emitters[part[0] as usize];
    let (mut lo, mut hi, mut cone, mut power) =
        (first.lo, first.hi, (first.axis, first.cos_spread), 0.0f64);
    for &i in part {
        let e = &emitters[i as usize];
        lo = lo.min(e.lo);
        hi = hi.max(e.hi);
        if part.len() > 1 {
            cone = cone_union(cone, (e.axis, e.cos_spread));
        }
        power += e.power as f64;
    }
    let cos_spread = cone.1.clamp(-1.0, 1.0);
    Node {
        centre: 0.5 * (lo + hi),
        radius2: 0.25 * (hi - lo).length_squared(),
        axis: cone.0,
        cos_spread,
        sin_spread: (1.0 - cos_spread * cos_spread).max(0.0).sqrt(),
        power: power as f32,
        leaf: part.len() == 1,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::light_bounds::LEAF;
    use crate::sampling::{uniform_sphere, uniform_triangle, Purpose, Rng};

    /// Random one-sided triangles in a 10-unit cube, with random powers.
    fn random_triangles(n: usize, rng: &mut Rng) -> Vec<[Vec3; 3]> {
        (0..n)
            .map(|_| {
                let a = Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 10.0;
                let e1 = uniform_sphere(rng.uniform2()) * rng.uniform();
                let e2 = uniform_sphere(rng.uniform2()) * rng.uniform();
                [a, a + e1, a + e2]
            })
            .collect()
    }

    fn bounds(tris: &[[Vec3; 3]], rng: &mut Rng) -> Vec<EmitterBounds> {
        tris.iter()
            .map(|&[a, b, c]| EmitterBounds {
                lo: a.min(b).min(c),
                hi: a.max(b).max(c),
                power: rng.uniform() + 0.01,
                axis: (b - a).cross(c - a).normalize(),
                cos_spread: 1.0,
            })
            .collect()
    }

    /// `count` downward-facing 0.2 x 0.2 emitters on a grid `width` wide at height `y`, the
    /// `i`-th of power `power(i)`.
    fn ceiling(
        width: usize,
        count: usize,
        y: f32,
        mut power: impl FnMut(usize) -> f32,
    ) -> Vec<EmitterBounds> {
        (0..count)
            .map(|i| {
                let c = Vec3::new((i % width) as f32, y, (i / width) as f32);
                EmitterBounds {
                    lo: c - Vec3::new(0.1, 0.0, 0.1),
                    hi: c + Vec3::new(0.1, 0.0, 0.1),
                    power: power(i),
                    axis: -Vec3::Y,
                    cos_spread: 1.0,
                }
            })
            .collect()
    }

    fn random_receiver(rng: &mut Rng) -> (Vec3, Vec3) {
        (
            Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 12.0 - 1.0,
            uniform_sphere(rng.uniform2()),
        )
    }

    /// Whether any of `samples` points of the triangle lights `(p, n)`: in front of the
    /// triangle's normal and above the receiver's plane.
    fn can_light(tri: &[Vec3; 3], p: Vec3, n: Vec3, rng: &mut Rng) -> bool {
        let [a, b, c] = *tri;
        let nl = (b - a).cross(c - a).normalize();
        (0..64).any(|_| {
            let bary = uniform_triangle(rng.uniform2());
            let y = a * (1.0 - bary.x - bary.y) + b * bary.x + c * bary.y;
            let w = (p - y).normalize();
            nl.dot(w) > 1e-3 && n.dot(-w) > 1e-3
        })
    }

    /// The probabilities of all emitters sum to at most one, to one where every emitter lights
    /// the receiver, and every emitter that can light the receiver has a positive probability.
    #[test]
    fn probabilities_are_conservative_and_sum_to_at_most_one() {
        let mut rng = Rng::new(3, 0, 0, Purpose::Test);
        for n_tris in [1usize, 2, 3, 17, 300] {
            let tris = random_triangles(n_tris, &mut rng);
            let tree = EmitterTree::build(&bounds(&tris, &mut rng)).unwrap();
            for _ in 0..200 {
                let (p, n) = random_receiver(&mut rng);
                let pmf: Vec<f64> = (0..n_tris).map(|i| tree.pmf(p, n, i)).collect();
                let sum: f64 = pmf.iter().sum();
                assert!(sum <= 1.0 + 1e-9, "{n_tris} emitters: sum {sum}");
                for (i, tri) in tris.iter().enumerate() {
                    if can_light(tri, p, n, &mut rng) {
                        assert!(pmf[i] > 0.0, "emitter {i} lights {p} but has pmf 0");
                    }
                }
            }
        }
        // A receiver below a ceiling of downward-facing emitters is lit by all of them: no
        // mass is lost in dead ends.
        let mut ceiling = ceiling(10, 100, 5.0, |i| 1.0 + (i % 7) as f32);
        ceiling[17].power = 0.0; // left out of the tree, never drawn
        let tree = EmitterTree::build(&ceiling).unwrap();
        let p = Vec3::new(4.5, 0.0, 4.5);
        assert_eq!(tree.pmf(p, Vec3::Y, 17), 0.0);
        let sum: f64 = (0..100).map(|i| tree.pmf(p, Vec3::Y, i)).sum();
        assert!((sum - 1.0).abs() < 1e-9, "sum {sum}");
        // Above the ceiling nothing is lit.
        assert_eq!(tree.sample(Vec3::new(4.5, 6.0, 4.5), Vec3::Y, 0.3), None);
    }

    /// Draws `draws` stratified samples at `(p, n)` and checks them against `pmf`: each
    /// sample's probability is the one `pmf` retraces, the emitters are drawn with their
    /// probabilities and the descents that end nowhere with the rest (counts within 5 standard
    /// errors).
    fn check_samples(tree: &EmitterTree, count: usize, p: Vec3, n: Vec3, rng: &mut Rng) {
        let pmf: Vec<f64> = (0..count).map(|i| tree.pmf(p, n, i)).collect();
        let draws = 20_000;
        let mut counts = vec![0u32; count];
        let mut none = 0;
        for j in 0..draws {
            let u = (j as f64 + rng.uniform_f64()) / draws as f64;
            match tree.sample(p, n, u) {
                Some((i, q, rest)) => {
                    assert!((q - pmf[i]).abs() <= 1e-12 * pmf[i].max(1e-300) + 1e-15);
                    assert!((0.0..1.0).contains(&rest));
                    counts[i] += 1;
                }
                None => none += 1,
            }
        }
        let dead = (1.0 - pmf.iter().sum::<f64>()).max(0.0);
        let se = |q: f64| (q * (1.0 - q) / draws as f64).sqrt() * draws as f64;
        assert!((none as f64 - dead * draws as f64).abs() <= 5.0 * se(dead) + 1.0);
        for i in 0..count {
            let expected = pmf[i] * draws as f64;
            assert!(
                (counts[i] as f64 - expected).abs() <= 5.0 * se(pmf[i]) + 1.0,
                "emitter {i}: {} draws, expected {expected}",
                counts[i]
            );
        }
    }

    /// Samples follow the pmf among random triangles and a point light.
    #[test]
    fn samples_follow_the_pmf() {
        let mut rng = Rng::new(4, 0, 0, Purpose::Test);
        let tris = random_triangles(40, &mut rng);
        let mut b = bounds(&tris, &mut rng);
        b.push(EmitterBounds {
            lo: Vec3::splat(5.0),
            hi: Vec3::splat(5.0),
            power: 3.0,
            axis: Vec3::Z,
            cos_spread: -1.0,
        });
        let tree = EmitterTree::build(&b).unwrap();
        for _ in 0..20 {
            let (p, n) = random_receiver(&mut rng);
            check_samples(&tree, b.len(), p, n, &mut rng);
        }
    }

    /// Seen from afar, a ceiling's clusters are drawn from by power: the probabilities still
    /// sum to one, and samples follow them.
    #[test]
    fn far_clusters_keep_the_probabilities() {
        let mut rng = Rng::new(6, 0, 0, Purpose::Test);
        let ceiling = ceiling(20, 400, 100.0, |_| 0.5 + rng.uniform());
        let tree = EmitterTree::build(&ceiling).unwrap();
        let (p, n) = (Vec3::new(3.0, 0.0, 12.0), Vec3::Y);
        let x = receiver(p, n);
        let far = tree.groups.iter().filter(|g| x.bound(g).1 != 0).count();
        assert!(
            far > 0,
            "no far cluster: the test would not exercise the rule"
        );
        let sum: f64 = (0..ceiling.len()).map(|i| tree.pmf(p, n, i)).sum();
        assert!((sum - 1.0).abs() < 1e-9, "sum {sum}");
        check_samples(&tree, ceiling.len(), p, n, &mut rng);
    }

    /// The emitters' trails lead to their own leaves, and each emitter sits in one leaf.
    #[test]
    fn every_emitter_has_one_leaf() {
        let mut rng = Rng::new(5, 0, 0, Purpose::Test);
        let tris = random_triangles(77, &mut rng);
        let tree = EmitterTree::build(&bounds(&tris, &mut rng)).unwrap();
        let mut seen = vec![0; tris.len()];
        for g in &tree.groups {
            for &c in &g.child {
                if c != LEAF && c & EMITTER != 0 {
                    seen[(c & !EMITTER) as usize] += 1;
                }
            }
        }
        assert!(seen.iter().all(|&s| s == 1));
        for i in 0..tris.len() {
            let (bits, depth) = tree.trail[i];
            let mut payload = 0;
            for level in 0..depth {
                payload = tree.groups[payload as usize].child[(bits >> (2 * level) & 3) as usize];
                if level + 1 < depth {
                    assert_eq!(payload & EMITTER, 0);
                }
            }
            assert_eq!(payload, i as u32 | EMITTER);
        }
    }
}
