//! The scene: a triangle soup with per-triangle materials, point lights and a camera.
//!
//! Shading data lives here, not in the ray-tracing backend: a backend reports a triangle index
//! and barycentrics, and [`Scene::surface`] turns them into a point, a normal and a material.

pub mod camera;
pub mod checks;
pub mod cutout;
pub mod emitter_tree;
pub mod envmap;
pub mod export;
pub mod lights;
pub mod loader;
pub mod mitsuba;
pub mod perturbation;
pub mod ply;
pub mod procedural;
pub mod serialized;

pub use camera::Camera;
pub use lights::{EmissionSample, LightSample, Lights};
pub use loader::{builtin_cornell_box, load_scene, load_scene_with};

use crate::accel::{Hit, TriangleSoup};
use crate::material::{Absorber, Material, Param, Perturbed};
use crate::options::Method;
use crate::texture::Texture;
use envmap::Envmap;
use glam::{Vec2, Vec3};
use perturbation::{coordinate_system, triangle_differentials, Differentials, NormalPerturbation};
use serde::{Deserialize, Serialize};
use std::borrow::Cow;

/// A named material: how it scatters and what it emits.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneMaterial {
    pub name: String,
    pub bsdf: Material,
    /// Whether `bsdf` scatters on both sides (wisp's OBJ materials, Mitsuba's `twosided`);
    /// a one-sided material absorbs what arrives from the back of its shading normal.
    /// Transmissive lobes scatter on both sides whatever this says.
    pub twosided: bool,
    /// Parameters of `bsdf` that vary over the surface, looked up at each hit's uv (the
    /// value in `bsdf` is the texture's mean, for what needs one number).
    pub textures: Vec<(Param, Texture)>,
    /// A normal or bump map tilting the shading normal.
    pub perturbation: Option<NormalPerturbation>,
    /// Radiance emitted on the front side of the geometric normal (MTL `Ke`); with a
    /// `radiance` texture among `textures`, the texture's mean (what light selection weighs).
    pub emission: Vec3,
}

impl SceneMaterial {
    /// Whether a texture drives the emitted radiance.
    #[inline]
    pub fn has_radiance_texture(&self) -> bool {
        self.textures.iter().any(|(p, _)| *p == Param::Radiance)
    }

    /// The radiance emitted at texture coordinates `uv`.
    #[inline]
    pub fn emission_at(&self, uv: Vec2) -> Vec3 {
        match self.textures.iter().find(|(p, _)| *p == Param::Radiance) {
            Some((_, t)) => t.eval(uv),
            None => self.emission,
        }
    }

    /// Whether the material emits.
    pub fn is_emitter(&self) -> bool {
        self.emission.max_element() > 0.0
    }
}

/// An isotropic point light (docs/design.md section 3): `intensity` in W/sr.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointLight {
    pub position: [f32; 3],
    pub intensity: [f32; 3],
}

/// A spot light (Mitsuba 3's `spot`): `intensity` (W/sr) on its axis, full within `beam_width`
/// of it, falling linearly in angle to zero at `cutoff_angle`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpotLight {
    pub position: Vec3,
    pub intensity: Vec3,
    /// World to the light's frame, in which it shines along +z (the inverse of `to_world`'s
    /// linear part: the falloff is taken of the normalised local direction, as Mitsuba does).
    pub to_local: glam::Mat3,
    /// Cutoff and beam half-angles, in radians.
    pub cutoff: f32,
    pub beam: f32,
}

impl SpotLight {
    /// The falloff factor in `[0, 1]` towards world direction `d` (from the light, any length):
    /// Mitsuba 3's profile, 1 within the beam, `(cutoff - theta) / (cutoff - beam)` between
    /// beam and cutoff, 0 beyond.
    pub fn falloff(&self, d: Vec3) -> f32 {
        let cos_theta = (self.to_local * d).normalize_or_zero().z;
        if !(cos_theta > self.cutoff.cos()) {
            0.0
        } else if cos_theta >= self.beam.cos() {
            1.0
        } else {
            ((self.cutoff - cos_theta.min(1.0).acos()) / (self.cutoff - self.beam)).clamp(0.0, 1.0)
        }
    }

