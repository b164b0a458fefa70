//! Side-by-side comparison of renders: tone-mapped images above their false-colour error maps.
//!
//! [`montage`] lays out one column per method: its label, the image in sRGB, and beneath it the
//! map of its per-pixel relative error against the reference ([`relative_error_map`]), coloured by
//! [`false_colour`]. A colour bar at the bottom gives the scale.

use super::{plot_error, register_font, FONT};
use crate::film::{encode_srgb, write_png_atomically, Image, RELMSE_EPSILON};
use anyhow::{anyhow, bail, Result};
use plotters::backend::RGBPixel;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::Path;

/// An 8-bit sRGB image, row 0 at the top.
pub type Image8 = image::RgbImage;

/// The colour of values that are NaN or infinite: they stand out from every colour of the map.
pub const NON_FINITE: [u8; 3] = [255, 0, 255];

/// Matplotlib's viridis at 0, 0.1, ..., 1 (sRGB): dark blue to yellow, perceptually uniform,
/// increasing in luminance, readable by colour-blind viewers.
const VIRIDIS: [[u8; 3]; 11] = [
    [68, 1, 84],
    [72, 36, 117],
    [65, 68, 135],
    [53, 95, 141],
    [42, 120, 142],
    [33, 145, 140],
    [34, 168, 132],
    [68, 191, 112],
    [122, 209, 81],
    [189, 223, 38],
    [253, 231, 37],
];

/// The false colour of `value` on a scale from 0 (darkest) to `max` (brightest): viridis,
/// interpolated linearly between its table entries. Values below 0 take the colour of 0 and
/// values above `max` that of `max`; NaN and infinite values are [`NON_FINITE`] (magenta). If
/// `max` is not positive and finite, every finite value above 0 is at the top of the scale.
pub fn false_colour(value: f32, max: f32) -> [u8; 3] {
    if !value.is_finite() {
        return NON_FINITE;
    }
    let t = if max > 0.0 && max.is_finite() {
        (value / max).clamp(0.0, 1.0)
    } else if value > 0.0 {
        1.0
    } else {
        0.0
    };
    let s = t * (VIRIDIS.len() - 1) as f32;
    let i = (s.floor() as usize).min(VIRIDIS.len() - 2);
    let f = s - i as f32;
    let (a, b) = (VIRIDIS[i], VIRIDIS[i + 1]);
    std::array::from_fn(|c| (a[c] as f32 + f * (b[c] as f32 - a[c] as f32)).round() as u8)
}

/// The relative error of one pixel: `|x - r| / (r + 0.01)` per channel, averaged over the three
/// channels. A negative reference value counts as 0, so the denominator is at least 0.01.
pub fn relative_error(x: glam::Vec3, r: glam::Vec3) -> f32 {
    let r = r.max(glam::Vec3::ZERO);
    ((x - r).abs() / (r + RELMSE_EPSILON as f32)).element_sum() / 3.0
}

/// The map of [`relative_error`] of `image` against `reference`, each pixel coloured by
/// [`false_colour`] on the scale 0 to `max`. NaN or infinite pixels show as magenta.
///
/// # Panics
///
/// If the two images differ in size ([`montage`] checks this and returns an error instead).
pub fn relative_error_map(image: &Image, reference: &Image, max: f32) -> Image8 {
    assert_eq!(
        (image.width, image.height),
        (reference.width, reference.height),
        "relative_error_map: the image and the reference differ in size"
    );
    Image8::from_fn(image.width, image.height, |x, y| {
        image::Rgb(false_colour(
            relative_error(image.get(x, y), reference.get(x, y)),
            max,
        ))
    })
}

/// The image scaled by `2^exposure` and encoded as 8-bit sRGB.
pub fn tone_map(image: &Image, exposure: f32) -> Image8 {
    let scale = exposure.exp2();
    Image8::from_fn(image.width, image.height, |x, y| {
        let p = image.get(x, y) * scale;
        image::Rgb([encode_srgb(p.x), encode_srgb(p.y), encode_srgb(p.z)])
    })
}

