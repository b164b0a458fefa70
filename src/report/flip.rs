//! HDR-FLIP (Andersson, Nilsson, Shirley and Akenine-Möller, Eurographics 2021): the perceptual
//! difference of a test image from a reference as seen by someone flipping between them, per
//! pixel in `[0, 1]` (docs/design.md section 8).
//!
//! [`ldr_flip`] is LDR-FLIP (Andersson et al., HPG 2020) on linear RGB in `[0, 1]`: both images
//! are filtered by contrast sensitivity functions in the opponent space YCxCz and compared in
//! Hunt-adjusted CIELab by the HyAB distance (colour pipeline), and their edges and points are
//! compared on luminance (feature pipeline), which raises the colour error where features
//! differ. [`hdr_flip`] exposes both HDR images over a range of exposures found from the
//! reference, tone maps each with ACES and clamps it to `[0, 1]`, evaluates LDR-FLIP there and
//! keeps the per-pixel maximum.
//!
//! Written in safe Rust after the papers and NVIDIA's reference implementation, whose numbers it
//! uses (the colour matrices, the filters' radii and normalisations, the exposure range, edge
//! clamping at the borders), so that it agrees with `flip-evaluator` (`scripts/flip-check.sh`
//! prints both). The `nv-flip` crate binds LDR-FLIP and agrees with it, but takes only 8-bit
//! sRGB input: each tone-mapped exposure would have to be quantised, which the reference does
//! not do.

use crate::film::{write_png_atomically, Image};
use anyhow::{bail, Result};
use glam::Vec3;
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;

/// Pixels per degree of visual angle of FLIP's default viewer: 0.7 m from a monitor 0.7 m wide
/// showing 3840 pixels across (about 67.02).
pub const DEFAULT_PPD: f32 = 0.7 * (3840.0 / 0.7) * (std::f32::consts::PI / 180.0);

/// The exposures, in stops, at which [`hdr_flip`] evaluates LDR-FLIP: `count` of them (at least
/// 2, so both ends are evaluated even when they coincide), evenly spaced from `start` to `stop`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Exposures {
    pub start: f32,
    pub stop: f32,
    pub count: u32,
}

impl Exposures {
    /// The `i`-th exposure, in stops.
    pub fn at(&self, i: u32) -> f32 {
        self.start + i as f32 * (self.stop - self.start) / (self.count - 1) as f32
    }
}

/// The outcome of [`hdr_flip`].
#[derive(Clone, Debug, PartialEq)]
pub struct FlipResult {
    /// The mean of `map` over pixels (summed in f64).
    pub mean: f64,
    /// The FLIP error of every pixel, in `[0, 1]`, row 0 at the top.
    pub map: Vec<f32>,
    pub width: u32,
    pub height: u32,
    /// The exposures evaluated; `None` when both images are black, whose FLIP is 0.
    pub exposures: Option<Exposures>,
}

/// What an error report records of a FLIP evaluation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct FlipSummary {
    /// Mean HDR-FLIP of the image against the reference.
    pub mean: f64,
    /// The pixels per degree it assumed.
    pub ppd: f32,
    pub exposures: Option<Exposures>,
}

impl FlipResult {
    /// The summary an error report records.
    pub fn summary(&self, ppd: f32) -> FlipSummary {
        FlipSummary {
            mean: self.mean,
            ppd,
            exposures: self.exposures,
        }
    }
}

/// ACES filmic tone curve with FLIP's coefficients (Narkowicz's fit, its 0.6 pre-exposure
/// folded in), applied per channel: `(k0 x^2 + k1 x) / (k3 x^2 + k4 x + k5)`.
const ACES: [f32; 6] = [
    0.6 * 0.6 * 2.51,
    0.6 * 0.03,
    0.0,
    0.6 * 0.6 * 2.43,
    0.6 * 0.59,
    0.14,
];

/// The ACES tone curve of a linear value (not clamped: it exceeds 1 above about 11.6).
pub fn aces(x: f32) -> f32 {
    let k = ACES;
    (x * x * k[0] + x * k[1] + k[2]) / (x * x * k[3] + x * k[4] + k[5])
}

/// The value the exposure range maps the reference's brightest and median luminances to, after
/// the tone curve.
const EXPOSURE_TARGET: f32 = 0.85;

/// The luminance FLIP's exposure range uses (Rec. 709 weights of linear RGB).
fn luminance(c: Vec3) -> f32 {
    0.2126 * c.x + 0.7152 * c.y + 0.0722 * c.z
}

/// HDR input as FLIP may see it: NaN, infinite and negative values (which a renderer's film
/// should not hold, and the tone curve is not meant for) count as 0.
fn light(c: Vec3) -> Vec3 {
    Vec3::from_array(
        c.to_array()
            .map(|v| if v.is_finite() && v > 0.0 { v } else { 0.0 }),
    )
}

