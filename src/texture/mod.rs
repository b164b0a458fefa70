//! Textures as Mitsuba 3 defines them: constants, bitmaps (`src/textures/bitmap.cpp`) and the
//! procedural checkerboard (`src/textures/checkerboard.cpp`).
//!
//! A texture maps surface uv to linear RGB ([`Texture::eval`]) or to one scalar
//! ([`Texture::eval_1`], Mitsuba's `eval_1`, for roughness, opacity and other
//! one-channel parameters). `to_uv` is Mitsuba's 3x3 affine uv transform applied to
//! `(u, v, 1)`; as a `glam::Mat3` it is column-major, so a row-major matrix read from XML is
//! transposed on the way in. The bitmap conventions (orientation, pixel centres, wrap modes,
//! sRGB decoding) are in [`bitmap`].

pub mod bitmap;
pub mod checkerboard;

pub use bitmap::{
    luminance, obj_vt_to_uv, srgb_to_linear, transform_uv, uv_transform_from_mat4, Bitmap,
    BitmapSampling, FilterType, WrapMode,
};
pub use checkerboard::Checkerboard;

use anyhow::Result;
use checkerboard::scalar_of;
use glam::{Mat3, Vec2, Vec3};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// Decodes each `(file, raw)` once and hands out shared bitmaps: a scene whose materials use
/// one picture several times (or as colour and as roughness) holds it in memory once.
#[derive(Default, Debug)]
pub struct BitmapCache {
    loaded: Mutex<HashMap<(PathBuf, bool), Arc<Bitmap>>>,
}

impl BitmapCache {
    /// An empty cache.
    pub fn new() -> BitmapCache {
        BitmapCache::default()
    }

    /// The bitmap of `path` as Mitsuba's bitmap texture stores it ([`Bitmap::load_texture`]),
    /// decoded on the first request only.
    pub fn load(&self, path: &Path, raw: bool) -> Result<Arc<Bitmap>> {
        let key = (path.to_path_buf(), raw);
        if let Some(b) = self.loaded.lock().unwrap().get(&key) {
            return Ok(b.clone());
        }
        let b = Arc::new(Bitmap::load_texture(path, raw)?);
        Ok(self.loaded.lock().unwrap().entry(key).or_insert(b).clone())
    }

    /// How many distinct bitmaps are held.
    pub fn len(&self) -> usize {
        self.loaded.lock().unwrap().len()
    }

    /// Whether none is.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A spatially varying (or constant) colour.
#[derive(Clone, Debug, PartialEq)]
pub enum Texture {
    /// The same linear RGB everywhere.
    Constant(Vec3),
    /// A shared bitmap with its own filter, wrap mode and `to_uv`.
    Bitmap(Arc<Bitmap>, BitmapSampling),
    /// Mitsuba's checkerboard.
    Checkerboard(Checkerboard),
}

impl Texture {
    /// A constant colour (a grey constant for scalar parameters).
    pub fn constant(c: Vec3) -> Texture {
        Texture::Constant(c)
    }

    /// Mitsuba's `bitmap` texture read from `path` (PNG, JPEG, TGA, OpenEXR, Radiance HDR):
    /// `raw` turns off the sRGB decoding of 8- and 16-bit files; `filter`, `wrap` and
    /// `to_uv` as in [`BitmapSampling`].
    pub fn bitmap(
        path: &Path,
        raw: bool,
        filter: FilterType,
        wrap: WrapMode,
        to_uv: Mat3,
    ) -> Result<Texture> {
        let b = Bitmap::load_texture(path, raw)?;
        Ok(Texture::Bitmap(
            Arc::new(b),
            BitmapSampling {
                filter,
                wrap,
                to_uv,
            },
        ))
    }

    /// Mitsuba's `checkerboard` texture.
    pub fn checkerboard(color0: Vec3, color1: Vec3, to_uv: Mat3) -> Texture {
        Texture::Checkerboard(Checkerboard {
            color0,
            color1,
            to_uv,
        })
    }

    /// Linear RGB at `uv`.
    #[inline]
    pub fn eval(&self, uv: Vec2) -> Vec3 {
        match self {
            Texture::Constant(c) => *c,
            Texture::Bitmap(b, s) => b.eval(transform_uv(&s.to_uv, uv), s.filter, s.wrap),
            Texture::Checkerboard(c) => c.eval(uv),
        }
    }

