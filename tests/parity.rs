#![cfg(feature = "obvhs")]
//! The obvhs backend against Embree: the same answers on the same rays, for every scene under
//! `scenes/`, and against hand-computed hits on small soups.
//!
//! Run with `cargo test --release --features obvhs --test parity -- --nocapture` to see the
//! counts per scene (about 3 s for the 1e6 rays on two cores).
//!
//! Per scene, 1e5 rays from fixed seeds: camera rays through random pixels (30%), shadow segments
//! between random surface points built as the renderer builds them (40%, in groups of 16 sharing
//! an origin), rays aimed exactly at triangle edges and vertices from the camera, from surfaces and
//! from random points (25%), and rays from beside an edge nearly in the triangle's plane (5%).
//! Each is traced for the closest hit by both backends and tested for occlusion through both
//! backends' batch calls (checked against their single calls).
//!
//! Closest hits must name the same triangle unless the two distances are within 1e-5 (a tie on
//! a shared edge or coincident surfaces), at distances within 1e-4 and points within 1e-5
//! (relative); occlusion must agree on >= 99.99% of the camera and shadow rays of every scene.
//! Every other disagreement must be explained by the numerics of a ray that is ambiguous in
//! exact arithmetic too, found by a brute-force f64 scan of all triangles (run only on the rays
//! that disagree): the disputed crossing lies within a tiny relative distance (NEAR_REL, divided
//! by |cos|) of the triangle's boundary (near an edge; near-tangent when |cos| < 1e-2) or of
//! the interval's ends (near the segment end), and no clear crossing lies before it that one of
//! the backends would have skipped. For the same triangle at distances or points further apart,
//! only a near-tangent crossing may explain it, within the same rounding bound.

mod common;

use glam::{DVec3, Vec3};
use rayon::prelude::*;
use std::sync::Arc;
use std::time::Instant;
use wisp::accel::obvhs::ObvhsAccel;
use wisp::accel::{
    build, Accel, BackendKind, FilteredTriangles, Hit, HitFilter, Ray, TriangleSoup,
};
use wisp::geometry::offset_ray_origin;
use wisp::sampling::{uniform_triangle, Distribution1D, Purpose, Rng};
use wisp::scene::{load_scene, Scene};
use wisp::transport::Context;

// ---------------------------------------------------------------------------------------------
// Small hand-computed cases
// ---------------------------------------------------------------------------------------------

/// Triangle 0 in the plane z = 1: (0,0,1), (1,0,1), (0,1,1); triangle 1 the same at z = 3.
fn two_triangles() -> TriangleSoup {
    let near = [
        Vec3::new(0.0, 0.0, 1.0),
        Vec3::new(1.0, 0.0, 1.0),
        Vec3::new(0.0, 1.0, 1.0),
    ];
    let mut positions = near.to_vec();
    positions.extend(near.iter().map(|p| *p + Vec3::new(0.0, 0.0, 2.0)));
    TriangleSoup {
        positions,
        indices: vec![[0, 1, 2], [3, 4, 5]],
        filtered: None,
    }
}

fn both_backends(soup: &TriangleSoup) -> (Box<dyn Accel>, Box<dyn Accel>) {
    let embree = build(BackendKind::Embree, soup, 1).unwrap();
    let obvhs = build(BackendKind::Obvhs, soup, 1).unwrap();
    (embree, obvhs)
}

fn assert_hit(hit: Option<Hit>, t: f32, prim: u32, u: f32, v: f32) {
    let hit = hit.expect("a hit");
    assert_eq!(hit.prim, prim, "{hit:?}");
    assert!((hit.t - t).abs() < 1e-6, "t: {hit:?}, expected {t}");
    assert!(
        (hit.u - u).abs() < 1e-6 && (hit.v - v).abs() < 1e-6,
        "barycentrics: {hit:?}, expected ({u}, {v})"
    );
}

#[test]
fn small_soup_matches_hand_computed_hits() {
    let soup = two_triangles();
    let (embree, obvhs) = both_backends(&soup);
    for (accel, name) in [(&embree, "embree"), (&obvhs, "obvhs")] {
        // (0.25, 0.5) = (1-u-v) v0 + u v1 + v v2 with v1 = (1,0), v2 = (0,1).
        let ray = Ray::new(Vec3::new(0.25, 0.5, 0.0), Vec3::Z, f32::INFINITY);
        assert_hit(accel.intersect(&ray), 1.0, 0, 0.25, 0.5);

        // tnear excludes the near triangle; t is in units of the unnormalised direction.
        let mut ray = Ray::new(Vec3::new(0.25, 0.5, 0.0), Vec3::Z * 2.0, f32::INFINITY);
        ray.tnear = 0.75;
        assert_hit(accel.intersect(&ray), 1.5, 1, 0.25, 0.5);

        // From above, along -Z = (-0.0, -0.0, -1): the far triangle first (obvhs's own
        // `Ray::new` would cull every box for a -0.0 component).
        let ray = Ray::new(Vec3::new(0.25, 0.25, 5.0), -Vec3::Z, f32::INFINITY);
        assert_eq!(ray.dir[0].to_bits(), (-0.0f32).to_bits());
        assert_hit(accel.intersect(&ray), 2.0, 1, 0.25, 0.25);

        // Nearly axis-parallel components (obvhs's `safe_inverse` would clamp them).
        let ray = Ray::new(
            Vec3::new(0.25, 0.5, 0.0),
            Vec3::new(1e-9, -1e-12, 1.0),
            f32::INFINITY,
        );
        assert_hit(accel.intersect(&ray), 1.0, 0, 0.25, 0.5);

        // Misses: beside the triangles, pointing away, and too short.
        let misses = [
            Ray::new(Vec3::new(0.8, 0.8, 0.0), Vec3::Z, f32::INFINITY),
            Ray::new(Vec3::new(0.2, 0.2, 0.0), -Vec3::Z, f32::INFINITY),
            Ray::new(Vec3::new(0.2, 0.2, 0.0), Vec3::Z, 0.5),
            Ray::new(Vec3::new(0.2, 0.2, 0.0), Vec3::ZERO, f32::INFINITY),
        ];
        for ray in &misses {
            assert!(accel.intersect(ray).is_none(), "{name}: {ray:?}");
            assert!(!accel.occluded(ray), "{name}: {ray:?}");
        }

        // Occlusion true and false, and the ends of the interval: tnear < t <= tfar.
        let o = Vec3::new(0.2, 0.2, 0.0);
        assert!(accel.occluded(&Ray::new(o, Vec3::Z, 2.0)), "{name}");
        assert!(!accel.occluded(&Ray::new(o, Vec3::Z, 0.9)), "{name}");
        assert!(
            accel.occluded(&Ray::new(o, Vec3::Z, 1.0)),
            "{name}: t = tfar counts"
        );
        let mut ray = Ray::new(o, Vec3::Z, 2.5);
        ray.tnear = 1.0;
        assert!(!accel.occluded(&ray), "{name}: t = tnear does not count");
        ray.tfar = 3.5;
        assert!(accel.occluded(&ray), "{name}");
        assert!(!accel.occluded(&Ray::new(Vec3::new(0.9, 0.9, 0.0), Vec3::Z, 10.0)));
        // From inside the far triangle's plane region, backwards onto the near one (a back
        // face: no culling).
        assert_hit(
            accel.intersect(&Ray::new(Vec3::new(0.1, 0.3, 2.0), -Vec3::Z, 5.0)),
            1.0,
            0,
            0.1,
            0.3,
        );
    }
}

