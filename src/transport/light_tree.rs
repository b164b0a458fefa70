//! A light tree over one pass's VPLs, for gathering `K` VPLs per shading point instead of all of
//! them (stochastic lightcuts, Yuksel 2019; the bounds of Conty and Kulla 2018; docs/design.md
//! section 13).
//!
//! The VPLs are sorted along a Morton curve over their bounding box, and the tree is 4-wide over
//! that order: a node covers a contiguous range of VPLs, split into four near-equal quarters
//! down to leaves of at most [`LEAF_SIZE`]. The ranges follow from the VPL count alone, so
//! nodes store none; the four children of a node are adjacent (breadth-first order), so a level
//! of a descent reads one run of memory. Each node keeps its bounding box, a cone bounding its
//! VPLs' normals and their total power (luminance), the four children of a node stored field by
//! field so that one pass of 4-lane arithmetic bounds them all. A sample descends from the
//! root, choosing a child with probability proportional to an importance bound at the shading
//! point `x`,
//!
//! `I(node, x) = Phi * cos_x^bound * cos_y^bound * f_x^bound / max(d^2, r^2)`,
//!
//! (`d` the distance to the centre of the node's box, `r` its half diagonal), and in the leaf one VPL with
//! probability proportional to its own `lum(Phi) cos_x cos_y f_x / d^2`. The cosine and lobe
//! bounds hold for every point of the box, so a node's importance is 0 only where none of its
//! VPLs can light `x`: `q_y(x) > 0` wherever `c_y(x) > 0`, and `c_y / q_y` is unbiased for the sum
//! over all VPLs. The `K` draws of a shading point share one stratified descent, and a node far
//! from `x` at or below the cluster level is drawn from by power through a binary search over
//! prefix sums of its VPLs' power (design doc 13).

use crate::geometry::{cone_about, luminance, reflect};
use crate::material::Material;
use crate::sampling::light_bounds::{choose, lane_probability, Group, LEAF};
pub use crate::sampling::light_bounds::{Node, ReceiverBound, ARITY};
use crate::sampling::Rng;
use crate::transport::receiver::Receiver;
use crate::transport::vpl_set::VplSet;
use glam::Vec3;
use rayon::prelude::*;
use smallvec::SmallVec;
use std::ops::Range;

/// The importance bound of receiver `x`: its Phong lobe about the mirror direction of `wo`,
/// or a constant for a Lambert receiver.
pub fn receiver_bound(x: &Receiver) -> ReceiverBound {
    let lobe = match x.bsdf {
        Material::Phong(m) => Some((
            reflect(x.wo, x.n),
            m.exponent,
            luminance(m.kd) * std::f32::consts::FRAC_1_PI,
            luminance(m.ks) * (m.exponent + 2.0) * 0.5 * std::f32::consts::FRAC_1_PI,
        )),
        _ => None,
    };
    ReceiverBound::new(x.p, x.n, lobe)
}

/// Most VPLs in a leaf.
pub const LEAF_SIZE: usize = 4;

/// Most VPLs of a node that a far receiver draws from by power alone.
pub const CLUSTER_MAX: usize = 256;

/// The units of power each cluster-level node's VPLs share in its prefix sums: every VPL of
/// positive power has at least one, and the node's shares add up to exactly this.
const UNITS: u32 = u16::MAX as u32;

/// A node while the tree is built: its box instead of the sphere, its first child's index in
/// the breadth-first order.
#[derive(Clone, Copy, Debug)]
struct BuildNode {
    lo: Vec3,
    hi: Vec3,
    axis: Vec3,
    cos_spread: f32,
    power: f32,
    child: u32,
}

impl BuildNode {
    fn finish(&self) -> Node {
        let c = self.cos_spread.clamp(-1.0, 1.0);
        Node {
            centre: 0.5 * (self.lo + self.hi),
            radius2: 0.25 * (self.hi - self.lo).length_squared(),
            axis: self.axis,
            cos_spread: c,
            sin_spread: (1.0 - c * c).max(0.0).sqrt(),
            power: self.power,
            leaf: self.child == LEAF,
        }
    }
}

/// The `k`-th of the [`ARITY`] quarters of `range`.
#[inline]
fn quarter(range: &Range<usize>, k: usize) -> Range<usize> {
    let n = range.end - range.start;
    range.start + n * k / ARITY..range.start + n * (k + 1) / ARITY
}

/// The tree over one VPL set.
#[derive(Clone, Debug, Default)]
pub struct LightTree {
    /// The root's children first, then each level's groups in order; empty where the root is
    /// a leaf.
    groups: Vec<Group>,
    /// The root (its bounds are never read by a descent).
    root: Option<Node>,
    /// The cluster level: the first depth whose nodes hold at most [`CLUSTER_MAX`] VPLs, by the
    /// smallest and largest count there (no other depth has counts in that span, so a node is
    /// at or below that level exactly where it holds at most the largest); `None` where its
    /// nodes are leaves.
    cluster_len: Option<(usize, usize)>,
    /// `prefix[i]`: the units of power ([`UNITS`] per node, shared in proportion to
    /// `lum(Phi)`) of the VPLs before `i` in its cluster-level node, so that any far node at or
    /// below that level is drawn from by power with a binary search over its own range (two
    /// bytes per VPL: the search's lines are few enough to load ahead).
    prefix: Vec<u16>,
    /// VPLs under the root.
    pub len: usize,
}

/// One VPL that a stratified descent chose: its index in the sorted set, how many of the `K`
/// draws chose it, and its probability `q_y(x)` per draw.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drawn {
    pub index: usize,
    pub count: u32,
    pub q: f64,
}

/// A node a stratified descent has yet to visit: its group (or [`LEAF`]), its range, the
/// draws it carries and the probability of reaching it.
type Pending = (u32, Range<usize>, u32, f64);