    /// The power the light selection weights it by: `I 2 pi (1 - (cos cutoff + cos beam) / 2)`,
    /// the solid angle of a cone halfway between beam and cutoff (close to the falloff's
    /// integral; any positive weight keeps the estimator unbiased).
    pub fn power(&self) -> f64 {
        let cone = 1.0 - 0.5 * (self.cutoff.cos() as f64 + self.beam.cos() as f64);
        self.intensity.element_sum() as f64 * 2.0 * std::f64::consts::PI * cone
    }
}

/// A directional light (Mitsuba 3's `directional`): irradiance `irradiance` (W/m^2) on a
/// surface facing it, arriving from infinitely far along `direction`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DirectionalLight {
    /// The unit direction the light travels in.
    pub direction: Vec3,
    pub irradiance: Vec3,
}

/// Render settings that may be left unset: a scene file's `[render]` suggestions, and what a
/// command line asks for, which overrides them (`render::RenderConfig::resolve`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RenderDefaults {
    /// Parsed where the scene is loaded, so a misspelt method is a load error naming the file.
    pub method: Option<Method>,
    pub passes: Option<u32>,
    pub light_paths: Option<u32>,
    pub time: Option<f64>,
    /// Camera samples per pixel and pass; with `light_paths`, a fixed allocation.
    pub samples: Option<u32>,
    /// `vpl --oversample F`.
    pub oversample: Option<u32>,
    /// `vpl --clamp c` (biased).
    pub clamp: Option<f32>,
    /// `--glimit G`: `vpl`'s bound on `G`, `wis-hybrid`'s split.
    pub glimit: Option<f32>,
    /// `vpl --compensate`: Kollig-Keller compensation of the bound (unbiased).
    pub compensate: Option<bool>,
    /// `--compensation-rays`.
    pub compensation_rays: Option<u32>,
}

/// A point on a surface, found by a ray.
///
/// Two normals, as in Mitsuba and pbrt: `n` is the geometric normal (rays leave off it, and
/// emitters emit on its front), `ns` the shading normal that scattering is evaluated about
/// (interpolated vertex normals, or `n` itself where the mesh has none).
#[derive(Clone, Copy, Debug)]
pub struct SurfacePoint {
    pub p: Vec3,
    /// Unit geometric normal from the triangle's winding.
    pub n: Vec3,
    /// Unit shading normal.
    pub ns: Vec3,
    /// Texture coordinates (zero where the mesh has none).
    pub uv: Vec2,
    pub prim: u32,
    pub material: u32,
}

/// A loaded, validated scene.
#[derive(Clone, Debug)]
pub struct Scene {
    /// Short name (the scene directory's name).
    pub name: String,
    /// Where it came from, for messages.
    pub source: String,
    pub positions: Vec<Vec3>,
    /// Unit shading normal per vertex, or zero where a vertex has none (then its triangles
    /// shade with their face normal). Empty when no mesh has vertex normals.
    pub vertex_normals: Vec<Vec3>,
    /// Texture coordinates per vertex; empty when no mesh has them.
    pub uvs: Vec<Vec2>,
    pub indices: Vec<[u32; 3]>,
    /// Unit geometric normal per triangle, `normalize((v1-v0) x (v2-v0))`.
    pub normals: Vec<Vec3>,
    pub areas: Vec<f32>,
    pub tri_material: Vec<u32>,
    /// Index into `objects` per triangle (OBJ `o`/`g` groups).
    pub tri_object: Vec<u32>,
    pub objects: Vec<String>,
    pub materials: Vec<SceneMaterial>,
    pub point_lights: Vec<PointLight>,
    /// Spot and directional lights (Mitsuba scenes): delta lights as the point lights are.
    pub spot_lights: Vec<SpotLight>,
    pub directional_lights: Vec<DirectionalLight>,
    pub camera: Camera,
    pub defaults: RenderDefaults,
    pub bounds_min: Vec3,
    pub bounds_max: Vec3,
    /// Triangles dropped at load time, by reason.
    pub skipped: SkippedTriangles,
    /// Path length and visibility of emitters, as the scene's integrator asks.
    pub paths: PathSettings,
    /// Light from infinitely far away (Mitsuba's `envmap`), seen by rays that leave the scene.
    pub environment: Option<std::sync::Arc<Envmap>>,
    /// What the loader changed or ignored without changing the image (a Mitsuba 0.6 file's
    /// upgrade, a sampler wisp does not use): information, not warnings.
    pub notes: Vec<String>,
    /// Seconds of the loading steps worth reporting on their own (a Mitsuba scene's mesh
    /// files and textures, read in parallel), for `--stats`.
    pub load_phases: Vec<(String, f64)>,
    /// The files the scene was read from (scene file, meshes, materials, textures, and a
    /// scene directory's reference): a render must not write over any of them.
    pub inputs: Vec<std::path::PathBuf>,
}

