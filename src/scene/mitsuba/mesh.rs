//! Mesh data: OBJ files as Mitsuba reads them, the analytic shapes' tessellations, and the
//! shading-normal check.

use super::MeshData;
use anyhow::{anyhow, bail, Result};
use glam::{DVec3, Vec2, Vec3};
use std::path::Path;

/// Mitsuba's vertex normals for a mesh that has none (`recompute_vertex_normals`): at each
/// vertex, the face normals around it weighted by the corner's angle (Thürmer and Wüthrich
/// 1998). A vertex of degenerate faces only gets zero (its triangles shade flat).
pub(super) fn smooth_normals(positions: &[Vec3], tris: &[[u32; 3]]) -> Vec<Vec3> {
    let mut smooth = vec![DVec3::ZERO; positions.len()];
    for t in tris {
        let p = t.map(|i| positions[i as usize].as_dvec3());
        let face = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
        for c in 0..3 {
            let (u, v) = (p[(c + 1) % 3] - p[c], p[(c + 2) % 3] - p[c]);
            let angle = u
                .normalize_or_zero()
                .dot(v.normalize_or_zero())
                .clamp(-1.0, 1.0)
                .acos();
            smooth[t[c] as usize] += angle * face;
        }
    }
    smooth
        .iter()
        .map(|s| s.normalize_or_zero().as_vec3())
        .collect()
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

/// Segments around the tessellated disk and cylinder (as many as the sphere's longitudes).
pub const ROUND_SEGMENTS: u32 = 2 * SPHERE_RINGS;

/// Mitsuba's disk: the unit disk in the xy plane, facing +z, as a fan of [`ROUND_SEGMENTS`]
/// triangles whose radius is scaled so that its area is `pi` (an emitting disk keeps its
/// power; the rim vertices lie 2.01e-4 outside the circle). Texture coordinates are Mitsuba's
/// `(r, phi / 2 pi)`: each triangle has its own centre vertex, at the angle of its middle, so
/// that `phi` is interpolated within one segment and not across the centre.
pub(super) fn disk() -> (Vec<DVec3>, Vec<Vec2>, Vec<[u32; 3]>) {
    let n = ROUND_SEGMENTS;
    let step = std::f64::consts::TAU / n as f64;
    let scale = (std::f64::consts::PI / (0.5 * n as f64 * step.sin())).sqrt();
    let mut v = Vec::new();
    let mut uv = Vec::new();
    // The rim, with the seam's vertex twice (at phi / 2 pi = 0 and 1).
    for j in 0..=n {
        let phi = step * j as f64;
        v.push(scale * DVec3::new(phi.cos(), phi.sin(), 0.0));
        uv.push(Vec2::new(1.0, j as f32 / n as f32));
    }
    let mut t = Vec::new();
    for j in 0..n {
        let centre = v.len() as u32;
        v.push(DVec3::ZERO);
        uv.push(Vec2::new(0.0, (j as f32 + 0.5) / n as f32));
        t.push([centre, j, j + 1]);
    }
    (v, uv, t)
}

/// Mitsuba's cylinder around the segment `p0`-`p1` with `radius`, open at both ends: two rings
/// of [`ROUND_SEGMENTS`] vertices (the seam's twice), the radius scaled so that the area is
/// `2 pi radius length` (its power kept; the vertices lie 1.01e-4 radii outside it), the exact
/// outward normal at each vertex, and Mitsuba's texture coordinates `(phi / 2 pi, z / length)`
/// with `phi` measured in Mitsuba's frame about the axis ([`frame_about`]).
pub(super) fn cylinder(
    p0: DVec3,
    p1: DVec3,
    radius: f64,
) -> (Vec<DVec3>, Vec<DVec3>, Vec<Vec2>, Vec<[u32; 3]>) {
    let n = ROUND_SEGMENTS;
    let step = std::f64::consts::TAU / n as f64;
    let d = p1 - p0;
    let (s, t) = frame_about(d.normalize());
    let scale = step / (2.0 * (0.5 * step).sin());
    let (mut v, mut normals, mut uv) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..2 {
        for j in 0..=n {
            let phi = step * j as f64;
            let normal = phi.cos() * s + phi.sin() * t;
            v.push(p0 + k as f64 * d + scale * radius * normal);
            normals.push(normal);
            uv.push(Vec2::new(j as f32 / n as f32, k as f32));
        }
    }
    let ring = n + 1;
    let mut tris = Vec::new();
    for j in 0..n {
        // Counter-clockwise about the axis seen from outside: wound outwards.
        tris.push([j, j + 1, ring + j + 1]);
        tris.push([j, ring + j + 1, ring + j]);
    }
    (v, normals, uv, tris)
}

/// The tangents Mitsuba's `Frame3f(n)` puts about a unit `n` (its `coordinate_system`, after
/// Duff et al. 2017): the cylinder's `phi = 0` lies along the first.
pub(super) fn frame_about(n: DVec3) -> (DVec3, DVec3) {
    let sign = 1f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        DVec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        DVec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

/// The geometry of an OBJ file as Mitsuba's `obj` shape reads it (its materials ignored): one
/// vertex per distinct `v/vt/vn` corner, fanned triangles, and the vertex normals and texture
/// coordinates when every corner has them. `flip_tex_coords` stores `1 - v`, Mitsuba's default.
pub(super) fn read_obj(path: &Path, flip_tex_coords: bool) -> Result<MeshData> {
    let label = path.display().to_string();
    let text = crate::input::read_to_string(path)?;
    crate::scene::checks::check_obj_lines(&text, &label)?;
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, _) = tobj::load_obj_buf(
        &mut std::io::BufReader::new(text.as_bytes()),
        &options,
        |_| Err(tobj::LoadError::OpenFileFailed),
    )
    .map_err(|e| anyhow!("{label}: cannot parse OBJ: {e}"))?;
    let mut mesh = MeshData::default();
    let mut normals = Some(Vec::new());
    let mut uvs = Some(Vec::new());
    for model in &models {
        let m = &model.mesh;
        let base = mesh.positions.len() as u32;
        let count = m.positions.len() / 3;
        mesh.positions.extend(
            m.positions
                .chunks_exact(3)
                .map(|p| Vec3::new(p[0], p[1], p[2])),
        );
        for tri in m.indices.chunks_exact(3) {
            if tri.iter().any(|&i| i as usize >= count) {
                bail!(
                    "{label}: face index out of range in object '{}'",
                    model.name
                );
            }
            mesh.tris
                .push([base + tri[0], base + tri[1], base + tri[2]]);
        }
        match &mut normals {
            Some(all) if m.normals.len() == 3 * count => all.extend(
                m.normals
                    .chunks_exact(3)
                    .map(|n| Vec3::new(n[0], n[1], n[2])),
            ),
            _ => normals = None,
        }
        match &mut uvs {
            Some(all) if m.texcoords.len() == 2 * count => all.extend(
                m.texcoords
                    .chunks_exact(2)
                    .map(|t| Vec2::new(t[0], if flip_tex_coords { 1.0 - t[1] } else { t[1] })),
            ),
            _ => uvs = None,
        }
    }
    mesh.normals = normals.filter(|n| !n.is_empty());
    mesh.uvs = uvs.filter(|t| !t.is_empty());
    Ok(mesh)
}
