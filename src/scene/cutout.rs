//! Alpha testing of `mask` materials: the [`HitFilter`] through which closest-hit and shadow
//! rays pass the parts of a masked surface that are not there (cut-out leaves), in the
//! traversal of either backend.
//!
//! A mask is a surface that is there with probability `opacity(uv)` and otherwise lets light
//! straight through. Here a hit on a masked triangle counts with that probability, decided by
//! a hash of the triangle and the ray (the bits of its origin and direction): a pure function,
//! so that the backends agree and a render is the same for any number of threads. A hit that
//! counts meets the mask's inner lobe alone ([`super::Scene::bsdf`] unwraps it). Mitsuba's
//! `path` draws the same choice at the hit instead (its shadow rays stop at the leaf, and a
//! path crosses the cut-out by sampling the mask's pass-through); the expected image is the
//! same, and drawing the choice in the traversal lets light sampling reach what lies behind.

use super::Scene;
use crate::accel::{FilteredTriangles, HitFilter, Ray};
use crate::material::{Material, Param};
use crate::sampling::mix64;
use crate::texture::Texture;
use glam::{Vec2, Vec3};
use std::sync::Arc;

/// A masked triangle: its corners' texture coordinates and its material's opacity.
#[derive(Clone, Debug)]
struct CutTriangle {
    uv: [Vec2; 3],
    /// Index into [`Cutouts::opacities`].
    opacity: u32,
}

/// The opacity of one masked material.
#[derive(Clone, Debug)]
enum Opacity {
    Constant(f32),
    Texture(Texture),
}

/// The alpha test of a scene's masked triangles.
#[derive(Debug)]
pub struct Cutouts {
    /// Per soup triangle: its index into `triangles`, or [`Cutouts::NONE`].
    slot: Vec<u32>,
    triangles: Vec<CutTriangle>,
    opacities: Vec<Opacity>,
}

impl Cutouts {
    const NONE: u32 = u32::MAX;

    /// The filtered triangles of `scene`: those whose material is a `mask`, unless every such
    /// mask is fully opaque everywhere. `None` if there are none.
    pub fn of(scene: &Scene) -> Option<FilteredTriangles> {
        let mut opacities = Vec::new();
        // Per material: its index into `opacities`, if it is a mask that can let light through.
        let of_material: Vec<Option<u32>> = scene
            .materials
            .iter()
            .map(|m| {
                let Material::Mask(mask) = &m.bsdf else {
                    return None;
                };
                let opacity = match m.textures.iter().find(|(p, _)| *p == Param::Opacity) {
                    Some((_, t)) => Opacity::Texture(t.clone()),
                    None if mask.opacity >= 1.0 => return None,
                    None => Opacity::Constant(mask.opacity),
                };
                opacities.push(opacity);
                Some(opacities.len() as u32 - 1)
            })
            .collect();
        let mut slot = vec![Cutouts::NONE; scene.triangle_count()];
        let mut triangles = Vec::new();
        let mut prims = Vec::new();
        for (t, &material) in scene.tri_material.iter().enumerate() {
            let Some(opacity) = of_material[material as usize] else {
                continue;
            };
            let corners = scene.indices[t];
            let uv = if scene.uvs.is_empty() {
                [Vec2::ZERO; 3]
            } else {
                corners.map(|i| scene.uvs[i as usize])
            };
            slot[t] = triangles.len() as u32;
            triangles.push(CutTriangle { uv, opacity });
            prims.push(t as u32);
        }
        if prims.is_empty() {
            return None;
        }
        let cutouts = Cutouts {
            slot,
            triangles,
            opacities,
        };
        Some(FilteredTriangles {
            prims,
            filter: Arc::new(cutouts),
        })
    }
}

/// A number in `[0, 1)` that is a hash of triangle `prim` and the ray's origin and direction.
#[inline]
fn hash_unit(prim: u32, ray: &Ray) -> f32 {
    let bits = |a: [f32; 3]| {
        (a[0].to_bits() as u64) ^ ((a[1].to_bits() as u64) << 21) ^ ((a[2].to_bits() as u64) << 42)
    };
    let h = mix64(mix64(bits(ray.org) ^ (prim as u64) << 32) ^ bits(ray.dir));
    (h >> 40) as f32 / (1u64 << 24) as f32
}

impl HitFilter for Cutouts {
    fn accepts(&self, prim: u32, u: f32, v: f32, ray: &Ray) -> bool {
        let slot = self
            .slot
            .get(prim as usize)
            .copied()
            .unwrap_or(Cutouts::NONE);
        if slot == Cutouts::NONE {
            return true;
        }
        let t = &self.triangles[slot as usize];
        let opacity = match &self.opacities[t.opacity as usize] {
            Opacity::Constant(a) => *a,
            Opacity::Texture(texture) => {
                let w = Vec3::new(1.0 - u - v, u, v);
                texture.eval_1(t.uv[0] * w.x + t.uv[1] * w.y + t.uv[2] * w.z)
            }
        };
        // Also false for NaN: a surface whose opacity is not a number is not there.
        hash_unit(prim, ray) < opacity
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::{Purpose, Rng};

    /// The share of hits that count is the opacity, for rays that differ in any coordinate.
    #[test]
    fn hits_count_with_the_opacity() {
        let cutouts = Cutouts {
            slot: vec![Cutouts::NONE, 0],
            triangles: vec![CutTriangle {
                uv: [Vec2::ZERO; 3],
                opacity: 0,
            }],
            opacities: vec![Opacity::Constant(0.3)],
        };
        let mut rng = Rng::new(3, 0, 0, Purpose::Camera);
        let n = 200_000;
        let mut counted = 0;
        for _ in 0..n {
            let org = Vec3::new(rng.uniform(), rng.uniform(), 1.0);
            let ray = Ray::new(org, Vec3::new(rng.uniform() - 0.5, 0.1, -1.0), 10.0);
            assert!(cutouts.accepts(0, 0.2, 0.2, &ray), "an unmasked triangle");
            counted += cutouts.accepts(1, 0.2, 0.2, &ray) as u32;
        }
        let share = counted as f64 / n as f64;
        // Five standard errors of a binomial share.
        let se = (0.3f64 * 0.7 / n as f64).sqrt();
        assert!((share - 0.3).abs() < 5.0 * se, "share {share}");
    }
}
