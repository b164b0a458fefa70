//! Pure-Rust backend on the `obvhs` 0.4 crate, for parity tests against Embree and comparison
//! runs (docs/design.md section 10).
//!
//! Builder: `cwbvh::builder::build_cwbvh_from_tris` with `BvhBuildParams::medium_build()`, a
//! compressed 8-wide BVH (CWBVH) whose traversal tests four children at a time with SIMD. It is
//! the obvhs configuration NOTES.md measured: closest hit 24 M rays/s on the Cornell box and
//! 13–16 M on 1M triangles (Embree's `rtcIntersect1`: 29–36 and 16–24), occlusion 21–25 and
//! 5–6 M, build of 1M triangles 670 ms (Embree medium: 383 ms on one thread). After the build the
//! triangles are stored in the BVH's leaf order (`primitive_indices`), so a leaf slot indexes
//! them directly, and a hit reports the original triangle index through `primitive_indices`.
//!
//! What this module does differently from obvhs's own helpers, so that it answers like Embree:
//!
//! - Triangle test: not `obvhs::triangle::Triangle::intersect` but Embree 3's Möller–Trumbore
//!   (`triangle_intersector_moeller.h`) with Embree's edge vectors `e1 = v0 - v1`,
//!   `e2 = v2 - v0`, `Ng = (v1 - v0) x (v2 - v0)`: closed edges (a `-0.0` edge value counts as
//!   inside, where obvhs's sign-bit test rejects it), depth test `tnear < t <= tfar`, and the
//!   barycentrics Embree reports (`u` weights `v1`, `v` weights `v2`) from the same products.
//!   Embree's AVX2 kernels fuse multiply-adds and this code does not, so a ray through an edge
//!   or vertex to within rounding can still get a different answer (`tests/parity.rs` counts
//!   and classifies those).
//! - Closest hit: `CwBvh::ray_traverse`, whose callback returns only `t`; the callback keeps
//!   `(t, u, v, slot)` of the best hit itself.
//! - Occlusion: `CwBvh::ray_traverse_miss`, which stops at the first hit (`ray_traverse_anyhit`
//!   visits every primitive and never stops: not an occlusion query).
//! - The obvhs ray is built by hand rather than with `obvhs::ray::Ray::new`. Its node test
//!   ignores `tmin` and clamps the entry distance to `t >= 1e-4` in the ray's own units, which for
//!   a shadow ray parametrised over `[0, 1)` would skip boxes within 1e-4 of the segment length
//!   of its origin; so the direction handed to obvhs is rescaled to length `1e-4 x` the scene's
//!   diagonal, which moves that floor to `1e-8` diagonals. And `Ray::new`'s `safe_inverse` clamps
//!   `1/d` to `1/f32::EPSILON` (too small: the box interval shrinks for nearly axis-parallel rays)
//!   and maps `d = -0.0` to a negative inverse while the octant logic treats `-0.0` as positive,
//!   which culls every box; here `-0.0` becomes `+0.0` and the inverse is clamped at `1e30`.
//!
//! - Filtered triangles (alpha-tested masks): a candidate hit the soup's [`HitFilter`] rejects
//!   is passed over in both queries, as Embree's filter callback passes it over.
//!
//! Negative `tnear` is treated as 0 (obvhs never looks behind the origin). Queries take no locks
//! and allocate nothing; the BVH is immutable once built.

use super::{Accel, Hit, HitFilter, Ray, TriangleSoup};
use glam::{Vec3, Vec3A};
use obvhs::cwbvh::{builder::build_cwbvh_from_tris, CwBvh};
use obvhs::ray::{Ray as BvhRay, RayHit};
use obvhs::triangle::Triangle;
use obvhs::BvhBuildParams;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Why a triangle soup cannot be built.
#[derive(Debug, thiserror::Error)]
pub enum ObvhsError {
    #[error("triangle {triangle}: vertex index {index} out of range for {vertices} vertices")]
    IndexOutOfRange {
        triangle: usize,
        index: u32,
        vertices: usize,
    },
    #[error("vertex {0} has a non-finite coordinate")]
    NonFinite(u32),
}

/// Largest magnitude of a direction's inverse handed to obvhs's box test: finite, so that no
/// `0 * inf` appears, and large enough that no box interval of a real scene is shortened.
const MAX_INVERSE: f32 = 1e30;

/// Length, in scene diagonals, of the direction handed to obvhs's node test (see module doc).
const BVH_DIR_LENGTH: f32 = 1e-4;

/// One triangle in Embree's Möller–Trumbore form.
#[derive(Clone, Copy, Debug)]
struct Tri {
    v0: Vec3A,
    /// `v0 - v1`.
    e1: Vec3A,
    /// `v2 - v0`.
    e2: Vec3A,
    /// `(v1 - v0) x (v2 - v0)`, unnormalised.
    ng: Vec3A,
}

