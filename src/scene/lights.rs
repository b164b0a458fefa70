//! Emitters: every emissive triangle and every point, spot and directional light, in one
//! distribution by power and, for scenes with many emitters, in a light tree.
//!
//! Spot and directional lights come after the point lights, so that a scene without them
//! keeps its distribution (and its image) bit for bit.
//!
//! The same object serves next-event estimation (a point with its area pdf, the emitter picked
//! by power or, through the tree, by its importance at the shading point) and photon shooting
//! (a point and a cosine-distributed direction, with both pdfs; always by power).

use super::emitter_tree::{EmitterBounds, EmitterTree};
use super::Scene;
use crate::options::LightSelection;
use crate::sampling::{
    cosine_hemisphere, uniform_sphere, uniform_triangle, Distribution1D, Frame, Rng,
};
use glam::{Vec2, Vec3};
use std::f32::consts::PI;

#[derive(Clone, Copy, Debug)]
enum Emitter {
    Triangle(u32),
    Point(u32),
    Spot(u32),
    Directional(u32),
}

/// Bits of a 24-bit uniform number that [`Lights::sample`] keeps for the point after the
/// emitter pick has spent `log2(1/pmf)` of them.
pub const MIN_REUSED_BITS: u32 = 14;
const MIN_REUSED_PMF: f64 = 1.0 / (1u32 << (24 - MIN_REUSED_BITS)) as f64;

/// All emitters of a scene.
#[derive(Clone, Debug)]
pub struct Lights {
    emitters: Vec<Emitter>,
    distribution: Option<Distribution1D>,
    /// Selection probability divided by area, per triangle (0 for non-emitters).
    triangle_pdf_area: Vec<f32>,
    /// The light tree next-event estimation picks through (`None`: by power).
    tree: Option<EmitterTree>,
    /// Per triangle, its index in `emitters` (`u32::MAX` for non-emitters).
    emitter_of: Vec<u32>,
    /// The scene's bounding sphere (centre, radius): light from a directional light or the
    /// environment enters the scene through its disks.
    sphere: (Vec3, f32),
    /// The probability that a light path starts on the environment (by power).
    environment_share: f32,
}

/// A point sampled on an emitter for next-event estimation.
#[derive(Clone, Copy, Debug)]
pub struct LightSample {
    /// The point (zero for a directional light, which has none).
    pub position: Vec3,
    /// The emitter's normal; `None` for point, spot and directional lights.
    pub normal: Option<Vec3>,
    /// Radiance `Le` of an area emitter, intensity `I` (W/sr) of a point light or of a spot
    /// light towards the shading point (its falloff included: 0 where none was given), or
    /// irradiance `E` (W/m^2) of a directional light.
    pub emission: Vec3,
    /// `pL`: selection probability times the area density (selection probability alone for a
    /// delta light).
    pub pdf: f32,
    /// For a directional light, the unit direction towards it (opposite to the one the light
    /// travels): the light is at infinity, and its shadow ray leaves the scene.
    pub towards: Option<Vec3>,
}

/// A photon's start: a point on an emitter and a direction leaving it.
#[derive(Clone, Copy, Debug)]
pub struct EmissionSample {
    pub position: Vec3,
    /// The emitter's normal; `None` for point lights.
    pub normal: Option<Vec3>,
    pub direction: Vec3,
    /// `Le cos / (pL pdf(w))` (or `I / (pL pdf(w))` for a point light): the power of the path,
    /// before division by the number of light paths.
    pub power: Vec3,
    /// `pL(z0)`.
    pub pdf_position: f32,
    /// Solid-angle pdf of the direction.
    pub pdf_direction: f32,
}

