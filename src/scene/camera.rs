//! Pinhole or thin-lens camera (docs/design.md section 2): screen right is `normalize(cross(forward, up))`, raster
//! row 0 is the top row, each sample's offset from the pixel centre drawn from the
//! reconstruction filter (a box unless the scene says otherwise: [`crate::film::filter`]).
//!
//! ```toml
//! [camera]
//! position = [278.0, 273.0, -800.0]
//! look_at = [278.0, 273.0, 0.0]
//! up = [0.0, 1.0, 0.0]
//! fov = 39.3077   # vertical, degrees
//! width = 256
//! height = 256
//! ```

use crate::accel::Ray;
use crate::film::PixelFilter;
use glam::{Vec2, Vec3};

/// `v / |v|`, or zero if `v` is zero or not finite. `v` is first scaled by its largest component:
/// `normalize_or_zero` squares the components, which leaves a non-unit vector when the squared
/// length is subnormal (|v| below about 1e-19) and zero when it overflows (above about 1e19).
fn unit_or_zero(v: Vec3) -> Vec3 {
    let m = v.abs().max_element();
    if !(m > 0.0 && m.is_finite()) {
        return Vec3::ZERO;
    }
    (v / m).normalize_or_zero()
}

/// How far from orthonormal a camera frame read from a matrix may be (lengths and cosines).
pub const FRAME_TOL: f32 = 1e-4;

/// The largest raster accepted (64 Mpixel): the film keeps about 150 bytes per pixel, so this
/// bounds it at about 10 GB, and a typo in a resolution fails with a message, not an allocation.
pub const MAX_PIXELS: u64 = 1 << 26;

/// A raster size `W x H` (`--resolution`), parsed from `WxH`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Resolution {
    pub width: u32,
    pub height: u32,
}

impl std::str::FromStr for Resolution {
    type Err = String;
    /// Parses `WxH`, e.g. `640x480`.
    fn from_str(s: &str) -> Result<Resolution, String> {
        let (w, h) = s
            .split_once(['x', 'X'])
            .ok_or_else(|| format!("resolution '{s}' is not of the form WxH"))?;
        let parse = |t: &str| {
            t.trim()
                .parse::<u32>()
                .map_err(|_| format!("resolution '{s}': '{t}' is not a whole number"))
        };
        let (width, height) = (parse(w)?, parse(h)?);
        check_resolution(width, height)?;
        Ok(Resolution { width, height })
    }
}

/// Refuses an empty raster or one above [`MAX_PIXELS`].
pub fn check_resolution(width: u32, height: u32) -> Result<(), String> {
    if width == 0 || height == 0 {
        return Err(format!(
            "camera resolution must be positive, got {width} x {height}"
        ));
    }
    if width as u64 * height as u64 > MAX_PIXELS {
        return Err(format!(
            "camera resolution {width} x {height} exceeds the limit of {MAX_PIXELS} pixels"
        ));
    }
    Ok(())
}

/// A thin lens (Mitsuba's `thinlens`): rays leave a disk of radius `aperture_radius` about
/// the camera's position, at right angles to its forward axis, and pass through the point
/// the pinhole's ray meets on the plane `focus_distance` ahead.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ThinLens {
    pub aperture_radius: f32,
    pub focus_distance: f32,
}

/// A window of the full raster (Mitsuba's film crop): the image is `width x height` pixels
/// of a `full_width x full_height` frame, its top-left pixel at `(x, y)` of the frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Crop {
    pub x: u32,
    pub y: u32,
    pub full_width: u32,
    pub full_height: u32,
}

/// A pinhole (or thin-lens) camera with its raster.
#[derive(Clone, PartialEq)]
pub struct Camera {
    pub position: Vec3,
    pub forward: Vec3,
    pub right: Vec3,
    pub up: Vec3,
    /// Vertical field of view in degrees.
    pub fov_degrees: f32,
    pub width: u32,
    pub height: u32,
    /// The reconstruction filter camera samples are drawn from.
    pub filter: PixelFilter,
    tan_half: f32,
    /// The thin lens, if the camera has one (else a pinhole).
    pub lens: Option<ThinLens>,
    /// The window of the frame rendered (`width x height` is the window's size).
    pub crop: Option<Crop>,
}

