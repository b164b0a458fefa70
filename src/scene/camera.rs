//! Pinhole camera (docs/design.md section 2): screen right is `normalize(cross(forward, up))`, raster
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

/// A pinhole camera with its raster.
#[derive(Clone, Debug, PartialEq)]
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

    /// The same camera with another raster (tests and previews render at lower resolution;
    /// the image mean, an integral over the image plane, does not depend on it).
    pub fn with_resolution(&self, width: u32, height: u32) -> Result<Camera, String> {
        Camera::new(
            self.position,
            self.position + self.forward,
            self.up,
            self.fov_degrees,
            width,
            height,
        )
        .map(|c| c.with_filter(self.filter.clone()))
    }

    /// Number of pixels.
    pub fn pixel_count(&self) -> usize {
        self.width as usize * self.height as usize
    }

    /// The unit direction through raster position `(x, y)` in pixels (`(0, 0)` is the top-left
    /// corner of the top-left pixel).
    #[inline]
    pub fn direction(&self, raster: Vec2) -> Vec3 {
        let aspect = self.width as f32 / self.height as f32;
        let sx = (2.0 * raster.x / self.width as f32 - 1.0) * self.tan_half * aspect;
        let sy = (1.0 - 2.0 * raster.y / self.height as f32) * self.tan_half;
        (self.forward + sx * self.right + sy * self.up).normalize()
    }

    /// The direction through pixel `(px, py)`, offset from its centre by the filter sample
    /// that `u` drives (a uniform point of the pixel for the box).
    #[inline]
    pub fn pixel_direction(&self, px: u32, py: u32, u: Vec2) -> Vec3 {
        let d = self.filter.sample(u);
        self.direction(Vec2::new(px as f32 + d.x, py as f32 + d.y))
    }

    /// The camera ray through pixel `(px, py)`, jittered by `u`.
    #[inline]
    pub fn ray(&self, px: u32, py: u32, u: Vec2) -> Ray {
        Ray::new(
            self.position,
            self.pixel_direction(px, py, u),
            f32::INFINITY,
        )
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
}