#[test]
fn small_soup_batches_agree_with_single_calls_and_embree() {
    let soup = two_triangles();
    let (embree, obvhs) = both_backends(&soup);
    let mut rng = Rng::new(1, 0, 0, Purpose::Test);
    let origin = Vec3::new(0.3, 0.3, -1.0);
    let rays: Vec<Ray> = (0..1000)
        .map(|_| {
            let target = Vec3::new(rng.uniform() * 1.4 - 0.2, rng.uniform() * 1.4 - 0.2, 0.0)
                + Vec3::Z * (rng.uniform() * 4.0);
            Ray::new(origin, target - origin, 1.0)
        })
        .collect();
    let single: Vec<bool> = rays.iter().map(|r| obvhs.occluded(r)).collect();
    assert!(single.iter().any(|&b| b) && single.iter().any(|&b| !b));
    let mut batch = rays.clone();
    obvhs.occluded_batch(&mut batch);
    assert_eq!(
        batch.iter().map(Ray::is_occluded).collect::<Vec<_>>(),
        single
    );
    // Unblocked rays come back unchanged.
    for (before, after) in rays.iter().zip(&batch) {
        if !after.is_occluded() {
            assert_eq!(before, after);
        }
    }
    let reference: Vec<bool> = rays.iter().map(|r| embree.occluded(r)).collect();
    assert_eq!(single, reference);
    for ray in &rays {
        let (e, o) = (embree.intersect(ray), obvhs.intersect(ray));
        assert_eq!(e.map(|h| h.prim), o.map(|h| h.prim), "{ray:?}");
        if let (Some(e), Some(o)) = (e, o) {
            assert!((e.t - o.t).abs() <= 1e-6 * e.t, "{e:?} {o:?}");
            assert!(
                (e.u - o.u).abs() < 1e-5 && (e.v - o.v).abs() < 1e-5,
                "{e:?} {o:?}"
            );
        }
    }
}

#[test]
fn blockers_near_the_origin_of_long_segments() {
    // obvhs's node test clamps the entry distance to t >= 1e-4 in the ray's own units: a
    // shadow ray over [0, 1) of length 1000 would skip a blocker 0.05 away from its origin if the
    // backend handed obvhs the direction as given.
    let soup = TriangleSoup {
        positions: vec![
            Vec3::new(0.0, 0.0, 0.05),
            Vec3::new(1.0, 0.0, 0.05),
            Vec3::new(0.0, 1.0, 0.05),
            Vec3::new(0.0, 0.0, 900.0),
            Vec3::new(1.0, 0.0, 900.0),
            Vec3::new(0.0, 1.0, 900.0),
        ],
        indices: vec![[0, 1, 2], [3, 4, 5]],
        filtered: None,
    };
    let (embree, obvhs) = both_backends(&soup);
    let ray = Ray::new(Vec3::new(0.25, 0.5, 0.0), Vec3::new(0.0, 0.0, 1000.0), 1.0);
    for (accel, name) in [(&embree, "embree"), (&obvhs, "obvhs")] {
        assert!(accel.occluded(&ray), "{name}");
        let hit = accel.intersect(&ray).expect("the near blocker");
        assert_eq!(hit.prim, 0);
        assert!((hit.t - 5e-5).abs() < 1e-10, "{hit:?}");
    }
}

#[test]
fn hits_report_the_original_triangle_index() {
    // 200 small triangles in a row, stored in a shuffled order: the BVH reorders them, the hits
    // must still name the soup's index.
    let n = 200u32;
    let mut positions = Vec::new();
    let mut indices = Vec::new();
    let mut order: Vec<u32> = (0..n).collect();
    let mut rng = Rng::new(2, 0, 0, Purpose::Test);
    for i in (1..order.len()).rev() {
        order.swap(i, rng.next_u32() as usize % (i + 1));
    }
    for &cell in &order {
        let x = cell as f32 * 2.0;
        let base = positions.len() as u32;
        positions.extend([
            Vec3::new(x, 0.0, 1.0 + cell as f32 * 0.01),
            Vec3::new(x + 1.0, 0.0, 1.0 + cell as f32 * 0.01),
            Vec3::new(x, 1.0, 1.0 + cell as f32 * 0.01),
        ]);
        indices.push([base, base + 1, base + 2]);
    }
    let soup = TriangleSoup {
        positions,
        indices,
        filtered: None,
    };
    let direct = ObvhsAccel::new(&soup).unwrap();
    assert!(direct.build_seconds().is_finite() && direct.build_seconds() >= 0.0);
    let (embree, obvhs) = both_backends(&soup);
    for (prim, &cell) in order.iter().enumerate() {
        let ray = Ray::new(
            Vec3::new(cell as f32 * 2.0 + 0.25, 0.25, 0.0),
            Vec3::Z,
            f32::INFINITY,
        );
        let z = 1.0 + cell as f32 * 0.01;
        for accel in [&embree, &obvhs] {
            assert_hit(accel.intersect(&ray), z, prim as u32, 0.25, 0.25);
        }
        assert_hit(direct.intersect(&ray), z, prim as u32, 0.25, 0.25);
    }
}