    /// One scalar at `uv` as Mitsuba's `eval_1`: a grey bitmap's value, an RGB bitmap's
    /// luminance, a grey constant's value (an RGB constant's luminance).
    #[inline]
    pub fn eval_1(&self, uv: Vec2) -> f32 {
        match self {
            Texture::Constant(c) => scalar_of(*c),
            Texture::Bitmap(b, s) => b.eval_1(transform_uv(&s.to_uv, uv), s.filter, s.wrap),
            Texture::Checkerboard(c) => c.eval_1(uv),
        }
    }

    /// The uv gradient of [`Texture::eval_1`] (Mitsuba's `eval_1_grad`, what a bump map
    /// reads), through `to_uv` by the chain rule; `None` for a checkerboard, whose edges
    /// have no gradient Mitsuba defines.
    pub fn eval_1_grad(&self, uv: Vec2) -> Option<Vec2> {
        match self {
            Texture::Constant(_) => Some(Vec2::ZERO),
            Texture::Bitmap(b, s) => {
                let g = b.eval_1_grad(transform_uv(&s.to_uv, uv), s.filter, s.wrap);
                // d f / d uv = J^T g, J the linear part of to_uv (columns: d uv' / du, / dv).
                let (du, dv) = (s.to_uv.x_axis.truncate(), s.to_uv.y_axis.truncate());
                Some(Vec2::new(du.dot(g), dv.dot(g)))
            }
            Texture::Checkerboard(_) => None,
        }
    }

    /// The bitmap's alpha at `uv` (1 for textures without alpha). Mitsuba's bitmap texture
    /// has no such lookup: it drops alpha on loading (RGBA becomes RGB, YA becomes Y), so a
    /// Mitsuba `mask` BSDF whose `opacity` is an RGBA picture reads the RGB luminance
    /// ([`Texture::eval_1`]), not alpha. This is an extension for callers that want alpha.
    pub fn eval_alpha(&self, uv: Vec2) -> f32 {
        match self {
            Texture::Bitmap(b, s) => b.eval_alpha(transform_uv(&s.to_uv, uv), s.filter, s.wrap),
            _ => 1.0,
        }
    }

    /// The mean colour over the unit uv square (for a bitmap, over its pixels).
    pub fn mean(&self) -> Vec3 {
        match self {
            Texture::Constant(c) => *c,
            Texture::Bitmap(b, _) => b.mean(),
            Texture::Checkerboard(c) => c.mean(),
        }
    }

    /// Mitsuba's `mean()`: the mean of [`Texture::eval_1`] over the unit square (the
    /// luminance of [`Texture::mean`], or its value when grey).
    pub fn mean_1(&self) -> f32 {
        match self {
            Texture::Checkerboard(c) => 0.5 * (scalar_of(c.color0) + scalar_of(c.color1)),
            Texture::Bitmap(b, _) if b.channels() == 1 => b.mean().x,
            _ => luminance(self.mean()),
        }
    }

    /// A per-channel upper bound of [`Texture::eval`].
    pub fn max(&self) -> Vec3 {
        match self {
            Texture::Constant(c) => *c,
            Texture::Bitmap(b, _) => b.max(),
            Texture::Checkerboard(c) => c.max(),
        }
    }

