//! Bitmaps as Mitsuba 3 loads them (`src/core/bitmap.cpp`, `src/textures/bitmap.cpp`) and
//! looks them up (Dr.Jit's `Texture`, `include/drjit/texture.h`).
//!
//! Conventions, all from those sources:
//! - storage is row-major from the first row of the file (the top of the picture): uv `(0, 0)`
//!   is the top-left corner of the image and `v` grows downwards. Mitsuba flips no texture
//!   coordinate here; its OBJ loader flips `v` instead (`flip_tex_coords`, default true), so a
//!   standard OBJ `v = 0` lands on the bottom row;
//! - pixel `(i, j)` covers `[i, i+1) / width x [j, j+1) / height`, its centre at
//!   `((i + 0.5) / width, (j + 0.5) / height)`: nearest lookups take `floor(uv * res)`,
//!   bilinear lookups interpolate between the pixels around `uv * res - 0.5`;
//! - wrap modes act on integer pixel indices after that, so `repeat`, `mirror` and `clamp`
//!   also decide which pixels a bilinear lookup near an edge blends with;
//! - 8- and 16-bit files (PNG, JPEG, TGA) hold sRGB-encoded values that are decoded to linear
//!   unless `raw` is set; alpha is never decoded; EXR and Radiance HDR are linear;
//! - a one-channel (grey) file stays one channel; `eval_1` (our scalar lookup) of a
//!   three-channel bitmap is its luminance (Rec. 709 / sRGB primaries), never one channel;
//! - Mitsuba drops alpha (RGBA becomes RGB, YA becomes Y), so an opacity mask given as an
//!   RGBA picture is read through the luminance of its RGB; we keep alpha only for the
//!   separate [`Bitmap::eval_alpha`];
//! - unlike Mitsuba we do not upsample bitmaps smaller than 2x2 (lookups work at any size).

use anyhow::{anyhow, bail, Context, Result};
use glam::{Mat3, Vec2, Vec3};
use std::path::Path;
use std::sync::OnceLock;

/// How a lookup reconstructs values between pixel centres (Mitsuba's `filter_type`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum FilterType {
    /// The pixel that contains the point.
    Nearest,
    /// Bilinear interpolation of the four nearest pixel centres (the default).
    #[default]
    Bilinear,
}

/// What lies outside `[0, 1]^2` (Mitsuba's `wrap_mode`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum WrapMode {
    /// Tiled infinitely (the default).
    #[default]
    Repeat,
    /// Tiled, every other copy mirrored, so that edges meet their own mirror image.
    Mirror,
    /// The edge pixels extend outwards.
    Clamp,
}

impl FilterType {
    /// Mitsuba's `filter_type` string: `nearest` or `bilinear`; `trilinear` (a Mitsuba 0.6 /
    /// 2 name, whose MIP-mapping needs ray differentials we do not have) is read as
    /// `bilinear`.
    pub fn parse(s: &str) -> Result<FilterType> {
        match s {
            "nearest" => Ok(FilterType::Nearest),
            "bilinear" | "trilinear" => Ok(FilterType::Bilinear),
            _ => bail!("filter_type \"{s}\": expected nearest, bilinear or trilinear"),
        }
    }
}

impl WrapMode {
    /// Mitsuba's `wrap_mode` string: `repeat`, `mirror` or `clamp`.
    pub fn parse(s: &str) -> Result<WrapMode> {
        match s {
            "repeat" => Ok(WrapMode::Repeat),
            "mirror" => Ok(WrapMode::Mirror),
            "clamp" => Ok(WrapMode::Clamp),
            _ => bail!("wrap_mode \"{s}\": expected repeat, mirror or clamp"),
        }
    }

    /// The pixel index that `i` stands for in a row or column of `n` pixels.
    #[inline]
    pub fn wrap(self, i: i64, n: usize) -> usize {
        let n = n as i64;
        match self {
            WrapMode::Clamp => i.clamp(0, n - 1) as usize,
            WrapMode::Repeat => i.rem_euclid(n) as usize,
            WrapMode::Mirror => {
                // Period 2n: 0..n-1 forwards, then n-1..0 backwards (Dr.Jit's mirror repeats
                // each edge pixel: index -1 reads pixel 0).
                let m = i.rem_euclid(2 * n);
                (if m >= n { 2 * n - 1 - m } else { m }) as usize
            }
        }
    }
}