/// The fields of a pinhole camera of the whole frame as they always were, the lens and crop
/// only where there is one: a scene's content hash reads this form, and those of scenes
/// without either stay as they were.
impl std::fmt::Debug for Camera {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut d = f.debug_struct("Camera");
        d.field("position", &self.position)
            .field("forward", &self.forward)
            .field("right", &self.right)
            .field("up", &self.up)
            .field("fov_degrees", &self.fov_degrees)
            .field("width", &self.width)
            .field("height", &self.height)
            .field("filter", &self.filter)
            .field("tan_half", &self.tan_half);
        if let Some(lens) = &self.lens {
            d.field("lens", lens);
        }
        if let Some(crop) = &self.crop {
            d.field("crop", crop);
        }
        d.finish()
    }
}

impl Camera {
    /// A camera at `position` looking at `look_at`. `Err` names what is degenerate.
    pub fn new(
        position: Vec3,
        look_at: Vec3,
        up: Vec3,
        fov_degrees: f32,
        width: u32,
        height: u32,
    ) -> Result<Camera, String> {
        let forward = unit_or_zero(look_at - position);
        if forward == Vec3::ZERO {
            return Err("camera look_at equals its position".into());
        }
        let right = unit_or_zero(forward.cross(up));
        if right == Vec3::ZERO {
            return Err("camera up is parallel to the viewing direction".into());
        }
        Camera::checked(
            position,
            [forward, right, right.cross(forward)],
            fov_degrees,
            (width, height),
        )
    }

    /// The camera of an orthonormal frame `[forward, right, up]`, once its field of view and
    /// resolution are checked.
    fn checked(
        position: Vec3,
        [forward, right, up]: [Vec3; 3],
        fov_degrees: f32,
        (width, height): (u32, u32),
    ) -> Result<Camera, String> {
        if !(fov_degrees > 0.0 && fov_degrees < 180.0) {
            return Err(format!(
                "camera fov must be in (0, 180) degrees, got {fov_degrees}"
            ));
        }
        check_resolution(width, height)?;
        Ok(Camera {
            position,
            forward,
            right,
            up,
            fov_degrees,
            width,
            height,
            filter: PixelFilter::default(),
            tan_half: (0.5 * fov_degrees.to_radians()).tan(),
            lens: None,
            crop: None,
        })
    }

    /// A camera from its frame as given (a Mitsuba `to_world`): `forward`, `right` and `up`
    /// must be orthonormal and right-handed (`right = forward x up`) within [`FRAME_TOL`]
    /// (a matrix written with six digits is orthogonal only to about 1e-5). A frame that is
    /// exactly orthonormal is kept bit for bit, so that a camera written out exactly is read
    /// back exactly; one within the tolerance is orthonormalised (Gram-Schmidt from `forward`,
    /// then `up`).
    pub fn from_frame(
        position: Vec3,
        forward: Vec3,
        right: Vec3,
        up: Vec3,
        fov_degrees: f32,
        width: u32,
        height: u32,
    ) -> Result<Camera, String> {
        let unit = |v: Vec3| (v.length() - 1.0).abs() <= FRAME_TOL;
        if !(position.is_finite() && unit(forward) && unit(right) && unit(up)) {
            return Err(format!(
                "the camera's axes must be unit vectors (no scale), got lengths {} {} {}",
                right.length(),
                up.length(),
                forward.length()
            ));
        }
        let skew = forward
            .dot(right)
            .abs()
            .max(forward.dot(up).abs())
            .max(right.dot(up).abs());
        if skew > FRAME_TOL {
            return Err(format!(
                "the camera's axes must be orthogonal (no shear), got cosines up to {skew}"
            ));
        }
        if (forward.cross(up) - right).length() > 10.0 * FRAME_TOL {
            return Err("the camera's frame is mirrored (its determinant is negative)".into());
        }
        let exact = skew == 0.0
            && [forward, right, up]
                .iter()
                .all(|v| v.length_squared() == 1.0);
        let frame = if exact {
            [forward, right, up]
        } else {
            let f = forward.normalize();
            let u = (up - f * f.dot(up)).normalize();
            [f, f.cross(u), u]
        };
        Camera::checked(position, frame, fov_degrees, (width, height))
    }