/// Where one level of a lone draw leaves it.
enum Step {
    /// At its VPL and probability, or `None` at a dead end.
    Done(Option<(usize, f64)>),
    Next(Single),
}

/// A draw descending alone: its node (a group, [`LEAF`] or [`CLUSTER`]), range, probability
/// so far and uniform number.
#[derive(Clone, Copy)]
struct Single {
    at: u32,
    start: usize,
    len: usize,
    q: f64,
    u: f64,
}

/// Where a lone draw has reached a far cluster: it draws by power in the next step, so that
/// [`LightTree::touch`] loads the prefix sums it searches with the other draws' nodes.
const CLUSTER: u32 = LEAF - 1;

impl LightTree {
    /// Sorts `vpls` along a Morton curve and builds the tree over them. Drops their stored
    /// shadow-ray targets first ([`VplSet::drop_targets`]): a draw computes its VPL's.
    pub fn build(vpls: &mut VplSet) -> LightTree {
        let n = vpls.len();
        if n == 0 {
            return LightTree::default();
        }
        vpls.drop_targets();
        morton_sort(vpls);
        // Breadth-first layout: each level's ranges, children appended four at a time, so
        // that node `j > 0` is lane `(j - 1) % 4` of group `(j - 1) / 4`.
        let mut ranges: Vec<Range<usize>> = Vec::with_capacity(n / 2 + 1);
        ranges.push(0..n);
        let mut child = vec![LEAF; 1];
        let mut levels: Vec<Range<usize>> = Vec::new();
        levels.push(0..1);
        loop {
            let level = levels.last().unwrap().clone();
            let start = ranges.len();
            for i in level {
                if ranges[i].len() > LEAF_SIZE {
                    child[i] = ranges.len() as u32;
                    for k in 0..ARITY {
                        let q = quarter(&ranges[i], k);
                        ranges.push(q);
                        child.push(LEAF);
                    }
                }
            }
            if ranges.len() == start {
                break;
            }
            levels.push(start..ranges.len());
        }
        // Bounds bottom-up: leaves from their VPLs, then each level from its children.
        let lum: Vec<f32> = vpls
            .power
            .par_iter()
            .map(|&p| luminance(p).max(0.0))
            .collect();
        let mut nodes: Vec<BuildNode> = (0..ranges.len())
            .into_par_iter()
            .map(|i| match child[i] {
                LEAF => leaf(vpls, &lum, ranges[i].clone()),
                c => BuildNode { child: c, ..EMPTY },
            })
            .collect();
        for level in levels.iter().rev() {
            let merged: Vec<(usize, BuildNode)> = level
                .clone()
                .into_par_iter()
                .filter(|&i| nodes[i].child != LEAF)
                .map(|i| (i, merge(&nodes, nodes[i].child as usize)))
                .collect();
            for (i, node) in merged {
                nodes[i] = node;
            }
        }
        let groups = nodes[1..]
            .par_chunks(ARITY)
            .map(|chunk| {
                Group::new(chunk.iter().map(|b| {
                    let child = match b.child {
                        LEAF => LEAF,
                        c => (c - 1) / ARITY as u32,
                    };
                    (b.finish(), child)
                }))
            })
            .collect();
        // The cluster level and its nodes' prefix sums.
        let level = levels
            .iter()
            .find(|l| {
                ranges[l.start..l.end]
                    .iter()
                    .all(|r| r.len() <= CLUSTER_MAX)
            })
            .cloned()
            .unwrap_or(0..1);
        let lens = level.clone().map(|i| ranges[i].len());
        let (lo, hi) = (lens.clone().min().unwrap_or(0), lens.max().unwrap_or(0));
        let cluster_len = (lo > LEAF_SIZE).then_some((lo, hi));
        let mut prefix = vec![0u16; if cluster_len.is_some() { n } else { 0 }];
        if cluster_len.is_some() {
            // The level's ranges tile 0..n in order: split the sums at their ends.
            let mut rest: &mut [u16] = &mut prefix;
            let mut parts = Vec::with_capacity(level.len());
            for i in level {
                let (part, tail) = rest.split_at_mut(ranges[i].len());
                parts.push((part, &lum[ranges[i].clone()]));
                rest = tail;
            }
            parts
                .into_par_iter()
                .for_each(|(part, lum)| unit_prefix(lum, part));
        }
        LightTree {
            groups,
            root: Some(nodes[0].finish()),
            cluster_len,
            prefix,
            len: n,
        }
    }

    /// Bytes the tree takes per VPL.
    pub fn bytes_per_vpl(&self) -> f64 {
        let bytes = self.groups.len() * std::mem::size_of::<Group>()
            + self.prefix.len() * std::mem::size_of::<u16>()
            + std::mem::size_of::<Self>();
        bytes as f64 / self.len.max(1) as f64
    }

    /// Calls `f` with every node (in breadth-first numbering, the root 0) and its range of
    /// VPLs.
    pub fn for_each_node(&self, mut f: impl FnMut(usize, &Node, Range<usize>)) {
        let Some(root) = &self.root else {
            return;
        };
        f(0, root, 0..self.len);
        let mut stack = vec![];
        if !self.groups.is_empty() {
            stack.push((0usize, 0..self.len));
        }
        while let Some((g, range)) = stack.pop() {
            let group = &self.groups[g];
            for k in 0..ARITY {
                let r = quarter(&range, k);
                f(1 + ARITY * g + k, &group.node(k), r.clone());
                if group.child[k] != LEAF {
                    stack.push((group.child[k] as usize, r));
                }
            }
        }
    }