/// How a bitmap texture is looked up: filter, wrap mode and Mitsuba's `to_uv`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BitmapSampling {
    pub filter: FilterType,
    pub wrap: WrapMode,
    /// Affine map applied to `(u, v, 1)` before the lookup (identity by default).
    pub to_uv: Mat3,
}

impl Default for BitmapSampling {
    fn default() -> Self {
        BitmapSampling {
            filter: FilterType::Bilinear,
            wrap: WrapMode::Repeat,
            to_uv: Mat3::IDENTITY,
        }
    }
}

/// Applies a 3x3 affine uv transform to a point (homogeneous coordinate 1).
#[inline]
pub fn transform_uv(to_uv: &Mat3, uv: Vec2) -> Vec2 {
    to_uv.transform_point2(uv)
}

/// Mitsuba's reading of a 4x4 `to_uv` (a `<transform>` built from 3D `translate`, `scale`,
/// `rotate`...): the third row and column (z) are dropped, so x and y and the translation
/// column remain: `[[m00 m01 m03] [m10 m11 m13] [m30 m31 m33]]`.
pub fn uv_transform_from_mat4(m: glam::Mat4) -> Mat3 {
    // glam is column-major: `col(c)[r]` is row r of column c.
    let (c0, c1, c3) = (m.col(0), m.col(1), m.col(3));
    Mat3::from_cols(
        Vec3::new(c0.x, c0.y, c0.w),
        Vec3::new(c1.x, c1.y, c1.w),
        Vec3::new(c3.x, c3.y, c3.w),
    )
}

/// The uv a mesh loader must store for an OBJ `vt u v` line, as Mitsuba's OBJ loader does
/// with its default `flip_tex_coords = true`: `(u, 1 - v)`. OBJ puts `v = 0` at the bottom of
/// the picture; Mitsuba's textures put `v = 0` at the file's first (top) row.
#[inline]
pub fn obj_vt_to_uv(vt: Vec2) -> Vec2 {
    Vec2::new(vt.x, 1.0 - vt.y)
}

/// Luminance of linear sRGB / Rec. 709 RGB, with Mitsuba's coefficients (`luminance()` in
/// `include/mitsuba/core/spectrum.h`).
#[inline]
pub fn luminance(c: Vec3) -> f32 {
    0.212_671 * c.x + 0.715_160 * c.y + 0.072_169 * c.z
}

/// The exact sRGB decoding curve (IEC 61966-2-1). Mitsuba evaluates a rational fit of it
/// that agrees to float precision.
#[inline]
pub fn srgb_to_linear(x: f32) -> f32 {
    let x = x as f64;
    let y = if x <= 0.04045 {
        x / 12.92
    } else {
        ((x + 0.055) / 1.055).powf(2.4)
    };
    y as f32
}

/// 8-bit sRGB code to linear, tabulated once: a 2k texture has 12M channel values.
fn srgb8_table() -> &'static [f32; 256] {
    static TABLE: OnceLock<[f32; 256]> = OnceLock::new();
    TABLE.get_or_init(|| std::array::from_fn(|i| srgb_to_linear(i as f32 / 255.0)))
}

/// A decoded image: linear float colour (one or three channels) and an optional alpha plane.
#[derive(Clone, PartialEq)]
pub struct Bitmap {
    width: usize,
    height: usize,
    /// Colour channels per pixel: 1 (grey) or 3 (RGB).
    channels: usize,
    /// `width * height * channels` values, row-major from the top row of the file.
    data: Vec<f32>,
    /// `width * height` alpha values, linear, when the file has alpha.
    alpha: Option<Vec<f32>>,
    /// Bits per channel in the file (8, 16 or 32).
    file_bits: u32,
}

/// The size and a hash of every value, not the values: a scene's content hash formats its
/// materials, and a picture of millions of texels must not become a string of them.
impl std::fmt::Debug for Bitmap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mut h = 0xcbf2_9ce4_8422_2325u64;
        let values = self.data.iter().chain(self.alpha.iter().flatten());
        for v in values {
            h = (h ^ v.to_bits() as u64).wrapping_mul(0x0100_0000_01b3);
        }
        write!(
            f,
            "Bitmap({}x{}x{}, {} bits, alpha {}, hash {h:016x})",
            self.width,
            self.height,
            self.channels,
            self.file_bits,
            self.alpha.is_some()
        )
    }
}