    /// Whether the texture varies over the surface.
    pub fn is_constant(&self) -> bool {
        matches!(self, Texture::Constant(_))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Mat3;
    use std::path::Path;

    fn assert_close(a: Vec3, b: Vec3, tol: f32) {
        assert!((a - b).abs().max_element() <= tol, "{a} vs {b}");
    }

    /// Writes an 8-bit RGB PNG, row-major from the top row.
    fn write_png(path: &Path, w: u32, h: u32, rgb: &[u8]) {
        image::RgbImage::from_raw(w, h, rgb.to_vec())
            .unwrap()
            .save_with_format(path, image::ImageFormat::Png)
            .unwrap();
    }

    /// A 2x2 bitmap whose pixels are told apart by their red channel: top-left 1, top-right
    /// 2, bottom-left 3, bottom-right 4 (as the file stores them: top row first).
    fn quad() -> Bitmap {
        let px = [1.0, 2.0, 3.0, 4.0].map(|r| Vec3::new(r, 0.0, 0.0));
        Bitmap::from_rgb(2, 2, &px).unwrap()
    }

    fn tex(b: Bitmap, filter: FilterType, wrap: WrapMode) -> Texture {
        Texture::Bitmap(
            Arc::new(b),
            BitmapSampling {
                filter,
                wrap,
                to_uv: Mat3::IDENTITY,
            },
        )
    }

    #[test]
    fn texture_uv_origin_is_the_top_left_of_the_file() {
        // Mitsuba 3: uv (0, 0) is the first pixel of the file (top-left), v grows downwards.
        // The OBJ loader's flip_tex_coords (v -> 1 - v) is what makes OBJ's v = 0 the bottom.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("quad.png");
        // Top row: red, green; bottom row: blue, white.
        write_png(
            &path,
            2,
            2,
            &[255, 0, 0, 0, 255, 0, 0, 0, 255, 255, 255, 255],
        );
        let b = Bitmap::load(&path, false).unwrap();
        let t = tex(b, FilterType::Nearest, WrapMode::Repeat);
        assert_eq!(t.eval(Vec2::new(0.25, 0.25)), Vec3::new(1.0, 0.0, 0.0));
        assert_eq!(t.eval(Vec2::new(0.75, 0.25)), Vec3::new(0.0, 1.0, 0.0));
        assert_eq!(t.eval(Vec2::new(0.25, 0.75)), Vec3::new(0.0, 0.0, 1.0));
        assert_eq!(t.eval(Vec2::new(0.75, 0.75)), Vec3::ONE);
        // An OBJ coordinate (0.25, 0.25), near the picture's bottom-left, flipped by the loader.
        assert_eq!(
            t.eval(obj_vt_to_uv(Vec2::new(0.25, 0.25))),
            Vec3::new(0.0, 0.0, 1.0)
        );
        assert_eq!(
            t.eval(obj_vt_to_uv(Vec2::new(0.75, 0.75))),
            Vec3::new(0.0, 1.0, 0.0)
        );
        // The same through a texture built by the public constructor (fp16 storage of 8-bit
        // files keeps 0 and 1 exact).
        let t2 = Texture::bitmap(
            &path,
            false,
            FilterType::Nearest,
            WrapMode::Repeat,
            Mat3::IDENTITY,
        )
        .unwrap();
        assert_eq!(
            t2.eval(obj_vt_to_uv(Vec2::new(0.25, 0.25))),
            Vec3::new(0.0, 0.0, 1.0)
        );
    }

    #[test]
    fn texture_nearest_lookup_takes_the_containing_pixel() {
        let t = tex(quad(), FilterType::Nearest, WrapMode::Repeat);
        let r = |u: f32, v: f32| t.eval(Vec2::new(u, v)).x;
        assert_eq!(r(0.0, 0.0), 1.0);
        assert_eq!(r(0.49, 0.49), 1.0);
        assert_eq!(r(0.5, 0.0), 2.0);
        assert_eq!(r(0.0, 0.5), 3.0);
        assert_eq!(r(0.99, 0.99), 4.0);
        // Repeat: u = 1.25 is u = 0.25; u = -0.25 is u = 0.75.
        assert_eq!(r(1.25, 0.25), 1.0);
        assert_eq!(r(-0.25, 0.25), 2.0);
    }

    #[test]
    fn texture_bilinear_lookup_interpolates_pixel_centres() {
        let t = tex(quad(), FilterType::Bilinear, WrapMode::Clamp);
        let r = |u: f32, v: f32| t.eval(Vec2::new(u, v)).x;
        // Pixel centres return the pixel.
        assert!((r(0.25, 0.25) - 1.0).abs() < 1e-6);
        assert!((r(0.75, 0.75) - 4.0).abs() < 1e-6);
        // Half way between centres: the mean of the four.
        assert!((r(0.5, 0.5) - 2.5).abs() < 1e-6);
        // A quarter of the way from the top-left centre to the right: 1 + 0.25 * (2 - 1)... at
        // u = 0.375 the weight of the right column is (0.375 * 2 - 0.5) = 0.25.
        assert!((r(0.375, 0.25) - 1.25).abs() < 1e-6);
        // Clamp: beyond the centres the edge pixels hold.
        assert!((r(0.0, 0.25) - 1.0).abs() < 1e-6);
        assert!((r(1.0, 0.75) - 4.0).abs() < 1e-6);
    }

    #[test]
    fn texture_wrap_modes_at_the_edges() {
        // u = 0 lies half way between pixel 0's centre and its left neighbour (index -1).
        let at = |wrap: WrapMode, u: f32| {
            tex(quad(), FilterType::Bilinear, wrap)
                .eval(Vec2::new(u, 0.25))
                .x
        };
        // Repeat: index -1 is pixel 1 (value 2): (1 + 2) / 2.
        assert!((at(WrapMode::Repeat, 0.0) - 1.5).abs() < 1e-6);
        // Mirror: index -1 is pixel 0 again.
        assert!((at(WrapMode::Mirror, 0.0) - 1.0).abs() < 1e-6);
        // Clamp: pixel 0.
        assert!((at(WrapMode::Clamp, 0.0) - 1.0).abs() < 1e-6);
        // Nearest beyond the square: repeat tiles, mirror reflects, clamp holds.
        let near = |wrap: WrapMode, u: f32| {
            tex(quad(), FilterType::Nearest, wrap)
                .eval(Vec2::new(u, 0.25))
                .x
        };
        assert_eq!(near(WrapMode::Repeat, 1.25), 1.0);
        assert_eq!(near(WrapMode::Mirror, 1.25), 2.0);
        assert_eq!(near(WrapMode::Mirror, 1.75), 1.0);
        assert_eq!(near(WrapMode::Mirror, -0.25), 1.0);
        assert_eq!(near(WrapMode::Mirror, -0.75), 2.0);
        assert_eq!(near(WrapMode::Clamp, 7.0), 2.0);
        assert_eq!(near(WrapMode::Clamp, -7.0), 1.0);
    }

    #[test]
    fn texture_4x4_bilinear_and_to_uv() {
        // Pixel (x, y) holds 10 y + x in all channels.
        let data: Vec<f32> = (0..16).map(|i| (10 * (i / 4) + i % 4) as f32).collect();
        let b = Bitmap::new(4, 4, 1, data).unwrap();
        let t = tex(b.clone(), FilterType::Bilinear, WrapMode::Repeat);
        // Centre of pixel (1, 2): (1.5 / 4, 2.5 / 4).
        assert!((t.eval_1(Vec2::new(0.375, 0.625)) - 21.0).abs() < 1e-5);
        // Between (1, 2) and (2, 3): 0.5 * (21 + 32) ... bilinear of 21, 22, 31, 32.
        assert!((t.eval_1(Vec2::new(0.5, 0.75)) - 26.5).abs() < 1e-5);
        // Grey bitmaps broadcast to RGB.
        assert_close(t.eval(Vec2::new(0.375, 0.625)), Vec3::splat(21.0), 1e-5);
        // to_uv = translate by one pixel to the right: reads pixel (2, 2).
        let shifted = Texture::Bitmap(
            Arc::new(b),
            BitmapSampling {
                to_uv: Mat3::from_translation(Vec2::new(0.25, 0.0)),
                ..Default::default()
            },
        );
        assert!((shifted.eval_1(Vec2::new(0.375, 0.625)) - 22.0).abs() < 1e-5);
        assert_eq!(shifted.max(), Vec3::splat(33.0));
    }

    #[test]
    fn texture_srgb_decoding_and_raw() {
        assert!((srgb_to_linear(0.5) - 0.214_041).abs() < 1e-5);
        assert_eq!(srgb_to_linear(1.0), 1.0);
        assert_eq!(srgb_to_linear(0.0), 0.0);
        // The linear segment: 0.04 / 12.92.
        assert!((srgb_to_linear(0.04) - 0.04 / 12.92).abs() < 1e-8);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("grey.png");
        write_png(&path, 2, 1, &[128, 128, 128, 255, 255, 255]);
        let dec = Bitmap::load(&path, false).unwrap();
        let raw = Bitmap::load(&path, true).unwrap();
        let v = 128.0 / 255.0;
        assert!((dec.texel(0, 0).x - srgb_to_linear(v)).abs() < 1e-6);
        assert!((dec.texel(0, 0).x - 0.215_861).abs() < 1e-5);
        assert_eq!(dec.texel(1, 0), Vec3::ONE);
        assert!((raw.texel(0, 0).x - 0.501_96).abs() < 1e-5);
        // Mitsuba 3.9.1's texture looks a raw 128 up as 128 / 255 in single precision.
        let t = Bitmap::load_texture(&path, true).unwrap();
        assert_eq!(t.texel(0, 0).x, v);
    }

    #[test]
    fn texture_grey_and_alpha_files_keep_their_channels() {
        let dir = tempfile::tempdir().unwrap();
        let grey = dir.path().join("grey.png");
        image::GrayImage::from_raw(2, 1, vec![0, 255])
            .unwrap()
            .save(&grey)
            .unwrap();
        let g = Bitmap::load(&grey, false).unwrap();
        assert_eq!((g.channels(), g.has_alpha()), (1, false));
        let rgba = dir.path().join("rgba.png");
        image::RgbaImage::from_raw(1, 2, vec![255, 0, 0, 128, 0, 0, 255, 255])
            .unwrap()
            .save(&rgba)
            .unwrap();
        let b = Bitmap::load(&rgba, false).unwrap();
        assert_eq!((b.channels(), b.has_alpha()), (3, true));
        // Alpha is linear: 128 / 255, not sRGB-decoded.
        assert!((b.texel_alpha(0, 0) - 128.0 / 255.0).abs() < 1e-6);
        // The scalar of an RGB pixel is its luminance.
        assert!((b.texel_scalar(0, 1) - 0.072_169).abs() < 1e-6);
        let t = tex(b, FilterType::Nearest, WrapMode::Repeat);
        assert!((t.eval_alpha(Vec2::new(0.5, 0.25)) - 128.0 / 255.0).abs() < 1e-6);
        assert_eq!(t.eval_alpha(Vec2::new(0.5, 0.75)), 1.0);
    }

    #[test]
    fn texture_exr_hdr_and_jpeg_load() {
        let dir = tempfile::tempdir().unwrap();
        // EXR through the film's writer: linear floats kept exactly.
        let exr = dir.path().join("a.exr");
        let img = crate::film::Image {
            width: 2,
            height: 1,
            pixels: vec![Vec3::new(0.5, 2.0, 100.0), Vec3::new(0.0, 1e-3, 7.0)],
        };
        img.write_exr(&exr).unwrap();
        let b = Bitmap::load(&exr, false).unwrap();
        assert_eq!((b.width(), b.height(), b.channels()), (2, 1, 3));
        assert_eq!(b.texel(0, 0), Vec3::new(0.5, 2.0, 100.0));
        assert_eq!(b.texel(1, 0), Vec3::new(0.0, 1e-3, 7.0));
        // Radiance HDR: linear, RGBE precision (8-bit mantissas).
        let hdr = dir.path().join("a.hdr");
        let px = vec![image::Rgb([0.5f32, 2.0, 8.0]), image::Rgb([1.0, 1.0, 1.0])];
        let f = std::fs::File::create(&hdr).unwrap();
        image::codecs::hdr::HdrEncoder::new(f)
            .encode(&px, 2, 1)
            .unwrap();
        let h = Bitmap::load(&hdr, false).unwrap();
        assert_close(h.texel(0, 0), Vec3::new(0.5, 2.0, 8.0), 0.05);
        assert_close(h.texel(1, 0), Vec3::ONE, 0.01);
        // JPEG of a flat mid grey decodes close to sRGB 0.5.
        let jpg = dir.path().join("a.jpg");
        image::RgbImage::from_pixel(8, 8, image::Rgb([128, 128, 128]))
            .save(&jpg)
            .unwrap();
        let j = Bitmap::load(&jpg, false).unwrap();
        assert!((j.texel(3, 3).x - 0.2159).abs() < 0.01);
        // A broken file names itself.
        let bad = dir.path().join("bad.png");
        std::fs::write(&bad, b"not a png").unwrap();
        let err = format!("{:#}", Bitmap::load(&bad, false).unwrap_err());
        assert!(err.contains("bad.png"), "{err}");
    }

    #[test]
    fn texture_constant_and_means() {
        let c = Texture::Constant(Vec3::new(0.1, 0.2, 0.3));
        assert_eq!(c.eval(Vec2::new(5.0, -3.0)), Vec3::new(0.1, 0.2, 0.3));
        assert!((c.eval_1(Vec2::ZERO) - luminance(Vec3::new(0.1, 0.2, 0.3))).abs() < 1e-7);
        assert_eq!(Texture::Constant(Vec3::splat(0.7)).eval_1(Vec2::ZERO), 0.7);
        let t = tex(quad(), FilterType::Bilinear, WrapMode::Repeat);
        assert_close(t.mean(), Vec3::new(2.5, 0.0, 0.0), 1e-6);
        assert_eq!(t.max(), Vec3::new(4.0, 0.0, 0.0));
    }

    #[test]
    fn texture_parse_names_uv_transform_and_cache() {
        assert_eq!(FilterType::parse("nearest").unwrap(), FilterType::Nearest);
        assert_eq!(FilterType::parse("bilinear").unwrap(), FilterType::Bilinear);
        assert_eq!(
            FilterType::parse("trilinear").unwrap(),
            FilterType::Bilinear
        );
        assert!(FilterType::parse("bicubic").is_err());
        assert_eq!(WrapMode::parse("mirror").unwrap(), WrapMode::Mirror);
        assert_eq!(WrapMode::parse("clamp").unwrap(), WrapMode::Clamp);
        assert_eq!(WrapMode::parse("repeat").unwrap(), WrapMode::Repeat);
        assert!(WrapMode::parse("wrap").is_err());
        // A 4x4 scale (2, 3, 5) then translate (0.5, 0.25, 7): z is dropped.
        let m4 = glam::Mat4::from_translation(Vec3::new(0.5, 0.25, 7.0))
            * glam::Mat4::from_scale(Vec3::new(2.0, 3.0, 5.0));
        let m3 = uv_transform_from_mat4(m4);
        let p = transform_uv(&m3, Vec2::new(0.1, 0.2));
        assert!((p - Vec2::new(0.7, 0.85)).abs().max_element() < 1e-6, "{p}");
        assert_eq!(m3.row(2), Vec3::Z);
        // A checkerboard through the constructor, and Mitsuba's scalar mean.
        let c = Texture::checkerboard(Vec3::splat(0.4), Vec3::splat(0.2), m3);
        assert!((c.mean_1() - 0.3).abs() < 1e-7);
        let g = Texture::Bitmap(
            Arc::new(Bitmap::new(2, 1, 1, vec![0.0, 1.0]).unwrap()),
            Default::default(),
        );
        assert_eq!(g.mean_1(), 0.5);
        assert!(
            (tex(quad(), FilterType::Nearest, WrapMode::Repeat).mean_1() - 2.5 * 0.212_671).abs()
                < 1e-6
        );
        // The cache decodes a file once per raw flag.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.png");
        write_png(&path, 1, 1, &[10, 20, 30]);
        let cache = BitmapCache::new();
        let a = cache.load(&path, false).unwrap();
        let b = cache.load(&path, false).unwrap();
        assert!(Arc::ptr_eq(&a, &b));
        let r = cache.load(&path, true).unwrap();
        assert!(!Arc::ptr_eq(&a, &r));
        assert_eq!(cache.len(), 2);
    }

    #[test]
    fn texture_large_png_decodes_every_pixel() {
        // 2048 x 1024 RGB: 6M channel values through the tabulated sRGB decoding (its speed
        // is a benchmark's business, not a test's).
        let (w, h) = (2048u32, 1024u32);
        let rgb: Vec<u8> = (0..w * h * 3).map(|k| (k % 251) as u8).collect();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("big.png");
        write_png(&path, w, h, &rgb);
        let b = Bitmap::load_texture(&path, false).unwrap();
        assert_eq!((b.width(), b.height()), (2048, 1024));
        for (x, y) in [(0, 0), (7, 5), (1031, 517), (2047, 1023)] {
            let k = 3 * (y * 2048 + x);
            let want = Vec3::from_array(std::array::from_fn(|c| {
                srgb_to_linear(rgb[k + c] as f32 / 255.0)
            }));
            assert_eq!(b.texel(x, y), want, "pixel ({x}, {y})");
        }
    }
}