    /// Draws one VPL for `x` by descending the tree with the uniform number `u`: its index in
    /// `vpls` (as sorted by [`LightTree::build`]) and its probability `q_y(x)`. `None` where
    /// the descent ends at a node none of whose children (or VPLs) can light `x`.
    pub fn sample(&self, vpls: &VplSet, x: &ReceiverBound, u: f64) -> Option<(usize, f64)> {
        let mut draw = Single {
            at: if self.groups.is_empty() { LEAF } else { 0 },
            start: 0,
            len: self.len,
            q: 1.0,
            u,
        };
        loop {
            match self.step(vpls, x, draw) {
                Step::Done(found) => return found,
                Step::Next(next) => draw = next,
            }
        }
    }

    /// One level of a lone draw: `u` picks the child its share falls in, then is stretched
    /// over that share for the next level. Ends in a leaf, in a far cluster or at a dead end.
    #[inline]
    fn step(&self, vpls: &VplSet, x: &ReceiverBound, d: Single) -> Step {
        let range = d.start..d.start + d.len;
        if d.at == CLUSTER {
            let found = self.cluster_draw(range, d.u);
            return Step::Done(found.map(|(i, pc)| (i, d.q * pc)));
        }
        if d.at == LEAF {
            let w = leaf_weights(vpls, range.clone(), x);
            return Step::Done(choose(&w, d.u).map(|(k, p, _)| (range.start + k, d.q * p)));
        }
        let group = &self.groups[d.at as usize];
        let (w, far) = x.bound(group);
        let Some((k, p, u)) = choose(&w, d.u) else {
            return Step::Done(None);
        };
        let (r, q) = (quarter(&range, k), d.q * p);
        let at = if self.is_cluster(group.child[k], &r, far, k) {
            CLUSTER
        } else {
            group.child[k]
        };
        Step::Next(Single {
            at,
            start: r.start,
            len: r.len(),
            q,
            u,
        })
    }

    /// Whether the child `at` (lane `lane` of its group, over `range`) is drawn from by power
    /// alone: an internal node at or below the cluster level, far from `x` (`far`'s bit).
    #[inline]
    fn is_cluster(&self, at: u32, range: &Range<usize>, far: u32, lane: usize) -> bool {
        match self.cluster_len {
            Some((_, hi)) => at != LEAF && far & (1 << lane) != 0 && range.len() <= hi,
            None => false,
        }
    }

    /// The far cluster `range` with its units of power, read once for all its draws.
    #[inline]
    fn far(&self, range: Range<usize>) -> FarCluster<'_> {
        let lo = self.prefix[range.start] as u32;
        // The next node at the cluster level starts again from 0; a node inside one never
        // ends at 0 units unless it holds no power, and then it is never drawn from.
        let hi = match self.prefix.get(range.end) {
            Some(&s) if s > 0 => s as u32,
            _ => UNITS,
        };
        FarCluster {
            start: range.start,
            sums: &self.prefix[range],
            lo,
            hi,
        }
    }

    /// One draw from the far cluster `range` by power: [`FarCluster::draw`].
    #[inline]
    fn cluster_draw(&self, range: Range<usize>, u: f64) -> Option<(usize, f64)> {
        self.far(range).draw(u)
    }

    /// The probability of the `y`-th VPL of the far cluster `range` within it, as
    /// [`LightTree::cluster_draw`] draws it.
    #[inline]
    fn within_cluster(&self, range: Range<usize>, y: usize) -> f64 {
        self.far(range).share(y)
    }

    /// `count` draws from the far cluster `range` (reached with probability `q`) by power,
    /// stratified over its units of power: `count lum_y / Phi_node` each on average, equal
    /// draws merged.
    fn cluster_split(&self, range: Range<usize>, count: u32, q: f64, u: f64, out: &mut Vec<Drawn>) {
        let far = self.far(range);
        let first = out.len();
        for j in 0..count {
            let Some((y, p)) = far.draw((j as f64 + u) / count as f64) else {
                continue;
            };
            // The targets increase with j: an equal draw is the last one pushed.
            match out[first..].last_mut() {
                Some(d) if d.index == y => d.count += 1,
                _ => out.push(Drawn {
                    index: y,
                    count: 1,
                    q: q * p,
                }),
            }
        }
    }

    /// The `k` draws of a shading point, stratified: one descent carries all of them, and at
    /// each node splits its count among the children by systematic sampling (an expected
    /// `count * p_child` each), so that shared nodes are bounded once and a VPL chosen by
    /// several draws comes back once with its count. `E[count_y] = k q_y(x)`, so
    /// `sum count_y c_y / (k q_y)` is unbiased for the full sum. Draws lost in dead ends (no
    /// child can light `x`) are left out.
    pub fn sample_stratified(
        &self,
        vpls: &VplSet,
        x: &ReceiverBound,
        k: u32,
        rng: &mut Rng,
        out: &mut Vec<Drawn>,
    ) {
        out.clear();
        if self.len == 0 || k == 0 {
            return;
        }
        let mut stack: SmallVec<[Pending; 64]> = SmallVec::new();
        let mut singles: SmallVec<[Single; 64]> = SmallVec::new();
        stack.push((
            if self.groups.is_empty() { LEAF } else { 0 },
            0..self.len,
            k,
            1.0,
        ));
        while let Some((at, range, count, q)) = stack.pop() {
            if count == 1 {
                // One draw left: no more sharing; descended below with the others.
                singles.push(Single {
                    at,
                    start: range.start,
                    len: range.len(),
                    q,
                    u: rng.uniform_f64(),
                });
                continue;
            }
            if at == LEAF {
                let w = leaf_weights(vpls, range.clone(), x);
                let (counts, p) = split(&w, count, rng.uniform_f64());
                for lane in 0..LEAF_SIZE {
                    if counts[lane] > 0 {
                        out.push(Drawn {
                            index: range.start + lane,
                            count: counts[lane],
                            q: q * p[lane],
                        });
                    }
                }
                continue;
            }
            let group = &self.groups[at as usize];
            let (w, far) = x.bound(group);
            let (counts, p) = split(&w, count, rng.uniform_f64());
            for lane in (0..ARITY).rev() {
                if counts[lane] > 0 {
                    let r = quarter(&range, lane);
                    let child = group.child[lane];
                    if self.is_cluster(child, &r, far, lane) {
                        let u = rng.uniform_f64();
                        self.cluster_split(r, counts[lane], q * p[lane], u, out);
                    } else {
                        stack.push((child, r, counts[lane], q * p[lane]));
                    }
                }
            }
        }
        // The lone draws a level at a time, all of them: their node loads are independent,
        // so the misses of one overlap the arithmetic of the others.
        while !singles.is_empty() {
            self.touch(vpls, &singles);
            let mut i = 0;
            while i < singles.len() {
                match self.step(vpls, x, singles[i]) {
                    Step::Next(next) => {
                        singles[i] = next;
                        i += 1;
                    }
                    Step::Done(found) => {
                        if let Some((index, q)) = found {
                            out.push(Drawn { index, count: 1, q });
                        }
                        singles.swap_remove(i);
                    }
                }
            }
        }
    }

    /// Loads the first word of each cache line that the next level of `singles` reads, all
    /// before any of them is bounded: the loads are independent, so their misses overlap each
    /// other instead of each stalling the arithmetic that needs it (a prefetch without
    /// `unsafe`).
    #[inline]
    fn touch(&self, vpls: &VplSet, singles: &[Single]) {
        let mut sum = 0.0f32;
        for d in singles {
            if d.at == CLUSTER {
                // Sixteen words 16 apart: every line of the binary search's range (at most
                // [`CLUSTER_MAX`] two-byte sums, which need not start on a line).
                for k in 0..16 {
                    sum += self.prefix[d.start + d.len * k / 16] as f32;
                }
            } else if d.at == LEAF {
                sum += vpls.touch(d.start);
            } else {
                sum += self.groups[d.at as usize].touch();
            }
        }
        std::hint::black_box(sum);
    }

    /// `q_y(x)` of VPL `index`: the probability that [`LightTree::sample`] returns it.
    pub fn probability(&self, vpls: &VplSet, x: &ReceiverBound, index: usize) -> f64 {
        let mut range = 0..self.len;
        let mut q = 1.0f64;
        let mut at = if self.groups.is_empty() { LEAF } else { 0 };
        loop {
            if at == LEAF {
                let w = leaf_weights(vpls, range.clone(), x);
                return q * lane_probability(&w, index - range.start);
            }
            let group = &self.groups[at as usize];
            let (w, far) = x.bound(group);
            let k = (0..ARITY)
                .find(|&k| quarter(&range, k).contains(&index))
                .unwrap_or(ARITY - 1);
            q *= lane_probability(&w, k);
            if !(q > 0.0) {
                return 0.0;
            }
            range = quarter(&range, k);
            at = group.child[k];
            if self.is_cluster(at, &range, far, k) {
                let y = index - range.start;
                return q * self.within_cluster(range, y);
            }
        }
    }
}

