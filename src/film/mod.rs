//! The film: accumulation of passes ([`accumulator`]), linear RGB images, EXR output and input,
//! PNG previews.
//!
//! Every file is written to a temporary name beside its destination and renamed into place, so a
//! failed or interrupted write never leaves a partial file and never destroys an existing one.

use anyhow::{anyhow, bail, Context, Result};
use glam::Vec3;
use std::path::{Path, PathBuf};

pub mod accumulator;
pub mod filter;

pub use accumulator::{Accumulator, PixelSample};
pub use filter::{FilterKind, PixelFilter};

/// The `eps` of relMSE, `mean((x - r)^2 / (r^2 + eps))`: keeps black reference pixels from
/// dominating (docs/design.md section 8).
pub const RELMSE_EPSILON: f64 = 0.01;

/// A linear RGB image, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub pixels: Vec<Vec3>,
}

impl Image {
    /// A black image.
    pub fn new(width: u32, height: u32) -> Image {
        Image {
            width,
            height,
            pixels: vec![Vec3::ZERO; width as usize * height as usize],
        }
    }

    /// The pixel at column `x`, row `y`.
    pub fn get(&self, x: u32, y: u32) -> Vec3 {
        self.pixels[(y * self.width + x) as usize]
    }

    /// The image box-filtered down by an integer factor to `width x height` (which must divide
    /// the image's size): the same as rendering at that raster with a box pixel filter.
    pub fn box_downsample(&self, width: u32, height: u32) -> Option<Image> {
        if width == 0 || height == 0 || self.width % width != 0 || self.height % height != 0 {
            return None;
        }
        let (fx, fy) = (self.width / width, self.height / height);
        let mut out = Image::new(width, height);
        for y in 0..height {
            for x in 0..width {
                let mut sum = Vec3::ZERO;
                for j in 0..fy {
                    for i in 0..fx {
                        sum += self.get(x * fx + i, y * fy + j);
                    }
                }
                out.pixels[(y * width + x) as usize] = sum / (fx * fy) as f32;
            }
        }
        Some(out)
    }

    /// Mean over pixels, per channel, summed in f64.
    pub fn mean(&self) -> [f64; 3] {
        let mut sum = [0.0f64; 3];
        for p in &self.pixels {
            for c in 0..3 {
                sum[c] += p[c] as f64;
            }
        }
        let n = self.pixels.len().max(1) as f64;
        sum.map(|s| s / n)
    }

    /// Writes an EXR (32-bit float RGB, lossless ZIP compression).
    pub fn write_exr(&self, path: &Path) -> Result<()> {
        use exr::prelude::*;
        let (w, h) = (self.width as usize, self.height as usize);
        write_atomically(path, |tmp| {
            let channels = SpecificChannels::rgb(|pos: Vec2<usize>| {
                let p = self.pixels[pos.y() * w + pos.x()];
                (p.x, p.y, p.z)
            });
            let layer = Layer::new(
                (w, h),
                LayerAttributes::named("rgb"),
                Encoding::SMALL_LOSSLESS,
                channels,
            );
            // Encoded in memory and written in one call, so that a write error is never lost
            // in a buffered writer's drop.
            let mut bytes = std::io::Cursor::new(Vec::new());
            exr::prelude::Image::from_layer(layer)
                .write()
                .to_buffered(&mut bytes)
                .map_err(|e| anyhow!("{e}"))?;
            Ok(std::fs::write(tmp, bytes.get_ref())?)
        })
    }

    /// Reads the first RGB(A) layer of an EXR.
    pub fn read_exr(path: &Path) -> Result<self::Image> {
        use exr::prelude::*;
        let image = read_first_rgba_layer_from_file(
            path,
            |resolution, _| {
                (
                    resolution.width(),
                    vec![Vec3::ZERO; resolution.width() * resolution.height()],
                )
            },
            |(w, pixels): &mut (usize, Vec<Vec3>), pos, (r, g, b, _a): (f32, f32, f32, f32)| {
                pixels[pos.y() * *w + pos.x()] = Vec3::new(r, g, b);
            },
        )
        .map_err(|e| anyhow!("{}: cannot read EXR: {e}", path.display()))?;
        let size = image.layer_data.size;
        let (_, pixels) = image.layer_data.channel_data.pixels;
        Ok(self::Image {
            width: size.width() as u32,
            height: size.height() as u32,
            pixels,
        })
    }