/// The integrator settings of a scene that change its image (Mitsuba's `max_depth` and
/// `hide_emitters`); the default is unbounded paths with visible emitters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PathSettings {
    /// Mitsuba's `max_depth`: the most path segments from the eye (1: only emitters seen
    /// directly; 2: direct light). `None`: unbounded.
    pub max_depth: Option<u32>,
    /// Emitters seen directly from the eye are black.
    pub hide_emitters: bool,
}

impl PathSettings {
    /// Whether a path whose last vertex is number `depth` (0: the first hit from the eye) may
    /// add a segment: `depth + 1 < max_depth`, Mitsuba's test before next-event estimation and
    /// BSDF sampling.
    #[inline]
    pub fn continues_after(&self, depth: u32) -> bool {
        self.max_depth.is_none_or(|m| depth + 1 < m)
    }

    /// Whether the settings are the default (unbounded paths, visible emitters).
    pub fn is_default(&self) -> bool {
        *self == PathSettings::default()
    }
}

impl Scene {
    /// A scene of no triangles yet: its materials, point lights and camera, empty bounds.
    pub fn empty(
        name: &str,
        source: &str,
        materials: Vec<SceneMaterial>,
        point_lights: Vec<PointLight>,
        camera: Camera,
    ) -> Scene {
        Scene {
            name: name.to_string(),
            source: source.to_string(),
            positions: Vec::new(),
            vertex_normals: Vec::new(),
            uvs: Vec::new(),
            indices: Vec::new(),
            normals: Vec::new(),
            areas: Vec::new(),
            tri_material: Vec::new(),
            tri_object: Vec::new(),
            objects: Vec::new(),
            materials,
            point_lights,
            spot_lights: Vec::new(),
            directional_lights: Vec::new(),
            camera,
            defaults: RenderDefaults::default(),
            bounds_min: Vec3::splat(f32::INFINITY),
            bounds_max: Vec3::splat(f32::NEG_INFINITY),
            skipped: SkippedTriangles::default(),
            paths: PathSettings::default(),
            environment: None,
            notes: Vec::new(),
            load_phases: Vec::new(),
            inputs: Vec::new(),
        }
    }

    /// A hash of everything the scene renders from (geometry, materials, lights, camera),
    /// not of its name or source: partial renders of one scene carry it, so that a merge can
    /// tell them from another scene's.
    pub fn content_hash(&self) -> u64 {
        use crate::sampling::mix64;
        let mut h = 0x243f_6a88_85a3_08d3u64;
        let mut eat = |x: u64| h = mix64(h ^ x);
        for p in &self.positions {
            p.to_array().iter().for_each(|c| eat(c.to_bits() as u64));
        }
        for t in &self.indices {
            eat((t[0] as u64) | (t[1] as u64) << 32);
            eat(t[2] as u64);
        }
        self.tri_material.iter().for_each(|&m| eat(m as u64));
        for n in &self.vertex_normals {
            n.to_array().iter().for_each(|c| eat(c.to_bits() as u64));
        }
        for t in &self.uvs {
            t.to_array().iter().for_each(|c| eat(c.to_bits() as u64));
        }
        // The small parts through their Debug form: every field, floats exactly.
        let mut small = format!(
            "{:?}|{:?}|{:?}",
            self.materials, self.point_lights, self.camera
        );
        // Only a non-default setting enters, so that the hashes of scenes without one stay.
        if !self.paths.is_default() {
            small += &format!("|{:?}", self.paths);
        }
        if let Some(env) = &self.environment {
            small += &format!("|{env:?}");
        }
        if !self.spot_lights.is_empty() || !self.directional_lights.is_empty() {
            small += &format!("|{:?}|{:?}", self.spot_lights, self.directional_lights);
        }
        small.bytes().for_each(|b| eat(b as u64));
        h
    }
}

