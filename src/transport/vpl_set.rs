//! The VPL set of one pass, stored as a structure of arrays laid out for the gather loop.
//!
//! Only the arrays the plan needs are filled (docs/design.md section 7): `w_in` only where VPL
//! materials are glossy, `ratio` only for full-path weighting, `area` only for single-step
//! weighting. [`VplSet::bytes_for`] reports what a VPL costs. A set gathered through a light
//! tree drops its stored shadow-ray targets ([`VplSet::drop_targets`]).

use crate::geometry::offset_ray_origin;
use crate::material::Material;
use crate::sampling::Rng;
use crate::scene::Scene;
use glam::Vec3;
use rayon::prelude::*;

/// What the VPL records of a pass carry besides position, normal, power and material.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct VplFields {
    /// The incoming direction `w_in` (glossy VPL materials).
    pub w_in: bool,
    /// The path-ratio term of section 6.2 (`wis-path`).
    pub ratio: bool,
    /// The density area `A_y / k` of section 6.1 (`wis-step`).
    pub area: bool,
    /// The shading normal at the VPL (a scene with vertex normals or normal maps).
    pub shading: bool,
    /// The VPL's depth on its light path, counting every surface vertex (a scene with
    /// `max_depth`).
    pub depth: bool,
    /// A lobe of its own per VPL (a scene whose lobes vary over a surface: textures,
    /// anisotropy, normal maps).
    pub own_lobes: bool,
}

/// The bit of [`VplSet::material`] that marks an index into [`VplSet::lobes`].
pub const OWN_LOBE: u32 = 1 << 31;

/// The shadow-ray target of a VPL at `position` with `normal`: the position offset off the
/// surface along the normal. Shooting stores it, [`VplSet::shadow_target`] recomputes it.
#[inline]
pub fn target_of(position: Vec3, normal: Vec3) -> Vec3 {
    offset_ray_origin(position, normal, normal)
}

/// The VPLs of one pass.
#[derive(Clone, Debug, Default)]
pub struct VplSet {
    /// Light paths shot for this set (`N_L`).
    pub light_paths: u32,
    pub fields: VplFields,
    pub position: Vec<Vec3>,
    /// Unit geometric normal flipped to the side the photon arrived from.
    pub normal: Vec<Vec3>,
    /// The shadow-ray target: the position offset off the surface along `normal` (every
    /// connection that survives culling arrives from that side). Stored, not computed where
    /// needed: computing it per connection made the full sum's gather 6% slower. Empty once
    /// [`VplSet::drop_targets`] has run; read it through [`VplSet::shadow_target`].
    pub target: Vec<Vec3>,
    /// Incident power `Phi_y`, already divided by `N_L`.
    pub power: Vec<Vec3>,
    /// The VPL's lobe: a scene material's, or with [`OWN_LOBE`] set an index into `lobes`
    /// (read it through [`VplSet::lobe`]).
    pub material: Vec<u32>,
    /// Lobes that differ from their material's at the VPL (textured, anisotropic or
    /// perturbed parameters): one per such VPL, never reordered.
    pub lobes: Vec<Material>,
    /// Unit shading normal (where `fields.shading`), as the surface gives it.
    pub shading: Vec<Vec3>,
    /// Bounce index `j` of the vertex on its light path (1 for the first hit).
    pub bounce: Vec<u16>,
    /// Surface vertices of the light path up to this one, Dirac ones included (where
    /// `fields.depth`).
    pub depth: Vec<u16>,
    /// Unit direction towards the previous vertex of the light path.
    pub w_in: Vec<Vec3>,
    /// Shooting-time part of `r_y(x) / t_k` (section 6.2), in f64.
    pub ratio: Vec<f64>,
    /// `A_y / k` (section 6.1).
    pub area: Vec<f32>,
    /// Per scene object: whether any VPL of the set lies on it.
    pub objects_with_vpls: Vec<bool>,
}

impl VplSet {
    /// An empty set.
    pub fn new(light_paths: u32, fields: VplFields) -> VplSet {
        VplSet {
            light_paths,
            fields,
            ..VplSet::default()
        }
    }