/// The exposure range HDR-FLIP evaluates for `reference` (the HDR-FLIP paper's automatic
/// choice): from the exposure that takes its brightest luminance to 0.85 after the ACES curve
/// to the one that takes its median luminance there; `max(2, ceil(stop - start))` exposures.
/// The median is the upper one (element `n / 2` in order), as NVIDIA's code takes it. Where
/// more than half the image is black the median is 0 and the range would be infinite; the
/// smallest positive luminance stands in for it. `None` if the image is black.
pub fn exposure_range(reference: &Image) -> Option<Exposures> {
    let mut lum: Vec<f32> = reference
        .pixels
        .iter()
        .map(|&p| luminance(light(p)))
        .collect();
    let max = lum.iter().copied().fold(0.0f32, f32::max);
    if lum.is_empty() || max <= 0.0 {
        return None;
    }
    let smallest_positive = lum
        .iter()
        .copied()
        .filter(|&y| y > 0.0)
        .fold(f32::INFINITY, f32::min);
    let n = lum.len();
    let (_, &mut median, _) = lum.select_nth_unstable_by(n / 2, f32::total_cmp);
    let median = if median > 0.0 {
        median
    } else {
        smallest_positive
    };
    // The tone-mapped value t at x solves (k0 - t k3) x^2 + (k1 - t k4) x + (k2 - t k5) = 0;
    // the larger root is the one on the increasing branch.
    let k = ACES;
    let t = EXPOSURE_TARGET;
    let (a, b, c) = (k[0] - t * k[3], k[1] - t * k[4], k[2] - t * k[5]);
    let d1 = -0.5 * b / a;
    let x = d1 + (d1 * d1 - c / a).sqrt();
    let start = (x / max).log2();
    let stop = (x / median).log2();
    let count = ((stop - start).ceil() as u32).max(2);
    Some(Exposures { start, stop, count })
}

/// HDR-FLIP of `test` against `reference` (linear RGB, same size) at `ppd` pixels per degree:
/// LDR-FLIP of the two tone-mapped at every exposure of the reference's [`exposure_range`]
/// (the test's if the reference is black), the per-pixel maximum over exposures, and its mean.
/// FLIP is not symmetric: the reference fixes the exposures, and its features are the ones
/// the test is compared against.
pub fn hdr_flip(reference: &Image, test: &Image, ppd: f32) -> Result<FlipResult> {
    check_sizes(reference, test, ppd)?;
    let (w, h) = (reference.width as usize, reference.height as usize);
    let mut map = vec![0.0f32; w * h];
    let exposures = exposure_range(reference).or_else(|| exposure_range(test));
    if let Some(e) = exposures {
        let r: Vec<Vec3> = reference.pixels.iter().map(|&p| light(p)).collect();
        let t: Vec<Vec3> = test.pixels.iter().map(|&p| light(p)).collect();
        for i in 0..e.count {
            let scale = e.at(i).exp2();
            let tone_map = |pixels: &[Vec3]| -> Vec<Vec3> {
                pixels
                    .iter()
                    .map(|&p| {
                        Vec3::from_array((p * scale).to_array().map(aces))
                            .clamp(Vec3::ZERO, Vec3::ONE)
                    })
                    .collect()
            };
            let ldr = ldr_flip_pixels(&tone_map(&r), &tone_map(&t), w, h, ppd);
            for (m, v) in map.iter_mut().zip(ldr) {
                *m = m.max(v);
            }
        }
    }
    Ok(FlipResult {
        mean: mean(&map),
        map,
        width: reference.width,
        height: reference.height,
        exposures,
    })
}

/// LDR-FLIP of `test` against `reference`, both linear RGB (clamped to `[0, 1]`), at `ppd`
/// pixels per degree: the error of every pixel, in `[0, 1]`.
pub fn ldr_flip(reference: &Image, test: &Image, ppd: f32) -> Result<Vec<f32>> {
    check_sizes(reference, test, ppd)?;
    let clamp = |img: &Image| -> Vec<Vec3> {
        img.pixels
            .iter()
            .map(|&p| light(p).min(Vec3::ONE))
            .collect()
    };
    Ok(ldr_flip_pixels(
        &clamp(reference),
        &clamp(test),
        reference.width as usize,
        reference.height as usize,
        ppd,
    ))
}

/// The mean of a map, summed in f64 (0 for an empty one).
pub fn mean(map: &[f32]) -> f64 {
    map.iter().map(|&v| v as f64).sum::<f64>() / map.len().max(1) as f64
}

/// The most pixels per degree FLIP takes: 15 times its default (a 3840-pixel monitor seen
/// from 0.7 m), a retina display seen from metres away; its filters span `ppd`-proportional
/// radii, so that far larger values only spend time.
pub const MAX_PPD: f32 = 1000.0;

fn check_sizes(reference: &Image, test: &Image, ppd: f32) -> Result<()> {
    if (reference.width, reference.height) != (test.width, test.height) {
        bail!(
            "FLIP needs images of one size: the reference is {} x {}, the test {} x {}",
            reference.width,
            reference.height,
            test.width,
            test.height
        );
    }
    if !(ppd > 0.0 && ppd <= MAX_PPD) {
        bail!(
            "--ppd {ppd}: FLIP needs a positive number of pixels per degree of at most \
             {MAX_PPD} (its filters' radii grow with it, and their cost with its square)"
        );
    }
    Ok(())
}