/// Space between and around the pictures, in pixels.
const PAD: u32 = 8;
/// Height of the label strip above each column.
const LABEL_HEIGHT: u32 = 26;
/// Largest font size of the column labels; smaller for narrow columns.
const LABEL_FONT: u32 = 16;
/// Height of the colour bar and of the strip of text beneath it.
const BAR_HEIGHT: u32 = 12;
const BAR_TEXT_HEIGHT: u32 = 20;

/// Writes one PNG comparing renders with their references: for each column
/// `(label, image, reference)`, the label, then the image tone-mapped to sRGB after scaling by
/// `2^exposure`, then beneath it its [`relative_error_map`] on the scale 0 to `max_error`. A
/// colour bar at the bottom shows the scale.
///
/// Every image and reference must have the size of the first, which must not be empty; there must
/// be at least one column. Labels too wide for their column are drawn smaller, then shortened.
pub fn montage(
    columns: &[(String, &Image, &Image)],
    exposure: f32,
    max_error: f32,
    png: &Path,
) -> Result<()> {
    let Some((_, first, _)) = columns.first() else {
        bail!("montage: no columns");
    };
    let (w, h) = (first.width, first.height);
    if w == 0 || h == 0 {
        bail!("montage: the images are empty ({w}x{h})");
    }
    for (label, image, reference) in columns {
        for (what, i) in [("image", image), ("reference", reference)] {
            if (i.width, i.height) != (w, h) {
                bail!(
                    "montage: the {what} of column {label:?} is {}x{}, not {w}x{h} like the first image",
                    i.width,
                    i.height
                );
            }
            if i.pixels.len() != w as usize * h as usize {
                bail!("montage: the {what} of column {label:?} has the wrong number of pixels");
            }
        }
    }
    register_font()?;

    let n = columns.len() as u32;
    let width = PAD + n * (w + PAD);
    let bar_top = LABEL_HEIGHT + h + PAD + h + PAD;
    let height = bar_top + BAR_HEIGHT + BAR_TEXT_HEIGHT + PAD;
    let mut canvas = Image8::from_pixel(width, height, image::Rgb([255, 255, 255]));

    // The pictures are copied straight into the canvas; plotters draws only the text over it.
    for (i, (_, image, reference)) in columns.iter().enumerate() {
        let x = (PAD + i as u32 * (w + PAD)) as i64;
        image::imageops::replace(
            &mut canvas,
            &tone_map(image, exposure),
            x,
            LABEL_HEIGHT as i64,
        );
        let error = relative_error_map(image, reference, max_error);
        image::imageops::replace(&mut canvas, &error, x, (LABEL_HEIGHT + h + PAD) as i64);
    }
    // The colour bar spans the canvas (at most 512 pixels), centred.
    let bar_width = (width - 2 * PAD).min(512);
    let bar_left = (width - bar_width) / 2;
    for bx in 0..bar_width {
        let t = if bar_width > 1 {
            bx as f32 / (bar_width - 1) as f32
        } else {
            0.0
        };
        let c = image::Rgb(false_colour(t, 1.0));
        for by in 0..BAR_HEIGHT {
            canvas.put_pixel(bar_left + bx, bar_top + by, c);
        }
    }

    let mut buffer = canvas.into_raw();
    {
        let backend =
            BitMapBackend::<RGBPixel>::with_buffer_and_format(&mut buffer, (width, height))
                .map_err(plot_error)?;
        let root = backend.into_drawing_area();
        for (i, (label, _, _)) in columns.iter().enumerate() {
            let centre = (PAD + i as u32 * (w + PAD) + w / 2) as i32;
            let (text, size) = fit_label(&root, label, w)?;
            let style = TextStyle::from((FONT, size).into_font())
                .color(&BLACK)
                .pos(Pos::new(HPos::Center, VPos::Center));
            root.draw_text(&text, &style, (centre, (LABEL_HEIGHT / 2) as i32))
                .map_err(plot_error)?;
        }
        let text_y = (bar_top + BAR_HEIGHT + BAR_TEXT_HEIGHT / 2) as i32;
        let scale_text = [
            (HPos::Left, bar_left as i32, "0".to_string()),
            (
                HPos::Center,
                (bar_left + bar_width / 2) as i32,
                format!("|x - r| / (r + {RELMSE_EPSILON})"),
            ),
            (
                HPos::Right,
                (bar_left + bar_width) as i32,
                format!("{max_error}"),
            ),
        ];
        for (hpos, x, text) in scale_text {
            let style = TextStyle::from((FONT, 13).into_font())
                .color(&BLACK)
                .pos(Pos::new(hpos, VPos::Center));
            root.draw_text(&text, &style, (x, text_y))
                .map_err(plot_error)?;
        }
        root.present().map_err(plot_error)?;
    }
    let image = Image8::from_raw(width, height, buffer)
        .ok_or_else(|| anyhow!("montage buffer size mismatch"))?;
    write_png_atomically(png, &image)
}