/// Triangles the loader dropped, by reason. Each would otherwise give a normal that rounding
/// decides, or hits that the backend breaks arbitrarily.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct SkippedTriangles {
    /// Zero or non-finite area.
    pub degenerate: usize,
    /// Slivers: height below [`SLIVER_RATIO`] of the longest edge.
    pub sliver: usize,
    /// Exact duplicates of an earlier triangle (the same three vertex positions).
    pub duplicate: usize,
}

/// Keeps the elements of `v` whose flag in `keep` is set.
fn retain_flagged<T>(v: &mut Vec<T>, keep: &[bool]) {
    let mut flags = keep.iter();
    v.retain(|_| *flags.next().expect("one flag per element"));
}

/// A triangle whose height is below this fraction of its longest edge is a sliver: f32 vertex
/// rounding (6e-8 relative) then moves its normal by more than a degree, and its area is nil.
pub const SLIVER_RATIO: f64 = 1e-5;

/// The most power (per colour channel, [`Scene::emitted_power`]) the VPL methods take: a light
/// path starts with about the lights' whole power in f32, and a VPL's contribution multiplies
/// it by BSDFs and a geometry term `1/d^2`; this leaves eight orders of magnitude of f32's
/// 3.4e38 for them (at 1e34 most samples overflowed and the image was black).
pub const MAX_VPL_POWER: f64 = 1e30;

impl Scene {
    /// Adds a triangle of existing vertices, or counts it as skipped if it is degenerate or a
    /// sliver. The normal and area are computed in f64, so tiny but well-shaped triangles keep
    /// a unit normal.
    pub(crate) fn push_triangle(&mut self, idx: [u32; 3], material: u32, object: u32) {
        let [a, b, c] = idx.map(|i| self.positions[i as usize].as_dvec3());
        let cross = (b - a).cross(c - a);
        let twice_area = cross.length();
        let area = (0.5 * twice_area) as f32;
        // Subnormal areas count as zero: their reciprocal (a light's area pdf) overflows.
        if !(area >= f32::MIN_POSITIVE && area.is_finite()) {
            self.skipped.degenerate += 1;
            return;
        }
        let longest2 = (b - a)
            .length_squared()
            .max((c - b).length_squared())
            .max((a - c).length_squared());
        // height / longest edge = 2 area / longest^2.
        if twice_area < SLIVER_RATIO * longest2 {
            self.skipped.sliver += 1;
            return;
        }
        self.indices.push(idx);
        self.normals.push((cross / twice_area).as_vec3());
        self.areas.push(area);
        self.tri_material.push(material);
        self.tri_object.push(object);
    }

    /// Notes the triangles the loader dropped: the image does not depend on them (zero area,
    /// a sliver's nil area, a copy seen once), but a user should know the mesh has them.
    pub(crate) fn note_skipped_triangles(&mut self) {
        let skipped = self.skipped;
        for (count, what) in [
            (skipped.degenerate, "zero-area"),
            (skipped.sliver, "sliver"),
            (skipped.duplicate, "duplicate"),
        ] {
            if count > 0 {
                let name = &self.name;
                self.notes.push(format!(
                    "{name}: {count} {what} triangles were dropped at load time"
                ));
            }
        }
    }

    /// Drops every triangle whose three vertex positions (in any order) repeat an earlier
    /// triangle's: coincident copies make the backend pick a hit arbitrarily and would count
    /// an emitter twice in light sampling while a ray sees it once.
    pub(crate) fn drop_duplicate_triangles(&mut self) {
        use rayon::prelude::*;
        // Sorting (key, index) puts copies side by side with the earliest first; a parallel
        // sort takes 0.10 s on the 1.3M triangles of cornell-sphere-1m, a hash set took 0.56 s.
        let positions = &self.positions;
        let mut keys: Vec<([[u32; 3]; 3], u32)> = self
            .indices
            .par_iter()
            .enumerate()
            .map(|(t, idx)| {
                // (+ 0.0 makes -0.0 and 0.0 one key.)
                let mut key = idx.map(|i| {
                    positions[i as usize]
                        .to_array()
                        .map(|x| (x + 0.0).to_bits())
                });
                key.sort_unstable();
                (key, t as u32)
            })
            .collect();
        keys.par_sort_unstable();
        let mut keep = vec![true; self.indices.len()];
        for pair in keys.windows(2) {
            if pair[0].0 == pair[1].0 {
                keep[pair[1].1 as usize] = false;
            }
        }
        let dropped = keep.iter().filter(|k| !**k).count();
        if dropped == 0 {
            return;
        }
        self.skipped.duplicate += dropped;
        retain_flagged(&mut self.indices, &keep);
        retain_flagged(&mut self.normals, &keep);
        retain_flagged(&mut self.areas, &keep);
        retain_flagged(&mut self.tri_material, &keep);
        retain_flagged(&mut self.tri_object, &keep);
    }