/// `count` draws split among the lanes of `w` by systematic sampling with the uniform `u`:
/// lane `j` gets `floor(count C_j + u) - floor(count C_{j-1} + u)` (`C` the cumulative
/// probabilities), `count p_j` in expectation and within one of it always; and the
/// probabilities `p`. No draws where every weight is 0.
#[inline]
pub fn split<const N: usize>(w: &[f32; N], count: u32, u: f64) -> ([u32; N], [f64; N]) {
    let mut counts = [0u32; N];
    let mut p = [0.0f64; N];
    let total: f64 = w.iter().map(|&v| v as f64).sum();
    if !(total > 0.0) {
        return (counts, p);
    }
    let Some(last) = (0..N).rev().find(|&k| w[k] > 0.0) else {
        return (counts, p);
    };
    let n = count as f64;
    let (mut acc, mut below) = (0.0f64, 0u32);
    for k in 0..=last {
        p[k] = w[k] as f64 / total;
        acc += w[k] as f64;
        let upto = if k == last {
            count
        } else {
            // Truncation is the floor of this non-negative value (and no libm call).
            ((n * acc / total + u) as u32).min(count)
        };
        counts[k] = upto.saturating_sub(below);
        below = below.max(upto);
    }
    (counts, p)
}

/// A far cluster's units of power: `sums` its VPLs' prefix sums (from `start` in the set),
/// `lo..hi` the units it holds in its cluster-level node.
struct FarCluster<'a> {
    start: usize,
    sums: &'a [u16],
    lo: u32,
    hi: u32,
}

impl FarCluster<'_> {
    /// The VPL whose units of power hold the uniform number `u`, and its probability within
    /// the cluster, its units over the cluster's: about `lum(Phi_y) / Phi_node`, and exactly
    /// what the search draws.
    #[inline]
    fn draw(&self, u: f64) -> Option<(usize, f64)> {
        let (lo, hi) = (self.lo, self.hi);
        if hi <= lo {
            return None;
        }
        let target = lo + ((u * (hi - lo) as f64) as u32).min(hi - lo - 1);
        let y = self.sums.partition_point(|&s| s as u32 <= target).max(1) - 1;
        let p = self.share(y);
        (p > 0.0).then_some((self.start + y, p))
    }

    /// The probability of the `y`-th VPL within the cluster, as [`FarCluster::draw`] draws it.
    #[inline]
    fn share(&self, y: usize) -> f64 {
        let end = match self.sums.get(y + 1) {
            Some(&s) => s as u32,
            None => self.hi,
        };
        let units = end.saturating_sub(self.sums[y] as u32);
        if self.hi > self.lo {
            units as f64 / (self.hi - self.lo) as f64
        } else {
            0.0
        }
    }
}

