//! Texture elements (`bitmap`, `checkerboard`) and the material parameters they drive.

use super::{Ctx, Props};
use crate::material::Param;
use crate::texture::{uv_transform_from_mat4, FilterType, Texture, WrapMode};
use anyhow::{Context as _, Result};
use glam::{Mat3, Vec3};
use roxmltree::Node;

impl<'a, 'input> Ctx<'a, 'input> {
    /// A colour parameter that may be a texture: a texture is bound to `param` in `bound`, and
    /// its mean returned (the lobe's constant, for what needs one number); a colour is
    /// returned as it is.
    pub(super) fn textured(
        &mut self,
        p: &mut Props<'a, 'input>,
        name: &str,
        default: f64,
        param: Param,
        bound: &mut Vec<(Param, Texture)>,
    ) -> Result<Vec3> {
        let is_texture = p.items.iter().any(|(n, node)| {
            n == name
                && self
                    .resolve(*node)
                    .is_ok_and(|r| r.tag_name().name() == "texture")
        });
        if !is_texture {
            let c = self.color(p, name, default)?;
            return Ok(if param.is_scalar() {
                Vec3::splat(c.x)
            } else {
                c
            });
        }
        let node = self.take(p, name).expect("present");
        let node = self.resolve(node)?;
        let texture = self.texture(node)?;
        let mean = if param.is_scalar() {
            Vec3::splat(texture.mean_1())
        } else {
            texture.mean()
        };
        bound.push((param, texture));
        Ok(mean)
    }

    /// A `<texture>` element.
    pub(super) fn texture(&mut self, node: Node<'a, 'input>) -> Result<Texture> {
        let kind = self.need_attr(node, "type")?;
        let mut p = self.props(node)?;
        let to_uv = match self.take(&mut p, "to_uv") {
            Some(t) => uv_transform_from_mat4(self.transform(t)?.matrix.as_mat4()),
            None => Mat3::IDENTITY,
        };
        let texture = match kind.as_str() {
            "bitmap" => {
                let file = self
                    .string(&mut p, "filename")?
                    .ok_or_else(|| self.err(node, "needs <string name=\"filename\">"))?;
                let raw = self.boolean(&mut p, "raw", false)?;
                let filter = match self.string(&mut p, "filter_type")? {
                    Some(f) => FilterType::parse(&f).map_err(|e| self.err(node, &e.to_string()))?,
                    None => FilterType::Bilinear,
                };
                let wrap = match self.string(&mut p, "wrap_mode")? {
                    Some(w) => WrapMode::parse(&w).map_err(|e| self.err(node, &e.to_string()))?,
                    None => WrapMode::Repeat,
                };
                let path = self.base.join(&file);
                self.inputs.push(path.clone());
                let bitmap = self
                    .bitmaps
                    .load(&path, raw)
                    .with_context(|| self.at(node))?;
                Texture::Bitmap(
                    bitmap,
                    crate::texture::BitmapSampling {
                        filter,
                        wrap,
                        to_uv,
                    },
                )
            }
            "checkerboard" => {
                let c0 = self.color(&mut p, "color0", 0.4)?;
                let c1 = self.color(&mut p, "color1", 0.2)?;
                Texture::checkerboard(c0, c1, to_uv)
            }
            other => {
                return Err(self.err(
                    node,
                    &format!("texture '{other}' is not supported (bitmap, checkerboard)"),
                ))
            }
        };
        self.finish(p, &[])?;
        Ok(texture)
    }
}