    /// Appends a mesh as a new object with one material.
    pub(crate) fn append_mesh(
        &mut self,
        name: &str,
        material: u32,
        positions: &[Vec3],
        indices: &[[u32; 3]],
    ) {
        self.append_mesh_with(name, material, positions, indices, None, None);
    }

    /// Appends a mesh as a new object with one material, with per-vertex shading normals
    /// (unit, or zero where a vertex has none) and texture coordinates where it has them.
    pub(crate) fn append_mesh_with(
        &mut self,
        name: &str,
        material: u32,
        positions: &[Vec3],
        indices: &[[u32; 3]],
        normals: Option<&[Vec3]>,
        uvs: Option<&[Vec2]>,
    ) {
        debug_assert!(normals.is_none_or(|v| v.len() == positions.len()));
        debug_assert!(uvs.is_none_or(|v| v.len() == positions.len()));
        let base = self.positions.len() as u32;
        for &p in positions {
            self.bounds_min = self.bounds_min.min(p);
            self.bounds_max = self.bounds_max.max(p);
        }
        // The attribute arrays stay empty until a mesh brings one, then run beside positions.
        fn extend<T: Copy>(all: &mut Vec<T>, base: usize, new: Option<&[T]>, n: usize, zero: T) {
            if new.is_none() && all.is_empty() {
                return;
            }
            all.resize(base, zero);
            match new {
                Some(v) => all.extend_from_slice(v),
                None => all.resize(base + n, zero),
            }
        }
        let n = positions.len();
        extend(
            &mut self.vertex_normals,
            base as usize,
            normals,
            n,
            Vec3::ZERO,
        );
        extend(&mut self.uvs, base as usize, uvs, n, Vec2::ZERO);
        self.positions.extend_from_slice(positions);
        let object = self.objects.len() as u32;
        self.objects.push(name.to_string());
        for t in indices {
            self.push_triangle(t.map(|i| base + i), material, object);
        }
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.indices.len()
    }

    /// The geometry for a ray-tracing backend, masked triangles alpha-tested
    /// ([`cutout::Cutouts`]).
    pub fn soup(&self) -> TriangleSoup {
        TriangleSoup {
            positions: self.positions.clone(),
            indices: self.indices.clone(),
            filtered: cutout::Cutouts::of(self),
        }
    }

