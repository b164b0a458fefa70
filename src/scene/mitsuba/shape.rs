//! Shapes: meshes from files and Mitsuba's analytic shapes, as triangles.

use super::mesh::{cube, read_obj, shading_normal_deviation, sphere};
use super::{Builder, Ctx};
use crate::material::{Lambert, Material};
use crate::scene::ply::read_ply;
use crate::scene::SceneMaterial;
use anyhow::{Context, Result};
use glam::{DVec3, Vec3};
use roxmltree::Node;

impl<'a, 'input> Ctx<'a, 'input> {
    pub(super) fn shape(&mut self, node: Node<'a, 'input>, out: &mut Builder) -> Result<()> {
        let kind = self.need_attr(node, "type")?;
        let mut p = self.props(node)?;
        let to_world = match self.take(&mut p, "to_world") {
            Some(t) => Some(self.transform(t)?),
            None => None,
        };
        let flip = self.boolean(&mut p, "flip_normals", false)?;
        // Local vertices, triangles, and whether a mirroring to_world must keep the normal
        // Mitsuba gives analytic shapes (transformed as a normal, not by the winding).
        let (mut positions, mut tris, normals, analytic) = match kind.as_str() {
            "obj" | "ply" => {
                let file = self
                    .string(&mut p, "filename")?
                    .ok_or_else(|| self.err(node, "needs <string name=\"filename\">"))?;
                let face_normals = self.boolean(&mut p, "face_normals", false)?;
                self.boolean(&mut p, "flip_tex_coords", true)?;
                let path = self.base.join(&file);
                let (pos, tris, normals) = if kind == "ply" {
                    let m = read_ply(&path).with_context(|| self.at(node))?;
                    let corners = m.normals.map(|n| {
                        m.triangles
                            .iter()
                            .map(|t| t.map(|i| n[i as usize]))
                            .collect()
                    });
                    (m.positions, m.triangles, corners)
                } else {
                    read_obj(&path).with_context(|| self.at(node))?
                };
                let normals = if face_normals { None } else { Some(normals) };
                (
                    pos.iter().map(|v| v.as_dvec3()).collect::<Vec<_>>(),
                    tris,
                    normals,
                    false,
                )
            }
            "rectangle" => (
                vec![
                    DVec3::new(-1.0, -1.0, 0.0),
                    DVec3::new(1.0, -1.0, 0.0),
                    DVec3::new(1.0, 1.0, 0.0),
                    DVec3::new(-1.0, 1.0, 0.0),
                ],
                vec![[0, 1, 2], [0, 2, 3]],
                None,
                true,
            ),
            "cube" => {
                let (v, t) = cube();
                (v, t, None, true)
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
                    let l = [t.matrix.x_axis, t.matrix.y_axis, t.matrix.z_axis]
                        .map(|a| a.truncate().length());
                    let shear = t
                        .matrix
                        .x_axis
                        .truncate()
                        .dot(t.matrix.y_axis.truncate())
                        .abs()
                        + t.matrix
                            .y_axis
                            .truncate()
                            .dot(t.matrix.z_axis.truncate())
                            .abs()
                        + t.matrix
                            .x_axis
                            .truncate()
                            .dot(t.matrix.z_axis.truncate())
                            .abs();
                    if (l[0] - l[1]).abs() > 1e-6 * l[0]
                        || (l[0] - l[2]).abs() > 1e-6 * l[0]
                        || shear > 1e-6 * l[0] * l[0]
                    {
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
                (
                    v.iter().map(|&x| center + radius * x).collect(),
                    t,
                    None,
                    true,
                )
            }
            other => {
                return Err(self.err(
                    node,
                    &format!(
                        "shape '{other}' is not supported (obj, ply, rectangle, cube, sphere)"
                    ),
                ))
            }
        };
        if let Some(t) = &to_world {
            for v in &mut positions {
                *v = t.matrix.transform_point3(*v);
            }
            if analytic && t.matrix.determinant() < 0.0 {
                tris.iter_mut().for_each(|t| t.swap(1, 2));
            }
        }
        if flip {
            tris.iter_mut().for_each(|t| t.swap(1, 2));
        }
        let positions: Vec<Vec3> = positions.iter().map(|v| v.as_vec3()).collect();
        if !positions.iter().all(|v| v.is_finite()) {
            return Err(self.err(node, "the shape's vertices overflow f32"));
        }
        if let Some(normals) = normals {
            let normals = normals.map(|n| {
                let nt = to_world.as_ref().map_or(glam::DMat3::IDENTITY, |t| {
                    glam::DMat3::from_mat4(t.matrix).inverse().transpose()
                });
                let sign = if flip { -1.0 } else { 1.0 };
                n.iter()
                    .map(|c| c.map(|v| (nt * v.as_dvec3()).normalize_or_zero().as_vec3() * sign))
                    .collect::<Vec<_>>()
            });
            let worst = shading_normal_deviation(&positions, &tris, normals.as_deref());
            if worst > 1e-3 {
                let whose = if normals.is_some() {
                    "the file's vertex normals"
                } else {
                    "Mitsuba's smooth vertex normals (face_normals is false)"
                };
                self.approx(node, &format!("{whose} differ from the face normals by up to {:.3} degrees; wisp shades with face normals", worst.to_degrees()), "face normals (set face_normals to true for the same in Mitsuba)")?;
            }
        }
        let children: Vec<Node> = node
            .children()
            .filter(|c| c.has_tag_name("bsdf") || c.has_tag_name("ref"))
            .collect();
        let bsdf = match children.as_slice() {
            [] => Material::Lambert(Lambert {
                kd: Vec3::splat(0.5),
            }),
            [one] => self.bsdf(*one)?,
            [_, second, ..] => return Err(self.err(*second, "a shape has one BSDF")),
        };
        let mut emission = Vec3::ZERO;
        for e in node.children().filter(|c| c.has_tag_name("emitter")) {
            let t = self.need_attr(e, "type")?;
            if t != "area" {
                return Err(self.err(e, &format!("a shape's emitter must be 'area', not '{t}'")));
            }
            let mut ep = self.props(e)?;
            emission = self.color(&mut ep, "radiance", 1.0)?;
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
            bsdf,
            twosided: true,
            emission,
        });
        let object = node
            .attribute("id")
            .map(String::from)
            .unwrap_or_else(|| format!("{kind}-line-{}", self.line(node)));
        out.objects.push((object, material, positions, tris));
        Ok(())
    }
}