/// A test filter: odd layers let through the hits at `u < 0.4` and, by a hash of the ray, one
/// in two of the others; even layers count every hit.
#[derive(Debug)]
struct HalfCut;

impl HitFilter for HalfCut {
    fn accepts(&self, prim: u32, u: f32, _v: f32, ray: &Ray) -> bool {
        let h = ray.org[0].to_bits() ^ ray.dir[1].to_bits().rotate_left(7) ^ prim;
        prim % 2 == 0 || (u >= 0.4 && h.count_ones() % 2 == 0)
    }
}

/// Both backends pass the same filtered hits over, in closest-hit, single and batched
/// occlusion queries, and report soup indices though the filtered triangles are stored apart.
#[test]
fn filtered_hits_agree_between_backends() {
    // Eight large triangles stacked along z; the filter cuts the odd ones (1, 3, 5, 7).
    let mut positions = Vec::new();
    let mut indices = Vec::new();
    for layer in 0..8u32 {
        let z = 1.0 + layer as f32;
        let base = positions.len() as u32;
        positions.extend([
            Vec3::new(-10.0, -10.0, z),
            Vec3::new(10.0, -10.0, z),
            Vec3::new(-10.0, 10.0, z),
        ]);
        indices.push([base, base + 1, base + 2]);
    }
    // The rays start between the layers, so that each even layer can be the first blocker.
    let filtered = FilteredTriangles {
        prims: vec![1, 3, 5, 7],
        filter: Arc::new(HalfCut),
    };
    let soup = TriangleSoup {
        positions,
        indices,
        filtered: Some(filtered),
    };
    let (embree, obvhs) = both_backends(&soup);
    let mut rng = Rng::new(5, 0, 0, Purpose::Test);
    let (mut passed, mut mismatches, n) = (0, 0, 20_000);
    let mut batch = Vec::new();
    for _ in 0..n {
        // Below odd layer 2k + 1 (at z = 2k + 2), above even layer 2k.
        let k = rng.next_u32() % 3;
        let start = 1.5 + 2.0 * k as f32;
        let org = Vec3::new(rng.uniform() * 4.0 - 6.0, rng.uniform() * 4.0 - 6.0, start);
        let dir = Vec3::new(0.2 * rng.uniform(), 0.2 * rng.uniform(), 1.0);
        let ray = Ray::new(org, dir, f32::INFINITY);
        let (a, b) = (embree.intersect(&ray), obvhs.intersect(&ray));
        let first = a.map(|h| h.prim);
        passed += (first == Some(2 * k + 2)) as u32;
        // A hit at u within rounding of the cut's edge may go either way.
        let near_edge = |h: Option<Hit>| h.is_some_and(|h| (h.u - 0.4).abs() < 1e-4);
        if first != b.map(|h| h.prim) && !(near_edge(a) || near_edge(b)) {
            mismatches += 1;
        }
        // A segment that ends between the odd layer and the even one behind it.
        let seg = Ray::new(org, dir, 1.0 / dir.z);
        let blocked = embree.occluded(&seg);
        assert_eq!(blocked, obvhs.occluded(&seg), "{seg:?}");
        batch.push((seg, blocked));
    }
    assert_eq!(
        mismatches, 0,
        "closest hits that differ away from the cut's edge"
    );
    // Some rays passed an odd layer to reach an even one behind it.
    assert!(passed > n / 10, "{passed} of {n}");
    let mut rays: Vec<Ray> = batch.iter().map(|(r, _)| *r).collect();
    embree.occluded_batch(&mut rays);
    let blocked = batch.iter().filter(|(_, b)| *b).count();
    assert!(
        blocked > 0 && blocked < n as usize,
        "{blocked} of {n} segments blocked"
    );
    for (r, (_, single)) in rays.iter().zip(&batch) {
        assert_eq!(r.is_occluded(), *single, "batched against single occlusion");
    }
}

#[test]
fn empty_and_bad_soups() {
    let empty = build(BackendKind::Obvhs, &TriangleSoup::default(), 1).unwrap();
    let ray = Ray::new(Vec3::ZERO, Vec3::Z, f32::INFINITY);
    assert!(empty.intersect(&ray).is_none());
    assert!(!empty.occluded(&ray));
    let mut batch = [ray];
    empty.occluded_batch(&mut batch);
    assert!(!batch[0].is_occluded());

    let bad = TriangleSoup {
        positions: vec![Vec3::ZERO, Vec3::X, Vec3::Y],
        indices: vec![[0, 1, 7]],
        filtered: None,
    };
    let err = build(BackendKind::Obvhs, &bad, 1).err().expect("an error");
    assert!(err.to_string().contains("out of range"), "{err}");
}

#[test]
fn obvhs_accel_is_send_and_sync() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<ObvhsAccel>();
}

// ---------------------------------------------------------------------------------------------
// Parity on the scenes
// ---------------------------------------------------------------------------------------------