    /// The same camera with samples drawn from `filter`.
    pub fn with_filter(mut self, filter: PixelFilter) -> Camera {
        self.filter = filter;
        self
    }

    /// The same camera with a thin lens (`None`: a pinhole). `Err` unless the radius is
    /// finite and not negative and the focus distance finite and positive.
    pub fn with_lens(mut self, lens: Option<ThinLens>) -> Result<Camera, String> {
        if let Some(l) = lens {
            if !(l.aperture_radius >= 0.0 && l.aperture_radius.is_finite()) {
                return Err(format!(
                    "aperture_radius {} must be finite and not negative",
                    l.aperture_radius
                ));
            }
            if !(l.focus_distance > 0.0 && l.focus_distance.is_finite()) {
                return Err(format!(
                    "focus_distance {} must be finite and positive",
                    l.focus_distance
                ));
            }
        }
        self.lens = lens;
        Ok(self)
    }

    /// The same camera rendering only the window `width x height` at `(x, y)` of its frame
    /// (whose size the camera has until then). `Err` if the window leaves the frame.
    pub fn with_crop(mut self, x: u32, y: u32, width: u32, height: u32) -> Result<Camera, String> {
        let (full_width, full_height) = self.full_size();
        let fits = |o: u32, w: u32, f: u32| w > 0 && o as u64 + w as u64 <= f as u64;
        if !(fits(x, width, full_width) && fits(y, height, full_height)) {
            return Err(format!(
                "crop window {width} x {height} at ({x}, {y}) does not fit the {full_width} x \
                 {full_height} film"
            ));
        }
        if (x, y, width, height) == (0, 0, full_width, full_height) {
            self.crop = None;
        } else {
            self.crop = Some(Crop {
                x,
                y,
                full_width,
                full_height,
            });
        }
        self.width = width;
        self.height = height;
        Ok(self)
    }

    /// The size of the whole frame (the image's own size without a crop).
    pub fn full_size(&self) -> (u32, u32) {
        match self.crop {
            Some(c) => (c.full_width, c.full_height),
            None => (self.width, self.height),
        }
    }

    /// The same camera with another raster (tests and previews render at lower resolution;
    /// the image mean, an integral over the image plane, does not depend on it). A cropped
    /// camera keeps its window only at its own size (`Err` otherwise: a window is pixels
    /// of one frame size).
    pub fn with_resolution(&self, width: u32, height: u32) -> Result<Camera, String> {
        if self.crop.is_some() {
            if (width, height) == (self.width, self.height) {
                return Ok(self.clone());
            }
            return Err(format!(
                "the film is cropped to {} x {}: it renders at that size only",
                self.width, self.height
            ));
        }
        Camera::new(
            self.position,
            self.position + self.forward,
            self.up,
            self.fov_degrees,
            width,
            height,
        )
        .map(|c| c.with_filter(self.filter.clone()))
        .and_then(|c| c.with_lens(self.lens))
    }

    /// The index of image pixel `(px, py)` in the whole frame, row by row: what a pixel's
    /// random streams are keyed by, so that a crop window renders exactly the pixels the
    /// whole frame would.
    #[inline]
    pub fn frame_index(&self, px: u32, py: u32) -> u64 {
        match self.crop {
            None => py as u64 * self.width as u64 + px as u64,
            Some(c) => (py + c.y) as u64 * c.full_width as u64 + (px + c.x) as u64,
        }
    }

