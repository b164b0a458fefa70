//! Shapes: meshes from files and Mitsuba's analytic shapes, as triangles.

use super::bsdf::default_bsdf;
use super::mesh::{cube, cylinder, disk, smooth_normals, sphere};
use super::prefetch::read_mesh;
use super::{Builder, Ctx, MeshData, Shape, Transform};
use crate::material::Param;
use crate::scene::serialized::read_serialized;
use crate::scene::SceneMaterial;
use anyhow::{Context, Result};
use glam::{DMat4, DVec3, Vec2, Vec3};
use roxmltree::Node;

/// An instance a shape is read within: its `to_world`, and its name (the prefix of the
/// shapes' names).
#[derive(Clone)]
struct Instance {
    to_world: DMat4,
    name: String,
}

impl<'a, 'input> Ctx<'a, 'input> {
    /// A top-level `<shape>`: a shape, a `shapegroup` (read where it is instanced) or an
    /// `instance` of one.
    pub(super) fn shape(&mut self, node: Node<'a, 'input>, out: &mut Builder) -> Result<()> {
        match self.need_attr(node, "type")?.as_str() {
            "shapegroup" => self.check_group(node),
            "instance" => self.instance(node, out),
            _ => self.shape_in(node, out, None),
        }
    }

    /// Checks a `shapegroup`'s contents: shapes only, none of them an emitter, a group or an
    /// instance (Mitsuba instances neither emitters nor groups).
    fn check_group(&mut self, node: Node<'a, 'input>) -> Result<()> {
        let p = self.props(node)?;
        self.finish(p, &["shape"])?;
        for child in node.children().filter(|c| c.has_tag_name("shape")) {
            let kind = self.need_attr(child, "type")?;
            if kind == "shapegroup" || kind == "instance" {
                return Err(self.err(child, &format!("a shapegroup cannot hold a {kind}")));
            }
            if let Some(e) = child.descendants().find(|c| c.has_tag_name("emitter")) {
                return Err(self.err(
                    e,
                    "a shape in a shapegroup cannot emit (Mitsuba does not instance emitters)",
                ));
            }
        }
        Ok(())
    }

    /// An `instance`: its group's shapes, each transformed by the instance's `to_world` after
    /// its own. The ray-tracing core has no instancing, so each instance is a transformed copy
    /// of its group's triangles (the image is the same; the memory grows with the instances).
    fn instance(&mut self, node: Node<'a, 'input>, out: &mut Builder) -> Result<()> {
        let mut p = self.props(node)?;
        let to_world = match self.take(&mut p, "to_world") {
            Some(t) => self.transform(t)?.matrix,
            None => DMat4::IDENTITY,
        };
        self.finish(p, &["ref", "shape"])?;
        let children: Vec<Node> = node
            .children()
            .filter(|c| c.has_tag_name("ref") || c.has_tag_name("shape"))
            .collect();
        let group = match children.as_slice() {
            [one] => self.resolve(*one)?,
            [] => return Err(self.err(node, "an instance needs a shapegroup (<ref id=\"...\"/>)")),
            [_, second, ..] => return Err(self.err(*second, "an instance has one shapegroup")),
        };
        if !group.has_tag_name("shape") || group.attribute("type") != Some("shapegroup") {
            return Err(self.err(
                children[0],
                &format!("an instance must name a shapegroup, not {}", self.at(group)),
            ));
        }
        // A top-level group is checked where it stands (once, however often it is instanced).
        if group.parent() != Some(self.doc.root_element()) {
            self.check_group(group)?;
        }
        let name = node
            .attribute("id")
            .map(String::from)
            .unwrap_or_else(|| format!("instance-line-{}", self.line(node)));
        let instance = Instance { to_world, name };
        let before: usize = out.objects.iter().map(|o| o.mesh.tris.len()).sum();
        for child in group.children().filter(|c| c.has_tag_name("shape")) {
            self.shape_in(child, out, Some(&instance))?;
        }
        let after: usize = out.objects.iter().map(|o| o.mesh.tris.len()).sum();
        let group_name = group
            .attribute("id")
            .map(String::from)
            .unwrap_or_else(|| format!("shapegroup-line-{}", self.line(group)));
        let entry = self.expanded.entry(group_name).or_default();
        entry.0 += 1;
        entry.1 += after - before;
        Ok(())
    }