/// Rays per group (one random stream each; the shadow rays of a group share their origin).
const GROUP: usize = 16;
/// Groups per scene: 10 scenes x 6250 x 16 = 1e6 rays.
const GROUPS: u64 = 6250;
/// Relative distance within which two different closest hits count as a tie.
const TIE_REL: f32 = 1e-5;
/// Relative agreement of the distances of the same closest hit.
const T_REL: f32 = 1e-4;
/// Agreement of the same closest hit's points computed from the two backends' barycentrics,
/// relative to the magnitude of the coordinates.
const POINT_REL: f64 = 1e-5;
/// "A tiny relative distance" (of an edge or a segment end), relative to the magnitude of the
/// coordinates involved: about 8 f32 ulps. Divided by |cos| for a crossing at angle.
const NEAR_REL: f64 = 1e-6;
/// Below this |cos| an ambiguous crossing is called near-tangent rather than near-edge.
const TANGENT_COS: f64 = 1e-2;
/// Required occlusion agreement on the camera and shadow rays of every scene.
const OCCLUSION_AGREEMENT: f64 = 0.9999;

/// Bounds on the closest-hit disagreements that the f64 scan explains, per kind of ray and
/// scene (measured on the shipped and stiff scenes: none on camera rays, at most 1.1% of
/// shadow segments, whose ends touch surfaces, and 18% of the rays aimed at edges and along
/// planes on purpose, on the crease). An explanation that grew into a catch-all, or backends
/// that drift apart, show here first.
const MAX_EXPLAINED_SHARE: [f64; 4] = [0.0, 0.02, 0.25, 0.25];

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    /// Through random pixels from the camera.
    Camera,
    /// Between random surface points, as the renderer builds them (groups share an origin).
    Shadow,
    /// Aimed exactly at a point of a triangle edge, or a vertex, from anywhere.
    Edge,
    /// From beside an edge, nearly in the triangle's plane, onto the triangle.
    Tangent,
}

const KINDS: [Kind; 4] = [Kind::Camera, Kind::Shadow, Kind::Edge, Kind::Tangent];

impl Kind {
    fn of_group(g: u64) -> Kind {
        match g % 20 {
            0..=5 => Kind::Camera,  // 30%
            6..=13 => Kind::Shadow, // 40%
            14..=18 => Kind::Edge,  // 25%
            _ => Kind::Tangent,     // 5%
        }
    }

    fn index(self) -> usize {
        KINDS.iter().position(|&k| k == self).unwrap()
    }

    /// The rays the renderer casts (as opposed to the ones aimed at edges on purpose).
    fn is_plain(self) -> bool {
        matches!(self, Kind::Camera | Kind::Shadow)
    }
}

/// Why a crossing is ambiguous.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Class {
    Tangent,
    Edge,
    End,
}

impl Class {
    fn slot(class: Option<Class>) -> usize {
        match class {
            Some(Class::Tangent) => 0,
            Some(Class::Edge) => 1,
            Some(Class::End) => 2,
            None => 3,
        }
    }
}

/// How a ray meets one triangle, in f64.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Crossing {
    /// No crossing in the interval, not even a nearly one.
    Outside,
    /// Inside the triangle and the interval by more than the tolerance: every backend must
    /// report it.
    Clear { t: f64 },
    /// Within the tolerance of the triangle's boundary or of the interval's ends; `severity`
    /// is that distance times |cos| over the coordinates' magnitude (<= NEAR_REL).
    Ambiguous { t: f64, class: Class, severity: f64 },
}

#[derive(Clone, Debug, Default)]
struct Stats {
    rays: [u64; 4],
    both_hit: u64,
    both_miss: u64,
    same_prim: u64,
    ties: u64,
    ties_kind: [u64; 4],
    /// Closest-hit disagreements (hit/miss, different primitives not tied, the same primitive
    /// with distances or barycentrics apart) by class: tangent, edge, end, unclassified ...
    hit_diff: [u64; 4],
    /// ... and by kind of ray.
    hit_diff_kind: [u64; 4],
    occluded: u64,
    occlusion_diff: [u64; 4],
    occlusion_diff_kind: [u64; 4],
    embree_single_vs_batch: u64,
    obvhs_single_vs_batch: u64,
    /// Largest differences of the same closest hit by kind of ray: relative distance,
    /// barycentrics, and hit points relative to the coordinates.
    max_t_rel: [f32; 4],
    max_bary: [f32; 4],
    max_point_rel: [f64; 4],
    /// Largest severity among the classified disagreements.
    max_severity: f64,
    examples: Vec<String>,
}

impl Stats {
    fn total(&self) -> u64 {
        self.rays.iter().sum()
    }

    fn merge(mut self, o: Stats) -> Stats {
        for k in 0..4 {
            self.rays[k] += o.rays[k];
            self.hit_diff[k] += o.hit_diff[k];
            self.hit_diff_kind[k] += o.hit_diff_kind[k];
            self.occlusion_diff[k] += o.occlusion_diff[k];
            self.occlusion_diff_kind[k] += o.occlusion_diff_kind[k];
            self.ties_kind[k] += o.ties_kind[k];
            self.max_t_rel[k] = self.max_t_rel[k].max(o.max_t_rel[k]);
            self.max_bary[k] = self.max_bary[k].max(o.max_bary[k]);
            self.max_point_rel[k] = self.max_point_rel[k].max(o.max_point_rel[k]);
        }
        self.both_hit += o.both_hit;
        self.both_miss += o.both_miss;
        self.same_prim += o.same_prim;
        self.ties += o.ties;
        self.occluded += o.occluded;
        self.embree_single_vs_batch += o.embree_single_vs_batch;
        self.obvhs_single_vs_batch += o.obvhs_single_vs_batch;
        self.max_severity = self.max_severity.max(o.max_severity);
        // Unclassified cases first, then a few classified ones.
        self.examples.extend(o.examples);
        self.examples
            .sort_by_key(|e| !e.starts_with("UNCLASSIFIED"));
        self.examples.truncate(8);
        self
    }

    fn example(&mut self, class: Option<Class>, text: String) {
        match class {
            None => self.examples.push(format!("UNCLASSIFIED {text}")),
            Some(c) if self.examples.len() < 2 => self.examples.push(format!("{c:?}: {text}")),
            _ => {}
        }
    }
}

