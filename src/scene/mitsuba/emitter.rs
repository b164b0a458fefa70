//! Emitters outside shapes.

use super::{Builder, Ctx};
use crate::scene::envmap::Envmap;
use crate::scene::PointLight;
use crate::texture::Bitmap;
use anyhow::{Context as _, Result};
use glam::DVec3;
use roxmltree::Node;

impl<'a, 'input> Ctx<'a, 'input> {
    pub(super) fn emitter(&mut self, node: Node<'a, 'input>, out: &mut Builder) -> Result<()> {
        let kind = self.need_attr(node, "type")?;
        if kind == "envmap" || kind == "constant" {
            return self.environment(node, &kind);
        }
        if kind != "point" {
            let what = if kind == "area" {
                "an area emitter outside a shape".to_string()
            } else {
                format!(
                    "emitter '{kind}' is not supported (wisp has point, area, envmap and constant)"
                )
            };
            return self.approx(node, &what, "nothing (the emitter is dropped)");
        }
        let mut p = self.props(node)?;
        let intensity = self.color(&mut p, "intensity", 1.0)?;
        let position = match (self.take(&mut p, "position"), self.take(&mut p, "to_world")) {
            (Some(pos), None) => self.vec3(pos, "value")?,
            (None, Some(t)) => self.transform(t)?.matrix.w_axis.truncate(),
            (None, None) => DVec3::ZERO,
            (Some(_), Some(t)) => {
                return Err(self.err(t, "a point emitter has position or to_world, not both"))
            }
        };
        if intensity.min_element() < 0.0 || !intensity.is_finite() {
            return Err(self.err(
                node,
                &format!("intensity {intensity} must be finite and not negative"),
            ));
        }
        self.finish(p, &[])?;
        out.point_lights.push(PointLight {
            position: position.as_vec3().to_array(),
            intensity: intensity.to_array(),
        });
        Ok(())
    }

    /// An `envmap` (an equirectangular picture, `scale`, `to_world`) or a `constant`
    /// (`radiance`): light from infinitely far away.
    fn environment(&mut self, node: Node<'a, 'input>, kind: &str) -> Result<()> {
        if self.environment.is_some() {
            return Err(self.err(node, "a scene has one envmap or constant emitter"));
        }
        let mut p = self.props(node)?;
        let env = if kind == "envmap" {
            let file = self
                .string(&mut p, "filename")?
                .ok_or_else(|| self.err(node, "needs <string name=\"filename\">"))?;
            let scale = self.float(&mut p, "scale", 1.0)?;
            if !(scale >= 0.0 && scale.is_finite()) {
                return Err(self.err(
                    node,
                    &format!("scale {scale} must be finite and not negative"),
                ));
            }
            let to_world = match self.take(&mut p, "to_world") {
                Some(t) => {
                    let m = self.transform(t)?.matrix;
                    let r = glam::DMat3::from_mat4(m);
                    let ortho = (r.transpose() * r - glam::DMat3::IDENTITY)
                        .to_cols_array()
                        .iter()
                        .all(|x| x.abs() < 1e-4);
                    if !ortho {
                        return Err(self.err(t, "an envmap's to_world must be a rotation"));
                    }
                    r.as_mat3()
                }
                None => glam::Mat3::IDENTITY,
            };
            let path = self.base.join(&file);
            self.inputs.push(path.clone());
            Envmap::load(&path, scale as f32, to_world).with_context(|| self.at(node))?
        } else {
            let radiance = self.color(&mut p, "radiance", 1.0)?;
            if radiance.min_element() < 0.0 || !radiance.is_finite() {
                return Err(self.err(
                    node,
                    &format!("radiance {radiance} must be finite and not negative"),
                ));
            }
            let bitmap = Bitmap::from_rgb(2, 3, &[radiance; 6])
                .map_err(|e| self.err(node, &e.to_string()))?;
            Envmap::new(&bitmap, 1.0, glam::Mat3::IDENTITY)
                .map_err(|e| self.err(node, &e.to_string()))?
        };
        self.finish(p, &[])?;
        self.environment = Some(env);
        Ok(())
    }
}
