//! Every shipped reference against a short render of its scene, by a statistical test: a
//! reference that the current renderer no longer agrees with (stale, or of the wrong scene)
//! fails.
//!
//! The short render (a quarter of the reference's resolution, 64 independent passes: 4 camera
//! samples each of the path tracer, `--sampler independent` so that passes are independent)
//! and the reference are compared over 4 x 4 blocks: per block and channel
//! `z = (x - r) / sqrt(se_x^2 + se_r^2)`, with `se_x` from the spread of the block's 64 pass
//! means and `se_r` from the reference's recorded per-pixel standard error. Under agreement
//! each `z` is t-distributed with 63 degrees of freedom. The test fails when any `|z|`
//! exceeds [`MAX_Z`] or a scene's mean `z^2` exceeds [`MAX_MEAN_Z2`].
//!
//! Scenes lit through a gap have VPL references, and a short path-traced render of them is too
//! heavy-tailed for the test (the rare paths through the gap: its pass means are mostly low,
//! with a small spread), so their check renders the unbiased VPL sum (unclamped, with the
//! scene's oversampling) instead.

mod common;

use wisp::film::Image;
use wisp::options::{Method, Sampler, VplOptions};
use wisp::render::{render_observed, Observer, PassReport, RenderConfig};
use wisp::report::reference::ReferenceInfo;
use wisp::scene::Scene;

/// Blocks per side of the compared image.
const BLOCKS: u32 = 4;

/// Passes of the short render.
const PASSES: u32 = 64;

/// The largest `|z|` allowed: 624 values (13 scenes x 16 blocks x 3 channels) of a t
/// distribution with 63 degrees of freedom exceed it with a probability below 0.2% when every
/// reference agrees.
const MAX_Z: f64 = 4.8;

/// The largest mean `z^2` of a scene allowed: its 48 values have a mean of 1.03 under
/// agreement, but the three channels of a grey scene are nearly one value, so the mean has
/// about 16 degrees of freedom (standard deviation 0.36): 3 is more than five of them above.
const MAX_MEAN_Z2: f64 = 3.0;

/// Collects the image after every pass.
struct Passes(Vec<Image>);

impl Observer for Passes {
    fn pass_done(&mut self, report: &PassReport) -> Option<String> {
        self.0.push(report.accumulator.image());
        None
    }
}

/// The block means (per channel) of `image` over `BLOCKS x BLOCKS` equal blocks.
fn block_means(image: &Image) -> Vec<[f64; 3]> {
    let (bw, bh) = (image.width / BLOCKS, image.height / BLOCKS);
    let mut out = vec![[0.0; 3]; (BLOCKS * BLOCKS) as usize];
    for y in 0..BLOCKS * bh {
        for x in 0..BLOCKS * bw {
            let p = image.get(x, y);
            let b = &mut out[((y / bh) * BLOCKS + x / bw) as usize];
            for c in 0..3 {
                b[c] += p[c] as f64 / (bw * bh) as f64;
            }
        }
    }
    out
}

/// Per block and channel, the mean of the short render's passes and its standard error.
struct ShortRender {
    mean: Vec<[f64; 3]>,
    se: Vec<[f64; 3]>,
}

/// Renders the short check of `scene` (whose reference `info` describes) at `w x h`.
fn short_render(mut scene: Scene, info: &ReferenceInfo, w: u32, h: u32) -> ShortRender {
    scene.camera = scene.camera.with_resolution(w, h).unwrap();
    let config = match info.method.as_str() {
        "vpl" => RenderConfig {
            method: Method::Vpl,
            light_paths: info.light_paths.max(256),
            samples: 1,
            vpl: VplOptions {
                clamp: None,
                oversample: scene.defaults.oversample.unwrap_or(1),
                ..VplOptions::default()
            },
            ..RenderConfig::default()
        },
        _ => RenderConfig {
            method: Method::Pt,
            samples: 4,
            ..RenderConfig::default()
        },
    };
    let config = RenderConfig {
        passes: PASSES,
        sampler: Sampler::Independent,
        seed: 77,
        ..config
    };
    let mut passes = Passes(Vec::new());
    render_observed(&scene, &config, &mut passes).unwrap();
    // Pass k's own block means from the running means: (k + 1) m_k - k m_(k-1).
    let running: Vec<Vec<[f64; 3]>> = passes.0.iter().map(block_means).collect();
    let own = |k: usize, b: usize, c: usize| match k {
        0 => running[0][b][c],
        _ => (k + 1) as f64 * running[k][b][c] - k as f64 * running[k - 1][b][c],
    };
    let p = PASSES as f64;
    let blocks = running[0].len();
    let (mut mean, mut se) = (vec![[0.0; 3]; blocks], vec![[0.0; 3]; blocks]);
    for b in 0..blocks {
        for c in 0..3 {
            let values: Vec<f64> = (0..running.len()).map(|k| own(k, b, c)).collect();
            let m = values.iter().sum::<f64>() / p;
            let var = values.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (p - 1.0);
            mean[b][c] = m;
            se[b][c] = (var / p).sqrt();
        }
    }
    ShortRender { mean, se }
}