    /// A shape, within `instance` if it is in an instanced group.
    fn shape_in(
        &mut self,
        node: Node<'a, 'input>,
        out: &mut Builder,
        instance: Option<&Instance>,
    ) -> Result<()> {
        let kind = self.need_attr(node, "type")?;
        let mut p = self.props(node)?;
        let to_world = match self.take(&mut p, "to_world") {
            Some(t) => Some(self.transform(t)?),
            None => None,
        };
        // Composed in f64, so that an instanced shape has the bits of the plain shape whose
        // to_world is the product.
        let to_world = match (instance, to_world) {
            (None, t) => t,
            (Some(i), None) => Some(Transform {
                matrix: i.to_world,
                lookat: None,
            }),
            (Some(i), Some(t)) => Some(Transform {
                matrix: i.to_world * t.matrix,
                lookat: None,
            }),
        };
        let flip = self.boolean(&mut p, "flip_normals", false)?;
        // The local mesh, and whether a mirroring to_world must keep the normal Mitsuba gives
        // analytic shapes (transformed as a normal, not by the winding).
        let mut smooth = false;
        let (mesh, analytic) = match kind.as_str() {
            "obj" | "ply" => {
                let file = self
                    .string(&mut p, "filename")?
                    .ok_or_else(|| self.err(node, "needs <string name=\"filename\">"))?;
                let face_normals = self.boolean(&mut p, "face_normals", false)?;
                let flip_uv = self.boolean(&mut p, "flip_tex_coords", true)?;
                let key = (self.base.join(&file), kind == "ply", flip_uv);
                self.inputs.push(key.0.clone());
                let mesh = match self.meshes.take(&key) {
                    Some(read) => read,
                    None => read_mesh(&key),
                };
                let mut mesh = mesh.with_context(|| self.at(node))?;
                smooth = file_mesh_normals(&mut mesh, face_normals);
                (mesh, false)
            }
            "serialized" => {
                let file = self
                    .string(&mut p, "filename")?
                    .ok_or_else(|| self.err(node, "needs <string name=\"filename\">"))?;
                let index_node = node
                    .children()
                    .find(|c| c.attribute("name") == Some("shape_index"))
                    .unwrap_or(node);
                let index = self.int(&mut p, "shape_index", 0)?;
                let index = u32::try_from(index).map_err(|_| {
                    self.err(
                        index_node,
                        &format!("shape_index {index} must be 0 or more"),
                    )
                })?;
                let face_normals = self.boolean(&mut p, "face_normals", false)?;
                // The file's face-normal flag is ignored, as Mitsuba 3 ignores it.
                self.inputs.push(self.base.join(&file));
                let m = read_serialized(&self.base.join(&file), index)
                    .with_context(|| self.at(node))?;
                let mut mesh = MeshData {
                    positions: m.positions,
                    tris: m.triangles,
                    normals: m.normals,
                    uvs: m.uvs,
                };
                smooth = file_mesh_normals(&mut mesh, face_normals);
                (mesh, false)
            }
            "rectangle" => {
                let corners = [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)];
                let mesh = MeshData {
                    positions: corners.map(|(x, y)| Vec3::new(x, y, 0.0)).to_vec(),
                    tris: vec![[0, 1, 2], [0, 2, 3]],
                    normals: None,
                    uvs: Some(
                        corners
                            .map(|(x, y)| Vec2::new(0.5 * (x + 1.0), 0.5 * (y + 1.0)))
                            .to_vec(),
                    ),
                };
                (mesh, true)
            }
            "cube" => {
                let (v, t) = cube();
                let square = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0)];
                let mesh = MeshData {
                    uvs: Some((0..v.len()).map(|i| Vec2::from(square[i % 4])).collect()),
                    positions: v.iter().map(|x| x.as_vec3()).collect(),
                    tris: t,
                    normals: None,
                };
                (mesh, true)
            }
            "sphere" => {
                let center = match self.take(&mut p, "center") {
                    Some(c) => self.vec3(c, "value")?,
                    None => DVec3::ZERO,
                };
                let radius = self.float(&mut p, "radius", 1.0)?;
                if !(radius > 0.0) {
                    return Err(self.err(node, &format!("radius {radius} must be positive")));
                }
                if let Some(t) = &to_world {
                    if !is_similarity(&t.matrix) {
                        let tnode = node
                            .children()
                            .find(|c| c.attribute("name") == Some("to_world"))
                            .unwrap_or(node);
                        return Err(self.err(
                            tnode,
                            "bad to_world for a sphere: non-uniform scale or shear",
                        ));
                    }
                }
                let (v, t) = sphere();
                // Mitsuba's sphere: the exact normal, and (phi / 2 pi, theta / pi) about +z.
                let uv = |d: DVec3| {
                    let phi = d.y.atan2(d.x).rem_euclid(std::f64::consts::TAU);
                    let theta = d.z.clamp(-1.0, 1.0).acos();
                    Vec2::new(
                        (phi / std::f64::consts::TAU) as f32,
                        (theta / std::f64::consts::PI) as f32,
                    )
                };
                let mesh = MeshData {
                    positions: v.iter().map(|&x| (center + radius * x).as_vec3()).collect(),
                    normals: Some(v.iter().map(|x| x.normalize().as_vec3()).collect()),
                    uvs: Some(v.iter().map(|&x| uv(x.normalize())).collect()),
                    tris: t,
                };
                (mesh, true)
            }
            "disk" => {
                let (v, uv, t) = disk();
                let mesh = MeshData {
                    positions: v.iter().map(|x| x.as_vec3()).collect(),
                    tris: t,
                    normals: None,
                    uvs: Some(uv),
                };
                (mesh, true)
            }
            "cylinder" => {
                let point =
                    |p: &mut super::Props<'a, 'input>, name: &str, default| -> Result<DVec3> {
                        match self.take(p, name) {
                            Some(c) => self.vec3(c, "value"),
                            None => Ok(default),
                        }
                    };
                let p0 = point(&mut p, "p0", DVec3::ZERO)?;
                let p1 = point(&mut p, "p1", DVec3::Z)?;
                let radius = self.float(&mut p, "radius", 1.0)?;
                if !(radius > 0.0) {
                    return Err(self.err(node, &format!("radius {radius} must be positive")));
                }
                if !((p1 - p0).length() > 0.0) {
                    return Err(self.err(node, "p0 and p1 must differ"));
                }
                let (v, n, uv, t) = cylinder(p0, p1, radius);
                if let Some(tr) = &to_world {
                    // Mitsuba keeps a cylinder round: to_world may scale along the axis, but
                    // across it only uniformly, and may not shear.
                    let (s, u) = super::mesh::frame_about((p1 - p0).normalize());
                    let l = glam::DMat3::from_mat4(tr.matrix);
                    let (a, b, c) = (l * s, l * u, l * (p1 - p0));
                    let size = a.length().max(b.length());
                    let off = a.dot(b).abs() + a.dot(c).abs() + b.dot(c).abs();
                    if (a.length() - b.length()).abs() > 1e-6 * size
                        || off > 1e-6 * size * (size + c.length())
                    {
                        let tnode = node
                            .children()
                            .find(|c| c.attribute("name") == Some("to_world"))
                            .unwrap_or(node);
                        return Err(self.err(
                            tnode,
                            "bad to_world for a cylinder: non-uniform scale across its axis, or shear",
                        ));
                    }
                }
                let mesh = MeshData {
                    positions: v.iter().map(|x| x.as_vec3()).collect(),
                    normals: Some(n.iter().map(|x| x.as_vec3()).collect()),
                    uvs: Some(uv),
                    tris: t,
                };
                (mesh, true)
            }
            other => {
                return Err(self.err(
                    node,
                    &format!(
                        "shape '{other}' is not supported (obj, ply, serialized, rectangle, cube, \
                         sphere, disk, cylinder)"
                    ),
                ))
            }
        };
        let mut mesh = mesh;
        if let Some(t) = &to_world {
            for v in &mut mesh.positions {
                *v = t.matrix.transform_point3(v.as_dvec3()).as_vec3();
            }
            if let Some(normals) = &mut mesh.normals {
                let nt = glam::DMat3::from_mat4(t.matrix).inverse().transpose();
                for n in normals.iter_mut() {
                    *n = (nt * n.as_dvec3()).normalize_or_zero().as_vec3();
                }
            }
            // An instance transforms a mesh's normals as normals too (Mitsuba's instance
            // transforms the normal of the group's shape), so a mirroring instance keeps
            // every shape's facing; a mesh's own mirroring to_world turns it.
            let mirrored = if analytic {
                t.matrix.determinant() < 0.0
            } else {
                instance.is_some_and(|i| i.to_world.determinant() < 0.0)
            };
            if mirrored {
                mesh.tris.iter_mut().for_each(|t| t.swap(1, 2));
            }
        }
        if flip {
            mesh.tris.iter_mut().for_each(|t| t.swap(1, 2));
            if let Some(normals) = &mut mesh.normals {
                normals.iter_mut().for_each(|n| *n = -*n);
            }
        }
        if !mesh.positions.iter().all(|v| v.is_finite()) {
            return Err(self.err(node, "the shape's vertices overflow f32"));
        }
        if let Some(normals) = &mut mesh.normals {
            // A file's zero or non-finite normal shades its triangles flat.
            normals
                .iter_mut()
                .for_each(|n| *n = n.try_normalize().unwrap_or(Vec3::ZERO));
        }
        if smooth {
            mesh.normals = Some(smooth_normals(&mesh.positions, &mesh.tris));
        }
        if mesh
            .normals
            .as_deref()
            .is_some_and(|n| shades_flat(&mesh.positions, &mesh.tris, n))
        {
            mesh.normals = None;
        }
        let children: Vec<Node> = node
            .children()
            .filter(|c| c.has_tag_name("bsdf") || c.has_tag_name("ref"))
            .collect();
        let bsdf = match children.as_slice() {
            [] => default_bsdf(node.children().any(|c| c.has_tag_name("emitter"))),
            [one] => self.bsdf(*one)?,
            [_, second, ..] => return Err(self.err(*second, "a shape has one BSDF")),
        };
        let mut emission = Vec3::ZERO;
        let mut textures = bsdf.textures;
        let emitters: Vec<Node> = node
            .children()
            .filter(|c| c.has_tag_name("emitter"))
            .collect();
        if let [_, second, ..] = emitters.as_slice() {
            return Err(self.err(*second, "a shape has one emitter"));
        }
        for e in emitters {
            let t = self.need_attr(e, "type")?;
            if t != "area" {
                return Err(self.err(e, &format!("a shape's emitter must be 'area', not '{t}'")));
            }
            let mut ep = self.props(e)?;
            emission = self.textured(&mut ep, "radiance", 1.0, Param::Radiance, &mut textures)?;
            if emission.min_element() < 0.0 || !emission.is_finite() {
                return Err(self.err(
                    e,
                    &format!("radiance {emission} must be finite and not negative"),
                ));
            }
            self.finish(ep, &[])?;
        }
        self.finish(p, &["bsdf", "ref", "emitter"])?;
        let material_name = children
            .first()
            .and_then(|c| c.attribute("id"))
            .map(String::from)
            .unwrap_or_else(|| format!("bsdf-line-{}", self.line(node)));
        let material = out.material(SceneMaterial {
            name: material_name,
            bsdf: bsdf.material,
            twosided: bsdf.twosided,
            textures,
            perturbation: bsdf.perturbation,
            emission,
        });
        let mut object = node
            .attribute("id")
            .map(String::from)
            .unwrap_or_else(|| format!("{kind}-line-{}", self.line(node)));
        if let Some(i) = instance {
            object = format!("{}/{object}", i.name);
        }
        out.objects.push(Shape {
            name: object,
            material,
            mesh,
        });
        Ok(())
    }
}

