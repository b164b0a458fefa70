//! The ray-tracing core: one small trait that light transport sees, and its backends.
//!
//! A backend answers two questions about a committed triangle soup: where does a ray first hit
//! it (distance, triangle index, barycentrics), and is a segment blocked. Shading data (normals,
//! materials) is computed afterwards in common code, so two backends can be compared hit for hit.

#[cfg(feature = "embree")]
pub mod embree;
#[cfg(feature = "obvhs")]
pub mod obvhs;

#[cfg(not(any(feature = "embree", feature = "obvhs")))]
compile_error!("wisp needs a ray-tracing backend: the `embree` feature (default) or `obvhs`");

use glam::Vec3;
use std::sync::Arc;

/// A ray with its valid interval `[tnear, tfar]`.
///
/// The layout is exactly Embree's `RTCRay`, so a batch of shadow rays goes to Embree's stream
/// call without a copy. After [`Accel::occluded_batch`] a blocked ray has `tfar = -inf`.
#[repr(C, align(16))]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub org: [f32; 3],
    pub tnear: f32,
    pub dir: [f32; 3],
    pub time: f32,
    pub tfar: f32,
    pub mask: u32,
    pub id: u32,
    pub flags: u32,
}

impl Ray {
    /// A ray from `origin` along `dir` (not necessarily unit) over `t` in `[0, tfar]`.
    #[inline]
    pub fn new(origin: Vec3, dir: Vec3, tfar: f32) -> Ray {
        Ray {
            org: origin.to_array(),
            tnear: 0.0,
            dir: dir.to_array(),
            time: 0.0,
            tfar,
            // Debian's Embree is built with ray masks: a zero mask hits nothing.
            mask: u32::MAX,
            id: 0,
            flags: 0,
        }
    }

    /// The origin.
    #[inline]
    pub fn origin(&self) -> Vec3 {
        Vec3::from_array(self.org)
    }

    /// The direction, as given (not normalised).
    #[inline]
    pub fn direction(&self) -> Vec3 {
        Vec3::from_array(self.dir)
    }

    /// Whether a batch occlusion query found this ray blocked.
    #[inline]
    pub fn is_occluded(&self) -> bool {
        self.tfar == f32::NEG_INFINITY
    }

    /// Marks the ray as blocked, as Embree does.
    #[inline]
    pub fn set_occluded(&mut self) {
        self.tfar = f32::NEG_INFINITY;
    }
}

/// The minimal closest hit: distance along the ray, triangle index into the soup the backend was
/// built from, and barycentrics `(u, v)` of the point `(1-u-v) v0 + u v1 + v v2`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    pub t: f32,
    pub prim: u32,
    pub u: f32,
    pub v: f32,
}

/// What light transport needs of a ray tracer. Implementations are immutable once built and
/// safe to query from many threads.
pub trait Accel: Send + Sync {
    /// The closest hit of `ray` in `[tnear, tfar]`, if any.
    fn intersect(&self, ray: &Ray) -> Option<Hit>;

    /// Whether anything blocks `ray` in `[tnear, tfar]`.
    fn occluded(&self, ray: &Ray) -> bool;

    /// Occlusion of many rays at once (typically shadow rays sharing an origin). On return the
    /// blocked rays have `tfar = -inf` ([`Ray::is_occluded`]); the others are unchanged.
    fn occluded_batch(&self, rays: &mut [Ray]);
}

/// Which candidate hits count: the core's one hook for surfaces that are partly not there
/// (alpha-tested cut-outs). A backend asks it at every candidate hit, in closest-hit and
/// occlusion queries alike, on the triangles the soup lists as filtered; a rejected hit is
/// passed through as if the triangle were not there. It must be a pure function of its
/// arguments, so that backends agree and renders are deterministic.
pub trait HitFilter: Send + Sync + std::fmt::Debug {
    /// Whether `ray`'s hit of soup triangle `prim` at barycentrics `(u, v)` counts.
    fn accepts(&self, prim: u32, u: f32, v: f32, ray: &Ray) -> bool;
}