    /// Writes an 8-bit sRGB PNG preview of the image scaled by `2^exposure`.
    pub fn write_png(&self, path: &Path, exposure: f32) -> Result<()> {
        let scale = exposure.exp2();
        let mut bytes = Vec::with_capacity(self.pixels.len() * 3);
        for p in &self.pixels {
            for c in 0..3 {
                // A finite value the scale takes past f32 is as bright as the preview shows.
                let v = p[c] * scale;
                bytes.push(encode_srgb(if v == f32::INFINITY && p[c].is_finite() {
                    1.0
                } else {
                    v
                }));
            }
        }
        let img = image::RgbImage::from_raw(self.width, self.height, bytes)
            .ok_or_else(|| anyhow!("image buffer size mismatch"))?;
        write_png_atomically(path, &img)
    }
}

/// Writes `img` as a PNG at `path` through [`write_atomically`]. The file is encoded in memory
/// and written in one call whose error is kept: the `image` crate's own file writer drops the
/// error of its last flush, so a full disk left a short PNG and a success.
pub fn write_png_atomically(path: &Path, img: &image::RgbImage) -> Result<()> {
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, image::ImageFormat::Png)
        .map_err(|e| anyhow!("{e}"))?;
    write_atomically(path, |tmp| Ok(std::fs::write(tmp, bytes.get_ref())?))
}

/// The sRGB transfer function of a linear value, clamped and quantised to 8 bits.
pub fn encode_srgb(linear: f32) -> u8 {
    let x = if linear.is_finite() {
        linear.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let s = if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0 + 0.5) as u8
}

/// The PNG preview's path beside an EXR: `out.exr` gives `out.png`.
pub fn preview_path(exr: &Path) -> PathBuf {
    exr.with_extension("png")
}

/// Calls `write` on a temporary path beside `path`, then renames it into place. On error the
/// temporary file is removed and `path` is untouched.
pub fn write_atomically(path: &Path, write: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        bail!(
            "{}: the directory {} does not exist",
            path.display(),
            dir.display()
        );
    }
    let file_name = path
        .file_name()
        .ok_or_else(|| anyhow!("{}: not a file path", path.display()))?
        .to_string_lossy();
    let tmp = dir.join(format!(".{file_name}.{}.tmp", std::process::id()));
    // The data reaches the disk before the rename: a late error (a full disk, a quota) fails
    // here and leaves the old file in place.
    let sync = |tmp: &Path| -> Result<()> { Ok(std::fs::File::open(tmp)?.sync_all()?) };
    let result = write(&tmp)
        .and_then(|()| sync(&tmp))
        .with_context(|| format!("{}: cannot write", path.display()))
        .and_then(|()| {
            std::fs::rename(&tmp, path).with_context(|| {
                format!(
                    "{}: cannot move the finished file into place",
                    path.display()
                )
            })
        });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_downsample_averages_blocks() {
        let mut img = Image::new(4, 2);
        for (i, p) in img.pixels.iter_mut().enumerate() {
            *p = Vec3::splat(i as f32);
        }
        let small = img.box_downsample(2, 1).unwrap();
        // Blocks {0, 1, 4, 5} and {2, 3, 6, 7}.
        assert_eq!(small.pixels, vec![Vec3::splat(2.5), Vec3::splat(4.5)]);
        assert!(img.box_downsample(3, 1).is_none());
    }

    #[test]
    fn srgb_end_points() {
        assert_eq!(encode_srgb(0.0), 0);
        assert_eq!(encode_srgb(1.0), 255);
        assert_eq!(encode_srgb(7.0), 255);
        assert_eq!(encode_srgb(f32::NAN), 0);
        // Mid grey 0.214 encodes to about 128.
        assert!((encode_srgb(0.214) as i32 - 128).abs() <= 1);
    }

    #[test]
    fn exr_round_trip_is_exact() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.exr");
        let mut img = Image::new(5, 3);
        for (i, p) in img.pixels.iter_mut().enumerate() {
            *p = Vec3::new(i as f32 * 0.1, 1e-7 * i as f32, 1e6 / (i + 1) as f32);
        }
        img.write_exr(&path).unwrap();
        assert_eq!(Image::read_exr(&path).unwrap(), img);
    }

    #[test]
    fn failed_write_leaves_no_file_and_keeps_the_old_one() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("keep.txt");
        std::fs::write(&path, "old").unwrap();
        let r = write_atomically(&path, |tmp| {
            std::fs::write(tmp, "partial")?;
            bail!("disk full")
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
