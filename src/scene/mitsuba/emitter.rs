//! Emitters outside shapes.

use super::{Builder, Ctx};
use crate::scene::PointLight;
use anyhow::Result;
use glam::DVec3;
use roxmltree::Node;

impl<'a, 'input> Ctx<'a, 'input> {
    pub(super) fn emitter(&mut self, node: Node<'a, 'input>, out: &mut Builder) -> Result<()> {
        let kind = self.need_attr(node, "type")?;
        if kind != "point" {
            let what = if kind == "area" {
                "an area emitter outside a shape".to_string()
            } else {
                format!("emitter '{kind}' is not supported (wisp has point and area)")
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
}