/// The label and font size to draw it in a column `width` pixels wide: the largest size from
/// [`LABEL_FONT`] down to 9 at which it fits, and failing that the label shortened with "…".
fn fit_label<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    label: &str,
    width: u32,
) -> Result<(String, u32)> {
    let fits = |text: &str, size: u32| -> Result<bool> {
        let (tw, _) = root
            .estimate_text_size(text, &TextStyle::from((FONT, size).into_font()))
            .map_err(plot_error)?;
        Ok(tw <= width)
    };
    for size in (9..=LABEL_FONT).rev() {
        if fits(label, size)? {
            return Ok((label.to_string(), size));
        }
    }
    let chars: Vec<char> = label.chars().collect();
    for keep in (0..chars.len()).rev() {
        let text: String = chars[..keep].iter().chain(std::iter::once(&'…')).collect();
        if fits(&text, 9)? {
            return Ok((text, 9));
        }
    }
    Ok((String::new(), 9))
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;

    /// Rec. 709 relative luminance of an sRGB colour (linearised).
    fn luminance(c: [u8; 3]) -> f64 {
        let lin = |v: u8| {
            let s = v as f64 / 255.0;
            if s <= 0.04045 {
                s / 12.92
            } else {
                ((s + 0.055) / 1.055).powf(2.4)
            }
        };
        0.2126 * lin(c[0]) + 0.7152 * lin(c[1]) + 0.0722 * lin(c[2])
    }

    fn gradient(w: u32, h: u32) -> Image {
        let mut image = Image::new(w, h);
        for y in 0..h {
            for x in 0..w {
                image.pixels[(y * w + x) as usize] =
                    Vec3::new(x as f32 / w as f32, y as f32 / h as f32, 0.25);
            }
        }
        image
    }

    #[test]
    fn colour_map_is_monotonic_in_luminance_from_end_to_end() {
        let max = 2.5;
        assert_eq!(false_colour(0.0, max), VIRIDIS[0]);
        assert_eq!(false_colour(max, max), VIRIDIS[VIRIDIS.len() - 1]);
        assert_eq!(false_colour(-1.0, max), VIRIDIS[0]);
        assert_eq!(false_colour(10.0 * max, max), VIRIDIS[VIRIDIS.len() - 1]);
        // The table rises in luminance, and so does the map in steps of 1/64 of the scale.
        assert!(VIRIDIS
            .windows(2)
            .all(|w| luminance(w[1]) > luminance(w[0])));
        let steps =
            |n: u32| (0..=n).map(move |i| luminance(false_colour(max * i as f32 / n as f32, max)));
        let coarse: Vec<f64> = steps(64).collect();
        assert!(coarse.windows(2).all(|w| w[1] > w[0]), "{coarse:?}");
        // In finer steps it may fall only by 8-bit rounding: less than one code value of red.
        let fine: Vec<f64> = steps(1000).collect();
        for (i, w) in fine.windows(2).enumerate() {
            assert!(w[1] > w[0] - 1e-3, "luminance falls at {}/1000", i + 1);
        }
        assert!(luminance(VIRIDIS[VIRIDIS.len() - 1]) > 10.0 * luminance(VIRIDIS[0]));
    }

    #[test]
    fn non_finite_values_are_magenta() {
        assert_eq!(false_colour(f32::NAN, 1.0), NON_FINITE);
        assert_eq!(false_colour(f32::INFINITY, 1.0), NON_FINITE);
        assert_eq!(false_colour(f32::NEG_INFINITY, 1.0), NON_FINITE);
        // A degenerate scale does not panic.
        assert_eq!(false_colour(0.0, 0.0), VIRIDIS[0]);
        assert_eq!(false_colour(1.0, f32::NAN), VIRIDIS[VIRIDIS.len() - 1]);
    }

    #[test]
    fn error_map_of_an_image_against_itself_is_the_colour_of_zero() {
        let image = gradient(7, 5);
        let map = relative_error_map(&image, &image, 1.0);
        assert_eq!(map.dimensions(), (7, 5));
        assert!(map.pixels().all(|p| p.0 == false_colour(0.0, 1.0)));
    }

    #[test]
    fn error_map_follows_the_formula() {
        let reference = Image {
            width: 2,
            height: 1,
            pixels: vec![Vec3::splat(0.99), Vec3::splat(1.0)],
        };
        let image = Image {
            width: 2,
            height: 1,
            pixels: vec![Vec3::splat(1.49), Vec3::new(f32::NAN, 1.0, 1.0)],
        };
        // |1.49 - 0.99| / (0.99 + 0.01) = 0.5: the middle of the scale 0..1.
        let map = relative_error_map(&image, &reference, 1.0);
        assert_eq!(map.get_pixel(0, 0).0, false_colour(0.5, 1.0));
        assert_eq!(map.get_pixel(1, 0).0, NON_FINITE);
    }

    #[test]
    fn montage_writes_a_png_of_the_expected_size() {
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("m.png");
        let reference = gradient(64, 48);
        let mut noisy = reference.clone();
        for (i, p) in noisy.pixels.iter_mut().enumerate() {
            *p *= 1.0 + 0.5 * ((i * 7919 % 13) as f32 / 13.0 - 0.5);
        }
        let columns = [
            ("reference".to_string(), &reference, &reference),
            (
                "a rather long label for a column".to_string(),
                &noisy,
                &reference,
            ),
        ];
        montage(&columns, 0.0, 0.5, &png).unwrap();
        let decoded = image::open(&png).unwrap().to_rgb8();
        let (w, h) = (
            PAD + 2 * (64 + PAD),
            LABEL_HEIGHT + 2 * 48 + 2 * PAD + BAR_HEIGHT + BAR_TEXT_HEIGHT + PAD,
        );
        assert_eq!(decoded.dimensions(), (w, h));
        // The first column's error map is all the colour of 0; the labels drew dark pixels.
        let zero = false_colour(0.0, 0.5);
        for y in 0..48 {
            for x in 0..64 {
                assert_eq!(
                    decoded.get_pixel(PAD + x, LABEL_HEIGHT + 48 + PAD + y).0,
                    zero
                );
            }
        }
        let dark = (0..w)
            .flat_map(|x| (0..LABEL_HEIGHT).map(move |y| (x, y)))
            .filter(|&(x, y)| decoded.get_pixel(x, y).0.iter().all(|&c| c < 100))
            .count();
        assert!(dark > 20, "no label text ({dark} dark pixels)");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn montage_rejects_bad_input() {
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("m.png");
        let a = gradient(8, 8);
        let b = gradient(8, 9);
        let empty = Image::new(0, 0);
        assert!(montage(&[], 0.0, 1.0, &png).is_err());
        assert!(montage(&[("x".into(), &a, &b)], 0.0, 1.0, &png).is_err());
        assert!(montage(
            &[("x".into(), &a, &a), ("y".into(), &b, &b)],
            0.0,
            1.0,
            &png
        )
        .is_err());
        assert!(montage(&[("x".into(), &empty, &empty)], 0.0, 1.0, &png).is_err());
        assert!(!png.exists());
        // Tiny images, an empty label and a degenerate scale still work.
        let tiny = gradient(1, 1);
        montage(&[(String::new(), &tiny, &tiny)], 0.0, 0.0, &png).unwrap();
        assert!(png.exists());
    }
}