impl Lights {
    /// Collects the emitters of `scene`, weighted by emitted power, and builds the light tree
    /// if `selection` asks for it on this many emitters.
    pub fn new(scene: &Scene, selection: LightSelection) -> Lights {
        let mut emitters = Vec::new();
        let mut weights = Vec::new();
        let mut bounds = Vec::new();
        let mut emitter_of = vec![u32::MAX; scene.triangle_count()];
        for (i, &m) in scene.tri_material.iter().enumerate() {
            let le = scene.materials[m as usize].emission;
            if le.max_element() > 0.0 {
                emitter_of[i] = emitters.len() as u32;
                emitters.push(Emitter::Triangle(i as u32));
                let power = le.as_dvec3().element_sum() * scene.areas[i] as f64 * PI as f64;
                weights.push(power);
                let [a, b, c] = scene.triangle(i as u32);
                bounds.push(EmitterBounds {
                    lo: a.min(b).min(c),
                    hi: a.max(b).max(c),
                    power: (power as f32).min(f32::MAX),
                    axis: scene.normals[i],
                    cos_spread: 1.0,
                });
            }
        }
        for (i, light) in scene.point_lights.iter().enumerate() {
            let intensity = Vec3::from_array(light.intensity);
            if intensity.max_element() > 0.0 {
                emitters.push(Emitter::Point(i as u32));
                let power = intensity.as_dvec3().element_sum() * 4.0 * PI as f64;
                weights.push(power);
                let at = Vec3::from_array(light.position);
                bounds.push(EmitterBounds {
                    lo: at,
                    hi: at,
                    power: (power as f32).min(f32::MAX),
                    axis: Vec3::Z,
                    cos_spread: -1.0,
                });
            }
        }
        for (i, light) in scene.spot_lights.iter().enumerate() {
            let power = light.power();
            if light.intensity.max_element() > 0.0 && power > 0.0 {
                emitters.push(Emitter::Spot(i as u32));
                weights.push(power);
                // Bounded as a point light: the tree's cone bound is for emitters whose
                // emission spans a hemisphere about the axis, wider than needed but valid.
                bounds.push(EmitterBounds {
                    lo: light.position,
                    hi: light.position,
                    power: (power as f32).min(f32::MAX),
                    axis: Vec3::Z,
                    cos_spread: -1.0,
                });
            }
        }
        // The power a directional light sends through the scene's bounding sphere, as Mitsuba
        // weighs it (a point of the sphere's radius at least, for a scene of one point).
        let radius = 0.5 * (scene.diagonal() as f64).max(0.0);
        let radius = if radius.is_finite() && radius > 0.0 {
            radius
        } else {
            1.0
        };
        let mut directional = false;
        for (i, light) in scene.directional_lights.iter().enumerate() {
            if light.irradiance.max_element() > 0.0 {
                emitters.push(Emitter::Directional(i as u32));
                let power = light.irradiance.as_dvec3().element_sum() * PI as f64 * radius * radius;
                weights.push(power);
                directional = true;
            }
        }
        // The environment's power through a disk of the sphere's radius, for each direction.
        let environment = scene.environment.as_ref().map_or(0.0, |env| {
            env.mean_radiance().as_dvec3().element_sum()
                * 4.0
                * PI as f64
                * PI as f64
                * radius
                * radius
        });
        let lights: f64 = weights.iter().sum();
        let environment_share = if environment > 0.0 {
            (environment / (environment + lights)) as f32
        } else {
            0.0
        };
        let centre = 0.5 * (scene.bounds_min + scene.bounds_max);
        let centre = if centre.is_finite() {
            centre
        } else {
            Vec3::ZERO
        };
        let distribution = Distribution1D::new(&weights);
        // A directional light has no position to bound: with one, emitters are picked by
        // power alone.
        let tree = if selection.uses_tree(emitters.len()) && !directional {
            EmitterTree::build(&bounds)
        } else {
            None
        };
        let mut triangle_pdf_area = vec![0.0; scene.triangle_count()];
        if let Some(d) = &distribution {
            for (k, e) in emitters.iter().enumerate() {
                if let Emitter::Triangle(t) = *e {
                    triangle_pdf_area[t as usize] =
                        (d.pmf(k) / scene.areas[t as usize] as f64) as f32;
                }
            }
        }
        Lights {
            emitters,
            distribution,
            triangle_pdf_area,
            tree,
            emitter_of,
            sphere: (centre, radius as f32),
            environment_share,
        }
    }

    /// Whether there is nothing to sample.
    pub fn is_empty(&self) -> bool {
        self.distribution.is_none()
    }

    /// Number of emitters (triangles and point lights).
    pub fn len(&self) -> usize {
        self.emitters.len()
    }

    /// `pL` of a point on emissive triangle `prim` (0 for other triangles), as photon shooting
    /// samples it.
    #[inline]
    pub fn pdf_area(&self, prim: u32) -> f32 {
        self.triangle_pdf_area[prim as usize]
    }

    /// `pL` of a point on emissive triangle `prim` as next-event estimation at `p` (normal `n`,
    /// facing the side light is gathered on) samples it: [`Lights::pdf_area`] without the tree.
    #[inline]
    pub fn pdf_area_at(&self, scene: &Scene, prim: u32, p: Vec3, n: Vec3) -> f32 {
        match &self.tree {
            None => self.pdf_area(prim),
            Some(tree) => {
                let k = self.emitter_of[prim as usize];
                if k == u32::MAX {
                    return 0.0;
                }
                (tree.pmf(p, n, k as usize) / scene.areas[prim as usize] as f64) as f32
            }
        }
    }

