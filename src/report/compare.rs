//! `wisp compare`: several methods on one scene with one time budget each, K seeds each,
//! against the scene's reference. Writes one plot with every curve (and its spread over seeds),
//! the images side by side with false-colour relative-error maps beneath, and a Markdown and
//! JSON summary: relMSE at the budget, time to reach a given relMSE, spikes, the mean HDR-FLIP
//! of the final images (each method's FLIP map of its first seed beside them, `flip-<label>.png`),
//! and a bias estimate from the mean of the seeds (which only a biased method keeps away from the
//! reference as seeds are added).

use super::convergence::Recorder;
use super::flip::{hdr_flip, map_image, write_map_png, FlipResult, DEFAULT_PPD};
use super::metrics::errors;
use super::montage::{montage, relative_error_map, tone_map};
use super::page::{comparison_page, PageEntry};
use super::plot::{plot_relmse, Curve};
use crate::film::{write_atomically, Image};
use crate::options::{Method, VplOptions};
use crate::render::config::UNLIMITED_PASSES;
use crate::render::{render_observed, RenderConfig};
use crate::scene::Scene;
use anyhow::{bail, Result};
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// One row of the summary.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    pub method: String,
    pub seeds: u32,
    /// Mean, min and max over seeds of the relMSE at the end of the budget.
    pub relmse: f64,
    pub relmse_min: f64,
    pub relmse_max: f64,
    /// Mean passes done within the budget.
    pub passes: f64,
    /// Mean seconds to first reach the target relMSE (`None` if some seed never did).
    pub seconds_to_target: Option<f64>,
    /// Mean spike fraction (pixels above ten times the reference).
    pub spikes: f64,
    /// Mean over seeds of the mean HDR-FLIP of the final image against the reference.
    pub flip: f64,
    /// relMSE of the mean of the seeds' images.
    pub relmse_of_mean: f64,
    /// `relMSE(mean) - mean relMSE / K`: what noise cannot explain (the squared bias).
    pub bias_estimate: Option<f64>,
}

/// The outcome of a comparison.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    pub scene: String,
    pub seconds: f64,
    pub target_relmse: f64,
    pub rows: Vec<Row>,
}

/// One render of a comparison.
struct SeedRun {
    /// `(seconds, relMSE)` after every pass.
    curve: Vec<(f64, f64)>,
    image: Image,
    spikes: f64,
    /// HDR-FLIP of the final image against the reference.
    flip: FlipResult,
    passes: u32,
}

/// One configuration a comparison runs: a method, and VPL options of its own where it is not
/// run with the shared ones (`wisp compare --with "vpl --glimit 30 --compensate"`).
#[derive(Clone, Debug, PartialEq)]
pub struct Variant {
    /// How the summary, the plot and the montage name it.
    pub label: String,
    pub method: Method,
    /// Its own VPL options (`None`: the comparison's shared ones).
    pub vpl: Option<VplOptions>,
}

impl Variant {
    /// `method` with the shared options, named after it.
    pub fn of(method: Method) -> Variant {
        Variant {
            label: method.name().into(),
            method,
            vpl: None,
        }
    }
}

impl From<Method> for Variant {
    fn from(method: Method) -> Variant {
        Variant::of(method)
    }
}

/// What to compare.
#[derive(Clone, Debug)]
pub struct CompareConfig {
    pub methods: Vec<Variant>,
    /// Settings shared by every run (VPL options, light paths, threads, backend, first seed).
    pub base: RenderConfig,
    /// Time budget per run, seconds.
    pub seconds: f64,
    /// Seeds per method.
    pub seeds: u32,
    /// The relMSE whose reaching time is reported (default: the median final relMSE).
    pub target: Option<f64>,
}

