//! The sensor, its film and the integrator's settings.

use super::{Ctx, Transform};
use crate::film::{FilterKind, PixelFilter};
use crate::scene::Camera;
use anyhow::{anyhow, Result};
use glam::{DVec4, Vec3};
use roxmltree::Node;

impl<'a, 'input> Ctx<'a, 'input> {
    pub(super) fn sensor(&mut self, node: Node<'a, 'input>) -> Result<Camera> {
        let kind = self.need_attr(node, "type")?;
        if !matches!(kind.as_str(), "perspective" | "thinlens") {
            return Err(self.err(
                node,
                &format!("sensor '{kind}' is not supported (wisp has perspective and thinlens)"),
            ));
        }
        let mut p = self.props(node)?;
        let lens = if kind == "thinlens" {
            if self.take(&mut p, "aperture_radius").is_none() {
                return Err(self.err(node, "a thinlens needs <float name=\"aperture_radius\">"));
            }
            // Mitsuba's default focus distance is its default far clip.
            Some(crate::scene::camera::ThinLens {
                aperture_radius: self.float(&mut p, "aperture_radius", f64::NAN)? as f32,
                focus_distance: self.float(&mut p, "focus_distance", 1e4)? as f32,
            })
        } else {
            None
        };
        let fov_node = self.take(&mut p, "fov");
        let fov = self.float(&mut p, "fov", f64::NAN)?;
        let fov_node = fov_node.ok_or_else(|| {
            self.err(
                node,
                "needs <float name=\"fov\"> (focal_length is not supported)",
            )
        })?;
        let axis = self
            .string(&mut p, "fov_axis")?
            .unwrap_or_else(|| "x".into());
        for clip in ["near_clip", "far_clip"] {
            if let Some(c) = self.take(&mut p, clip) {
                self.approx(
                    c,
                    &format!("{clip}: wisp does not clip camera rays"),
                    "no clipping",
                )?;
            }
        }
        let to_world = match self.take(&mut p, "to_world") {
            Some(t) => Some((t, self.transform(t)?)),
            None => None,
        };
        let films: Vec<Node> = node.children().filter(|c| c.has_tag_name("film")).collect();
        let (width, height, filter, crop) = match films.as_slice() {
            [] => (768, 576, default_filter(), None),
            [film] => self.film(*film)?,
            [_, second, ..] => return Err(self.err(*second, "a sensor has one film")),
        };
        self.finish(p, &["film", "sampler"])?;
        let aspect = width as f64 / height as f64;
        let half = (0.5 * fov).to_radians().tan();
        let tan_y = match axis.as_str() {
            "y" => half,
            "x" => half / aspect,
            "diagonal" => half / (1.0 + aspect * aspect).sqrt(),
            "smaller" if width < height => half / aspect,
            "smaller" => half,
            "larger" if width > height => half / aspect,
            "larger" => half,
            other => {
                return Err(self.err(
                    node,
                    &format!("fov_axis '{other}' (x, y, diagonal, smaller or larger)"),
                ))
            }
        };
        // Exactly the number written when the fov is vertical already.
        let fov_y = if axis == "y" || (axis != "x" && tan_y == half) {
            fov as f32
        } else {
            (2.0 * tan_y.atan()).to_degrees() as f32
        };
        let at_fov = self.at(fov_node);
        let camera = match to_world {
            None => Camera::new(Vec3::ZERO, Vec3::Z, Vec3::Y, fov_y, width, height),
            Some((
                _,
                Transform {
                    lookat: Some([o, t, u]),
                    ..
                },
            )) => Camera::new(o.as_vec3(), t.as_vec3(), u.as_vec3(), fov_y, width, height),
            Some((t, Transform { matrix: m, .. })) => {
                // Mitsuba's camera looks along +z with +y up and +x to the image's left.
                let c = |v: DVec4| v.truncate().as_vec3();
                let camera = Camera::from_frame(
                    c(m.w_axis),
                    c(m.z_axis),
                    -c(m.x_axis),
                    c(m.y_axis),
                    fov_y,
                    width,
                    height,
                )
                .map_err(|e| self.err(t, &format!("bad to_world for a camera: {e}")))?;
                Ok(camera)
            }
        };
        let camera = camera
            .map(|c| c.with_filter(filter))
            .and_then(|c| c.with_lens(lens))
            .map_err(|e| anyhow!("{at_fov}: {e}"))?;
        match crop {
            None => Ok(camera),
            Some((film, [x, y, w, h])) => {
                camera.with_crop(x, y, w, h).map_err(|e| self.err(film, &e))
            }
        }
    }