    /// Number of pixels.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// The unit direction through raster position `(x, y)` in pixels (`(0, 0)` is the top-left
    /// corner of the top-left pixel).
    #[inline]
    pub fn direction(&self, raster: Vec2) -> Vec3 {
        match self.crop {
            None => self.frame_direction(raster),
            Some(c) => self.frame_direction(raster + Vec2::new(c.x as f32, c.y as f32)),
        }
    }

    /// The unit direction through position `raster` of the whole frame.
    #[inline]
    fn frame_direction(&self, raster: Vec2) -> Vec3 {
        let (width, height) = self.full_size();
        let aspect = width as f32 / height as f32;
        let sx = (2.0 * raster.x / width as f32 - 1.0) * self.tan_half * aspect;
        let sy = (1.0 - 2.0 * raster.y / height as f32) * self.tan_half;
        (self.forward + sx * self.right + sy * self.up).normalize()
    }

    /// The direction through pixel `(px, py)`, offset from its centre by the filter sample
    /// that `u` drives (a uniform point of the pixel for the box). The offset is added to the
    /// pixel's place in the whole frame, so a crop window's rays round as the frame's do.
    #[inline]
    pub fn pixel_direction(&self, px: u32, py: u32, u: Vec2) -> Vec3 {
        let d = self.filter.sample(u);
        let (fx, fy) = match self.crop {
            None => (px, py),
            Some(c) => (px + c.x, py + c.y),
        };
        self.frame_direction(Vec2::new(fx as f32 + d.x, fy as f32 + d.y))
    }

    /// The pinhole's ray through pixel `(px, py)`, jittered by `u` (a thin lens's is
    /// [`Camera::sample_ray`]).
    #[inline]
    pub fn ray(&self, px: u32, py: u32, u: Vec2) -> Ray {
        Ray::new(
            self.position,
            self.pixel_direction(px, py, u),
            f32::INFINITY,
        )
    }

    /// The camera ray through pixel `(px, py)`, jittered by `u`; through a thin lens, from
    /// the lens point `lens` draws (drawn only then, so that a pinhole consumes the samples
    /// it always did).
    #[inline]
    pub fn sample_ray(&self, px: u32, py: u32, u: Vec2, lens: impl FnOnce() -> Vec2) -> Ray {
        match self.lens {
            Some(l) if l.aperture_radius > 0.0 => {
                self.lens_ray(self.pixel_direction(px, py, u), l, lens())
            }
            _ => self.ray(px, py, u),
        }
    }