/// The exclusive prefix sums of one cluster-level node's units of power: `UNITS` shared in
/// proportion to `lum`, one to every VPL of positive `lum` first (so that each can be drawn)
/// and none to the others. The sums round the cumulative share, so every VPL's units are
/// within one of `1 + spare lum / total` and they add up to `UNITS` exactly.
fn unit_prefix(lum: &[f32], out: &mut [u16]) {
    let total: f64 = lum.iter().map(|&l| l as f64).sum();
    let positive = lum.iter().filter(|&&l| l > 0.0).count() as u32;
    if !(total > 0.0) {
        out.fill(0);
        return;
    }
    debug_assert!(positive <= CLUSTER_MAX as u32);
    let spare = (UNITS - positive) as f64;
    let (mut cumulative, mut counted) = (0.0f64, 0u32);
    for (p, &l) in out.iter_mut().zip(lum) {
        // `cumulative / total` is at most 1 (exactly 1 once every VPL is summed).
        *p = (counted + (spare * (cumulative / total)) as u32) as u16;
        if l > 0.0 {
            cumulative += l as f64;
            counted += 1;
        }
    }
}

/// A node before its bounds are known.
const EMPTY: BuildNode = BuildNode {
    lo: Vec3::splat(f32::INFINITY),
    hi: Vec3::splat(f32::NEG_INFINITY),
    axis: Vec3::Z,
    cos_spread: 1.0,
    power: 0.0,
    child: LEAF,
};

