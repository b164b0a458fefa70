//! Emitters outside shapes.

use super::{Builder, Ctx};
use crate::scene::envmap::Envmap;
use crate::scene::{DirectionalLight, PointLight, SpotLight};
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
        if kind == "spot" {
            return self.spot(node, out);
        }
        if kind == "directional" {
            return self.directional(node, out);
        }
        if kind != "point" {
            let what = if kind == "area" {
                "an area emitter outside a shape".to_string()
            } else {
                format!(
                    "emitter '{kind}' is not supported (wisp has point, spot, directional, area, envmap and constant)"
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

    /// A `spot`: `intensity`, `cutoff_angle` (degrees, default 20), `beam_width` (default
    /// three quarters of the cutoff) and `to_world` (the light shines along its +z).
    fn spot(&mut self, node: Node<'a, 'input>, out: &mut Builder) -> Result<()> {
        let mut p = self.props(node)?;
        if let Some(t) = self.take(&mut p, "texture") {
            return Err(self.err(t, "a spot light's projected texture is not supported"));
        }
        let intensity = self.color(&mut p, "intensity", 1.0)?;
        if intensity.min_element() < 0.0 || !intensity.is_finite() {
            return Err(self.err(
                node,
                &format!("intensity {intensity} must be finite and not negative"),
            ));
        }
        let cutoff = self.float(&mut p, "cutoff_angle", 20.0)?;
        let beam = self.float(&mut p, "beam_width", cutoff * 0.75)?;
        if !(cutoff > 0.0 && cutoff <= 180.0) {
            return Err(self.err(
                node,
                &format!("cutoff_angle {cutoff} must be in (0, 180] degrees"),
            ));
        }
        if !(beam >= 0.0 && beam <= cutoff) {
            return Err(self.err(
                node,
                &format!("beam_width {beam} must be in [0, cutoff_angle = {cutoff}] degrees"),
            ));
        }
        let (position, to_local) = match self.take(&mut p, "to_world") {
            Some(t) => {
                let m = self.transform(t)?.matrix;
                let linear = glam::DMat3::from_mat4(m);
                if !(linear.determinant().abs() > 1e-12) {
                    return Err(self.err(t, "a spot light's to_world must be invertible"));
                }
                (m.w_axis.truncate(), linear.inverse())
            }
            None => (DVec3::ZERO, glam::DMat3::IDENTITY),
        };
        self.finish(p, &[])?;
        out.spot_lights.push(SpotLight {
            position: position.as_vec3(),
            intensity,
            to_local: to_local.as_mat3(),
            cutoff: (cutoff as f32).to_radians(),
            beam: (beam as f32).to_radians(),
        });
        Ok(())
    }

    /// A `directional`: `irradiance`, and the direction the light travels: `direction`, or
    /// `to_world` applied to +z.
    fn directional(&mut self, node: Node<'a, 'input>, out: &mut Builder) -> Result<()> {
        let mut p = self.props(node)?;
        let irradiance = self.color(&mut p, "irradiance", 1.0)?;
        if irradiance.min_element() < 0.0 || !irradiance.is_finite() {
            return Err(self.err(
                node,
                &format!("irradiance {irradiance} must be finite and not negative"),
            ));
        }
        let (at, direction) = match (
            self.take(&mut p, "direction"),
            self.take(&mut p, "to_world"),
        ) {
            (Some(d), None) => (d, self.vec3(d, "value")?),
            (None, Some(t)) => (t, self.transform(t)?.matrix.z_axis.truncate()),
            (None, None) => (node, DVec3::Z),
            (Some(_), Some(t)) => {
                return Err(self.err(
                    t,
                    "a directional emitter has direction or to_world, not both",
                ))
            }
        };
        let direction = direction.normalize_or_zero().as_vec3();
        if direction == glam::Vec3::ZERO || !direction.is_finite() {
            return Err(self.err(at, "a directional emitter's direction must not be zero"));
        }
        self.finish(p, &[])?;
        out.directional_lights.push(DirectionalLight {
            direction,
            irradiance,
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