// Colour spaces. The matrix is the sRGB-to-XYZ one NVIDIA's implementation uses (D65), kept to
// its digits so that the two agree; white is the XYZ of linear RGB (1, 1, 1).

fn linear_rgb_to_xyz(c: Vec3) -> Vec3 {
    Vec3::new(
        0.412_386_56 * c.x + 0.357_591_5 * c.y + 0.180_450_49 * c.z,
        0.212_636_82 * c.x + 0.715_182_98 * c.y + 0.072_180_2 * c.z,
        0.019_330_62 * c.x + 0.119_197_16 * c.y + 0.950_372_6 * c.z,
    )
}

fn xyz_to_linear_rgb(c: Vec3) -> Vec3 {
    Vec3::new(
        3.241_003 * c.x - 1.537_399 * c.y - 0.498_615_9 * c.z,
        -0.969_224_2 * c.x + 1.875_93 * c.y + 0.041_554_226 * c.z,
        0.055_639_42 * c.x - 0.204_011_2 * c.y + 1.057_149 * c.z,
    )
}

/// The D65 white FLIP normalises by: the XYZ of linear RGB white.
fn white() -> Vec3 {
    linear_rgb_to_xyz(Vec3::ONE)
}

/// YCxCz (Zhang and Wandell's linearised CIELab): `Y = 116 y - 16`, `Cx = 500 (x - y)`,
/// `Cz = 200 (y - z)` on XYZ relative to white.
fn xyz_to_ycxcz(c: Vec3) -> Vec3 {
    let n = c / white();
    Vec3::new(116.0 * n.y - 16.0, 500.0 * (n.x - n.y), 200.0 * (n.y - n.z))
}

fn ycxcz_to_xyz(c: Vec3) -> Vec3 {
    let y = (c.x + 16.0) / 116.0;
    Vec3::new(y + c.y / 500.0, y, y - c.z / 200.0) * white()
}

fn xyz_to_lab(c: Vec3) -> Vec3 {
    const DELTA: f32 = 6.0 / 29.0;
    let f = |t: f32| {
        if t > DELTA * DELTA * DELTA {
            t.cbrt()
        } else {
            t / (3.0 * DELTA * DELTA) + 4.0 / 29.0
        }
    };
    let n = c / white();
    let (fx, fy, fz) = (f(n.x), f(n.y), f(n.z));
    Vec3::new(116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz))
}

/// CIELab with the Hunt effect (chroma scaled by lightness: dark colours look less colourful).
fn hunt_lab(linear_rgb: Vec3) -> Vec3 {
    let lab = xyz_to_lab(linear_rgb_to_xyz(linear_rgb));
    Vec3::new(lab.x, 0.01 * lab.x * lab.y, 0.01 * lab.x * lab.z)
}

/// HyAB: city-block distance in lightness plus Euclidean distance in chroma (better than
/// Euclidean CIELab for large colour differences).
fn hyab(a: Vec3, b: Vec3) -> f32 {
    (a.x - b.x).abs() + ((a.y - b.y).powi(2) + (a.z - b.z).powi(2)).sqrt()
}

// The colour pipeline's constants (FLIP paper, section 4).
const QC: f32 = 0.7;
const PC: f32 = 0.4;
const PT: f32 = 0.95;
// The feature pipeline's: the width of the edge and point detectors (degrees) and its exponent.
const FEATURE_WIDTH: f32 = 0.082;
const QF: f32 = 0.5;

/// The largest colour error, `HyAB(green, blue)^qc` in Hunt-adjusted CIELab: the pair of sRGB
/// primaries farthest apart, which maps to 1.
fn max_colour_distance() -> f32 {
    hyab(hunt_lab(Vec3::Y), hunt_lab(Vec3::Z)).powf(QC)
}

/// The contrast sensitivity filters: `a sqrt(pi / b) exp(-pi^2 r^2 / b)` per opponent channel
/// (a sum of two such terms for blue-yellow), `r` in degrees, over a square of half-width
/// `ceil(3 sigma_max ppd)` pixels, normalised to sum 1. A single Gaussian is separable, so the
/// achromatic and red-green filters are 1D filters applied across and then down; the
/// blue-yellow sum is two separable filters whose 1D factors are `sqrt(a sqrt(pi / b))` times
/// the exponential, normalised together so the 2D sum is 1.
struct SpatialFilters {
    y: Vec<f32>,
    cx: Vec<f32>,
    cz1: Vec<f32>,
    cz2: Vec<f32>,
}