/// Runs the comparison of `config` on `scene`, writing into `dir`.
pub fn compare(
    scene: &Scene,
    reference: &Image,
    config: &CompareConfig,
    dir: &Path,
) -> Result<Summary> {
    let (methods, base, seconds, seeds) =
        (&config.methods, &config.base, config.seconds, config.seeds);
    if methods.is_empty() || seeds == 0 {
        bail!("compare needs at least one method and one seed");
    }
    let run_config = |variant: &Variant, seed: u32| RenderConfig {
        method: variant.method,
        passes: UNLIMITED_PASSES,
        time: Some(seconds),
        seed: base.seed + seed as u64,
        vpl: variant.vpl.clone().unwrap_or_else(|| base.vpl.clone()),
        ..base.clone()
    };
    // Every run's settings are checked before the first one renders.
    for variant in methods {
        run_config(variant, 0).validate()?;
    }
    if !dir.is_dir() {
        std::fs::create_dir_all(dir)?;
    }
    let mut runs: Vec<(&str, Vec<SeedRun>)> = Vec::new();
    for variant in methods {
        let mut per_seed = Vec::new();
        for seed in 0..seeds {
            let mut recorder = Recorder::new(Some(reference));
            let out = render_observed(scene, &run_config(variant, seed), &mut recorder)?;
            let curve = recorder.relmse_curve();
            let spikes = errors(&out.image, reference).spikes;
            let flip = hdr_flip(reference, &out.image, DEFAULT_PPD)?;
            per_seed.push(SeedRun {
                curve,
                image: out.image,
                spikes,
                flip,
                passes: out.stats.passes,
            });
        }
        runs.push((&variant.label, per_seed));
    }

    let final_relmse = |c: &[(f64, f64)]| c.last().map_or(f64::INFINITY, |p| p.1);
    let target = config.target.unwrap_or_else(|| {
        let mut finals: Vec<f64> = runs
            .iter()
            .map(|(_, s)| s.iter().map(|r| final_relmse(&r.curve)).sum::<f64>() / s.len() as f64)
            .collect();
        finals.sort_by(f64::total_cmp);
        finals[finals.len() / 2]
    });

    let mut rows = Vec::new();
    let mut curves = Vec::new();
    for (method, per_seed) in &runs {
        let k = per_seed.len() as f64;
        let finals: Vec<f64> = per_seed.iter().map(|r| final_relmse(&r.curve)).collect();
        let mean = finals.iter().sum::<f64>() / k;
        let reach: Vec<Option<f64>> = per_seed
            .iter()
            .map(|r| r.curve.iter().find(|p| p.1 <= target).map(|p| p.0))
            .collect();
        let seconds_to_target = reach
            .iter()
            .copied()
            .collect::<Option<Vec<f64>>>()
            .map(|v| v.iter().sum::<f64>() / k);
        let mut mean_image = Image::new(reference.width, reference.height);
        for r in per_seed {
            for (m, p) in mean_image.pixels.iter_mut().zip(&r.image.pixels) {
                *m += *p / k as f32;
            }
        }
        let relmse_of_mean = errors(&mean_image, reference).relmse;
        rows.push(Row {
            method: method.to_string(),
            seeds: per_seed.len() as u32,
            relmse: mean,
            relmse_min: finals.iter().copied().fold(f64::INFINITY, f64::min),
            relmse_max: finals.iter().copied().fold(0.0, f64::max),
            passes: per_seed.iter().map(|r| r.passes as f64).sum::<f64>() / k,
            seconds_to_target,
            spikes: per_seed.iter().map(|r| r.spikes).sum::<f64>() / k,
            flip: per_seed.iter().map(|r| r.flip.mean).sum::<f64>() / k,
            relmse_of_mean,
            bias_estimate: (per_seed.len() > 1).then(|| (relmse_of_mean - mean / k).max(0.0)),
        });
        curves.push(seed_curve(
            method,
            per_seed.iter().map(|r| r.curve.as_slice()),
        ));
    }

    let title = format!("{}: relMSE against time, {} seed(s)", scene.name, seeds);
    plot_relmse(
        &curves,
        &title,
        &dir.join("convergence.png"),
        &dir.join("convergence.svg"),
    )?;
    let mut columns: Vec<(String, &Image, &Image)> =
        vec![("reference".into(), reference, reference)];
    for (method, per_seed) in &runs {
        columns.push((method.to_string(), &per_seed[0].image, reference));
    }
    montage(&columns, 0.0, 1.0, &dir.join("images.png"))?;
    for (method, per_seed) in &runs {
        write_map_png(&per_seed[0].flip, &dir.join(flip_map_name(method)))?;
    }

    let summary = Summary {
        scene: scene.name.clone(),
        seconds,
        target_relmse: target,
        rows,
    };
    write_page(dir, &summary, reference, &runs)?;
    let md = markdown(&summary);
    write_atomically(&dir.join("summary.md"), |tmp| Ok(std::fs::write(tmp, &md)?))?;
    let json = serde_json::to_string_pretty(&summary)?;
    write_atomically(&dir.join("summary.json"), |tmp| {
        Ok(std::fs::write(tmp, &json)?)
    })?;
    Ok(summary)
}

/// The file name of a method's FLIP map in a comparison's directory: `flip-<label>.png`, the
/// label's characters other than letters, digits, `.`, `_` and `-` replaced by `_` (a `--with`
/// label holds spaces and options).
pub fn flip_map_name(label: &str) -> String {
    let safe: String = label
        .chars()
        .map(|c| match c {
            'a'..='z' | 'A'..='Z' | '0'..='9' | '.' | '_' | '-' => c,
            _ => '_',
        })
        .collect();
    format!("flip-{safe}.png")
}