impl Tri {
    fn new(v0: Vec3, v1: Vec3, v2: Vec3) -> Tri {
        let (v0, v1, v2) = (Vec3A::from(v0), Vec3A::from(v1), Vec3A::from(v2));
        let e1 = v0 - v1;
        let e2 = v2 - v0;
        Tri {
            v0,
            e1,
            e2,
            ng: e2.cross(e1),
        }
    }

    /// Embree's test: `Some([T, U, V, |den|])` with `t = T/|den|`, `u = U/|den|`, `v = V/|den|`
    /// if the ray hits the closed triangle at `tnear < t <= tfar`.
    #[inline(always)]
    fn test(&self, org: Vec3A, dir: Vec3A, tnear: f32, tfar: f32) -> Option<[f32; 4]> {
        let c = self.v0 - org;
        let r = c.cross(dir);
        let den = self.ng.dot(dir);
        let abs_den = den.abs();
        let sign = den.to_bits() & 0x8000_0000;
        let flip = |x: f32| f32::from_bits(x.to_bits() ^ sign);
        let u = flip(r.dot(self.e2));
        let v = flip(r.dot(self.e1));
        let t = flip(self.ng.dot(c));
        let valid = den != 0.0
            && u >= 0.0
            && v >= 0.0
            && u + v <= abs_den
            && abs_den * tnear < t
            && t <= abs_den * tfar;
        valid.then_some([t, u, v, abs_den])
    }
}

/// A ray prepared for one query: the exact ray for the triangle test, and its rescaled copy for
/// obvhs's node test.
struct Query {
    org: Vec3A,
    dir: Vec3A,
    tnear: f32,
    tfar: f32,
    /// `t` along the obvhs ray per unit of `t` along ours.
    to_bvh_t: f32,
    bvh_ray: BvhRay,
}

impl Query {
    /// `None` if the ray cannot hit anything: empty interval, zero or non-finite direction.
    #[inline]
    fn new(ray: &Ray, bvh_dir_length: f32) -> Option<Query> {
        let org = Vec3A::from_array(ray.org);
        let dir = Vec3A::from_array(ray.dir);
        let tnear = ray.tnear.max(0.0);
        let tfar = ray.tfar;
        // Also false for NaN.
        if !(tnear < tfar) || !org.is_finite() || !dir.is_finite() {
            return None;
        }
        let length = dir.length();
        if !(length > 0.0 && length.is_finite()) {
            return None;
        }
        // `+ 0.0` turns -0.0 into +0.0, the sign obvhs's octant and slab selection assume.
        let bvh_dir = dir * (bvh_dir_length / length) + Vec3A::ZERO;
        let inverse = |d: f32| {
            let inv = 1.0 / d;
            if inv.abs() <= MAX_INVERSE {
                inv
            } else if d < 0.0 {
                -MAX_INVERSE
            } else {
                MAX_INVERSE
            }
        };
        let to_bvh_t = length / bvh_dir_length;
        let bvh_ray = BvhRay {
            origin: org,
            direction: bvh_dir,
            inv_direction: Vec3A::new(inverse(bvh_dir.x), inverse(bvh_dir.y), inverse(bvh_dir.z)),
            tmin: tnear * to_bvh_t,
            tmax: widen(tfar * to_bvh_t),
        };
        Some(Query {
            org,
            dir,
            tnear,
            tfar,
            to_bvh_t,
            bvh_ray,
        })
    }

    /// A distance along our ray in obvhs's units, rounded up so that box culling stays
    /// conservative.
    #[inline(always)]
    fn bvh_t(&self, t: f32) -> f32 {
        widen(t * self.to_bvh_t)
    }
}

/// `x` plus a few ulps (`x` >= 0), so that a conversion's rounding never culls a box too early.
#[inline(always)]
fn widen(x: f32) -> f32 {
    x * (1.0 + 4.0 * f32::EPSILON)
}

/// The obvhs backend: a CWBVH over the soup's triangles.
pub struct ObvhsAccel {
    /// `None` for an empty soup.
    bvh: Option<CwBvh>,
    /// Triangles in leaf order: slot `i` is soup triangle `prim_ids[i]`.
    tris: Vec<Tri>,
    prim_ids: Vec<u32>,
    /// The soup's hit filter, and per slot whether it decides that triangle's hits.
    filter: Option<(Arc<dyn HitFilter>, Vec<bool>)>,
    /// Length of the direction handed to obvhs's node test.
    bvh_dir_length: f32,
    build_seconds: f64,
}