impl Bitmap {
    /// A bitmap from linear values (`channels` is 1 or 3), row-major from the top row.
    pub fn new(width: usize, height: usize, channels: usize, data: Vec<f32>) -> Result<Bitmap> {
        if channels != 1 && channels != 3 {
            bail!("bitmap: {channels} colour channels (expected 1 or 3)");
        }
        if width == 0 || height == 0 || data.len() != width * height * channels {
            bail!(
                "bitmap: {} values for {width}x{height} pixels of {channels} channels",
                data.len()
            );
        }
        Ok(Bitmap {
            width,
            height,
            channels,
            data,
            alpha: None,
            file_bits: 32,
        })
    }

    /// A bitmap from linear RGB pixels, row-major from the top row.
    pub fn from_rgb(width: usize, height: usize, pixels: &[Vec3]) -> Result<Bitmap> {
        let data = pixels.iter().flat_map(|p| p.to_array()).collect();
        Bitmap::new(width, height, 3, data)
    }

    /// Attaches an alpha plane (`width * height` values).
    pub fn with_alpha(mut self, alpha: Vec<f32>) -> Result<Bitmap> {
        if alpha.len() != self.width * self.height {
            bail!(
                "bitmap: {} alpha values for {} pixels",
                alpha.len(),
                self.width * self.height
            );
        }
        self.alpha = Some(alpha);
        Ok(self)
    }