    /// Samples an emitter by power and a point on it uniformly, from one 2D sample: `u.x` picks
    /// the emitter and, rescaled within the pick, becomes the point's first coordinate, so a
    /// stratified `u` stays stratified over all emitters together. Where the pick leaves fewer
    /// than [`MIN_REUSED_BITS`] bits of `u.x`, a number from `u_spare` replaces it (drawn only
    /// then).
    pub fn sample(
        &self,
        scene: &Scene,
        u: Vec2,
        u_spare: impl FnOnce() -> f32,
    ) -> Option<LightSample> {
        let d = self.distribution.as_ref()?;
        let (k, pmf, rest) = d.sample_remapped(u.x);
        Some(self.point_on(scene, k, pmf, rest, u.y, u_spare, None))
    }

    /// Samples an emitter point for next-event estimation at `p` (normal `n`, facing the side
    /// light is gathered on): through the light tree if there is one, else as
    /// [`Lights::sample`]. The tree's pick spends `u.x` the same way.
    pub fn sample_at(
        &self,
        scene: &Scene,
        p: Vec3,
        n: Vec3,
        u: Vec2,
        u_spare: impl FnOnce() -> f32,
    ) -> Option<LightSample> {
        let (k, pmf, rest) = match &self.tree {
            None => self.distribution.as_ref()?.sample_remapped(u.x),
            Some(tree) => {
                let (k, pmf, rest) = tree.sample(p, n, u.x as f64)?;
                (
                    k,
                    pmf,
                    (rest as f32).min(crate::sampling::ONE_MINUS_EPSILON),
                )
            }
        };
        Some(self.point_on(scene, k, pmf, rest, u.y, u_spare, Some(p)))
    }

    /// The point on emitter `k` (picked with probability `pmf`) from the pick's leftover
    /// `rest` of `u.x` and `u_y`: `rest` serves as the point's first coordinate where the pick
    /// left it at least [`MIN_REUSED_BITS`] bits, else a number from `u_spare` does. A spot
    /// light's intensity is the one towards `from` (its full intensity without one).
    #[allow(clippy::too_many_arguments)]
    fn point_on(
        &self,
        scene: &Scene,
        k: usize,
        pmf: f64,
        rest: f32,
        u_y: f32,
        u_spare: impl FnOnce() -> f32,
        from: Option<Vec3>,
    ) -> LightSample {
        let first = if pmf >= MIN_REUSED_PMF {
            rest
        } else {
            u_spare()
        };
        self.sample_emitter(scene, k, pmf, Vec2::new(first, u_y), from)
    }

    /// A point on emitter `k`, picked with probability `pmf`.
    fn sample_emitter(
        &self,
        scene: &Scene,
        k: usize,
        pmf: f64,
        u_pos: Vec2,
        from: Option<Vec3>,
    ) -> LightSample {
        match self.emitters[k] {
            Emitter::Triangle(t) => {
                let [a, b, c] = scene.triangle(t);
                let bary = uniform_triangle(u_pos);
                // Uniform in area also on a textured emitter (as Mitsuba samples one): the
                // estimate divides by the density it was drawn with and reads the texture at
                // the point, so it stays unbiased; only its noise follows the texture.
                LightSample {
                    position: a * (1.0 - bary.x - bary.y) + b * bary.x + c * bary.y,
                    normal: Some(scene.normals[t as usize]),
                    emission: scene.emission_on(t, bary),
                    pdf: (pmf / scene.areas[t as usize] as f64) as f32,
                    towards: None,
                }
            }
            Emitter::Point(i) => {
                let light = &scene.point_lights[i as usize];
                LightSample {
                    position: Vec3::from_array(light.position),
                    normal: None,
                    emission: Vec3::from_array(light.intensity),
                    pdf: pmf as f32,
                    towards: None,
                }
            }
            Emitter::Spot(i) => {
                let light = &scene.spot_lights[i as usize];
                let falloff = from.map_or(1.0, |p| light.falloff(p - light.position));
                LightSample {
                    position: light.position,
                    normal: None,
                    emission: light.intensity * falloff,
                    pdf: pmf as f32,
                    towards: None,
                }
            }
            Emitter::Directional(i) => {
                let light = &scene.directional_lights[i as usize];
                LightSample {
                    position: Vec3::ZERO,
                    normal: None,
                    emission: light.irradiance,
                    pdf: pmf as f32,
                    towards: Some(-light.direction),
                }
            }
        }
    }