/// A scene with the samplers the ray generators need.
struct Setup {
    scene: Scene,
    tris: Vec<[DVec3; 3]>,
    by_area: Distribution1D,
    diag: f32,
}

impl Setup {
    fn new(scene: Scene) -> Setup {
        let tris = (0..scene.triangle_count() as u32)
            .map(|i| scene.triangle(i).map(|p| p.as_dvec3()))
            .collect();
        let weights: Vec<f64> = scene.areas.iter().map(|&a| a as f64).collect();
        let by_area = Distribution1D::new(&weights).expect("a scene with area");
        let diag = scene.diagonal();
        Setup {
            scene,
            tris,
            by_area,
            diag,
        }
    }

    /// A random triangle: by area half of the time, uniformly by index otherwise (so both the
    /// walls and the small facets of the spheres get their share).
    fn triangle(&self, rng: &mut Rng) -> u32 {
        if rng.uniform() < 0.5 {
            self.by_area.sample(rng.uniform()).0 as u32
        } else {
            (rng.next_u32() as usize % self.scene.triangle_count()) as u32
        }
    }

    /// A random surface point and its geometric normal.
    fn surface_point(&self, rng: &mut Rng) -> (Vec3, Vec3) {
        let prim = self.triangle(rng);
        let [a, b, c] = self.scene.triangle(prim);
        let bary = uniform_triangle(rng.uniform2());
        (
            a * (1.0 - bary.x - bary.y) + b * bary.x + c * bary.y,
            self.scene.normals[prim as usize],
        )
    }

    fn point_in_bounds(&self, rng: &mut Rng) -> Vec3 {
        let (lo, hi) = (self.scene.bounds_min, self.scene.bounds_max);
        lo + (hi - lo) * Vec3::new(rng.uniform(), rng.uniform(), rng.uniform())
    }

    /// A point on an edge of a random triangle (a vertex a quarter of the time).
    fn edge_point(&self, rng: &mut Rng) -> Vec3 {
        let v = self.scene.triangle(self.triangle(rng));
        let i = rng.next_u32() as usize % 3;
        let j = (i + 1) % 3;
        if rng.uniform() < 0.25 {
            v[i]
        } else {
            v[i] + (v[j] - v[i]) * rng.uniform()
        }
    }

    /// The rays of group `g`: (closest-hit ray, occlusion ray) pairs.
    fn rays(&self, scene_index: u64, g: u64) -> (Kind, Vec<(Ray, Ray)>) {
        let kind = Kind::of_group(g);
        let mut rng = Rng::new(0x9a41, scene_index, g, Purpose::Test);
        let cam = &self.scene.camera;
        let mut out = Vec::with_capacity(GROUP);
        match kind {
            Kind::Camera => {
                for _ in 0..GROUP {
                    let px = rng.next_u32() % cam.width;
                    let py = rng.next_u32() % cam.height;
                    let dir = cam.pixel_direction(px, py, rng.uniform2());
                    let ray = Ray::new(cam.position, dir, f32::INFINITY);
                    // Occlusion over a random length, up to two diagonals.
                    let shadow = Ray::new(cam.position, dir, 2.0 * self.diag * rng.uniform());
                    out.push((ray, shadow));
                }
            }
            Kind::Shadow => {
                let (a, na) = self.surface_point(&mut rng);
                for _ in 0..GROUP {
                    let (b, nb) = self.surface_point(&mut rng);
                    let ray = Context::shadow_ray(a, na, b, Some(nb));
                    out.push((ray, ray));
                }
            }
            Kind::Edge => {
                for _ in 0..GROUP {
                    let target = self.edge_point(&mut rng);
                    let origin = match rng.next_u32() % 3 {
                        0 => cam.position,
                        1 => {
                            let (p, n) = self.surface_point(&mut rng);
                            offset_ray_origin(p, n, target - p)
                        }
                        _ => self.point_in_bounds(&mut rng),
                    };
                    let dir = target - origin;
                    let ray = Ray::new(origin, dir, f32::INFINITY);
                    // The segment ends just short of the edge, just past it, or far beyond.
                    let tfar = match rng.next_u32() % 3 {
                        0 => 1.0 - 1e-5,
                        1 => 1.0 + 1e-5,
                        _ => f32::INFINITY,
                    };
                    out.push((ray, Ray::new(origin, dir, tfar)));
                }
            }
            Kind::Tangent => {
                for _ in 0..GROUP {
                    let prim = self.triangle(&mut rng);
                    let v = self.scene.triangle(prim);
                    let n = self.scene.normals[prim as usize];
                    let i = rng.next_u32() as usize % 3;
                    let (vi, vj, vk) = (v[i], v[(i + 1) % 3], v[(i + 2) % 3]);
                    let edge = vj - vi;
                    let mut away = edge.cross(n).normalize();
                    if away.dot(vk - vi) > 0.0 {
                        away = -away;
                    }
                    let e = vi + edge * rng.uniform();
                    let len = edge.length() * (0.1 + rng.uniform());
                    let sign = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
                    let lift = [0.0, 1e-7, 1e-5, 1e-3, 1e-2][rng.next_u32() as usize % 5] * sign;
                    let origin = e + away * len + n * (lift * len);
                    let target = if rng.uniform() < 0.5 {
                        let b = uniform_triangle(rng.uniform2());
                        vi * (1.0 - b.x - b.y) + vj * b.x + vk * b.y
                    } else {
                        e
                    };
                    let ray = Ray::new(origin, target - origin, f32::INFINITY);
                    out.push((ray, ray));
                }
            }
        }
        (kind, out)
    }