/// The mean curve of a method over seeds (geometric mean of relMSE on a common log-spaced time
/// grid) with the min-max band.
fn seed_curve<'a>(label: &str, seeds: impl Iterator<Item = &'a [(f64, f64)]>) -> Curve {
    let seeds: Vec<&[(f64, f64)]> = seeds.filter(|c| !c.is_empty()).collect();
    let start = seeds.iter().map(|c| c[0].0).fold(0.0, f64::max);
    let end = seeds
        .iter()
        .map(|c| c[c.len() - 1].0)
        .fold(f64::INFINITY, f64::min);
    let mut points = Vec::new();
    let mut band = Vec::new();
    if seeds.len() == 1 || !(end > start && start > 0.0) {
        points = seeds.first().map(|c| c.to_vec()).unwrap_or_default();
    } else {
        let n = 40;
        for i in 0..=n {
            let t = start * (end / start).powf(i as f64 / n as f64);
            let values: Vec<f64> = seeds.iter().map(|c| interpolate(c, t)).collect();
            let log_mean = values.iter().map(|v| v.ln()).sum::<f64>() / values.len() as f64;
            points.push((t, log_mean.exp()));
            let lo = values.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = values.iter().copied().fold(0.0, f64::max);
            band.push((t, lo, hi));
        }
    }
    Curve {
        label: label.to_string(),
        points,
        band: (!band.is_empty()).then_some(band),
    }
}

/// The relMSE of a curve at time `t`: the last record at or before `t` (a render's image only
/// changes when a pass ends).
fn interpolate(curve: &[(f64, f64)], t: f64) -> f64 {
    curve
        .iter()
        .take_while(|p| p.0 <= t)
        .last()
        .map_or(curve[0].1, |p| p.1)
}

/// Writes the comparison page, `index.html` (beside the plot, which it inlines).
fn write_page(
    dir: &Path,
    summary: &Summary,
    reference: &Image,
    runs: &[(&str, Vec<SeedRun>)],
) -> Result<()> {
    let mut entries = vec![PageEntry {
        label: "reference".into(),
        image: tone_map(reference, 0.0),
        error: None,
        flip: None,
    }];
    for (method, per_seed) in runs {
        let first = &per_seed[0];
        entries.push(PageEntry {
            label: method.to_string(),
            image: tone_map(&first.image, 0.0),
            error: Some(relative_error_map(&first.image, reference, 1.0)),
            flip: Some(map_image(&first.flip)),
        });
    }
    let plot = std::fs::read(dir.join("convergence.png")).ok();
    let rows = table_rows(summary);
    let page = comparison_page(
        &heading(summary),
        &entries,
        plot.as_deref(),
        &COLUMNS,
        &rows,
    )?;
    write_atomically(&dir.join("index.html"), |tmp| {
        Ok(std::fs::write(tmp, &page)?)
    })
}

/// The summary table's column names.
const COLUMNS: [&str; 8] = [
    "method",
    "relMSE at budget (min-max)",
    "passes",
    "time to target",
    "spikes",
    "HDR-FLIP",
    "relMSE of seed mean",
    "bias^2 estimate",
];

/// The summary table's rows, one per method, as text cells under [`COLUMNS`].
fn table_rows(s: &Summary) -> Vec<Vec<String>> {
    s.rows
        .iter()
        .map(|r| {
            let reach = r
                .seconds_to_target
                .map_or("not reached".into(), |t| format!("{t:.2} s"));
            let bias = r
                .bias_estimate
                .map_or("needs 2+ seeds".into(), |b| format!("{b:.2e}"));
            vec![
                r.method.clone(),
                format!(
                    "{:.2e} ({:.2e}-{:.2e})",
                    r.relmse, r.relmse_min, r.relmse_max
                ),
                format!("{:.0}", r.passes),
                reach,
                format!("{:.1e}", r.spikes),
                format!("{:.4}", r.flip),
                format!("{:.2e}", r.relmse_of_mean),
                bias,
            ]
        })
        .collect()
}

/// The summary's heading line.
fn heading(s: &Summary) -> String {
    format!(
        "{}, {} s per method, target relMSE {:.2e}",
        s.scene, s.seconds, s.target_relmse
    )
}

/// The summary as a Markdown table.
pub fn markdown(s: &Summary) -> String {
    let mut out = format!(
        "{}\n\n| {} |\n|{}\n",
        heading(s),
        COLUMNS.join(" | "),
        " --- |".to_string() + &" ---: |".repeat(COLUMNS.len() - 1)
    );
    for row in table_rows(s) {
        let _ = writeln!(out, "| {} |", row.join(" | "));
    }
    out
}