    /// A film: its size, filter, and crop window (`crop_offset_x/y`, `crop_width/height`, as
    /// Mitsuba's: by default the rest of the film from the offset), if it has one.
    #[allow(clippy::type_complexity)]
    pub(super) fn film(
        &mut self,
        node: Node<'a, 'input>,
    ) -> Result<(u32, u32, PixelFilter, Option<(Node<'a, 'input>, [u32; 4])>)> {
        let kind = self.need_attr(node, "type")?;
        if kind != "hdrfilm" {
            self.approx(node, &format!("film '{kind}'"), "an hdrfilm of its size")?;
        }
        let mut p = self.props(node)?;
        let mut size = [768i64, 576];
        for (k, key) in ["width", "height"].iter().enumerate() {
            size[k] = self.int(&mut p, key, size[k])?;
        }
        let [w, h] = size;
        if !(1..=u32::MAX as i64).contains(&w) || !(1..=u32::MAX as i64).contains(&h) {
            return Err(self.err(node, &format!("film size {w} x {h} must be positive")));
        }
        for key in [
            "pixel_format",
            "component_format",
            "file_format",
            "banner",
            "high_quality_edges",
            "sample_border",
            "compensate",
        ] {
            self.take(&mut p, key);
        }
        let cropped = [
            "crop_offset_x",
            "crop_offset_y",
            "crop_width",
            "crop_height",
        ]
        .iter()
        .any(|k| p.items.iter().any(|(n, _)| n == k));
        let crop = if cropped {
            let ox = self.int(&mut p, "crop_offset_x", 0)?;
            let oy = self.int(&mut p, "crop_offset_y", 0)?;
            let cw = self.int(&mut p, "crop_width", w - ox)?;
            let ch = self.int(&mut p, "crop_height", h - oy)?;
            let fits = |o: i64, c: i64, full: i64| o >= 0 && c >= 1 && o + c <= full;
            if !(fits(ox, cw, w) && fits(oy, ch, h)) {
                return Err(self.err(
                    node,
                    &format!(
                        "crop window {cw} x {ch} at ({ox}, {oy}) does not fit the {w} x {h} film"
                    ),
                ));
            }
            Some((node, [ox as u32, oy as u32, cw as u32, ch as u32]))
        } else {
            None
        };
        let filters: Vec<Node> = node
            .children()
            .filter(|c| c.has_tag_name("rfilter"))
            .collect();
        let filter = match filters.as_slice() {
            [] => default_filter(),
            [f] => self.rfilter(*f)?,
            [_, second, ..] => return Err(self.err(*second, "a film has one rfilter")),
        };
        self.finish(p, &["rfilter"])?;
        Ok((w as u32, h as u32, filter, crop))
    }

    /// A reconstruction filter: `box`, `tent` (`radius`, default 1) or `gaussian` (`stddev`,
    /// default 0.5), as Mitsuba defines them.
    fn rfilter(&mut self, node: Node<'a, 'input>) -> Result<PixelFilter> {
        let kind = self.need_attr(node, "type")?;
        let mut p = self.props(node)?;
        let kind = match kind.as_str() {
            "box" => FilterKind::Box,
            "tent" => FilterKind::Tent {
                radius: self.float(&mut p, "radius", 1.0)? as f32,
            },
            "gaussian" => FilterKind::Gaussian {
                stddev: self.float(&mut p, "stddev", 0.5)? as f32,
            },
            other => {
                self.approx(
                    node,
                    &format!("reconstruction filter '{other}' (wisp has box, tent, gaussian)"),
                    "Mitsuba's default Gaussian",
                )?;
                return Ok(default_filter());
            }
        };
        self.finish(p, &[])?;
        PixelFilter::new(kind).map_err(|e| self.err(node, &e))
    }

    pub(super) fn integrator(&mut self, node: Node<'a, 'input>) -> Result<()> {
        let kind = self.need_attr(node, "type")?;
        if kind != "path" {
            return self.approx(
                node,
                &format!("integrator '{kind}'"),
                "all light transport (wisp's --method chooses how)",
            );
        }
        let mut p = self.props(node)?;
        let depth = self.int(&mut p, "max_depth", -1)?;
        let rr = self.int(&mut p, "rr_depth", 5)?;
        self.paths.max_depth = match depth {
            -1 => None,
            d if d >= 1 && d <= u32::MAX as i64 => Some(d as u32),
            d => {
                return Err(self.err(
                    node,
                    &format!("max_depth {d} must be -1 (unbounded) or at least 1"),
                ))
            }
        };
        if rr < 1 {
            return Err(self.err(node, &format!("rr_depth {rr} must be at least 1")));
        }
        if rr != 5 {
            self.notes.push(format!(
                "{}: rr_depth {rr} ignored: wisp's Russian roulette has its own start; it changes only the noise",
                self.at(node)
            ));
        }
        self.paths.hide_emitters = self.boolean(&mut p, "hide_emitters", false)?;
        self.finish(p, &[])
    }
}

/// Mitsuba's filter when a film names none: a Gaussian of standard deviation 0.5 pixels.
fn default_filter() -> PixelFilter {
    PixelFilter::new(FilterKind::Gaussian { stddev: 0.5 }).expect("a valid radius")
}