    /// How `ray`, restricted to `[ray.tnear, ray.tfar]`, meets triangle `prim`.
    fn crossing(&self, ray: &Ray, prim: usize) -> Crossing {
        let [a, b, c] = self.tris[prim];
        let o = Vec3::from_array(ray.org).as_dvec3();
        let d = Vec3::from_array(ray.dir).as_dvec3();
        let (t_lo, t_hi) = (ray.tnear as f64, ray.tfar as f64);
        let n = (b - a).cross(c - a);
        let (nlen, dlen) = (n.length(), d.length());
        if nlen == 0.0 || dlen == 0.0 {
            return Crossing::Outside;
        }
        let den = n.dot(d);
        let cos = den.abs() / (nlen * dlen);
        let magnitude = o.abs().max_element().max(a.abs().max_element());
        if den == 0.0 {
            // Exactly parallel: ambiguous if the line lies (nearly) in the plane.
            return if n.dot(o - a).abs() / nlen <= NEAR_REL * magnitude {
                Crossing::Ambiguous {
                    t: t_lo,
                    class: Class::Tangent,
                    severity: 0.0,
                }
            } else {
                Crossing::Outside
            };
        }
        let t = n.dot(a - o) / den;
        let p = o + d * t;
        let scale = magnitude.max(p.abs().max_element()) + (p - o).length();
        // f32 rounding moves the crossing by about eps * scale / |cos|.
        let tol = NEAR_REL * scale / cos;
        let t_tol = tol / dlen;
        let margin = signed_boundary_distance(a, b, c, n, p);
        if margin < -tol || t < t_lo - t_tol || t > t_hi + t_tol {
            return Crossing::Outside;
        }
        let mut worst: Option<(Class, f64)> = None;
        let mut consider = |class: Class, distance: f64| {
            let severity = distance * cos / scale;
            if worst.is_none_or(|(_, s)| severity < s) {
                worst = Some((class, severity));
            }
        };
        if margin.abs() <= tol {
            let class = if cos < TANGENT_COS {
                Class::Tangent
            } else {
                Class::Edge
            };
            consider(class, margin.abs());
        }
        for end in [t_lo, t_hi] {
            if end.is_finite() && (t - end).abs() <= t_tol {
                consider(Class::End, (t - end).abs() * dlen);
            }
        }
        match worst {
            Some((class, severity)) => Crossing::Ambiguous { t, class, severity },
            None => Crossing::Clear { t },
        }
    }

    fn crossings(&self, ray: &Ray) -> Vec<(usize, Crossing)> {
        (0..self.tris.len())
            .map(|i| (i, self.crossing(ray, i)))
            .filter(|(_, c)| *c != Crossing::Outside)
            .collect()
    }

    /// Explains a closest-hit disagreement. `disputed` is the hit only one backend reported
    /// (the nearer one, or the same primitive at different distances), `other_t` the distance
    /// the other backend reported (infinite for a miss). The disputed crossing must be
    /// ambiguous, and no clear crossing may lie before `other_t` (one backend skipped it).
    fn explain_closest(&self, ray: &Ray, disputed: u32, other_t: f32) -> (Option<Class>, f64) {
        let all = self.crossings(ray);
        let other_t = other_t as f64;
        let skipped = all.iter().any(|&(i, c)| match c {
            Crossing::Clear { t } => i != disputed as usize && t < other_t * (1.0 - TIE_REL as f64),
            _ => false,
        });
        match all.iter().find(|(i, _)| *i == disputed as usize) {
            Some((
                _,
                Crossing::Ambiguous {
                    class, severity, ..
                },
            )) if !skipped => (Some(*class), *severity),
            _ => (None, f64::INFINITY),
        }
    }

    /// How far apart the two backends put the same closest hit: (distance between the hit
    /// points from the two barycentrics, distance between them along the ray), both relative
    /// to the magnitude of the coordinates, and the |cos| of the crossing.
    fn same_prim_gap(&self, ray: &Ray, e: &Hit, o: &Hit) -> (f64, f64, f64) {
        let [a, b, c] = self.tris[e.prim as usize];
        let org = Vec3::from_array(ray.org).as_dvec3();
        let d = Vec3::from_array(ray.dir).as_dvec3();
        let n = (b - a).cross(c - a);
        let cos = n.dot(d).abs() / (n.length() * d.length());
        let point = |h: &Hit| a + (b - a) * h.u as f64 + (c - a) * h.v as f64;
        let (pe, po) = (point(e), point(o));
        let magnitude = org.abs().max_element().max(a.abs().max_element());
        let scale = magnitude.max(pe.abs().max_element()) + (pe - org).length();
        let along = (e.t as f64 - o.t as f64).abs() * d.length();
        ((pe - po).length() / scale, along / scale, cos)
    }

    /// Explains the same closest hit at distances further apart than `T_REL` or at points
    /// further apart than `POINT_REL`: only a near-tangent ray may do that, and only within
    /// rounding: the gaps times |cos| (their components off the plane) within NEAR_REL.
    fn explain_same_prim(&self, ray: &Ray, e: &Hit, o: &Hit) -> (Option<Class>, f64) {
        let (point, along, cos) = self.same_prim_gap(ray, e, o);
        let severity = point.max(along) * cos;
        if cos < TANGENT_COS && severity <= NEAR_REL {
            (Some(Class::Tangent), severity)
        } else {
            (None, f64::INFINITY)
        }
    }