    /// The three vertices of triangle `prim`.
    #[inline]
    pub fn triangle(&self, prim: u32) -> [Vec3; 3] {
        let [a, b, c] = self.indices[prim as usize];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    /// The surface point of a hit, from barycentrics (more accurate than `o + t d`).
    #[inline]
    pub fn surface(&self, hit: &Hit) -> SurfacePoint {
        let [a, b, c] = self.triangle(hit.prim);
        let corners = self.indices[hit.prim as usize];
        let w = Vec3::new(1.0 - hit.u - hit.v, hit.u, hit.v);
        let n = self.normals[hit.prim as usize];
        SurfacePoint {
            p: a * w.x + b * w.y + c * w.z,
            n,
            ns: self.shading_normal(corners, w).unwrap_or(n),
            uv: self.uv_at(corners, w),
            prim: hit.prim,
            material: self.tri_material[hit.prim as usize],
        }
    }

    /// The interpolated vertex normal at barycentrics `w` of a triangle, if all three corners
    /// have one and it does not vanish (Mitsuba's `sh_frame.n`).
    #[inline]
    fn shading_normal(&self, corners: [u32; 3], w: Vec3) -> Option<Vec3> {
        if self.vertex_normals.is_empty() {
            return None;
        }
        let [na, nb, nc] = corners.map(|i| self.vertex_normals[i as usize]);
        if na == Vec3::ZERO || nb == Vec3::ZERO || nc == Vec3::ZERO {
            return None;
        }
        (na * w.x + nb * w.y + nc * w.z).try_normalize()
    }

    /// The interpolated texture coordinates at barycentrics `w` (zero without UVs).
    #[inline]
    fn uv_at(&self, corners: [u32; 3], w: Vec3) -> Vec2 {
        if self.uvs.is_empty() {
            return Vec2::ZERO;
        }
        let [ta, tb, tc] = corners.map(|i| self.uvs[i as usize]);
        ta * w.x + tb * w.y + tc * w.z
    }

    /// The radiance emitted at `sp` (on the front of its geometric normal): the material's,
    /// or its `radiance` texture's at the point's uv.
    #[inline]
    pub fn emission_at(&self, sp: &SurfacePoint) -> Vec3 {
        self.materials[sp.material as usize].emission_at(sp.uv)
    }

    /// The radiance emitted at barycentrics `(b1, b2)` of triangle `t` (the weights of its
    /// second and third corners), as [`Scene::emission_at`] gives it.
    #[inline]
    pub fn emission_on(&self, t: u32, b: Vec2) -> Vec3 {
        let m = &self.materials[self.tri_material[t as usize] as usize];
        if !m.has_radiance_texture() {
            return m.emission;
        }
        let w = Vec3::new(1.0 - b.x - b.y, b.x, b.y);
        m.emission_at(self.uv_at(self.indices[t as usize], w))
    }

    /// The material of a surface point.
    #[inline]
    pub fn material(&self, sp: &SurfacePoint) -> &SceneMaterial {
        &self.materials[sp.material as usize]
    }

    /// The scattering function at `sp` seen from `wo` (the direction towards the eye or the
    /// previous vertex of a light path): the material's lobe, or an absorber where a one-sided
    /// material is seen from the back of its shading normal (Mitsuba's convention), with its
    /// textured parameters looked up at the point's uv. A normal or bump map turns `sp.ns`
    /// into the perturbed normal and wraps the lobe in a [`Perturbed`] that keeps the
    /// unperturbed one.
    #[inline]
    pub fn bsdf(&self, sp: &mut SurfacePoint, wo: Vec3) -> Cow<'_, Material> {
        let m = self.material(sp);
        let Some(perturbation) = &m.perturbation else {
            return self.lobe(m, sp, wo);
        };
        let (ns, base) = perturbation.normals(&self.differentials(sp), wo);
        sp.ns = ns;
        let inner = self.lobe(m, sp, wo).into_owned();
        Cow::Owned(Material::Perturbed(Perturbed {
            ns: base,
            shadowing: perturbation.shadowing,
            inner: Box::new(inner),
        }))
    }

    /// The lobe [`Scene::bsdf`] hands out for material `m` where nothing varies over the
    /// surface: the material's, a mask's inner lobe.
    #[inline]
    pub fn base_lobe(&self, m: u32) -> &Material {
        self.base_lobe_of(&self.materials[m as usize])
    }

    /// Whether some lobe varies over a surface (textured parameters, anisotropy, normal or
    /// bump maps): [`Scene::bsdf`] then hands out lobes of its own.
    pub fn has_varying_lobes(&self) -> bool {
        self.used_materials().any(|m| {
            m.perturbation.is_some()
                || self.base_lobe_of(m).is_anisotropic()
                || m.textures
                    .iter()
                    .any(|(p, _)| !matches!(p, Param::Radiance | Param::Opacity))
        })
    }