    /// Loads PNG, JPEG, TGA (8 or 16 bits; sRGB-decoded unless `raw`), OpenEXR or Radiance HDR
    /// (linear), by the file's extension (then its content). Errors name the file.
    pub fn load(path: &Path, raw: bool) -> Result<Bitmap> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(|e| e.to_ascii_lowercase())
            .unwrap_or_default();
        crate::input::check_input(path)?;
        if ext == "exr" {
            return Bitmap::load_exr(path);
        }
        let reader = image::ImageReader::open(path)
            .with_context(|| format!("{}: cannot open", path.display()))?
            .with_guessed_format()
            .with_context(|| format!("{}: cannot read", path.display()))?;
        let img = reader
            .decode()
            .map_err(|e| anyhow!("{}: cannot decode: {e}", path.display()))?;
        Ok(Bitmap::from_dynamic(img, raw))
    }

    /// The bitmap as Mitsuba's bitmap *texture* holds it: [`Bitmap::load`], at single
    /// precision (Mitsuba's default `format`, the variant's own precision; checked against
    /// Mitsuba 3.9.1's lookups of 8-bit files, raw and sRGB).
    pub fn load_texture(path: &Path, raw: bool) -> Result<Bitmap> {
        Bitmap::load(path, raw)
    }

    fn from_dynamic(img: image::DynamicImage, raw: bool) -> Bitmap {
        use image::DynamicImage as D;
        let (width, height) = (img.width() as usize, img.height() as usize);
        let lut = srgb8_table();
        let dec8 = |v: u8| {
            if raw {
                v as f32 / 255.0
            } else {
                lut[v as usize]
            }
        };
        let dec16 = |v: u16| {
            let x = v as f32 / 65_535.0;
            if raw {
                x
            } else {
                srgb_to_linear(x)
            }
        };
        // Splits interleaved samples of `n` channels into colour (the first `colour`) and alpha.
        fn split<T: Copy>(
            s: &[T],
            n: usize,
            colour: usize,
            c: impl Fn(T) -> f32,
            a: impl Fn(T) -> f32,
        ) -> (Vec<f32>, Option<Vec<f32>>) {
            let mut data = Vec::with_capacity(s.len() / n * colour);
            let mut alpha = (n > colour).then(|| Vec::with_capacity(s.len() / n));
            for px in s.chunks_exact(n) {
                data.extend(px[..colour].iter().map(|&v| c(v)));
                if let Some(al) = &mut alpha {
                    al.push(a(px[colour]));
                }
            }
            (data, alpha)
        }
        let a8 = |v: u8| v as f32 / 255.0;
        let a16 = |v: u16| v as f32 / 65_535.0;
        let id = |v: f32| v;
        let (channels, (data, alpha), file_bits) = match img {
            D::ImageLuma8(b) => (1, split(b.as_raw(), 1, 1, dec8, a8), 8),
            D::ImageLumaA8(b) => (1, split(b.as_raw(), 2, 1, dec8, a8), 8),
            D::ImageRgb8(b) => (3, split(b.as_raw(), 3, 3, dec8, a8), 8),
            D::ImageRgba8(b) => (3, split(b.as_raw(), 4, 3, dec8, a8), 8),
            D::ImageLuma16(b) => (1, split(b.as_raw(), 1, 1, dec16, a16), 16),
            D::ImageLumaA16(b) => (1, split(b.as_raw(), 2, 1, dec16, a16), 16),
            D::ImageRgb16(b) => (3, split(b.as_raw(), 3, 3, dec16, a16), 16),
            D::ImageRgba16(b) => (3, split(b.as_raw(), 4, 3, dec16, a16), 16),
            // Float images (Radiance HDR) are linear radiance already.
            D::ImageRgb32F(b) => (3, split(b.as_raw(), 3, 3, id, id), 32),
            D::ImageRgba32F(b) => (3, split(b.as_raw(), 4, 3, id, id), 32),
            other => {
                let b = other.to_rgba8();
                (3, split(b.as_raw(), 4, 3, dec8, a8), 8)
            }
        };
        Bitmap {
            width,
            height,
            channels,
            data,
            alpha,
            file_bits,
        }
    }

    fn load_exr(path: &Path) -> Result<Bitmap> {
        use exr::prelude::*;
        let image = read_first_rgba_layer_from_file(
            path,
            |resolution, _| {
                (
                    resolution.width(),
                    vec![[0.0f32; 4]; resolution.width() * resolution.height()],
                )
            },
            |(w, px): &mut (usize, Vec<[f32; 4]>), pos, (r, g, b, a): (f32, f32, f32, f32)| {
                px[pos.y() * *w + pos.x()] = [r, g, b, a];
            },
        )
        .map_err(|e| {
            anyhow!(
                "{}: cannot read EXR (RGB or RGBA expected): {e}",
                path.display()
            )
        })?;
        let size = image.layer_data.size;
        let has_alpha = image.layer_data.channel_data.channels.3.is_some();
        let (_, px) = image.layer_data.channel_data.pixels;
        let data = px.iter().flat_map(|p| [p[0], p[1], p[2]]).collect();
        let alpha = has_alpha.then(|| px.iter().map(|p| p[3]).collect());
        Ok(Bitmap {
            width: size.width(),
            height: size.height(),
            channels: 3,
            data,
            alpha,
            file_bits: 32,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Colour channels per pixel: 1 or 3.
    pub fn channels(&self) -> usize {
        self.channels
    }

    /// Whether the file had an alpha channel.
    pub fn has_alpha(&self) -> bool {
        self.alpha.is_some()
    }

    /// Bits per channel of the file the bitmap came from (32 for float files and `new`).
    pub fn file_bits(&self) -> u32 {
        self.file_bits
    }

    /// The colour of pixel `(x, y)` (row `y` from the top), grey broadcast to RGB.
    #[inline]
    pub fn texel(&self, x: usize, y: usize) -> Vec3 {
        let i = (y * self.width + x) * self.channels;
        if self.channels == 1 {
            Vec3::splat(self.data[i])
        } else {
            Vec3::new(self.data[i], self.data[i + 1], self.data[i + 2])
        }
    }

    /// The scalar of pixel `(x, y)`: its value if grey, its luminance if RGB (Mitsuba's
    /// `eval_1`).
    #[inline]
    pub fn texel_scalar(&self, x: usize, y: usize) -> f32 {
        if self.channels == 1 {
            self.data[y * self.width + x]
        } else {
            luminance(self.texel(x, y))
        }
    }

    /// The alpha of pixel `(x, y)`; 1 without an alpha channel.
    #[inline]
    pub fn texel_alpha(&self, x: usize, y: usize) -> f32 {
        self.alpha.as_ref().map_or(1.0, |a| a[y * self.width + x])
    }

    /// Looks `f(x, y)` up at `uv` (already through `to_uv`) as Dr.Jit's texture does.
    #[inline]
    fn lookup<T>(
        &self,
        uv: Vec2,
        filter: FilterType,
        wrap: WrapMode,
        f: impl Fn(usize, usize) -> T,
    ) -> T
    where
        T: std::ops::Mul<f32, Output = T> + std::ops::Add<Output = T>,
    {
        let (w, h) = (self.width, self.height);
        match filter {
            FilterType::Nearest => {
                let x = (uv.x * w as f32).floor() as i64;
                let y = (uv.y * h as f32).floor() as i64;
                f(wrap.wrap(x, w), wrap.wrap(y, h))
            }
            FilterType::Bilinear => {
                let ([x0, x1, y0, y1], tx, ty) = self.bilinear_cell(uv, wrap);
                let top = f(x0, y0) * (1.0 - tx) + f(x1, y0) * tx;
                let bottom = f(x0, y1) * (1.0 - tx) + f(x1, y1) * tx;
                top * (1.0 - ty) + bottom * ty
            }
        }
    }

    /// The four texels a bilinear lookup at `uv` blends (`[x0, x1, y0, y1]`, wrapped) and the
    /// weights of `x1` and `y1`. Pixel centres sit at half-integers: the shift puts them at
    /// integers.
    #[inline]
    fn bilinear_cell(&self, uv: Vec2, wrap: WrapMode) -> ([usize; 4], f32, f32) {
        let (w, h) = (self.width, self.height);
        let px = uv.x * w as f32 - 0.5;
        let py = uv.y * h as f32 - 0.5;
        let (fx, fy) = (px.floor(), py.floor());
        let (ix, iy) = (fx as i64, fy as i64);
        (
            [
                wrap.wrap(ix, w),
                wrap.wrap(ix + 1, w),
                wrap.wrap(iy, h),
                wrap.wrap(iy + 1, h),
            ],
            px - fx,
            py - fy,
        )
    }

    /// RGB at `uv` (no `to_uv` applied here).
    #[inline]
    pub fn eval(&self, uv: Vec2, filter: FilterType, wrap: WrapMode) -> Vec3 {
        self.lookup(uv, filter, wrap, |x, y| self.texel(x, y))
    }

    /// The scalar (grey value or luminance) at `uv`.
    #[inline]
    pub fn eval_1(&self, uv: Vec2, filter: FilterType, wrap: WrapMode) -> f32 {
        self.lookup(uv, filter, wrap, |x, y| self.texel_scalar(x, y))
    }

    /// The uv gradient of [`Bitmap::eval_1`] at `uv` (Mitsuba's `eval_1_grad`): the slopes of
    /// the bilinear interpolation, in value per unit of u and v; zero for nearest lookups
    /// (piecewise constant).
    pub fn eval_1_grad(&self, uv: Vec2, filter: FilterType, wrap: WrapMode) -> Vec2 {
        if filter == FilterType::Nearest {
            return Vec2::ZERO;
        }
        let (w, h) = (self.width, self.height);
        let ([x0, x1, y0, y1], tx, ty) = self.bilinear_cell(uv, wrap);
        let f = |x, y| self.texel_scalar(x, y);
        let (f00, f10, f01, f11) = (f(x0, y0), f(x1, y0), f(x0, y1), f(x1, y1));
        let d_px = (1.0 - ty) * (f10 - f00) + ty * (f11 - f01);
        let d_py = (1.0 - tx) * (f01 - f00) + tx * (f11 - f10);
        Vec2::new(d_px * w as f32, d_py * h as f32)
    }

    /// Alpha at `uv`; 1 without an alpha channel.
    #[inline]
    pub fn eval_alpha(&self, uv: Vec2, filter: FilterType, wrap: WrapMode) -> f32 {
        if self.alpha.is_none() {
            return 1.0;
        }
        self.lookup(uv, filter, wrap, |x, y| self.texel_alpha(x, y))
    }

    /// The mean colour over the pixels.
    pub fn mean(&self) -> Vec3 {
        let mut sum = [0.0f64; 3];
        for y in 0..self.height {
            for x in 0..self.width {
                let t = self.texel(x, y);
                for c in 0..3 {
                    sum[c] += t[c] as f64;
                }
            }
        }
        let n = (self.width * self.height) as f64;
        Vec3::new(
            (sum[0] / n) as f32,
            (sum[1] / n) as f32,
            (sum[2] / n) as f32,
        )
    }

    /// The per-channel maximum over the pixels (a bound on every bilinear lookup too).
    pub fn max(&self) -> Vec3 {
        let mut m = Vec3::splat(f32::NEG_INFINITY);
        for y in 0..self.height {
            for x in 0..self.width {
                m = m.max(self.texel(x, y));
            }
        }
        m
    }
}