fn spatial_filters(ppd: f32) -> SpatialFilters {
    use std::f32::consts::PI;
    // (a1, b1, a2, b2) per channel (FLIP paper, table 1).
    let params: [(f32, f32, f32, f32); 3] = [
        (1.0, 0.0047, 0.0, 1e-5),
        (1.0, 0.0053, 0.0, 1e-5),
        (34.1, 0.04, 13.5, 0.025),
    ];
    let b_max = params
        .iter()
        .flat_map(|p| [p.1, p.3])
        .fold(0.0f32, f32::max);
    let radius = (3.0 * (b_max / (2.0 * PI * PI)).sqrt() * ppd).ceil() as i32;
    let gaussian = |a: f32, b: f32, x: f32| a * (PI / b).sqrt() * (-PI * PI * x * x / b).exp();
    let taps = |f: &dyn Fn(f32) -> f32| -> Vec<f32> {
        (-radius..=radius).map(|i| f(i as f32 / ppd)).collect()
    };
    let normalised = |v: Vec<f32>| {
        let s: f32 = v.iter().sum();
        v.into_iter().map(|x| x / s).collect::<Vec<f32>>()
    };
    let (a1, b1, a2, b2) = params[2];
    let cz1 = taps(&|x| (a1 * (PI / b1).sqrt()).sqrt() * (-PI * PI * x * x / b1).exp());
    let cz2 = taps(&|x| (a2 * (PI / b2).sqrt()).sqrt() * (-PI * PI * x * x / b2).exp());
    let (s1, s2): (f32, f32) = (cz1.iter().sum(), cz2.iter().sum());
    let norm = (s1 * s1 + s2 * s2).sqrt();
    SpatialFilters {
        y: normalised(taps(&|x| gaussian(params[0].0, params[0].1, x))),
        cx: normalised(taps(&|x| gaussian(params[1].0, params[1].1, x))),
        cz1: cz1.iter().map(|v| v / norm).collect(),
        cz2: cz2.iter().map(|v| v / norm).collect(),
    }
}

/// The edge and point detectors: a Gaussian of standard deviation `0.5 * 0.082 ppd` pixels and
/// its first and second derivatives, over `ceil(3 sigma)` pixels each side. The Gaussian sums to
/// 1; each derivative's positive weights sum to 1 and its negative ones to -1, so a feature's
/// response does not depend on the filter's sampling.
struct FeatureFilters {
    g: Vec<f32>,
    dg: Vec<f32>,
    ddg: Vec<f32>,
}

fn feature_filters(ppd: f32) -> FeatureFilters {
    let sd = 0.5 * FEATURE_WIDTH * ppd;
    let radius = (3.0 * sd).ceil() as i32;
    let xs: Vec<f32> = (-radius..=radius).map(|i| i as f32).collect();
    let g: Vec<f32> = xs
        .iter()
        .map(|x| (-x * x / (2.0 * sd * sd)).exp())
        .collect();
    let dg: Vec<f32> = xs.iter().zip(&g).map(|(x, g)| -x * g).collect();
    let ddg: Vec<f32> = xs
        .iter()
        .zip(&g)
        .map(|(x, g)| (x * x / (sd * sd) - 1.0) * g)
        .collect();
    let balanced = |v: Vec<f32>| {
        let pos: f32 = v.iter().filter(|&&x| x > 0.0).sum();
        let neg: f32 = -v.iter().filter(|&&x| x < 0.0).sum::<f32>();
        v.into_iter()
            .map(|x| if x > 0.0 { x / pos } else { x / neg })
            .collect::<Vec<f32>>()
    };
    let sum: f32 = g.iter().sum();
    FeatureFilters {
        g: g.iter().map(|v| v / sum).collect(),
        dg: balanced(dg),
        ddg: balanced(ddg),
    }
}

/// Convolves the rows of a `w x h` image of `N`-vectors with `filters` (one filter per output
/// channel, each reading channel `source[k]` of the input), clamping at the borders.
fn filter_rows<const N: usize, const M: usize>(
    input: &[[f32; N]],
    w: usize,
    filters: [(&[f32], usize); M],
) -> Vec<[f32; M]> {
    let mut out = vec![[0.0f32; M]; input.len()];
    out.par_chunks_mut(w.max(1))
        .zip(input.par_chunks(w.max(1)))
        .for_each(|(row_out, row_in)| {
            for (x, o) in row_out.iter_mut().enumerate() {
                for (k, (filter, source)) in filters.iter().enumerate() {
                    let r = (filter.len() / 2) as isize;
                    let mut s = 0.0f32;
                    for (i, wgt) in filter.iter().enumerate() {
                        let xx = (x as isize + i as isize - r).clamp(0, w as isize - 1) as usize;
                        s += wgt * row_in[xx][*source];
                    }
                    o[k] = s;
                }
            }
        });
    out
}

/// Convolves the columns of a `w x h` image like [`filter_rows`] does its rows.
fn filter_columns<const N: usize, const M: usize>(
    input: &[[f32; N]],
    w: usize,
    h: usize,
    filters: [(&[f32], usize); M],
) -> Vec<[f32; M]> {
    let mut out = vec![[0.0f32; M]; input.len()];
    out.par_chunks_mut(w.max(1))
        .enumerate()
        .for_each(|(y, row_out)| {
            for (x, o) in row_out.iter_mut().enumerate() {
                for (k, (filter, source)) in filters.iter().enumerate() {
                    let r = (filter.len() / 2) as isize;
                    let mut s = 0.0f32;
                    for (i, wgt) in filter.iter().enumerate() {
                        let yy = (y as isize + i as isize - r).clamp(0, h as isize - 1) as usize;
                        s += wgt * input[yy * w + x][*source];
                    }
                    o[k] = s;
                }
            }
        });
    out
}

