//! Procedural geometry declared in `scene.toml`, for scenes too large to ship as OBJ text.
//!
//! ```toml
//! [[procedural]]
//! shape = "displaced-sphere"   # an icosphere with a smooth radial bump pattern
//! material = "white"           # a material of the scene's MTL file
//! center = [278.0, 150.0, 280.0]
//! radius = 140.0
//! subdivisions = 8             # 20 * 4^n triangles: 8 gives 1,310,720
//! displacement = 0.06          # relative amplitude of the bumps
//! ```

use glam::Vec3;
use serde::Deserialize;
use std::collections::HashMap;

/// Most subdivisions accepted (10 gives 21 million triangles).
pub const MAX_SUBDIVISIONS: u32 = 10;

/// One `[[procedural]]` entry.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Procedural {
    pub shape: Shape,
    pub material: String,
    pub center: [f32; 3],
    pub radius: f32,
    pub subdivisions: u32,
    #[serde(default)]
    pub displacement: f32,
}

/// The shapes on offer.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Shape {
    DisplacedSphere,
}

/// Triangles of an icosphere subdivided `n` times, unit radius, outward winding.
pub fn icosphere(n: u32) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    let t = (1.0 + 5f32.sqrt()) / 2.0;
    let mut v: Vec<Vec3> = [
        (-1.0, t, 0.0),
        (1.0, t, 0.0),
        (-1.0, -t, 0.0),
        (1.0, -t, 0.0),
        (0.0, -1.0, t),
        (0.0, 1.0, t),
        (0.0, -1.0, -t),
        (0.0, 1.0, -t),
        (t, 0.0, -1.0),
        (t, 0.0, 1.0),
        (-t, 0.0, -1.0),
        (-t, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| Vec3::new(x, y, z).normalize())
    .collect();
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..n {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::with_capacity(f.len() * 3 / 2);
        let mut midpoint = |a: u32, b: u32, v: &mut Vec<Vec3>| -> u32 {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
                v.len() as u32 - 1
            })
        };
        let mut next = Vec::with_capacity(f.len() * 4);
        for &[a, b, c] in &f {
            let ab = midpoint(a, b, &mut v);
            let bc = midpoint(b, c, &mut v);
            let ca = midpoint(c, a, &mut v);
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = next;
    }
    (v, f)
}

impl Procedural {
    /// Checks the entry; `Err` says what is wrong.
    pub fn validate(&self) -> Result<(), String> {
        if !(self.center.iter().all(|x| x.is_finite())
            && self.radius.is_finite()
            && self.displacement.is_finite())
        {
            return Err("procedural shape has a non-finite number".into());
        }
        if !(self.radius > 0.0) {
            return Err(format!(
                "procedural radius {} must be positive",
                self.radius
            ));
        }
        if self.subdivisions > MAX_SUBDIVISIONS {
            return Err(format!(
                "procedural subdivisions {} exceed {MAX_SUBDIVISIONS} (20 * 4^n triangles)",
                self.subdivisions
            ));
        }
        if !(self.displacement.abs() < 1.0) {
            return Err(format!(
                "procedural displacement {} must lie in (-1, 1)",
                self.displacement
            ));
        }
        Ok(())
    }

    /// The shape's vertices and triangles.
    pub fn triangles(&self) -> (Vec<Vec3>, Vec<[u32; 3]>) {
        let (mut v, f) = icosphere(self.subdivisions);
        let c = Vec3::from_array(self.center);
        for p in &mut v {
            let d = *p;
            let bump = (7.0 * d.x).sin() * (9.0 * d.y).sin() * (11.0 * d.z).sin();
            *p = c + d * self.radius * (1.0 + self.displacement * bump);
        }
        (v, f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn icosphere_counts_and_winding() {
        for n in 0..4 {
            let (v, f) = icosphere(n);
            assert_eq!(f.len(), 20 * 4usize.pow(n));
            assert_eq!(v.len(), 10 * 4usize.pow(n) + 2);
            for &[a, b, c] in &f {
                let (a, b, c) = (v[a as usize], v[b as usize], v[c as usize]);
                assert!((b - a).cross(c - a).dot(a + b + c) > 0.0, "inward triangle");
            }
        }
    }
}