/// Whether `m`'s linear part is a rotation times a uniform scale (within 1e-6): what a sphere
/// stays a sphere under.
fn is_similarity(m: &DMat4) -> bool {
    let axes = [m.x_axis, m.y_axis, m.z_axis].map(|a| a.truncate());
    let l = axes.map(|a| a.length());
    let shear =
        axes[0].dot(axes[1]).abs() + axes[1].dot(axes[2]).abs() + axes[0].dot(axes[2]).abs();
    (l[0] - l[1]).abs() <= 1e-6 * l[0]
        && (l[0] - l[2]).abs() <= 1e-6 * l[0]
        && shear <= 1e-6 * l[0] * l[0]
}

/// Largest angle (radians) between a corner's shading normal and its face normal for which a
/// mesh is shaded with face normals (directions move by at most that), and the
/// mesh stays within what the VPL methods carry.
pub(super) const FLAT_ANGLE: f64 = 1e-3;

/// Whether every corner normal of the mesh lies within [`FLAT_ANGLE`] of its face normal.
fn shades_flat(positions: &[Vec3], tris: &[[u32; 3]], normals: &[Vec3]) -> bool {
    let cos_min = FLAT_ANGLE.cos();
    tris.iter().all(|t| {
        let p = t.map(|i| positions[i as usize].as_dvec3());
        let face = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
        face == DVec3::ZERO
            || t.iter()
                .all(|&i| face.dot(normals[i as usize].as_dvec3()) >= cos_min)
    })
}

/// A mesh file's shading normals as Mitsuba reads them: dropped with `face_normals`; returns
/// whether the mesh, having none, gets Mitsuba's smooth vertex normals.
fn file_mesh_normals(mesh: &mut MeshData, face_normals: bool) -> bool {
    if face_normals {
        mesh.normals = None;
        return false;
    }
    mesh.normals.is_none()
}