/// The colour pipeline's error per pixel, in `[0, 1]`, of images already in YCxCz.
fn colour_errors(
    reference: &[[f32; 3]],
    test: &[[f32; 3]],
    w: usize,
    h: usize,
    ppd: f32,
) -> Vec<f32> {
    let f = spatial_filters(ppd);
    let filtered = |img: &[[f32; 3]]| -> Vec<Vec3> {
        let across = filter_rows(
            img,
            w,
            [
                (f.y.as_slice(), 0),
                (f.cx.as_slice(), 1),
                (f.cz1.as_slice(), 2),
                (f.cz2.as_slice(), 2),
            ],
        );
        let down = filter_columns(
            &across,
            w,
            h,
            [
                (f.y.as_slice(), 0),
                (f.cx.as_slice(), 1),
                (f.cz1.as_slice(), 2),
                (f.cz2.as_slice(), 3),
            ],
        );
        down.iter()
            .map(|c| {
                let rgb = xyz_to_linear_rgb(ycxcz_to_xyz(Vec3::new(c[0], c[1], c[2] + c[3])));
                // What the filtered image would show on a display: in gamut.
                hunt_lab(rgb.clamp(Vec3::ZERO, Vec3::ONE))
            })
            .collect()
    };
    let (r, t) = (filtered(reference), filtered(test));
    let cmax = max_colour_distance();
    let knee = PC * cmax;
    r.iter()
        .zip(&t)
        .map(|(&a, &b)| {
            let d = hyab(a, b).powf(QC);
            // Small differences spread over [0, pt], large ones compressed into (pt, 1].
            if d < knee {
                d * PT / knee
            } else {
                PT + (d - knee) / (cmax - knee) * (1.0 - PT)
            }
        })
        .collect()
}

/// The feature pipeline's difference per pixel, in `[0, 1]`: the larger of the differences in
/// edge and point strength of the luminance `y / y_white`.
fn feature_differences(
    reference: &[[f32; 3]],
    test: &[[f32; 3]],
    w: usize,
    h: usize,
    ppd: f32,
) -> Vec<f32> {
    let f = feature_filters(ppd);
    let features = |img: &[[f32; 3]]| -> Vec<[f32; 2]> {
        let y: Vec<[f32; 1]> = img.iter().map(|c| [(c[0] + 16.0) / 116.0]).collect();
        let across = filter_rows(
            &y,
            w,
            [
                (f.dg.as_slice(), 0),
                (f.ddg.as_slice(), 0),
                (f.g.as_slice(), 0),
            ],
        );
        let down = filter_columns(
            &across,
            w,
            h,
            [
                (f.g.as_slice(), 0),
                (f.dg.as_slice(), 2),
                (f.g.as_slice(), 1),
                (f.ddg.as_slice(), 2),
            ],
        );
        down.iter()
            .map(|d| [d[0].hypot(d[1]), d[2].hypot(d[3])])
            .collect()
    };
    let (r, t) = (features(reference), features(test));
    r.iter()
        .zip(&t)
        .map(|(a, b)| {
            let edge = (a[0] - b[0]).abs();
            let point = (a[1] - b[1]).abs();
            (edge.max(point) / std::f32::consts::SQRT_2).powf(QF)
        })
        .collect()
}

/// LDR-FLIP of linear RGB pixels in `[0, 1]`.
fn ldr_flip_pixels(reference: &[Vec3], test: &[Vec3], w: usize, h: usize, ppd: f32) -> Vec<f32> {
    let to_ycxcz = |p: &[Vec3]| -> Vec<[f32; 3]> {
        p.iter()
            .map(|&c| xyz_to_ycxcz(linear_rgb_to_xyz(c)).to_array())
            .collect()
    };
    let (r, t) = (to_ycxcz(reference), to_ycxcz(test));
    let colour = colour_errors(&r, &t, w, h, ppd);
    let feature = feature_differences(&r, &t, w, h, ppd);
    // Feature differences raise the colour error towards 1 (an exponent below 1).
    colour
        .iter()
        .zip(&feature)
        .map(|(&c, &f)| c.powf(1.0 - f))
        .collect()
}

/// Matplotlib's magma at 0, 0.1, ..., 1 (sRGB), the colour map FLIP shows its errors in: black
/// through purple and orange to pale yellow, increasing in luminance.
const MAGMA: [[u8; 3]; 11] = [
    [0, 0, 4],
    [20, 14, 54],
    [59, 15, 112],
    [100, 26, 128],
    [140, 41, 129],
    [183, 55, 121],
    [222, 73, 104],
    [247, 112, 92],
    [254, 159, 109],
    [254, 207, 146],
    [252, 253, 191],
];