    fn base_lobe_of<'a>(&self, m: &'a SceneMaterial) -> &'a Material {
        match &m.bsdf {
            Material::Mask(mask) => mask.inner.as_ref(),
            other => other,
        }
    }

    /// Whether some surface shades with a normal other than its geometric one.
    pub fn has_shading_normals(&self) -> bool {
        !self.vertex_normals.is_empty() || self.used_materials().any(|m| m.perturbation.is_some())
    }

    /// [`Scene::bsdf`] about `sp.ns` as it is. A mask is its inner lobe: the traversal has
    /// already decided that the hit counts ([`cutout::Cutouts`]).
    #[inline]
    fn lobe<'s>(&'s self, m: &'s SceneMaterial, sp: &SurfacePoint, wo: Vec3) -> Cow<'s, Material> {
        static ABSORBER: Material = Material::Absorber(Absorber);
        let base = self.base_lobe_of(m);
        if !m.twosided && !base.is_transmissive() && sp.ns.dot(wo) <= 0.0 {
            return Cow::Borrowed(&ABSORBER);
        }
        let anisotropic = base.is_anisotropic();
        let shading = |p: &Param| !matches!(p, Param::Radiance | Param::Opacity);
        if !anisotropic && !m.textures.iter().any(|(p, _)| shading(p)) {
            return Cow::Borrowed(base);
        }
        let mut bsdf = base.clone();
        if anisotropic {
            bsdf.set_tangent(self.differentials(sp).dp_du);
        }
        for (param, texture) in m.textures.iter().filter(|(p, _)| shading(p)) {
            let value = match param.is_scalar() {
                true => Vec3::splat(texture.eval_1(sp.uv)),
                false => texture.eval(sp.uv),
            };
            let known = bsdf.set_param(*param, value);
            debug_assert!(known, "the loader binds only parameters the lobe has");
        }
        Cow::Owned(bsdf)
    }

    /// The surface's normals and parametrisation at `sp`: `dp_du` and `dp_dv` from the
    /// triangle's uvs, or Mitsuba's `coordinate_system` of the geometric normal where it has
    /// none.
    pub fn differentials(&self, sp: &SurfacePoint) -> Differentials {
        let uvs = (!self.uvs.is_empty()).then(|| {
            let corners = self.indices[sp.prim as usize];
            corners.map(|i| self.uvs[i as usize])
        });
        let (dp_du, dp_dv) = uvs
            .and_then(|uv| triangle_differentials(self.triangle(sp.prim), uv))
            .unwrap_or_else(|| coordinate_system(sp.n));
        Differentials {
            n: sp.n,
            ns: sp.ns,
            dp_du,
            dp_dv,
            uv: sp.uv,
        }
    }

    /// The power the area and point emitters emit in their brightest colour channel (in f64:
    /// it may be past f32's range).
    pub fn emitted_power(&self) -> f64 {
        let mut sum = glam::DVec3::ZERO;
        for (i, &m) in self.tri_material.iter().enumerate() {
            let le = self.materials[m as usize].emission.as_dvec3();
            sum += le * f64::from(self.areas[i]) * std::f64::consts::PI;
        }
        for light in &self.point_lights {
            let intensity = Vec3::from_array(light.intensity).as_dvec3();
            sum += intensity * 4.0 * std::f64::consts::PI;
        }
        sum.max_element()
    }

    /// Why the VPL methods cannot render this scene, if they cannot: their light paths'
    /// f32 throughput must carry the emitted power.
    pub fn vpl_unsupported(&self) -> Option<String> {
        let power = self.emitted_power();
        if !(power <= MAX_VPL_POWER) {
            return Some(format!(
                "its lights emit {power:.3e} in a colour channel, past the {MAX_VPL_POWER:e} \
                 their light paths' f32 throughput carries with room for the geometry terms \
                 (the image scales with the emission: scale it down)"
            ));
        }
        None
    }

    /// What of this scene lies beyond wisp's own material model (two-sided Lambert, modified
    /// Phong, mirror and glass, face normals, area and point lights, unbounded paths), if
    /// anything: full-path weighting's path ratios are written for that model alone.
    pub fn beyond_own_model(&self) -> Option<String> {
        if !self.spot_lights.is_empty() {
            return Some("it has a spot light".into());
        }
        if !self.directional_lights.is_empty() {
            return Some("it has a directional light".into());
        }
        if self.environment.is_some() {
            return Some("it is lit by an environment map".into());
        }
        let own = |m: &Material| {
            matches!(
                m,
                Material::Lambert(_)
                    | Material::Phong(_)
                    | Material::Mirror(_)
                    | Material::Dielectric(_)
            )
        };
        if let Some(m) = self.used_materials().find(|m| !own(&m.bsdf)) {
            return Some(format!(
                "material '{}' is not Lambert, Phong, mirror or glass",
                m.name
            ));
        }
        if let Some(m) = self
            .used_materials()
            .find(|m| !m.twosided && !m.bsdf.is_transmissive())
        {
            return Some(format!("material '{}' is one-sided", m.name));
        }
        if self.has_shading_normals() {
            return Some("it has shading normals".into());
        }
        if self.has_varying_lobes() {
            return Some("its materials are textured".into());
        }
        if let Some(d) = self.paths.max_depth {
            return Some(format!("its integrator sets max_depth {d}"));
        }
        None
    }

    /// Length of the bounding box's diagonal.
    pub fn diagonal(&self) -> f32 {
        (self.bounds_max - self.bounds_min).length()
    }

    /// Whether any triangle has a Dirac material (mirror, glass).
    pub fn has_dirac(&self) -> bool {
        self.used_materials().any(|m| m.bsdf.is_dirac())
    }

    /// Whether some VPL-carried lobe is not Lambert: its `f(y)` depends on the direction the
    /// light arrived from, which VPLs then store.
    pub fn has_directional_vpls(&self) -> bool {
        self.used_materials().any(|m| {
            let lobe = self.base_lobe_of(m);
            lobe.vpl_part() != crate::material::VplPart::Nothing
                && !matches!(lobe, Material::Lambert(_))
        })
    }

    /// Whether some surface holds no VPLs (glossy and Dirac lobes: [`Material::vpl_part`]).
    pub fn has_surfaces_without_vpls(&self) -> bool {
        self.used_materials()
            .any(|m| self.base_lobe_of(m).vpl_part() == crate::material::VplPart::Nothing)
    }

    /// Whether any triangle has a glossy material.
    pub fn has_glossy(&self) -> bool {
        self.used_materials().any(|m| m.bsdf.is_glossy())
    }

    /// Whether the scene has any emitter (emissive triangle, point, spot or directional light,
    /// or environment).
    pub fn has_emitters(&self) -> bool {
        !self.point_lights.is_empty()
            || !self.spot_lights.is_empty()
            || !self.directional_lights.is_empty()
            || self.environment.is_some()
            || self.used_materials().any(|m| m.is_emitter())
    }

    /// Number of emitters next-event estimation picks among: emissive triangles, and point,
    /// spot and directional lights of positive power (as [`Lights::new`] collects them).
    pub fn emitter_count(&self) -> usize {
        let triangles = self
            .tri_material
            .iter()
            .filter(|&&m| self.materials[m as usize].is_emitter())
            .count();
        let points = self
            .point_lights
            .iter()
            .filter(|l| Vec3::from_array(l.intensity).max_element() > 0.0)
            .count();
        let spots = self
            .spot_lights
            .iter()
            .filter(|l| l.intensity.max_element() > 0.0 && l.cutoff > 0.0)
            .count();
        let directionals = self
            .directional_lights
            .iter()
            .filter(|l| l.irradiance.max_element() > 0.0)
            .count();
        triangles + points + spots + directionals
    }

    fn used_materials(&self) -> impl Iterator<Item = &SceneMaterial> {
        let mut used = vec![false; self.materials.len()];
        for &m in &self.tri_material {
            used[m as usize] = true;
        }
        self.materials
            .iter()
            .zip(used)
            .filter_map(|(m, u)| u.then_some(m))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spot_falloff_is_mitsuba_3s_linear_ramp_in_angle() {
        // A spot turned to shine along +x (to_local maps +x to +z), beam 10, cutoff 40.
        let to_world = glam::Mat3::from_cols(Vec3::Y, Vec3::Z, Vec3::X);
        let spot = SpotLight {
            position: Vec3::ZERO,
            intensity: Vec3::ONE,
            to_local: to_world.inverse(),
            cutoff: 40f32.to_radians(),
            beam: 10f32.to_radians(),
        };
        let at = |deg: f32| {
            let t = deg.to_radians();
            // Lengths other than 1: the profile depends on the direction only.
            spot.falloff(Vec3::new(t.cos(), t.sin(), 0.0) * 3.0)
        };
        assert_eq!(at(0.0), 1.0);
        assert_eq!(at(9.9), 1.0);
        for (deg, want) in [(25.0, 0.5), (17.5, 0.75), (32.5, 0.25)] {
            assert!((at(deg) - want).abs() < 1e-5, "{deg}: {}", at(deg));
        }
        assert_eq!(at(40.1), 0.0);
        assert_eq!(at(120.0), 0.0);
        assert_eq!(spot.falloff(-Vec3::X), 0.0);
    }
}