/// `(max |z|, mean z^2, where the max is)` of `short` against the reference `reference`
/// whose per-pixel standard error is `pixel_se`.
fn agreement(short: &ShortRender, reference: &Image, pixel_se: f64) -> (f64, f64, String) {
    let r = block_means(reference);
    let per_block = (reference.width / BLOCKS * reference.height / BLOCKS) as f64;
    let se_r = pixel_se / per_block.sqrt();
    let (mut worst, mut sum_sq, mut n) = (0.0f64, 0.0f64, 0.0f64);
    let mut worst_at = String::new();
    for (b, rb) in r.iter().enumerate() {
        for (c, &rc) in rb.iter().enumerate() {
            let (x, se_x) = (short.mean[b][c], short.se[b][c]);
            let se = (se_x * se_x + se_r * se_r).sqrt();
            if se == 0.0 {
                // Nothing but directly seen emission, or nothing at all: exact agreement.
                let exact = (x - rc).abs() <= 1e-6 * rc.abs().max(1e-6);
                let z = if exact { 0.0 } else { f64::INFINITY };
                worst = worst.max(z);
                continue;
            }
            let z = (x - rc) / se;
            if z.abs() > worst {
                worst = z.abs();
                worst_at = format!("block {b} channel {c}: {x:.5} against {rc:.5}");
            }
            sum_sq += z * z;
            n += 1.0;
        }
    }
    (worst, sum_sq / n.max(1.0), worst_at)
}

#[test]
fn every_reference_agrees_with_a_short_render() {
    let dirs: Vec<_> = common::shipped_scenes(false)
        .into_iter()
        .filter(|p| p.join("reference.exr").is_file())
        .collect();
    assert!(dirs.len() >= 10, "{dirs:?}");
    let mut failures = Vec::new();
    for dir in dirs {
        let name = dir.file_name().unwrap().to_string_lossy().into_owned();
        let info = common::reference_info(&name);
        let reference = Image::read_exr(&dir.join("reference.exr")).unwrap();
        let (w, h) = (reference.width / 4, reference.height / 4);
        let short = short_render(common::scene(&name), &info, w, h);
        let (worst, mean_sq, at) = agreement(&short, &reference, info.pixel_rms_standard_error);
        let made_by = match (info.version.as_str(), info.commit.as_str()) {
            ("", _) => "an unrecorded version".to_string(),
            (v, "") => format!("wisp {v}"),
            (v, c) => format!("wisp {v} at {c}"),
        };
        println!(
            "{name} ({} reference of {} passes by {made_by}): max |z| {worst:.2} ({at}), \
             mean z^2 {mean_sq:.2}",
            info.method, info.passes
        );
        if !(worst <= MAX_Z && mean_sq <= MAX_MEAN_Z2) {
            failures.push(format!(
                "{name}: max |z| {worst:.2} ({at}), mean z^2 {mean_sq:.2}"
            ));
        }
        // The test can tell: the same reference 3% too bright fails it.
        if name == "cornell-box" {
            let mut brighter = reference.clone();
            brighter.pixels.iter_mut().for_each(|p| *p *= 1.03);
            let (worst, mean_sq, _) = agreement(&short, &brighter, info.pixel_rms_standard_error);
            println!("{name}, reference x 1.03: max |z| {worst:.2}, mean z^2 {mean_sq:.2}");
            assert!(
                worst > MAX_Z && mean_sq > MAX_MEAN_Z2,
                "a wrong reference passes"
            );
        }
    }
    assert!(
        failures.is_empty(),
        "references that disagree: {failures:#?}"
    );
}