    /// Explains an occlusion disagreement: no clear crossing in the interval (which one
    /// backend would have missed), and at least one ambiguous one.
    fn explain_occlusion(&self, ray: &Ray) -> (Option<Class>, f64) {
        let all = self.crossings(ray);
        if all.iter().any(|(_, c)| matches!(c, Crossing::Clear { .. })) {
            return (None, f64::INFINITY);
        }
        all.iter()
            .filter_map(|(_, c)| match *c {
                Crossing::Ambiguous {
                    class, severity, ..
                } => Some((class, severity)),
                _ => None,
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map_or((None, f64::INFINITY), |(c, s)| (Some(c), s))
    }
}

/// Distance from `p` (in the triangle's plane) to the triangle's boundary: positive inside,
/// negative outside.
fn signed_boundary_distance(a: DVec3, b: DVec3, c: DVec3, n: DVec3, p: DVec3) -> f64 {
    let mut inside = f64::INFINITY;
    let mut outside = f64::INFINITY;
    let mut is_inside = true;
    for (x, y) in [(a, b), (b, c), (c, a)] {
        let e = y - x;
        let inward = n.cross(e).normalize();
        let s = (p - x).dot(inward);
        inside = inside.min(s);
        is_inside &= s >= 0.0;
        let w = ((p - x).dot(e) / e.length_squared()).clamp(0.0, 1.0);
        outside = outside.min((p - (x + e * w)).length());
    }
    if is_inside {
        inside
    } else {
        -outside
    }
}

fn rel_diff(a: f32, b: f32) -> f32 {
    (a - b).abs() / a.abs().max(b.abs()).max(f32::MIN_POSITIVE)
}

fn check_group(
    setup: &Setup,
    embree: &dyn Accel,
    obvhs: &dyn Accel,
    scene_index: u64,
    g: u64,
) -> Stats {
    let mut st = Stats::default();
    let (kind, rays) = setup.rays(scene_index, g);
    let k = kind.index();
    st.rays[k] += rays.len() as u64;

    // Occlusion through the batch calls (the renderer's path), checked against single calls.
    let mut e_batch: Vec<Ray> = rays.iter().map(|r| r.1).collect();
    let mut o_batch = e_batch.clone();
    embree.occluded_batch(&mut e_batch);
    obvhs.occluded_batch(&mut o_batch);

    for (i, (ray, shadow)) in rays.iter().enumerate() {
        // Closest hit. `dispute` = (the hit only one side has, the other side's distance).
        let (he, ho) = (embree.intersect(ray), obvhs.intersect(ray));
        let dispute = match (he, ho) {
            (None, None) => {
                st.both_miss += 1;
                None
            }
            (Some(e), Some(o)) => {
                st.both_hit += 1;
                let dt = rel_diff(e.t, o.t);
                if e.prim == o.prim {
                    st.same_prim += 1;
                    let duv = (e.u - o.u).abs().max((e.v - o.v).abs());
                    let (dp, _, _) = setup.same_prim_gap(ray, &e, &o);
                    st.max_t_rel[k] = st.max_t_rel[k].max(dt);
                    st.max_bary[k] = st.max_bary[k].max(duv);
                    st.max_point_rel[k] = st.max_point_rel[k].max(dp);
                    // Near the origin a relative distance means nothing: there the distances
                    // must agree to POINT_REL of the coordinates' magnitude, like the points.
                    let dir = glam::Vec3::from_array(ray.dir);
                    let org = glam::Vec3::from_array(ray.org);
                    let scale = org
                        .abs()
                        .max_element()
                        .max((org + dir * e.t).abs().max_element())
                        .max(1.0);
                    let gap = ((e.t - o.t).abs() * dir.length() / scale) as f64;
                    ((dt > T_REL && gap > POINT_REL) || dp > POINT_REL).then_some((e, o.t))
                } else if dt <= TIE_REL {
                    st.ties += 1;
                    st.ties_kind[k] += 1;
                    None
                } else if e.t < o.t {
                    Some((e, o.t))
                } else {
                    Some((o, e.t))
                }
            }
            (Some(e), None) => Some((e, f32::INFINITY)),
            (None, Some(o)) => Some((o, f32::INFINITY)),
        };
        if let Some((hit, other_t)) = dispute {
            let (class, severity) = match (he, ho) {
                (Some(e), Some(o)) if e.prim == o.prim => setup.explain_same_prim(ray, &e, &o),
                _ => setup.explain_closest(ray, hit.prim, other_t),
            };
            if class.is_some() {
                st.max_severity = st.max_severity.max(severity);
            }
            st.hit_diff[Class::slot(class)] += 1;
            st.hit_diff_kind[k] += 1;
            st.example(
                class,
                format!("{kind:?} ray, closest hit: embree {he:?} obvhs {ho:?}, {ray:?}"),
            );
        }

        // Occlusion.
        let (oe, oo) = (e_batch[i].is_occluded(), o_batch[i].is_occluded());
        st.occluded += oe as u64;
        st.embree_single_vs_batch += (embree.occluded(shadow) != oe) as u64;
        st.obvhs_single_vs_batch += (obvhs.occluded(shadow) != oo) as u64;
        // A ray found unblocked comes back unchanged.
        st.obvhs_single_vs_batch += (!oo && o_batch[i] != *shadow) as u64;
        if oe != oo {
            let (class, severity) = setup.explain_occlusion(shadow);
            if class.is_some() {
                st.max_severity = st.max_severity.max(severity);
            }
            st.occlusion_diff[Class::slot(class)] += 1;
            st.occlusion_diff_kind[k] += 1;
            st.example(
                class,
                format!("{kind:?} ray, occlusion: embree {oe} obvhs {oo}, {shadow:?}"),
            );
        }
    }
    st
}

/// `[1.2e-7, ...]`.
fn sci<T: Copy + Into<f64>>(values: &[T]) -> String {
    let v: Vec<String> = values
        .iter()
        .map(|&x| format!("{:.1e}", x.into()))
        .collect();
    format!("[{}]", v.join(", "))
}

/// Scenes above this many triangles are left out of the ray-by-ray parity test.
const MAX_SCAN_TRIANGLES: usize = 100_000;

#[test]
fn obvhs_agrees_with_embree_on_every_scene() {
    let dirs = common::shipped_scenes(true);
    let start = Instant::now();
    let mut total = Stats::default();
    let mut failures = Vec::new();
    println!(
        "counts by class are [tangent, edge, end, unclassified]; by kind [camera, shadow, \
         edge-aimed, tangent]"
    );
    for (scene_index, dir) in dirs.iter().enumerate() {
        let scene_start = Instant::now();
        let scene = load_scene(dir).unwrap();
        let name = scene.name.clone();
        // Classifying a disagreement scans every triangle in f64: quadratic in effect on the
        // 1.3M-triangle scale scene, whose parity the render-parity and scale tests cover.
        if scene.triangle_count() > MAX_SCAN_TRIANGLES {
            println!(
                "{name}: skipped ({} triangles; the brute-force classification is limited to {MAX_SCAN_TRIANGLES})",
                scene.triangle_count()
            );
            continue;
        }
        let soup = scene.soup();
        let embree = build(BackendKind::Embree, &soup, 2).unwrap();
        let obvhs = build(BackendKind::Obvhs, &soup, 2).unwrap();
        let build_ms = ObvhsAccel::new(&soup).unwrap().build_seconds() * 1e3;
        let setup = Setup::new(scene);
        let st = (0..GROUPS)
            .into_par_iter()
            .map(|g| check_group(&setup, &*embree, &*obvhs, scene_index as u64, g))
            .reduce(Stats::default, Stats::merge);

        let n = st.total();
        let plain_kinds = || KINDS.iter().filter(|k| k.is_plain()).map(|k| k.index());
        let plain: u64 = plain_kinds().map(|k| st.rays[k]).sum();
        let plain_diff: u64 = plain_kinds().map(|k| st.occlusion_diff_kind[k]).sum();
        let plain_agree = 1.0 - plain_diff as f64 / plain as f64;
        let all_agree = 1.0 - st.occlusion_diff.iter().sum::<u64>() as f64 / n as f64;
        println!(
            "{name}: {} triangles (obvhs build {build_ms:.2} ms), {n} rays by kind {:?}, {:.2} s",
            setup.tris.len(),
            st.rays,
            scene_start.elapsed().as_secs_f64()
        );
        println!(
            "  closest hit: both hit {}, both miss {}, same prim {}, ties {} (by kind {:?}); \
             disagreements by class {:?}, by kind {:?}",
            st.both_hit,
            st.both_miss,
            st.same_prim,
            st.ties,
            st.ties_kind,
            st.hit_diff,
            st.hit_diff_kind,
        );
        println!(
            "  same prim, by kind: max rel dt {}, max |duv| {}, max rel point gap {}",
            sci(&st.max_t_rel),
            sci(&st.max_bary),
            sci(&st.max_point_rel)
        );
        println!(
            "  occlusion: blocked {}, agreement {:.6} on camera+shadow rays, {:.6} on all; \
             disagreements by class {:?}, by kind {:?}; single vs batch: embree {}, obvhs {}; \
             max severity {:.1e}",
            st.occluded,
            plain_agree,
            all_agree,
            st.occlusion_diff,
            st.occlusion_diff_kind,
            st.embree_single_vs_batch,
            st.obvhs_single_vs_batch,
            st.max_severity
        );
        for e in &st.examples {
            println!("    e.g. {e}");
        }
        if st.hit_diff[3] + st.occlusion_diff[3] > 0 {
            failures.push(format!("{name}: unclassified disagreements"));
        }
        if st.obvhs_single_vs_batch > 0 {
            failures.push(format!("{name}: obvhs batch differs from single calls"));
        }
        for kind in KINDS {
            let k = kind.index();
            let share = st.hit_diff_kind[k] as f64 / st.rays[k].max(1) as f64;
            if share > MAX_EXPLAINED_SHARE[k] {
                failures.push(format!(
                    "{name}: {kind:?} rays: {share:.4} of closest hits disagree (at most {})",
                    MAX_EXPLAINED_SHARE[k]
                ));
            }
        }
        if st.embree_single_vs_batch > 0 {
            failures.push(format!(
                "{name}: Embree's batch differs from its single calls"
            ));
        }
        if plain_agree < OCCLUSION_AGREEMENT {
            failures.push(format!("{name}: occlusion agreement {plain_agree}"));
        }
        total = total.merge(st);
    }
    println!(
        "all scenes: {} rays in {:.2} s; ties {}; closest-hit disagreements by class {:?}, \
         by kind {:?}; occlusion disagreements by class {:?}, by kind {:?}",
        total.total(),
        start.elapsed().as_secs_f64(),
        total.ties,
        total.hit_diff,
        total.hit_diff_kind,
        total.occlusion_diff,
        total.occlusion_diff_kind
    );
    assert!(total.total() >= 1_000_000);
    assert!(failures.is_empty(), "{failures:#?}");
}

/// The same seed renders the Cornell box alike with both backends: the VPL methods and the
/// path tracer only see the backends through `Accel`, so where every hit agrees the images are
/// bit-identical, and a rare edge tie moves a few pixels by one path's worth at most.
#[test]
fn renders_agree_between_backends() {
    use wisp::options::Method;
    use wisp::render::{render, RenderConfig};
    let mut scene = wisp::scene::load_scene(&common::scenes_root().join("cornell-box")).unwrap();
    scene.camera = scene.camera.with_resolution(64, 64).unwrap();
    for method in [Method::WisStep, Method::Pt] {
        let config = |backend| RenderConfig {
            method,
            passes: 2,
            light_paths: 256,
            seed: 3,
            backend,
            ..RenderConfig::default()
        };
        let a = render(&scene, &config(BackendKind::Embree)).unwrap();
        let b = render(&scene, &config(BackendKind::Obvhs)).unwrap();
        let identical = a
            .image
            .pixels
            .iter()
            .zip(&b.image.pixels)
            .filter(|(x, y)| x == y)
            .count();
        let rel = wisp::report::metrics::errors(&b.image, &a.image).relmse;
        println!(
            "{}: {identical} of {} pixels bit-identical, relMSE between backends {rel:.2e}",
            method.name(),
            a.image.pixels.len()
        );
        // Measured: 1e-13 (`pt`) and 6e-12 (`wis-step`, whose kNN densities amplify the
        // last-bit differences of the hit points); bounded ten times above.
        let bound = match method {
            Method::Pt => 1e-12,
            _ => 1e-10,
        };
        assert!(
            rel < bound,
            "{}: relMSE {rel} between backends (at most {bound})",
            method.name()
        );
    }
}
