//! Log-log plots of relMSE against seconds, one coloured line per method.
//!
//! [`plot_relmse`] writes the same chart twice: a PNG (drawn by `plotters` into an RGB buffer and
//! encoded with `image`) and an SVG (text as `<text>` elements in the `sans-serif` family). Both are
//! written atomically.
//!
//! Log axes cannot show zero or negative values: such points (and non-finite ones) are skipped,
//! and the axis ranges are chosen from the points that remain, with a margin. Values beyond
//! [`VALUE_LIMITS`] are drawn at those limits. Ticks are chosen here (`log_ticks`) rather than
//! by plotters, whose log axes crowd labels on short ranges and do not finish on very long ones.
//! Input with nothing drawable still gives a chart with empty axes, so a report never fails for
//! lack of data.

use super::{plot_error, register_font, FONT};
use crate::film::{write_atomically, write_png_atomically};
use anyhow::{anyhow, Result};
use plotters::backend::RGBPixel;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::ops::Range;
use std::path::Path;

/// Size of the chart in pixels (PNG) or user units (SVG).
pub const PLOT_SIZE: (u32, u32) = (900, 600);

/// One method's error curve.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Curve {
    /// Legend text; an empty label leaves the curve out of the legend.
    pub label: String,
    /// `(seconds, relMSE)` after each pass, in the order they are to be joined.
    pub points: Vec<(f64, f64)>,
    /// `(seconds, low, high)`: the spread over seeds, drawn as a shaded band behind the line.
    pub band: Option<Vec<(f64, f64, f64)>>,
}

/// Line colours, cycled: Okabe and Ito's palette for colour-blind readers (without its yellow,
/// which is unreadable on white), then black.
const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // bluish green
    RGBColor(204, 121, 167), // reddish purple
    RGBColor(230, 159, 0),   // orange
    RGBColor(86, 180, 233),  // sky blue
    RGBColor(0, 0, 0),       // black
];

/// The colour of the `i`-th curve.
fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

/// Values are clamped to this range before drawing, on both axes; the axes never extend more
/// than a factor 10 beyond it.
pub const VALUE_LIMITS: (f64, f64) = (1e-15, 1e15);

/// Curves with at most this many drawable points also get a marker at each point, so that a
/// curve of one point is visible at all and a sparse one can be read.
const MARKER_LIMIT: usize = 20;

/// Draws `curves` as relMSE against seconds on log-log axes, titled `title`, and writes the chart
/// as a PNG to `png` and as an SVG to `svg`.
///
/// Non-positive and non-finite values are skipped, and values beyond [`VALUE_LIMITS`] clamped to
/// them; a band point is skipped unless its seconds, low and high are all positive and finite.
/// Empty input gives empty axes. Errors come only from drawing or writing the files (e.g. a
/// missing directory). Each file is written atomically, so an error never leaves a partial file;
/// both are drawn before either is written, but the PNG is already in place if writing the SVG
/// then fails.
pub fn plot_relmse(curves: &[Curve], title: &str, png: &Path, svg: &Path) -> Result<()> {
    register_font()?;
    let prepared = prepare(curves);
    let (x_range, y_range) = ranges(&prepared);
    let (w, h) = PLOT_SIZE;

    let mut buffer = vec![0u8; w as usize * h as usize * 3];
    {
        let backend = BitMapBackend::<RGBPixel>::with_buffer_and_format(&mut buffer, (w, h))
            .map_err(plot_error)?;
        let root = backend.into_drawing_area();
        draw_chart(&root, &prepared, title, x_range.clone(), y_range.clone())?;
        root.present().map_err(plot_error)?;
    }
    let image = image::RgbImage::from_raw(w, h, buffer)
        .ok_or_else(|| anyhow!("plot buffer size mismatch"))?;

    let mut svg_text = String::new();
    {
        let root = SVGBackend::with_string(&mut svg_text, (w, h)).into_drawing_area();
        draw_chart(&root, &prepared, title, x_range, y_range)?;
        root.present().map_err(plot_error)?;
    }

    write_png_atomically(png, &image)?;
    write_atomically(svg, |tmp| {
        std::fs::write(tmp, svg_text.as_bytes()).map_err(|e| anyhow!("{e}"))
    })
}

/// A curve reduced to what a log-log chart can show.
struct Prepared<'a> {
    label: &'a str,
    points: Vec<(f64, f64)>,
    /// `(seconds, low, high)` sorted by seconds, with `low <= high`.
    band: Vec<(f64, f64, f64)>,
}

