//! Mesh data: OBJ files as Mitsuba reads them, the analytic shapes' tessellations, and the
//! shading-normal check.

use super::MeshData;

/// The corner normals of each triangle.
pub(super) type CornerNormals = Vec<[Vec3; 3]>;
use anyhow::{anyhow, bail, Context, Result};
use glam::{DVec3, Vec3};
use std::path::Path;

/// The largest angle (radians) between a triangle's face normal and the shading normal Mitsuba
/// would use at one of its corners: the file's (`Some`, per triangle corner), or else the
/// average of the faces around the vertex, which Mitsuba computes when a mesh has none and
/// `face_normals` is false.
pub(super) fn shading_normal_deviation(
    positions: &[Vec3],
    tris: &[[u32; 3]],
    normals: Option<&[[Vec3; 3]]>,
) -> f64 {
    let face = |t: &[u32; 3]| {
        let [a, b, c] = t.map(|i| positions[i as usize].as_dvec3());
        (b - a).cross(c - a).normalize_or_zero()
    };
    let mut smooth = Vec::new();
    if normals.is_none() {
        smooth = vec![DVec3::ZERO; positions.len()];
        // Weighted by the corner's angle, as Mitsuba's `recompute_vertex_normals` does.
        for t in tris {
            let f = face(t);
            let p = t.map(|i| positions[i as usize].as_dvec3());
            for c in 0..3 {
                let (u, v) = (p[(c + 1) % 3] - p[c], p[(c + 2) % 3] - p[c]);
                let angle = u
                    .normalize_or_zero()
                    .dot(v.normalize_or_zero())
                    .clamp(-1.0, 1.0)
                    .acos();
                smooth[t[c] as usize] += angle * f;
            }
        }
        smooth.iter_mut().for_each(|s| *s = s.normalize_or_zero());
    }
    let mut worst: f64 = 0.0;
    for (k, t) in tris.iter().enumerate() {
        let f = face(t);
        if f == DVec3::ZERO {
            continue;
        }
        for c in 0..3 {
            let n = match normals {
                Some(n) => n[k][c].as_dvec3(),
                None => smooth[t[c] as usize],
            };
            worst = worst.max(f.dot(n).clamp(-1.0, 1.0).acos());
        }
    }
    worst
}

/// Mitsuba's cube: `[-1, 1]^3`, four vertices per face, wound outwards.
pub(super) fn cube() -> (Vec<DVec3>, Vec<[u32; 3]>) {
    let mut v = Vec::new();
    let mut t = Vec::new();
    for axis in 0..3 {
        for sign in [-1.0, 1.0] {
            let n = DVec3::AXES[axis] * sign;
            let u = DVec3::AXES[(axis + 1) % 3];
            let w = n.cross(u);
            let base = v.len() as u32;
            for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                v.push(n + a * u + b * w);
            }
            t.push([base, base + 1, base + 2]);
            t.push([base, base + 2, base + 3]);
        }
    }
    (v, t)
}

/// Latitude rings of the tessellated sphere (twice as many longitude segments).
pub const SPHERE_RINGS: u32 = 64;

/// A unit sphere tessellated into `SPHERE_RINGS` rings of `2 SPHERE_RINGS` segments, wound
/// outwards, its radius scaled so that its area is `4 pi`: an emitting sphere keeps its power,
/// and the surface stays within 4e-4 of the unit sphere (vertices 2.5e-4 outside, faces at
/// most 3.5e-4 inside).
pub(super) fn sphere() -> (Vec<DVec3>, Vec<[u32; 3]>) {
    let rings = SPHERE_RINGS;
    let segs = 2 * rings;
    let mut v = vec![DVec3::Z];
    for i in 1..rings {
        let theta = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segs {
            let phi = 2.0 * std::f64::consts::PI * j as f64 / segs as f64;
            v.push(DVec3::new(
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            ));
        }
    }
    v.push(-DVec3::Z);
    let south = (v.len() - 1) as u32;
    let at = |i: u32, j: u32| 1 + (i - 1) * segs + j % segs;
    let mut t = Vec::new();
    for j in 0..segs {
        t.push([0, at(1, j), at(1, j + 1)]);
        t.push([south, at(rings - 1, j + 1), at(rings - 1, j)]);
    }
    for i in 1..rings - 1 {
        for j in 0..segs {
            t.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
            t.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
        }
    }
    let area: f64 = t
        .iter()
        .map(|tri| {
            let [a, b, c] = tri.map(|i| v[i as usize]);
            0.5 * (b - a).cross(c - a).length()
        })
        .sum();
    let s = (4.0 * std::f64::consts::PI / area).sqrt();
    (v.iter().map(|&x| x * s).collect(), t)
}

/// The geometry of an OBJ file (Mitsuba's `obj` shape ignores its materials): positions,
/// fanned triangles, and each corner's normal when every corner has one.
pub(super) fn read_obj(path: &Path) -> Result<MeshData> {
    let label = path.display().to_string();
    let text = std::fs::read_to_string(path).with_context(|| format!("{label}: cannot read"))?;
    crate::scene::loader::check_obj_lines(&text, &label)?;
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, _) = tobj::load_obj_buf(
        &mut std::io::BufReader::new(text.as_bytes()),
        &options,
        |_| Err(tobj::LoadError::OpenFileFailed),
    )
    .map_err(|e| anyhow!("{label}: cannot parse OBJ: {e}"))?;
    let mut positions = Vec::new();
    let mut tris = Vec::new();
    let mut normals = Some(Vec::new());
    for model in &models {
        let m = &model.mesh;
        let base = positions.len() as u32;
        positions.extend(
            m.positions
                .chunks_exact(3)
                .map(|p| Vec3::new(p[0], p[1], p[2])),
        );
        let count = (m.positions.len() / 3) as u32;
        for (k, tri) in m.indices.chunks_exact(3).enumerate() {
            if tri.iter().any(|&i| i >= count) {
                bail!(
                    "{label}: face index out of range in object '{}'",
                    model.name
                );
            }
            tris.push([base + tri[0], base + tri[1], base + tri[2]]);
            let corner = |c: usize| {
                let j = *m.normal_indices.get(3 * k + c)? as usize;
                let n = m.normals.get(3 * j..3 * j + 3)?;
                Some(Vec3::new(n[0], n[1], n[2]))
            };
            match (&mut normals, corner(0), corner(1), corner(2)) {
                (Some(all), Some(a), Some(b), Some(c)) => all.push([a, b, c]),
                _ => normals = None,
            }
        }
    }
    if normals.as_ref().is_some_and(|n| n.is_empty()) {
        normals = None;
    }
    Ok((positions, tris, normals))
}