    /// The lobe of VPL `i` (the scene's material with a mask's inner lobe, as
    /// [`Scene::bsdf`] hands it out, or the VPL's own).
    #[inline]
    pub fn lobe<'a>(&'a self, scene: &'a Scene, i: usize) -> &'a Material {
        let m = self.material[i];
        if m & OWN_LOBE != 0 {
            &self.lobes[(m & !OWN_LOBE) as usize]
        } else {
            scene.base_lobe(m)
        }
    }

    /// The normal VPL `i`'s lobe is evaluated about: the shading normal where the set keeps
    /// one, else the geometric normal.
    #[inline]
    pub fn lobe_normal(&self, i: usize) -> Vec3 {
        match self.shading.get(i) {
            Some(&ns) => ns,
            None => self.normal[i],
        }
    }

    /// Number of VPLs.
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// The sum of the first word of each field that a light tree's connection to VPL `i`
    /// reads (position, normal, power, material; the tree's set holds no targets): reading it
    /// brings the record into cache (its value means nothing), so that a pass over several
    /// VPLs overlaps their misses.
    #[inline]
    pub fn touch(&self, i: usize) -> f32 {
        self.position[i].x + self.normal[i].x + self.power[i].x + self.material[i] as f32
    }

    /// The shadow-ray target of VPL `i`: the stored one, or where the set dropped them the
    /// same value computed from the position and normal.
    #[inline]
    pub fn shadow_target(&self, i: usize) -> Vec3 {
        match self.target.get(i) {
            Some(&t) => t,
            None => target_of(self.position[i], self.normal[i]),
        }
    }

    /// Frees the stored shadow-ray targets. A gather through a light tree connects a few
    /// VPLs per shading point, scattered over the set: computing their targets costs less
    /// than a field to reorder, keep (12 bytes per VPL) and miss in cache.
    pub fn drop_targets(&mut self) {
        self.target = Vec::new();
    }