/// Whether `v` can be placed on a log axis.
fn loggable(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

/// `v` within [`VALUE_LIMITS`].
fn limit(v: f64) -> f64 {
    v.clamp(VALUE_LIMITS.0, VALUE_LIMITS.1)
}

fn prepare(curves: &[Curve]) -> Vec<Prepared<'_>> {
    curves
        .iter()
        .map(|c| {
            let points = c
                .points
                .iter()
                .copied()
                .filter(|&(x, y)| loggable(x) && loggable(y))
                .map(|(x, y)| (limit(x), limit(y)))
                .collect();
            let mut band: Vec<(f64, f64, f64)> = c
                .band
                .iter()
                .flatten()
                .copied()
                .filter(|&(x, lo, hi)| loggable(x) && loggable(lo) && loggable(hi))
                .map(|(x, lo, hi)| (limit(x), limit(lo.min(hi)), limit(lo.max(hi))))
                .collect();
            band.sort_by(|a, b| a.0.total_cmp(&b.0));
            Prepared {
                label: &c.label,
                points,
                band,
            }
        })
        .collect()
}

/// Axis ranges covering every drawable point and band value.
fn ranges(curves: &[Prepared]) -> (Range<f64>, Range<f64>) {
    let mut xs = Vec::new();
    let mut ys = Vec::new();
    for c in curves {
        for &(x, y) in &c.points {
            xs.push(x);
            ys.push(y);
        }
        for &(x, lo, hi) in &c.band {
            xs.push(x);
            ys.push(lo);
            ys.push(hi);
        }
    }
    (log_range(&xs, (0.1, 10.0)), log_range(&ys, (1e-3, 1.0)))
}

/// A range for a log axis over `values` (positive, within [`VALUE_LIMITS`]): their extent widened by 5% of its width
/// in log space (at least a factor 1.1) on each side, and widened to at least one decade around
/// its geometric centre so that the axis has labelled ticks. `empty` is used when there are no
/// values.
fn log_range(values: &[f64], empty: (f64, f64)) -> Range<f64> {
    let (min, max) = values
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    if !(min <= max) {
        return empty.0..empty.1;
    }
    let pad = (max / min).powf(0.05).max(1.1);
    let (mut lo, mut hi) = (min / pad, max * pad);
    if !(hi / lo >= 10.0) {
        let centre = (min * max).sqrt();
        lo = centre / 10f64.sqrt();
        hi = centre * 10f64.sqrt();
    }
    lo.max(VALUE_LIMITS.0 / 10.0)..hi.min(VALUE_LIMITS.1 * 10.0)
}

/// A tick label: plain decimals between 0.01 and 10^4 ("0.05", "2", "300"), otherwise a
/// mantissa and exponent with at most three significant digits ("1e-5", "2.5e6").
fn tick_label(v: f64) -> String {
    if !(v > 0.0) || !v.is_finite() {
        return format!("{v}");
    }
    let exponent = v.log10().floor();
    if (-2.0..4.0).contains(&exponent) {
        let decimals = (2.0 - exponent).max(0.0) as usize;
        let s = format!("{v:.decimals$}");
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s
        }
    } else {
        let s = format!("{v:.2e}");
        match s.split_once('e') {
            Some((mantissa, exp)) => {
                let mantissa = mantissa.trim_end_matches('0').trim_end_matches('.');
                format!("{mantissa}e{exp}")
            }
            None => s,
        }
    }
}

/// Tick positions for a log axis over `range` (which spans at least a decade): `(labelled,
/// light)`. Up to 2.5 decades, labels at 1, 2 and 5 times powers of ten; up to 10 decades, at
/// powers of ten; beyond, at every n-th power of ten so that there are at most 8 or so. Light
/// grid lines mark 1 to 9 times powers of ten, or the unlabelled powers of ten on wide axes.
fn log_ticks(range: &Range<f64>) -> (Vec<f64>, Vec<f64>) {
    let (lo, hi) = (range.start, range.end);
    let inside = |v: f64| v >= lo * (1.0 - 1e-9) && v <= hi * (1.0 + 1e-9);
    let decades = (hi / lo).log10();
    let (first, last) = (lo.log10().floor() as i32, hi.log10().ceil() as i32);
    let (mut bold, mut light) = (Vec::new(), Vec::new());
    for k in first..=last {
        let p = 10f64.powi(k);
        if decades <= 10.0 {
            let labelled: &[u32] = if decades <= 2.5 { &[1, 2, 5] } else { &[1] };
            for m in 1..=9u32 {
                let v = f64::from(m) * p;
                if !inside(v) {
                    continue;
                }
                if labelled.contains(&m) {
                    bold.push(v);
                } else {
                    light.push(v);
                }
            }
        } else if inside(p) {
            let step = (decades / 8.0).ceil() as i32;
            if k.rem_euclid(step) == 0 {
                bold.push(p);
            } else {
                light.push(p);
            }
        }
    }
    (bold, light)
}