    /// Samples the start of a light path: the environment with probability
    /// [`Lights::environment_share`], else an emitter by power. On an area emitter a point
    /// as in [`Lights::sample`] and a cosine-distributed direction; a point light's direction
    /// uniform, a spot light's uniform in its cutoff cone; a directional light's or the
    /// environment's (drawn by the map's luminance) from a point on the disk of the scene's
    /// bounding sphere facing it. `rng` draws what the emitter needs beyond `u_pos`, `u_dir`.
    pub fn sample_emission(
        &self,
        scene: &Scene,
        u_pos: Vec2,
        u_dir: Vec2,
        rng: &mut Rng,
    ) -> Option<EmissionSample> {
        let p_env = self.environment_share;
        if p_env > 0.0 && (p_env >= 1.0 || self.is_empty() || rng.uniform() < p_env) {
            let p_env = if self.is_empty() { 1.0 } else { p_env };
            let env = scene.environment.as_ref()?;
            let (towards, le, pdf_direction) = env.sample(u_dir)?;
            let (position, pdf_area) = self.disk_point(towards, u_pos);
            let pdf_position = p_env * pdf_area;
            return Some(EmissionSample {
                position,
                normal: None,
                direction: -towards,
                power: le / (pdf_position * pdf_direction),
                pdf_position,
                pdf_direction,
            });
        }
        let p_lights = 1.0 - p_env;
        let d = self.distribution.as_ref()?;
        let (k, pmf, rest) = d.sample_remapped(u_pos.x);
        let pmf = pmf * p_lights as f64;
        match self.emitters[k] {
            Emitter::Spot(i) => {
                let light = &scene.spot_lights[i as usize];
                let cos_cutoff = light.cutoff.cos();
                let local = uniform_cone(u_dir, cos_cutoff);
                let direction = (light.to_local.inverse() * local).normalize();
                let pdf_direction = 1.0 / (2.0 * PI * (1.0 - cos_cutoff));
                let intensity = light.intensity * light.falloff(direction);
                Some(EmissionSample {
                    position: light.position,
                    normal: None,
                    direction,
                    power: intensity / (pmf as f32 * pdf_direction),
                    pdf_position: pmf as f32,
                    pdf_direction,
                })
            }
            Emitter::Directional(i) => {
                let light = &scene.directional_lights[i as usize];
                let (position, pdf_area) =
                    self.disk_point(-light.direction, Vec2::new(rest, u_pos.y));
                let pdf_position = pmf as f32 * pdf_area;
                Some(EmissionSample {
                    position,
                    normal: None,
                    direction: light.direction,
                    power: light.irradiance / pdf_position,
                    pdf_position,
                    pdf_direction: 1.0,
                })
            }
            Emitter::Triangle(_) | Emitter::Point(_) => {
                let mut s = self.point_on(scene, k, pmf, rest, u_pos.y, || rng.uniform(), None);
                s.pdf *= p_lights;
                emission_from(s, u_dir)
            }
        }
    }

    /// A point uniform on the disk of the bounding sphere that faces direction `towards`
    /// (just outside the sphere), and its area density.
    fn disk_point(&self, towards: Vec3, u: Vec2) -> (Vec3, f32) {
        let (centre, radius) = self.sphere;
        let radius = radius * 1.01;
        let r = radius * u.x.sqrt();
        let phi = 2.0 * PI * u.y;
        let frame = Frame::from_z(towards);
        let offset = frame.to_world(Vec3::new(r * phi.cos(), r * phi.sin(), 0.0));
        (
            centre + towards * radius + offset,
            1.0 / (PI * radius * radius),
        )
    }
}

/// A photon's start from area or point emitter sample `s`: a cosine-distributed direction
/// about an area emitter's normal, a uniform one from a point light.
fn emission_from(s: LightSample, u_dir: Vec2) -> Option<EmissionSample> {
    match s.normal {
        Some(n) => {
            let local = cosine_hemisphere(u_dir);
            let pdf_direction = local.z / PI;
            if pdf_direction <= 0.0 {
                return None;
            }
            // Le cos / (pL cos/pi) = Le pi / pL.
            Some(EmissionSample {
                position: s.position,
                normal: Some(n),
                direction: Frame::from_z(n).to_world(local),
                power: s.emission * (local.z / (s.pdf * pdf_direction)),
                pdf_position: s.pdf,
                pdf_direction,
            })
        }
        None => {
            let pdf_direction = 1.0 / (4.0 * PI);
            Some(EmissionSample {
                position: s.position,
                normal: None,
                direction: uniform_sphere(u_dir),
                power: s.emission / (s.pdf * pdf_direction),
                pdf_position: s.pdf,
                pdf_direction,
            })
        }
    }
}

/// A direction uniform in the cone of half-angle cosine `cos_max` about `+z`.
fn uniform_cone(u: Vec2, cos_max: f32) -> Vec3 {
    let cos_theta = 1.0 - u.x * (1.0 - cos_max);
    let sin_theta = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    let phi = 2.0 * PI * u.y;
    Vec3::new(sin_theta * phi.cos(), sin_theta * phi.sin(), cos_theta)
}