    /// Bytes one VPL occupies with the fields this set holds: [`VplSet::bytes_for`] its
    /// fields, less the target where the set holds none.
    pub fn bytes_per_vpl(&self) -> usize {
        let dropped = self.target.len() < self.position.len();
        Self::bytes_for(self.fields)
            - if dropped {
                std::mem::size_of::<Vec3>()
            } else {
                0
            }
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Bytes one VPL occupies with `fields`.
    pub fn bytes_for(fields: VplFields) -> usize {
        let v3 = std::mem::size_of::<Vec3>();
        let mut bytes = 4 * v3 + std::mem::size_of::<u32>() + std::mem::size_of::<u16>();
        if fields.w_in {
            bytes += v3;
        }
        if fields.ratio {
            bytes += std::mem::size_of::<f64>();
        }
        if fields.area {
            bytes += std::mem::size_of::<f32>();
        }
        if fields.shading {
            bytes += v3;
        }
        if fields.depth {
            bytes += std::mem::size_of::<u16>();
        }
        if fields.own_lobes {
            bytes += std::mem::size_of::<Material>();
        }
        bytes
    }

    /// Puts the VPLs in a random order drawn from `rng` (a Fisher-Yates shuffle), so that
    /// contiguous ranges are random subsets.
    pub fn shuffle(&mut self, rng: &mut Rng) {
        let n = self.len();
        let mut order: Vec<usize> = (0..n).collect();
        for i in (1..n).rev() {
            let j = (rng.next_u32() as usize) % (i + 1);
            order.swap(i, j);
        }
        self.retain(&order);
    }

    /// Keeps the VPLs `indices`, in that order.
    pub fn retain(&mut self, indices: &[usize]) {
        /// `v` gathered at `indices` into `spare`, which then holds `v`'s old buffer: the
        /// fields of one type share one new buffer, and fresh pages cost a fault each.
        fn pick<T: Copy + Send + Sync>(v: &mut Vec<T>, spare: &mut Vec<T>, indices: &[usize]) {
            if !v.is_empty() {
                spare.clear();
                spare.par_extend(indices.par_iter().map(|&i| v[i]));
                std::mem::swap(v, spare);
            }
        }
        let mut spare = Vec::new();
        pick(&mut self.position, &mut spare, indices);
        pick(&mut self.normal, &mut spare, indices);
        pick(&mut self.target, &mut spare, indices);
        pick(&mut self.power, &mut spare, indices);
        pick(&mut self.w_in, &mut spare, indices);
        pick(&mut self.shading, &mut spare, indices);
        pick(&mut self.material, &mut Vec::new(), indices);
        pick(&mut self.bounce, &mut Vec::new(), indices);
        pick(&mut self.depth, &mut Vec::new(), indices);
        pick(&mut self.ratio, &mut Vec::new(), indices);
        pick(&mut self.area, &mut Vec::new(), indices);
    }

    /// Makes room for `n` more VPLs (in the fields the set keeps), so that appending them
    /// allocates once.
    pub fn reserve(&mut self, n: usize) {
        let f = self.fields;
        self.position.reserve(n);
        self.normal.reserve(n);
        self.target.reserve(n);
        self.power.reserve(n);
        self.material.reserve(n);
        self.bounce.reserve(n);
        if f.w_in {
            self.w_in.reserve(n);
        }
        if f.ratio {
            self.ratio.reserve(n);
        }
        if f.area {
            self.area.reserve(n);
        }
        if f.shading {
            self.shading.reserve(n);
        }
        if f.depth {
            self.depth.reserve(n);
        }
    }

    /// Appends the VPLs of `other` (shot with the same settings).
    pub fn append(&mut self, other: &mut VplSet) {
        // The other set's own lobes follow this set's.
        let base = self.lobes.len() as u32;
        if base > 0 {
            for m in other.material.iter_mut().filter(|m| **m & OWN_LOBE != 0) {
                *m += base;
            }
        }
        self.lobes.append(&mut other.lobes);
        self.shading.append(&mut other.shading);
        self.position.append(&mut other.position);
        self.normal.append(&mut other.normal);
        self.target.append(&mut other.target);
        self.power.append(&mut other.power);
        self.material.append(&mut other.material);
        self.bounce.append(&mut other.bounce);
        self.depth.append(&mut other.depth);
        self.w_in.append(&mut other.w_in);
        self.ratio.append(&mut other.ratio);
        self.area.append(&mut other.area);
        if self.objects_with_vpls.len() < other.objects_with_vpls.len() {
            self.objects_with_vpls
                .resize(other.objects_with_vpls.len(), false);
        }
        for (a, b) in self
            .objects_with_vpls
            .iter_mut()
            .zip(&other.objects_with_vpls)
        {
            *a |= *b;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Dropping the stored targets changes no connection: `shadow_target` recomputes the same
    /// values, the set reorders without them, and a VPL costs 12 bytes less.
    #[test]
    fn dropped_targets_are_recomputed_exactly() {
        let mut set = VplSet::new(1, VplFields::default());
        let mut rng = Rng::new(3, 0, 0, crate::sampling::Purpose::Test);
        for _ in 0..100 {
            // Some coordinates near 0, where the offset switches to its float form.
            let p = (Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()) - 0.5) * 0.1;
            let n = crate::sampling::uniform_sphere(rng.uniform2());
            set.position.push(p);
            set.normal.push(n);
            set.target.push(target_of(p, n));
            set.power.push(Vec3::ONE);
            set.material.push(0);
            set.bounce.push(1);
        }
        let stored: Vec<Vec3> = (0..set.len()).map(|i| set.shadow_target(i)).collect();
        let bytes = set.bytes_per_vpl();
        set.drop_targets();
        assert_eq!(set.bytes_per_vpl() + 12, bytes);
        for (i, t) in stored.iter().enumerate() {
            assert_eq!(set.shadow_target(i).to_array(), t.to_array());
        }
        let order: Vec<usize> = (0..set.len()).rev().collect();
        set.retain(&order);
        assert_eq!(set.shadow_target(0).to_array(), stored[99].to_array());
    }
}