/// Reorders `vpls` along a Morton curve over their bounding box, so that contiguous ranges
/// are compact in space. A VPL's code and index share one `u64`, sorted as a plain integer:
/// the index in the low bits, the code above it with as many bits per axis as are left (14 at
/// a million VPLs, 10 at four billion; at most 21).
fn morton_sort(vpls: &mut VplSet) {
    let n = vpls.len();
    let (lo, hi) = vpls
        .position
        .par_iter()
        .fold(
            || (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        )
        .reduce(
            || (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |a, b| (a.0.min(b.0), a.1.max(b.1)),
        );
    let index_bits = usize::BITS - n.saturating_sub(1).leading_zeros();
    let bits = ((64 - index_bits) / 3).min(21);
    let top = ((1u64 << bits) - 1) as f32;
    let scale = top / (hi - lo).max(Vec3::splat(f32::MIN_POSITIVE));
    let mut keys: Vec<u64> = vpls
        .position
        .par_iter()
        .enumerate()
        .map(|(i, &p)| {
            let c = ((p - lo) * scale).clamp(Vec3::ZERO, Vec3::splat(top));
            let code = spread(c.x as u64) | (spread(c.y as u64) << 1) | (spread(c.z as u64) << 2);
            code << index_bits | i as u64
        })
        .collect();
    keys.par_sort_unstable();
    let mask = (1u64 << index_bits) - 1;
    let order: Vec<usize> = keys.into_par_iter().map(|k| (k & mask) as usize).collect();
    vpls.retain(&order);
}

/// The low 21 bits of `v` spread to every third bit.
#[inline]
fn spread(v: u64) -> u64 {
    let mut x = v & 0x1f_ffff;
    x = (x | x << 32) & 0x1f_0000_0000_ffff;
    x = (x | x << 16) & 0x1f_0000_ff00_00ff;
    x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
    x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
    x = (x | x << 2) & 0x1249_2492_4924_9249;
    x
}

fn leaf(vpls: &VplSet, lum: &[f32], range: Range<usize>) -> BuildNode {
    let mut node = EMPTY;
    let mut cones = [(Vec3::Z, 1.0); LEAF_SIZE];
    for (cone, i) in cones.iter_mut().zip(range.clone()) {
        let p = vpls.position[i];
        node.lo = node.lo.min(p);
        node.hi = node.hi.max(p);
        node.power += lum[i];
        cone.0 = vpls.normal[i];
    }
    (node.axis, node.cos_spread) = cone_about(&cones[..range.len()]);
    node
}

/// The internal node over the four children starting at `first`.
fn merge(nodes: &[BuildNode], first: usize) -> BuildNode {
    let children = &nodes[first..first + ARITY];
    let mut node = BuildNode {
        child: first as u32,
        ..EMPTY
    };
    let mut cones = [(Vec3::Z, 1.0); ARITY];
    for (cone, c) in cones.iter_mut().zip(children) {
        node.lo = node.lo.min(c.lo);
        node.hi = node.hi.max(c.hi);
        node.power += c.power;
        *cone = (c.axis, c.cos_spread);
    }
    (node.axis, node.cos_spread) = cone_about(&cones);
    node
}

/// The weights of the VPLs of a leaf's `range` for `x`: `lum(Phi) cos_x cos_y f_x / d^2`, 0 where
/// culled (and in the lanes past the range's end).
#[inline]
fn leaf_weights(vpls: &VplSet, range: Range<usize>, x: &ReceiverBound) -> [f32; LEAF_SIZE] {
    let mut w = [0.0; LEAF_SIZE];
    for (slot, i) in w.iter_mut().zip(range) {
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
        *slot = lum * cos_x * cos_y * x.lobe_bound(dir, 1.0, 0.0) / d2;
    }
    w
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
            let normal = uniform_sphere(rng.uniform2());
            push_vpl(&mut set, p, normal, rng);
        }
        set
    }

    /// Appends a VPL at `p` with `normal` and a random power.
    fn push_vpl(set: &mut VplSet, p: Vec3, normal: Vec3, rng: &mut Rng) {
        set.position.push(p);
        set.normal.push(normal);
        set.target.push(p);
        set.power
            .push(Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) + 0.01);
        set.material.push(0);
        set.bounce.push(1);
    }

    fn random_receiver(rng: &mut Rng) -> ReceiverBound {
        ReceiverBound {
            p: Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 12.0 - 1.0,
            n: uniform_sphere(rng.uniform2()),
            lobe: None,
        }
    }

    /// Every VPL sits in exactly one leaf, every node's sphere and cone hold its VPLs, its power is
    /// theirs, and the Morton order keeps the set a permutation of itself.
    #[test]
    fn nodes_bound_their_vpls() {
        let mut rng = Rng::new(1, 0, 0, Purpose::Test);
        for n in [1, 3, 4, 5, 17, 1000] {
            let mut set = random_set(n, &mut rng);
            let before: f32 = set.power.iter().map(|&p| luminance(p)).sum();
            let tree = LightTree::build(&mut set);
            let after: f32 = set.power.iter().map(|&p| luminance(p)).sum();
            assert!((before - after).abs() <= 1e-3 * before);
            let mut covered = vec![0; n];
            tree.for_each_node(|_, node, range| {
                let mut power = 0.0;
                for i in range.clone() {
                    let p = set.position[i];
                    let d2 = (p - node.centre).length_squared();
                    assert!(
                        d2 <= node.radius2 * (1.0 + 1e-5) + 1e-9,
                        "{d2} > {}",
                        node.radius2
                    );
                    assert!(set.normal[i].dot(node.axis) >= node.cos_spread - 1e-4);
                    power += luminance(set.power[i]);
                    if node.is_leaf() {
                        covered[i] += 1;
                    }
                }
                assert!((power - node.power).abs() <= 1e-3 * power.max(1.0));
                assert!(!node.is_leaf() || range.len() <= LEAF_SIZE);
            });
            assert!(covered.iter().all(|&c| c == 1), "n = {n}");
        }
    }

    /// The probability that a draw ends where no VPL below can light `x` (a node whose
    /// children all bound 0, or a leaf whose VPLs all weigh 0).
    fn dead_end_mass(tree: &LightTree, vpls: &VplSet, x: &ReceiverBound) -> f64 {
        fn walk(
            t: &LightTree,
            v: &VplSet,
            x: &ReceiverBound,
            at: u32,
            r: Range<usize>,
            q: f64,
        ) -> f64 {
            if at == LEAF {
                let total: f32 = leaf_weights(v, r, x).iter().sum();
                return if total > 0.0 { 0.0 } else { q };
            }
            let group = &t.groups[at as usize];
            let (imp, far) = x.bound(group);
            let total: f64 = imp.iter().map(|&w| w as f64).sum();
            if !(total > 0.0) {
                return q;
            }
            (0..ARITY)
                .map(|k| {
                    let (p, r) = (imp[k] as f64 / total, quarter(&r, k));
                    if t.is_cluster(group.child[k], &r, far, k) {
                        // Drawn from by power: never a dead end (its bound is positive, so
                        // is its power).
                        return 0.0;
                    }
                    walk(t, v, x, group.child[k], r, q * p)
                })
                .sum()
        }
        let root = if tree.groups.is_empty() { LEAF } else { 0 };
        walk(tree, vpls, x, root, 0..tree.len, 1.0)
    }

    /// At every shading point the selection probabilities of all VPLs and the mass of the
    /// draws that end empty sum to one; a VPL that can light `x` is never left out; a sample
    /// reports its own probability.
    #[test]
    fn probabilities_sum_to_one_and_cover_every_contribution() {
        let mut rng = Rng::new(2, 0, 0, Purpose::Test);
        let mut dead_ends = 0;
        for trial in 0..20 {
            let mut set = random_set(50 + 37 * trial, &mut rng);
            let tree = LightTree::build(&mut set);
            for _ in 0..20 {
                let x = random_receiver(&mut rng);
                let q: Vec<f64> = (0..set.len())
                    .map(|i| tree.probability(&set, &x, i))
                    .collect();
                let mut any = false;
                for (i, &qi) in q.iter().enumerate() {
                    let d = (set.position[i] - x.p).normalize();
                    if x.n.dot(d) > 0.0 && -set.normal[i].dot(d) > 0.0 {
                        assert!(qi > 0.0, "VPL {i} can light x but is never drawn");
                        any = true;
                    }
                }
                let total: f64 = q.iter().sum();
                let empty = dead_end_mass(&tree, &set, &x);
                assert!((total + empty - 1.0).abs() < 1e-9, "{total} + {empty}");
                assert_eq!(any, total > 0.0);
                dead_ends += (empty > 0.0) as u32;
                for _ in 0..10 {
                    if let Some((i, p)) = tree.sample(&set, &x, rng.uniform_f64()) {
                        assert!((p - q[i]).abs() <= 1e-9 * q[i], "{p} vs {}", q[i]);
                    }
                }
            }
        }
        // The bookkeeping of empty draws was exercised.
        assert!(dead_ends > 0);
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
        assert!(
            bins >= 10 && chi2 < limit,
            "chi2 {chi2:.1} over {bins} bins"
        );
    }

    /// VPLs on two walls of a 10-unit box (flat normals, so that cluster nodes have narrow
    /// cones), of random power.
    fn planar_set(n: usize, rng: &mut Rng) -> VplSet {
        let mut set = VplSet::new(n as u32, VplFields::default());
        for i in 0..n {
            let (a, b) = (rng.uniform() * 10.0, rng.uniform() * 10.0);
            let (p, normal) = if i % 2 == 0 {
                (Vec3::new(a, 0.0, b), Vec3::Y)
            } else {
                (Vec3::new(a, b, 0.0), Vec3::Z)
            };
            push_vpl(&mut set, p, normal, rng);
        }
        set
    }

    /// The checks every receiver passes: the probabilities sum to one with the dead ends,
    /// every VPL that can light `x` can be drawn, samples report their own probabilities, and
    /// stratified draws count `k q_y` on average. Returns `q_y(x)` for every VPL.
    fn assert_draws_follow_q(
        tree: &LightTree,
        set: &VplSet,
        x: &ReceiverBound,
        rng: &mut Rng,
    ) -> Vec<f64> {
        let q: Vec<f64> = (0..set.len())
            .map(|i| tree.probability(set, x, i))
            .collect();
        for (i, &qi) in q.iter().enumerate() {
            let d = (set.position[i] - x.p).normalize();
            if x.n.dot(d) > 0.0 && -set.normal[i].dot(d) > 0.0 {
                assert!(qi > 0.0, "VPL {i} can light x but is never drawn");
            }
        }
        let total: f64 = q.iter().sum();
        let empty = dead_end_mass(tree, set, x);
        assert!((total + empty - 1.0).abs() < 1e-6, "{total} + {empty}");
        for _ in 0..50 {
            if let Some((i, p)) = tree.sample(set, x, rng.uniform_f64()) {
                assert!((p - q[i]).abs() <= 1e-9 * q[i], "{p} vs {}", q[i]);
            }
        }
        let (k, trials) = (16u32, 20_000);
        let mut sum = vec![0.0f64; set.len()];
        let mut drawn = Vec::new();
        for _ in 0..trials {
            tree.sample_stratified(set, x, k, rng, &mut drawn);
            for d in &drawn {
                assert!((d.q - q[d.index]).abs() <= 1e-9 * q[d.index]);
                sum[d.index] += d.count as f64;
            }
        }
        // Each VPL drawn often enough to test: its count against k q, within five Poisson
        // standard errors (stratification only lowers the variance).
        for (i, &qi) in q.iter().enumerate() {
            let expected = qi * k as f64 * trials as f64;
            if expected >= 50.0 {
                let got = sum[i];
                assert!(
                    (got - expected).abs() <= 5.0 * expected.sqrt(),
                    "{i}: {got} vs {expected}"
                );
            }
        }
        q
    }

    /// Whether the VPLs of `range` are drawn as a far cluster draws them: `q` within the
    /// range in proportion to their units of power (which `unit_prefix` shares in proportion
    /// to `lum`), where the leaf weights would have told them apart by distance.
    fn by_power(tree: &LightTree, q: &[f64], range: Range<usize>) -> bool {
        let total: f64 = q[range.clone()].iter().sum();
        total > 0.0
            && range.clone().all(|i| {
                let share = tree.within_cluster(range.clone(), i - range.start);
                (q[i] / total - share).abs() <= 1e-9
            })
    }

    /// Where far clusters are drawn from by power (receivers far from flat walls), the draws
    /// still follow their probabilities, and the cluster rule was taken: `q / lum` equal over
    /// a node at the cluster level, where the leaf weights would have told its VPLs apart by
    /// distance.
    #[test]
    fn far_clusters_keep_the_probabilities() {
        let mut rng = Rng::new(7, 0, 0, Purpose::Test);
        let mut set = planar_set(4000, &mut rng);
        let tree = LightTree::build(&mut set);
        let (lo, hi) = tree.cluster_len.expect("a cluster level");
        assert!(lo > LEAF_SIZE && hi <= CLUSTER_MAX);
        let mut clustered = 0;
        for trial in 0..6 {
            let x = ReceiverBound {
                p: Vec3::new(5.0, 5.0, 5.0)
                    + Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) * 4.0
                    + Vec3::new(1.0, 1.0, 1.0) * (20.0 + 10.0 * trial as f32),
                n: -(uniform_sphere(rng.uniform2()) * 0.5 + Vec3::ONE.normalize()).normalize(),
                lobe: None,
            };
            let q = assert_draws_follow_q(&tree, &set, &x, &mut rng);
            tree.for_each_node(|_, _, r| {
                if (lo..=hi).contains(&r.len()) && by_power(&tree, &q, r) {
                    clustered += 1;
                }
            });
        }
        assert!(clustered > 0, "no far cluster was drawn from by power");
    }

    /// Nearer the walls, where the cluster level's nodes are too wide to be far, their far
    /// descendants are drawn from by power (through the same prefix sums), and the draws still
    /// follow their probabilities.
    #[test]
    fn far_nodes_below_the_cluster_level_draw_by_power() {
        let mut rng = Rng::new(8, 0, 0, Purpose::Test);
        let mut set = planar_set(4000, &mut rng);
        let tree = LightTree::build(&mut set);
        let (lo, hi) = tree.cluster_len.expect("a cluster level");
        let mut below = 0;
        for trial in 0..6 {
            // 8 to 18 units above the floor's middle, looking down: the cluster level's nodes
            // (about 250 VPLs, 3.5 units across) are not far, those of 15 or 60 VPLs can be.
            let x = ReceiverBound {
                p: Vec3::new(
                    5.0 + rng.uniform(),
                    8.0 + 2.0 * trial as f32,
                    5.0 + rng.uniform(),
                ),
                n: -Vec3::Y,
                lobe: None,
            };
            let q = assert_draws_follow_q(&tree, &set, &x, &mut rng);
            let mut cluster_level = Vec::new();
            let mut smaller = Vec::new();
            tree.for_each_node(|_, _, r| {
                if (lo..=hi).contains(&r.len()) {
                    cluster_level.push(r);
                } else if r.len() < lo && r.len() > LEAF_SIZE {
                    smaller.push(r);
                }
            });
            below += smaller
                .into_iter()
                .filter(|r| {
                    let parent = cluster_level.iter().find(|c| c.contains(&r.start)).unwrap();
                    by_power(&tree, &q, r.clone()) && !by_power(&tree, &q, parent.clone())
                })
                .count();
        }
        assert!(
            below > 0,
            "no node below the cluster level was drawn from by power"
        );
    }

    /// The units of a cluster-level node: `UNITS` in all, at least one for every VPL of
    /// positive power and none for the others, each within one of one plus its share of the
    /// units left after those minimums.
    #[test]
    fn units_follow_the_power() {
        let mut rng = Rng::new(9, 0, 0, Purpose::Test);
        for trial in 0..200 {
            let n = 1 + (rng.uniform() * CLUSTER_MAX as f32) as usize % CLUSTER_MAX;
            let lum: Vec<f32> = (0..n)
                .map(|_| match rng.uniform() {
                    v if v < 0.2 => 0.0,
                    // Some VPLs a million times dimmer than the rest.
                    v if v < 0.3 => 1e-6 * rng.uniform(),
                    _ => rng.uniform(),
                })
                .collect();
            let mut prefix = vec![0u16; n];
            unit_prefix(&lum, &mut prefix);
            let total: f64 = lum.iter().map(|&l| l as f64).sum();
            if total == 0.0 {
                assert!(prefix.iter().all(|&p| p == 0));
                continue;
            }
            let units: Vec<u32> = (0..n)
                .map(|i| prefix.get(i + 1).map_or(UNITS, |&p| p as u32) - prefix[i] as u32)
                .collect();
            assert_eq!(units.iter().sum::<u32>(), UNITS, "trial {trial}");
            let positive = lum.iter().filter(|&&l| l > 0.0).count() as u32;
            let spare = (UNITS - positive) as f64;
            for (&u, &l) in units.iter().zip(&lum) {
                if l == 0.0 {
                    assert_eq!(u, 0);
                } else {
                    let share = spare * l as f64 / total;
                    assert!(
                        u >= 1 && (u as f64 - 1.0 - share).abs() < 1.0,
                        "{u} vs {share}"
                    );
                }
            }
        }
    }

    /// Systematic splitting hands out every draw, never strays more than one from `count p`,
    /// and gives `count p` on average over `u`.
    #[test]
    fn split_counts_are_systematic() {
        let mut rng = Rng::new(5, 0, 0, Purpose::Test);
        for _ in 0..200 {
            let mut w = [0.0f32; ARITY];
            for v in &mut w {
                // Some lanes empty, as where a child cannot light x.
                *v = if rng.uniform() < 0.3 {
                    0.0
                } else {
                    rng.uniform()
                };
            }
            let count = 1 + (rng.uniform() * 40.0) as u32;
            let total: f64 = w.iter().map(|&v| v as f64).sum();
            let steps = 1000;
            let mut mean = [0.0f64; ARITY];
            for j in 0..steps {
                let u = (j as f64 + 0.5) / steps as f64;
                let (counts, p) = split(&w, count, u);
                if total == 0.0 {
                    assert_eq!(counts, [0; ARITY]);
                    continue;
                }
                assert_eq!(counts.iter().sum::<u32>(), count);
                for k in 0..ARITY {
                    let expected = count as f64 * p[k];
                    assert!((counts[k] as f64 - expected).abs() < 1.0 + 1e-9);
                    assert!(w[k] > 0.0 || counts[k] == 0);
                    mean[k] += counts[k] as f64 / steps as f64;
                }
            }
            for k in 0..ARITY {
                if total > 0.0 {
                    // Midpoints of `steps` strata: the mean is exact to 1/steps per boundary.
                    let expected = count as f64 * w[k] as f64 / total;
                    assert!(
                        (mean[k] - expected).abs() <= 2.0 / steps as f64,
                        "{mean:?} {w:?}"
                    );
                }
            }
        }
    }

    /// A stratified descent chooses each VPL `k q_y` times on average (the unbiasedness of
    /// the tree gather), reports `q_y` itself, and loses only the dead ends' share of draws.
    #[test]
    fn stratified_draws_count_k_q_on_average() {
        let mut rng = Rng::new(6, 0, 0, Purpose::Test);
        let mut set = random_set(300, &mut rng);
        let tree = LightTree::build(&mut set);
        let k = 16;
        for _ in 0..4 {
            let x = random_receiver(&mut rng);
            let q: Vec<f64> = (0..set.len())
                .map(|i| tree.probability(&set, &x, i))
                .collect();
            let trials = 4000;
            let (mut sum, mut sum2) = (vec![0.0f64; set.len()], vec![0.0f64; set.len()]);
            let mut drawn = Vec::new();
            let mut kept = 0u64;
            for _ in 0..trials {
                tree.sample_stratified(&set, &x, k, &mut rng, &mut drawn);
                for d in &drawn {
                    assert!((d.q - q[d.index]).abs() <= 1e-9 * q[d.index]);
                    sum[d.index] += d.count as f64;
                    sum2[d.index] += (d.count as f64).powi(2);
                    kept += d.count as u64;
                }
            }
            for i in 0..set.len() {
                let expected = k as f64 * q[i];
                let mean = sum[i] / trials as f64;
                if expected == 0.0 {
                    assert_eq!(sum[i], 0.0);
                    continue;
                }
                // The standard error from the sample variance, floored by the binomial's for
                // rarely drawn VPLs; five of them is a failure.
                let var = (sum2[i] / trials as f64 - mean * mean).max(expected * (1.0 - q[i]));
                let se = (var / trials as f64).sqrt();
                assert!(
                    (mean - expected).abs() < 5.0 * se,
                    "VPL {i}: {mean} vs {expected}"
                );
            }
            let live = 1.0 - dead_end_mass(&tree, &set, &x);
            let expected = k as f64 * live * trials as f64;
            assert!((kept as f64 - expected).abs() <= 0.02 * expected + 1.0);
        }
    }

    #[test]
    fn morton_codes_interleave_the_axes() {
        assert_eq!(spread(1), 1);
        assert_eq!(spread(0b11), 0b1001);
        assert_eq!(spread(0x1f_ffff).count_ones(), 21);
        assert_eq!(spread(1 << 20), 1 << 60);
    }
}