    /// The ray from the lens point that `u_lens` maps to (concentric disk, Mitsuba's frame:
    /// the disk's x along the camera's left) towards where the pinhole's direction `d` meets
    /// the focus plane.
    fn lens_ray(&self, d: Vec3, l: ThinLens, u_lens: Vec2) -> Ray {
        let disk = crate::material::microfacet::square_to_uniform_disk_concentric(u_lens)
            * l.aperture_radius;
        let origin = self.position - disk.x * self.right + disk.y * self.up;
        let focus = self.position + d * (l.focus_distance / d.dot(self.forward));
        Ray::new(origin, (focus - origin).normalize(), f32::INFINITY)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cornell() -> Camera {
        Camera::new(
            Vec3::new(278.0, 273.0, -800.0),
            Vec3::new(278.0, 273.0, 0.0),
            Vec3::Y,
            39.3077,
            256,
            256,
        )
        .unwrap()
    }

    #[test]
    fn centre_pixel_looks_forward() {
        let c = cornell();
        let d = c.direction(Vec2::new(128.0, 128.0));
        assert!((d - Vec3::Z).length() < 1e-6);
    }

    #[test]
    fn left_of_image_is_plus_x_and_top_is_up() {
        // Looking along +z with y up, screen right is -x: the red wall (x = 552.8) is on the left.
        let c = cornell();
        assert!(c.direction(Vec2::new(0.0, 128.0)).x > 0.0);
        assert!(c.direction(Vec2::new(128.0, 0.0)).y > 0.0);
        let top = c.direction(Vec2::new(128.0, 0.0));
        let half = top.y.atan2(top.z).to_degrees();
        assert!((half - 39.3077 / 2.0).abs() < 1e-3);
    }

    #[test]
    fn degenerate_cameras_are_rejected() {
        assert!(Camera::new(Vec3::ZERO, Vec3::ZERO, Vec3::Y, 40.0, 4, 4).is_err());
        assert!(Camera::new(Vec3::ZERO, Vec3::Y, Vec3::Y, 40.0, 4, 4).is_err());
        assert!(Camera::new(Vec3::ZERO, Vec3::Z, Vec3::Y, 0.0, 4, 4).is_err());
        assert!(Camera::new(Vec3::ZERO, Vec3::Z, Vec3::Y, 40.0, 0, 4).is_err());
    }

    #[test]
    fn a_thin_lens_focuses_its_plane_and_blurs_others_to_its_circle_of_confusion() {
        // Aperture a = 0.1, focus f = 2: the rays of one pixel sample meet at depth 2 and
        // spread over a disk of radius a |z - f| / f = 0.1 at depth 4 (and 0.05 at depth 1).
        let lens = ThinLens {
            aperture_radius: 0.1,
            focus_distance: 2.0,
        };
        let c = Camera::new(Vec3::ZERO, Vec3::Z, Vec3::Y, 40.0, 32, 32)
            .unwrap()
            .with_lens(Some(lens))
            .unwrap();
        let u = Vec2::new(0.3, 0.8);
        let pinhole = c.ray(5, 9, u);
        let at =
            |r: &Ray, z: f32| r.origin() + r.direction() * ((z - r.origin().z) / r.direction().z);
        for (z, radius) in [(2.0, 0.0), (4.0, 0.1), (1.0, 0.05)] {
            let centre = at(&pinhole, z);
            let mut widest = 0.0f32;
            for j in 0..32 {
                for i in 0..32 {
                    let l = Vec2::new((i as f32 + 0.5) / 32.0, (j as f32 + 0.5) / 32.0);
                    let r = c.sample_ray(5, 9, u, || l);
                    assert!(r.origin().length() <= 0.1 + 1e-6);
                    assert!((r.direction().length() - 1.0).abs() < 1e-5);
                    widest = widest.max((at(&r, z) - centre).length());
                }
            }
            // The grid's outer points sit 1/64 inside the disk's rim.
            assert!(
                widest <= radius * 1.0001 + 1e-5 && widest >= radius * (1.0 - 1.0 / 16.0) - 1e-5,
                "depth {z}: spread {widest} against {radius}"
            );
        }
        // Aperture 0 draws no lens sample and is the pinhole.
        let c0 = c
            .clone()
            .with_lens(Some(ThinLens {
                aperture_radius: 0.0,
                ..lens
            }))
            .unwrap();
        let r = c0.sample_ray(5, 9, u, || panic!("a pinhole draws no lens sample"));
        assert_eq!(
            (r.origin(), r.direction()),
            (pinhole.origin(), pinhole.direction())
        );
        assert!(c
            .clone()
            .with_lens(Some(ThinLens {
                focus_distance: 0.0,
                ..lens
            }))
            .is_err());
    }

    #[test]
    fn a_crop_window_maps_its_pixels_to_the_frames() {
        let full = Camera::new(Vec3::ZERO, Vec3::Z, Vec3::Y, 40.0, 32, 24).unwrap();
        let crop = full.clone().with_crop(5, 7, 10, 4).unwrap();
        assert_eq!(
            (crop.width, crop.height, crop.full_size()),
            (10, 4, (32, 24))
        );
        let u = Vec2::new(0.25, 0.75);
        assert_eq!(crop.ray(3, 2, u).direction(), full.ray(8, 9, u).direction());
        assert_eq!(crop.frame_index(3, 2), full.frame_index(8, 9));
        assert!(full.clone().with_crop(25, 0, 8, 4).is_err());
        assert!(crop.with_resolution(64, 64).is_err());
    }
}
