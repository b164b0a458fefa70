//! The VPL set of one pass, stored as a structure of arrays laid out for the gather loop.
//!
//! Only the arrays the plan needs are filled (docs/design.md section 7): `w_in` only where VPL
//! materials are glossy, `ratio` only for full-path weighting, `area` only for single-step
//! weighting. [`VplSet::bytes_for`] reports what a VPL costs.

use crate::sampling::Rng;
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
    /// needed: computing it per connection made the full sum's gather 6% slower.
    pub target: Vec<Vec3>,
    /// Incident power `Phi_y`, already divided by `N_L`.
    pub power: Vec<Vec3>,
    pub material: Vec<u32>,
    /// Bounce index `j` of the vertex on its light path (1 for the first hit).
    pub bounce: Vec<u16>,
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

    /// Number of VPLs.
    pub fn len(&self) -> usize {
        self.position.len()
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
        pick(&mut self.material, &mut Vec::new(), indices);
        pick(&mut self.bounce, &mut Vec::new(), indices);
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
    }

    /// Appends the VPLs of `other` (shot with the same settings).
    pub fn append(&mut self, other: &mut VplSet) {
        self.position.append(&mut other.position);
        self.normal.append(&mut other.normal);
        self.target.append(&mut other.target);
        self.power.append(&mut other.power);
        self.material.append(&mut other.material);
        self.bounce.append(&mut other.bounce);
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