/// The magma colour of a FLIP value in `[0, 1]` (interpolated between the table's entries;
/// values outside are clamped, NaN is black).
pub fn magma(value: f32) -> [u8; 3] {
    let t = if value.is_finite() {
        value.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let s = t * (MAGMA.len() - 1) as f32;
    let i = (s.floor() as usize).min(MAGMA.len() - 2);
    let f = s - i as f32;
    let (a, b) = (MAGMA[i], MAGMA[i + 1]);
    std::array::from_fn(|c| (a[c] as f32 + f * (b[c] as f32 - a[c] as f32)).round() as u8)
}

/// Writes the FLIP map of `result` as a PNG in [`magma`] colours (atomically).
pub fn write_map_png(result: &FlipResult, path: &Path) -> Result<()> {
    let img = map_image(result);
    write_png_atomically(path, &img)
}

/// The FLIP map in magma colours.
pub fn map_image(result: &FlipResult) -> image::RgbImage {
    let (w, h) = (result.width, result.height);
    image::RgbImage::from_fn(w, h, |x, y| {
        image::Rgb(magma(result.map[(y * w + x) as usize]))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn uniform(w: u32, h: u32, c: Vec3) -> Image {
        Image {
            width: w,
            height: h,
            pixels: vec![c; (w * h) as usize],
        }
    }

    /// A smooth HDR image with a bright spot, an edge and some texture.
    fn scene(w: u32, h: u32) -> Image {
        let mut img = Image::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let (u, v) = (x as f32 / w as f32, y as f32 / h as f32);
                let spot = 40.0 * (-((u - 0.7).powi(2) + (v - 0.3).powi(2)) * 200.0).exp();
                let edge = if u > 0.4 { 0.6 } else { 0.1 };
                let tex = 0.05 * (x as f32 * 0.9).sin() * (y as f32 * 0.7).cos();
                img.pixels[(y * w + x) as usize] =
                    Vec3::new(edge + spot + tex, 0.3 * v + spot + tex, 0.2 + spot * 0.5)
                        .max(Vec3::ZERO);
            }
        }
        img
    }

    /// `img` with deterministic multiplicative noise of relative size `amount`.
    fn noisy(img: &Image, amount: f32, seed: u32) -> Image {
        let mut out = img.clone();
        for (i, p) in out.pixels.iter_mut().enumerate() {
            let hash = (i as u32 ^ seed)
                .wrapping_mul(2_654_435_761)
                .rotate_left(13)
                .wrapping_mul(2_246_822_519);
            let u = hash as f32 / u32::MAX as f32 - 0.5;
            *p *= 1.0 + 2.0 * amount * u;
        }
        out
    }

    #[test]
    fn default_ppd_is_flips() {
        // 3840 px over 0.7 m seen from 0.7 m: 3840 / 0.7 px per metre, 0.7 m per radian.
        assert!((DEFAULT_PPD - 67.0206).abs() < 1e-3, "{DEFAULT_PPD}");
    }

    #[test]
    fn identical_images_have_zero_flip() {
        let img = scene(40, 30);
        let r = hdr_flip(&img, &img, DEFAULT_PPD).unwrap();
        assert_eq!(r.mean, 0.0);
        assert!(r.map.iter().all(|&v| v == 0.0));
        assert_eq!(r.map.len(), 40 * 30);
        assert_eq!((r.width, r.height), (40, 30));
        let black = Image::new(8, 8);
        let r = hdr_flip(&black, &black, DEFAULT_PPD).unwrap();
        assert_eq!((r.mean, r.exposures), (0.0, None));
    }

    #[test]
    fn colour_transforms_invert_and_white_is_lightness_100() {
        for c in [
            Vec3::new(0.2, 0.5, 0.9),
            Vec3::ONE,
            Vec3::new(1.0, 0.0, 0.3),
        ] {
            let back = xyz_to_linear_rgb(ycxcz_to_xyz(xyz_to_ycxcz(linear_rgb_to_xyz(c))));
            assert!((back - c).abs().max_element() < 1e-5, "{c} -> {back}");
        }
        let lab = xyz_to_lab(white());
        assert!(
            (lab - Vec3::new(100.0, 0.0, 0.0)).abs().max_element() < 1e-4,
            "{lab}"
        );
        assert!(xyz_to_lab(Vec3::ZERO).abs().max_element() < 1e-5);
    }

    #[test]
    fn uniform_pair_matches_the_colour_pipeline_by_hand() {
        // On uniform images every filter (normalised, clamped at the borders) returns the
        // colour itself, and there are no features: FLIP is the remapped HyAB distance of the
        // two colours' Hunt-adjusted CIELab, computed here in f64 from the formulas alone.
        let (a, b) = ([0.2f64, 0.4, 0.6], [0.25f64, 0.35, 0.5]);
        let m = [
            [0.412_386_563, 0.357_591_491, 0.180_450_491],
            [0.212_636_822, 0.715_182_982, 0.072_180_197],
            [0.019_330_620, 0.119_197_164, 0.950_372_587],
        ];
        let xyz = |c: [f64; 3]| -> [f64; 3] {
            std::array::from_fn(|i| m[i][0] * c[0] + m[i][1] * c[1] + m[i][2] * c[2])
        };
        let wht = xyz([1.0; 3]);
        let f = |t: f64| {
            let d = 6.0f64 / 29.0;
            if t > d.powi(3) {
                t.cbrt()
            } else {
                t / (3.0 * d * d) + 4.0 / 29.0
            }
        };
        let hunt = |c: [f64; 3]| {
            let x = xyz(c);
            let (fx, fy, fz) = (f(x[0] / wht[0]), f(x[1] / wht[1]), f(x[2] / wht[2]));
            let l = 116.0 * fy - 16.0;
            [
                l,
                0.01 * l * 500.0 * (fx - fy),
                0.01 * l * 200.0 * (fy - fz),
            ]
        };
        let hy = |p: [f64; 3], q: [f64; 3]| {
            (p[0] - q[0]).abs() + ((p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
        };
        let cmax = hy(hunt([0.0, 1.0, 0.0]), hunt([0.0, 0.0, 1.0])).powf(0.7);
        let d = hy(hunt(a), hunt(b)).powf(0.7);
        let expected = if d < 0.4 * cmax {
            d * 0.95 / (0.4 * cmax)
        } else {
            0.95 + (d - 0.4 * cmax) / (cmax - 0.4 * cmax) * 0.05
        };
        let v = |c: [f64; 3]| Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32);
        let map = ldr_flip(&uniform(24, 16, v(a)), &uniform(24, 16, v(b)), DEFAULT_PPD).unwrap();
        // The filters sum to 1 (and the derivative filters to 0) only to f32 rounding, about
        // 1e-7; the feature pipeline's square root turns a residual edge response of that
        // order into an exponent 1 - 1e-4 or so, which moves the result by about 1e-4 of itself
        // times |ln x|: 1e-3 relative is ample and still far below any real difference.
        for &x in &map {
            assert!(
                (x as f64 - expected).abs() < 1e-3 * expected,
                "{x} vs {expected}"
            );
        }
        assert!(
            expected > 0.05 && expected < 0.95,
            "a case away from the knee: {expected}"
        );
    }

    #[test]
    fn uniform_hdr_pair_is_the_largest_single_exposure_value() {
        // A uniform HDR reference: every pixel is the median and the maximum, so the range is
        // one exposure wide and evaluated twice at the same exposure (count 2).
        let (a, b) = (Vec3::new(2.0, 1.0, 0.5), Vec3::new(2.4, 0.9, 0.5));
        let (r, t) = (uniform(16, 16, a), uniform(16, 16, b));
        let res = hdr_flip(&r, &t, DEFAULT_PPD).unwrap();
        let e = res.exposures.unwrap();
        assert_eq!(e.count, 2);
        assert!((e.start - e.stop).abs() < 1e-6);
        // At that exposure the reference's luminance tone maps to 0.85.
        let s = e.start.exp2();
        let tm = |c: Vec3| Vec3::from_array((c * s).to_array().map(aces)).min(Vec3::ONE);
        let y = aces(luminance(a) * s);
        assert!((y - 0.85).abs() < 1e-4, "{y}");
        let ldr = ldr_flip(
            &uniform(16, 16, tm(a)),
            &uniform(16, 16, tm(b)),
            DEFAULT_PPD,
        )
        .unwrap();
        assert!((res.mean - mean(&ldr)).abs() < 1e-6);
    }

    #[test]
    fn hdr_flip_is_at_least_every_exposures_ldr_flip() {
        let r = scene(48, 40);
        let t = noisy(&r, 0.3, 7);
        let res = hdr_flip(&r, &t, DEFAULT_PPD).unwrap();
        let e = res.exposures.unwrap();
        assert!(e.count >= 3, "{e:?}");
        let tone_mapped = |img: &Image, exposure: f32| Image {
            pixels: img
                .pixels
                .iter()
                .map(|&p| Vec3::from_array((p * exposure.exp2()).to_array().map(aces)))
                .collect(),
            ..img.clone()
        };
        let mut max_of_means = 0.0f64;
        let mut per_pixel_max = vec![0.0f32; res.map.len()];
        for i in 0..e.count {
            let x = e.at(i);
            let ldr = ldr_flip(&tone_mapped(&r, x), &tone_mapped(&t, x), DEFAULT_PPD).unwrap();
            // The same computation on the same values: the comparison can be exact.
            assert!(
                res.map.iter().zip(&ldr).all(|(h, l)| h >= l),
                "exposure {x}"
            );
            max_of_means = max_of_means.max(mean(&ldr));
            for (m, l) in per_pixel_max.iter_mut().zip(&ldr) {
                *m = m.max(*l);
            }
        }
        assert!(res.mean >= max_of_means);
        // Nothing else enters: the map is the maximum over exposures, pixel by pixel, and the
        // maximum is reached at different exposures in different places (else the mean would
        // equal the largest single-exposure mean).
        assert_eq!(res.map, per_pixel_max);
        assert!(res.mean > max_of_means);
        assert!(res.mean > 0.0 && res.mean < 1.0);
        assert!(res.map.iter().all(|&v| (0.0..=1.0).contains(&v)));
    }

    #[test]
    fn exposure_range_follows_the_reference() {
        let img = scene(32, 32);
        let e = exposure_range(&img).unwrap();
        // Doubling the image moves the whole range down by one stop, and keeps its length.
        let brighter = Image {
            pixels: img.pixels.iter().map(|&p| p * 2.0).collect(),
            ..img.clone()
        };
        let e2 = exposure_range(&brighter).unwrap();
        assert!(
            (e2.start - (e.start - 1.0)).abs() < 1e-4 && (e2.stop - (e.stop - 1.0)).abs() < 1e-4
        );
        assert_eq!(e.count, e2.count);
        assert_eq!(e.count, ((e.stop - e.start).ceil() as u32).max(2));
        assert_eq!((e.at(0), e.at(e.count - 1)), (e.start, e.stop));
        // Mostly black: the median is 0, the smallest lit luminance stands in.
        let mut dark = Image::new(10, 10);
        dark.pixels[3] = Vec3::splat(4.0);
        dark.pixels[4] = Vec3::splat(0.25);
        let e = exposure_range(&dark).unwrap();
        assert!((e.stop - e.start - 4.0).abs() < 1e-4, "{e:?}");
        assert!(exposure_range(&Image::new(4, 4)).is_none());
    }

    #[test]
    fn flip_is_not_symmetric_but_grows_with_the_difference() {
        let r = scene(40, 40);
        let small = noisy(&r, 0.05, 1);
        let large = noisy(&r, 0.4, 1);
        let f = |a: &Image, b: &Image| hdr_flip(a, b, DEFAULT_PPD).unwrap().mean;
        assert!(f(&r, &small) < f(&r, &large));
        // The reference sets the exposures: swapping the roles changes the value (here the
        // images differ in brightness, so their ranges differ).
        let dim = Image {
            pixels: r.pixels.iter().map(|&p| p * 0.5).collect(),
            ..r.clone()
        };
        let (ab, ba) = (f(&r, &dim), f(&dim, &r));
        assert!(ab > 0.0 && ba > 0.0);
        assert!((ab - ba).abs() > 1e-4, "{ab} {ba}");
        // LDR-FLIP alone is symmetric per pixel: every step compares the two images by a
        // symmetric distance after filtering each alike.
        let (x, y) = (noisy(&r, 0.2, 3), noisy(&r, 0.2, 4));
        let clamp = |i: &Image| Image {
            pixels: i.pixels.iter().map(|p| p.min(Vec3::ONE)).collect(),
            ..i.clone()
        };
        let (x, y) = (clamp(&x), clamp(&y));
        assert_eq!(
            ldr_flip(&x, &y, DEFAULT_PPD).unwrap(),
            ldr_flip(&y, &x, DEFAULT_PPD).unwrap()
        );
    }

    #[test]
    fn a_detail_missing_from_the_test_is_found_where_it_is_and_nowhere_else() {
        // A bright dot on grey, missing from the test. The error peaks at the dot and is
        // exactly 0 beyond the filters' reach: 10 pixels for the colour filters at 67 ppd
        // (ceil(3 sqrt(0.04 / (2 pi^2)) 67.02)) and 9 for the feature filters (ceil(3 * 0.041
        // * 67.02)), where both images are the same grey.
        let n = 41u32;
        let r = {
            let mut i = uniform(n, n, Vec3::splat(0.3));
            i.pixels[(20 * n + 20) as usize] = Vec3::splat(5.0);
            i
        };
        let t = uniform(n, n, Vec3::splat(0.3));
        let res = hdr_flip(&r, &t, DEFAULT_PPD).unwrap();
        let at = |x: u32, y: u32| res.map[(y * n + x) as usize];
        let peak = res.map.iter().copied().fold(0.0f32, f32::max);
        assert_eq!(at(20, 20), peak);
        assert!(peak > 0.1, "{peak}");
        for y in 0..n {
            for x in 0..n {
                if x.abs_diff(20).max(y.abs_diff(20)) > 10 {
                    assert_eq!(at(x, y), 0.0, "({x}, {y})");
                } else if x.abs_diff(20).max(y.abs_diff(20)) <= 1 {
                    assert!(at(x, y) > 0.0, "({x}, {y})");
                }
            }
        }
    }

    #[test]
    fn mismatched_sizes_and_bad_ppd_are_refused() {
        let (a, b) = (Image::new(4, 4), Image::new(4, 5));
        assert!(hdr_flip(&a, &b, DEFAULT_PPD).is_err());
        assert!(hdr_flip(&a, &a, 0.0).is_err());
        assert!(ldr_flip(&a, &a, f32::NAN).is_err());
    }

    #[test]
    fn magma_runs_dark_to_light() {
        let lum = |c: [u8; 3]| 0.2126 * c[0] as f32 + 0.7152 * c[1] as f32 + 0.0722 * c[2] as f32;
        let mut last = -1.0;
        for i in 0..=100 {
            let l = lum(magma(i as f32 / 100.0));
            assert!(l >= last, "at {i}");
            last = l;
        }
        assert_eq!(magma(-1.0), magma(0.0));
        assert_eq!(magma(f32::NAN), magma(0.0));
        assert_eq!(magma(2.0), [252, 253, 191]);
    }
}