impl ObvhsAccel {
    /// Builds the BVH over `soup` (medium quality, on the calling thread).
    pub fn new(soup: &TriangleSoup) -> Result<ObvhsAccel, ObvhsError> {
        let start = Instant::now();
        let vertices = soup.positions.len();
        let mut tris = Vec::with_capacity(soup.indices.len());
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for (triangle, idx) in soup.indices.iter().enumerate() {
            let mut v = [Vec3::ZERO; 3];
            for (k, &index) in idx.iter().enumerate() {
                let p = *soup
                    .positions
                    .get(index as usize)
                    .ok_or(ObvhsError::IndexOutOfRange {
                        triangle,
                        index,
                        vertices,
                    })?;
                if !p.is_finite() {
                    return Err(ObvhsError::NonFinite(index));
                }
                lo = lo.min(p);
                hi = hi.max(p);
                v[k] = p;
            }
            tris.push(Triangle {
                v0: v[0].into(),
                v1: v[1].into(),
                v2: v[2].into(),
            });
        }
        let diagonal = (hi - lo).length();
        let bvh_dir_length = if diagonal > 0.0 && diagonal.is_finite() {
            BVH_DIR_LENGTH * diagonal
        } else {
            BVH_DIR_LENGTH
        };

        let (bvh, tris, prim_ids) = if tris.is_empty() {
            (None, Vec::new(), Vec::new())
        } else {
            let bvh = build_cwbvh_from_tris(
                &tris,
                BvhBuildParams::medium_build(),
                &mut Duration::default(),
            );
            let ordered = bvh
                .primitive_indices
                .iter()
                .map(|&i| {
                    let t = &tris[i as usize];
                    Tri::new(t.v0.into(), t.v1.into(), t.v2.into())
                })
                .collect();
            let prim_ids = bvh.primitive_indices.clone();
            (Some(bvh), ordered, prim_ids)
        };
        let filter = soup.filtered.as_ref().map(|f| {
            let mask = f.mask(soup.indices.len());
            let by_slot = prim_ids.iter().map(|&p| mask[p as usize]).collect();
            (f.filter.clone(), by_slot)
        });
        Ok(ObvhsAccel {
            bvh,
            tris,
            prim_ids,
            filter,
            bvh_dir_length,
            build_seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// Whether a candidate hit of `ray` on the triangle in `slot` counts: the soup's filter
    /// decides for the triangles it filters, as Embree's filter callback does.
    #[inline(always)]
    fn counts(&self, slot: usize, u: f32, v: f32, ray: &Ray) -> bool {
        match &self.filter {
            Some((filter, filtered)) if filtered[slot] => {
                filter.accepts(self.prim_ids[slot], u, v, ray)
            }
            _ => true,
        }
    }

    /// Wall-clock time of [`ObvhsAccel::new`]: BVH build plus the triangle reordering.
    pub fn build_seconds(&self) -> f64 {
        self.build_seconds
    }
}

impl Accel for ObvhsAccel {
    fn intersect(&self, ray: &Ray) -> Option<Hit> {
        let bvh = self.bvh.as_ref()?;
        let q = Query::new(ray, self.bvh_dir_length)?;
        let mut best_t = q.tfar;
        let mut best: Option<(usize, f32, f32)> = None;
        let mut unused = RayHit::none();
        bvh.ray_traverse(q.bvh_ray, &mut unused, |_, slot| {
            match self.tris[slot].test(q.org, q.dir, q.tnear, best_t) {
                Some([t, u, v, abs_den]) if self.counts(slot, u / abs_den, v / abs_den, ray) => {
                    best_t = t / abs_den;
                    best = Some((slot, u / abs_den, v / abs_den));
                    q.bvh_t(best_t)
                }
                _ => f32::INFINITY,
            }
        });
        best.map(|(slot, u, v)| Hit {
            t: best_t,
            prim: self.prim_ids[slot],
            u,
            v,
        })
    }

    fn occluded(&self, ray: &Ray) -> bool {
        let (Some(bvh), Some(q)) = (&self.bvh, Query::new(ray, self.bvh_dir_length)) else {
            return false;
        };
        let mut blocked = false;
        bvh.ray_traverse_miss(q.bvh_ray, |_, slot| {
            let hit = self.tris[slot].test(q.org, q.dir, q.tnear, q.tfar);
            if hit
                .is_some_and(|[_, u, v, abs_den]| self.counts(slot, u / abs_den, v / abs_den, ray))
            {
                blocked = true;
                // Below any tmax: ray_traverse_miss stops here.
                f32::NEG_INFINITY
            } else {
                f32::INFINITY
            }
        });
        blocked
    }

    fn occluded_batch(&self, rays: &mut [Ray]) {
        // The callers are already parallel (one batch per thread): a plain loop.
        for ray in rays {
            if self.occluded(ray) {
                ray.set_occluded();
            }
        }
    }
}