/// Draws the whole chart on `root`; shared by the PNG and SVG outputs.
fn draw_chart<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    curves: &[Prepared],
    title: &str,
    x_range: Range<f64>,
    y_range: Range<f64>,
) -> Result<()> {
    root.fill(&WHITE).map_err(plot_error)?;
    let (x_bold, x_light) = log_ticks(&x_range);
    let (y_bold, y_light) = log_ticks(&y_range);
    let x_axis = x_range
        .log_scale()
        .with_key_points(x_bold)
        .with_light_points(x_light);
    let y_axis = y_range
        .log_scale()
        .with_key_points(y_bold)
        .with_light_points(y_light);
    let mut chart = ChartBuilder::on(root)
        .caption(title, (FONT, 24))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x_axis, y_axis)
        .map_err(plot_error)?;

    chart
        .configure_mesh()
        .x_desc("seconds")
        .y_desc("relMSE")
        .x_label_formatter(&|v| tick_label(*v))
        .y_label_formatter(&|v| tick_label(*v))
        .label_style((FONT, 14))
        .axis_desc_style((FONT, 16))
        .light_line_style(RGBColor(235, 235, 235))
        .bold_line_style(RGBColor(200, 200, 200))
        .draw()
        .map_err(plot_error)?;

    // Bands first, so that every line is drawn over every band.
    for (i, c) in curves.iter().enumerate() {
        if c.band.is_empty() {
            continue;
        }
        let outline: Vec<(f64, f64)> = c
            .band
            .iter()
            .map(|&(x, _, hi)| (x, hi))
            .chain(c.band.iter().rev().map(|&(x, lo, _)| (x, lo)))
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(
                outline,
                colour(i).mix(0.2).filled(),
            )))
            .map_err(plot_error)?;
    }

    let mut labelled = false;
    for (i, c) in curves.iter().enumerate() {
        let style = colour(i).stroke_width(2);
        let series = chart
            .draw_series(LineSeries::new(c.points.iter().copied(), style))
            .map_err(plot_error)?;
        if !c.label.is_empty() {
            labelled = true;
            series.label(c.label).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 24, y)], colour(i).stroke_width(2))
            });
        }
        if c.points.len() <= MARKER_LIMIT {
            chart
                .draw_series(
                    c.points
                        .iter()
                        .map(|&p| Circle::new(p, 3, colour(i).filled())),
                )
                .map_err(plot_error)?;
        }
    }

    if labelled {
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, 14))
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .draw()
            .map_err(plot_error)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curve(label: &str, points: Vec<(f64, f64)>) -> Curve {
        Curve {
            label: label.into(),
            points,
            band: None,
        }
    }

    /// Plots into a temporary directory and returns the decoded PNG and the SVG text.
    fn plot(curves: &[Curve], title: &str) -> (image::RgbImage, String) {
        let dir = tempfile::tempdir().unwrap();
        let (png, svg) = (dir.path().join("p.png"), dir.path().join("p.svg"));
        plot_relmse(curves, title, &png, &svg).unwrap();
        assert!(std::fs::metadata(&png).unwrap().len() > 0);
        assert!(std::fs::metadata(&svg).unwrap().len() > 0);
        let decoded = image::open(&png).unwrap().to_rgb8();
        let text = std::fs::read_to_string(&svg).unwrap();
        // Nothing but the two outputs is left behind (no temporary files).
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
        (decoded, text)
    }

    fn decaying(label: &str, scale: f64, seeds: bool) -> Curve {
        let points: Vec<(f64, f64)> = (1..=40)
            .map(|i| {
                let t = 0.25 * i as f64;
                (t, scale / t)
            })
            .collect();
        let band = seeds.then(|| points.iter().map(|&(t, e)| (t, e * 0.7, e * 1.4)).collect());
        Curve {
            label: label.into(),
            points,
            band,
        }
    }

    #[test]
    fn writes_png_and_svg_of_the_expected_size_with_text() {
        let curves = [
            decaying("pt", 0.5, true),
            decaying("wis photon map", 0.05, false),
        ];
        let (png, svg) = plot(&curves, "cornell: relMSE against time");
        assert_eq!(png.dimensions(), PLOT_SIZE);
        // Text is drawn: the title strip of the PNG has dark pixels (the frame and lines lie
        // below it), and the SVG names the title, the axes and the legend.
        let dark = (0..PLOT_SIZE.0)
            .flat_map(|x| (0..40).map(move |y| (x, y)))
            .filter(|&(x, y)| png.get_pixel(x, y).0.iter().all(|&c| c < 100))
            .count();
        assert!(dark > 50, "no title text in the PNG ({dark} dark pixels)");
        for text in [
            "cornell: relMSE against time",
            "seconds",
            "relMSE",
            "pt",
            "wis photon map",
        ] {
            assert!(svg.contains(text), "the SVG lacks {text:?}");
        }
        // Both line colours appear in the PNG.
        for c in [colour(0), colour(1)] {
            assert!(png.pixels().any(|p| p.0 == [c.0, c.1, c.2]));
        }
    }

    #[test]
    fn degenerate_input_does_not_panic() {
        let cases: Vec<Vec<Curve>> = vec![
            vec![],
            vec![curve("", vec![])],
            vec![curve("one point", vec![(1.0, 0.1)])],
            vec![curve("zeros", vec![(0.0, 0.0), (1.0, 0.0), (-1.0, -2.0)])],
            vec![curve(
                "non-finite",
                vec![(f64::NAN, 1.0), (1.0, f64::INFINITY), (2.0, 0.5)],
            )],
            vec![curve("flat", vec![(1.0, 0.1), (1.0, 0.1), (1.0, 0.1)])],
            vec![curve("huge span", vec![(1e-300, 1e-300), (1e300, 1e300)])],
            vec![Curve {
                label: "bad band".into(),
                points: vec![(1.0, 0.1), (2.0, 0.05)],
                band: Some(vec![(1.0, 0.0, 0.2), (2.0, 0.1, 0.02), (3.0, -1.0, -0.5)]),
            }],
            vec![Curve {
                label: "band only".into(),
                points: vec![],
                band: Some(vec![(1.0, 0.05, 0.2)]),
            }],
        ];
        for curves in cases {
            let (png, _) = plot(&curves, "");
            assert_eq!(png.dimensions(), PLOT_SIZE);
        }
        // Markup in labels is escaped in the SVG.
        let (_, svg) = plot(&[curve("a < b & c", vec![(1.0, 0.1)])], "<title>");
        assert!(svg.contains("a &lt; b &amp; c") && svg.contains("&lt;title&gt;"));
    }

    #[test]
    fn missing_directory_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("no/such");
        let r = plot_relmse(
            &[decaying("a", 1.0, false)],
            "t",
            &missing.join("p.png"),
            &missing.join("p.svg"),
        );
        assert!(r.is_err());
    }

    #[test]
    fn ranges_cover_the_data_with_a_margin() {
        let r = log_range(&[0.5, 20.0], (0.1, 10.0));
        assert!(r.start < 0.5 && r.end > 20.0);
        assert!(r.start > 0.05 && r.end < 200.0);
        // A single value gets a decade around it.
        let r = log_range(&[3.0], (0.1, 10.0));
        assert!(r.start < 3.0 && r.end > 3.0);
        assert!((r.end / r.start - 10.0).abs() < 1e-9);
        assert_eq!(log_range(&[], (0.1, 10.0)), 0.1..10.0);
    }

    #[test]
    fn ticks_are_readable_and_inside_the_range() {
        let (bold, light) = log_ticks(&(0.18..13.0));
        let labels: Vec<String> = bold.iter().map(|&v| tick_label(v)).collect();
        assert_eq!(labels, ["0.2", "0.5", "1", "2", "5", "10"]);
        assert_eq!(light.len(), 12);
        let (bold, _) = log_ticks(&(1e-7..1e-2));
        assert_eq!(bold.len(), 6);
        let (bold, light) = log_ticks(&(1e-16..1e16));
        assert!(bold.len() <= 9 && bold.len() + light.len() == 33);
        for range in [0.18..13.0, 1e-7..1e-2, 1e-16..1e16, 3.3..33.0] {
            let (bold, light) = log_ticks(&range);
            assert!(!bold.is_empty());
            for v in bold.into_iter().chain(light) {
                assert!(v >= range.start * 0.999 && v <= range.end * 1.001);
            }
        }
    }

    #[test]
    fn tick_labels_are_short() {
        assert_eq!(tick_label(1.0), "1");
        assert_eq!(tick_label(0.05), "0.05");
        assert_eq!(tick_label(300.0), "300");
        assert_eq!(tick_label(1e-5), "1e-5");
        assert_eq!(tick_label(2.5e6), "2.5e6");
        assert_eq!(tick_label(0.000_999_999_9), "1e-3");
    }
}