/// The triangles of a soup whose hits a [`HitFilter`] decides.
#[derive(Clone, Debug)]
pub struct FilteredTriangles {
    /// Soup indices, ascending.
    pub prims: Vec<u32>,
    pub filter: Arc<dyn HitFilter>,
}

impl FilteredTriangles {
    /// Per soup triangle, whether it is filtered.
    pub fn mask(&self, triangles: usize) -> Vec<bool> {
        let mut mask = vec![false; triangles];
        for &p in &self.prims {
            mask[p as usize] = true;
        }
        mask
    }
}

/// The triangle soup a backend is built from.
#[derive(Clone, Debug, Default)]
pub struct TriangleSoup {
    pub positions: Vec<Vec3>,
    pub indices: Vec<[u32; 3]>,
    /// Triangles whose hits are filtered (none: every hit counts).
    pub filtered: Option<FilteredTriangles>,
}

/// Which ray-tracing backend to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    Embree,
    Obvhs,
}

impl Default for BackendKind {
    /// Embree where it is compiled in, else obvhs.
    fn default() -> BackendKind {
        if cfg!(feature = "embree") {
            BackendKind::Embree
        } else {
            BackendKind::Obvhs
        }
    }
}

impl std::str::FromStr for BackendKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "embree" => Ok(BackendKind::Embree),
            "obvhs" => Ok(BackendKind::Obvhs),
            _ => Err(format!("unknown backend '{s}' (expected embree or obvhs)")),
        }
    }
}

/// Builds an Embree scene over `soup` on a new device whose commit uses at most `threads`
/// threads (0: all). The benchmark uses the concrete type for its packet and stream calls.
/// Filtered triangles go into a geometry of their own, so that the others pay nothing for the
/// filter.
#[cfg(feature = "embree")]
pub fn build_embree(soup: &TriangleSoup, threads: usize) -> anyhow::Result<embree::CommittedScene> {
    let device = embree::Device::new(&format!("threads={threads}"))?;
    let mut builder = device.new_scene()?;
    match soup.filtered.as_ref().filter(|f| !f.prims.is_empty()) {
        None => {
            builder.add_triangle_mesh(&soup.positions, &soup.indices)?;
        }
        Some(filtered) => {
            let mask = filtered.mask(soup.indices.len());
            let (plain, cut): (Vec<u32>, Vec<u32>) =
                (0..soup.indices.len() as u32).partition(|&t| !mask[t as usize]);
            let pick = |ids: &[u32]| -> Vec<[u32; 3]> {
                ids.iter().map(|&t| soup.indices[t as usize]).collect()
            };
            builder.add_listed_triangle_mesh(
                &soup.positions,
                &pick(&plain),
                plain.clone(),
                None,
            )?;
            builder.add_listed_triangle_mesh(
                &soup.positions,
                &pick(&cut),
                cut.clone(),
                Some(filtered.filter.clone()),
            )?;
        }
    }
    Ok(builder.commit()?)
}

/// Builds the chosen backend over `soup`. `threads` bounds the threads Embree's build uses.
pub fn build(
    kind: BackendKind,
    soup: &TriangleSoup,
    threads: usize,
) -> anyhow::Result<Box<dyn Accel>> {
    let _ = threads;
    match kind {
        #[cfg(feature = "embree")]
        BackendKind::Embree => Ok(Box::new(build_embree(soup, threads)?)),
        #[cfg(not(feature = "embree"))]
        BackendKind::Embree => anyhow::bail!(
            "the Embree backend is not compiled in: rebuild with the default features (`cargo build --release`)"
        ),
        #[cfg(feature = "obvhs")]
        BackendKind::Obvhs => Ok(Box::new(obvhs::ObvhsAccel::new(soup)?)),
        #[cfg(not(feature = "obvhs"))]
        BackendKind::Obvhs => anyhow::bail!(
            "the obvhs backend is not compiled in: rebuild with `cargo build --release --features obvhs`"
        ),
    }
}
