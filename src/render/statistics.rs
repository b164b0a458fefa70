//! The statistics report of a render (`--stats FILE.json`), assembled once, when the render
//! ends, from the counters, the plan and the film ([`assemble`]).

use super::config::RenderConfig;
use super::state::PassMeans;
use crate::film::{Accumulator, PixelSample};
use crate::geometry::luminance;
use crate::options::{GatherModel, Method, Normalize};
use crate::scene::Scene;
use crate::stats::{peak_memory, Counters, Guards, RayCounts};
use crate::transport::plan::Plan;
use glam::Vec3;
use serde::Serialize;
use std::collections::BTreeMap;

/// What a render reports (`--stats FILE.json`).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Stats {
    pub scene: String,
    pub method: String,
    /// Why this method: the command line, the scene's `[render]` table, or the default.
    pub method_origin: String,
    /// The automatic choice's pilot, where it chose the method: every candidate's estimated
    /// error and work.
    pub choice: Option<super::candidates::Choice>,
    pub backend: String,
    /// Where camera samples drew their first 2D samples from (`--sampler`).
    pub sampler: crate::options::Sampler,
    pub width: u32,
    pub height: u32,
    pub passes: u32,
    pub seed: u64,
    pub threads: usize,
    pub triangles: usize,
    pub skipped_degenerate_triangles: usize,
    /// Sliver triangles (height below `scene::SLIVER_RATIO` of the longest edge) dropped at load time.
    pub skipped_sliver_triangles: usize,
    /// Exact duplicates of another triangle (same three vertices) dropped at load time.
    pub skipped_duplicate_triangles: usize,
    /// Seconds per phase (load, build, render, output, ...).
    pub phases: BTreeMap<String, f64>,
    pub rays: RayCounts,
    pub rays_per_second: f64,
    pub depth_cap_hits: u64,
    pub dirac_cap_hits: u64,
    /// Compensation recursions cut at their depth limit (`--compensate`).
    pub compensation_cap_hits: u64,
    /// VPL connections left untraced by shadow-ray roulette (`--shadow-roulette`).
    pub roulette_skipped: u64,
    /// Passes that drew their VPLs through a light tree (`--gather`).
    pub tree_passes: u64,
    pub nonfinite_samples: u64,
    /// Internal guards that fired (zero pdfs, zero denominators, non-finite ratios).
    pub guards: Guards,
    /// Mean of the image per channel.
    pub image_mean: [f64; 3],
    /// Warnings worth a user's attention (no emitters, ...).
    pub warnings: Vec<String>,
    /// What the planner decided, and what it left out.
    pub plan: Option<Plan>,
    /// Light paths per pass and VPLs stored per pass (mean).
    pub light_paths: u32,
    pub vpls_per_pass: f64,
    /// Image mean of the denominator `D` (before normalisation) over shading points (WIS).
    pub mean_density: Option<f64>,
    /// Mean share of gathering samples that escape the scene (WIS).
    pub escaped_share: Option<f64>,
    /// The image's relative bias that the weighted methods' measured coverage implies
    /// (docs/design.md 6.2a; `None` for the others).
    pub missing_mass_bias: Option<f64>,
    /// Mean of `D` over the shading points of each pass (WIS), for noise estimates.
    pub pass_density: Vec<f64>,
    /// Image means of each pass's samples (for unweighted methods: independent estimates).
    pub pass_means: Vec<PassMeans>,
    /// The automatic allocations the render chose, with the model's figures (`auto_allocate`).
    pub allocations: Vec<super::allocate::Decision>,
    /// Whether an interrupt (SIGINT, SIGTERM) ended the render before its budget: the image
    /// holds the passes done.
    pub interrupted: bool,
    /// The predicted peak memory, by part, and the limit it was checked against.
    pub memory: super::memory::MemoryPlan,
    /// Peak resident memory of the process when the render finished (Linux), bytes.
    pub peak_memory_bytes: Option<u64>,
    /// Bytes per VPL with the fields the plan keeps (VPL methods).
    pub vpl_bytes: Option<usize>,
}

impl PassMeans {
    /// Image means of one pass's samples (`direct` and `indirect / weight` per pixel).
    pub fn of(samples: &[PixelSample], vpls: u64) -> PassMeans {
        let mut m = PassMeans {
            vpls,
            ..PassMeans::default()
        };
        let n = samples.len().max(1) as f64;
        for s in samples {
            for c in 0..3 {
                m.plain[c] += s.direct[c] as f64 / n;
                if s.weight > 0.0 {
                    m.weighted[c] += s.indirect[c] as f64 / s.weight / n;
                }
            }
        }
        m
    }
}

/// Everything a finished render knows, for [`assemble`].
pub struct Finished<'a> {
    pub scene: &'a Scene,
    pub config: &'a RenderConfig,
    pub plan: Plan,
    pub threads: usize,
    /// Whether the scene has emitters (area or point lights).
    pub has_lights: bool,
    pub counters: Counters,
    pub accumulator: &'a Accumulator,
    pub pass_means: Vec<PassMeans>,
    pub pass_density: Vec<f64>,
    pub allocations: Vec<super::allocate::Decision>,
    pub interrupted: bool,
    pub memory: super::memory::MemoryPlan,
    pub build_seconds: f64,
    pub render_seconds: f64,
}

/// The statistics of a finished render, with its warnings.
pub fn assemble(f: Finished) -> Stats {
    let (scene, config, counters) = (f.scene, f.config, &f.counters);
    let uses_vpls = config.method.uses_vpls();
    let passes = f.accumulator.passes();
    let mut phases = BTreeMap::new();
    phases.insert("build".to_string(), f.build_seconds);
    phases.insert("render".to_string(), f.render_seconds);
    let vpls_per_pass = counters.vpls as f64 / passes.max(1) as f64;
    if uses_vpls {
        // Per-pixel phases are summed over threads; divide by the thread count for wall time.
        let t = f.threads as f64;
        for (name, seconds) in [
            ("shooting", counters.seconds_shoot),
            ("density", counters.seconds_density),
            ("normalize", counters.seconds_normalize),
            ("direct", counters.seconds_direct / t),
            ("gather", counters.seconds_gather / t),
            ("tree", counters.seconds_tree),
        ] {
            phases.insert(name.to_string(), seconds);
        }
    }
    let measured =
        |sum: f64| (counters.gather_points > 0).then(|| sum / counters.gather_points as f64);
    Stats {
        scene: scene.name.clone(),
        method: config.method.name().into(),
        method_origin: config.method_origin.into(),
        choice: config.choice.clone(),
        backend: format!("{:?}", config.backend).to_lowercase(),
        sampler: config.sampler,
        width: scene.camera.width,
        height: scene.camera.height,
        passes,
        seed: config.seed,
        threads: f.threads,
        triangles: scene.triangle_count(),
        skipped_degenerate_triangles: scene.skipped.degenerate,
        skipped_sliver_triangles: scene.skipped.sliver,
        skipped_duplicate_triangles: scene.skipped.duplicate,
        phases,
        rays: counters.rays,
        rays_per_second: counters.rays.total() as f64 / f.render_seconds.max(1e-9),
        depth_cap_hits: counters.depth_cap,
        dirac_cap_hits: counters.dirac_cap,
        compensation_cap_hits: counters.compensation_cap,
        roulette_skipped: counters.roulette_skipped,
        tree_passes: counters.tree_passes,
        nonfinite_samples: counters.nonfinite,
        guards: counters.guards,
        image_mean: f.accumulator.image().mean(),
        warnings: warnings(&f, vpls_per_pass),
        light_paths: if uses_vpls { config.light_paths } else { 0 },
        vpls_per_pass: if uses_vpls { vpls_per_pass } else { 0.0 },
        mean_density: measured(counters.density_sum),
        escaped_share: measured(counters.escaped_sum),
        missing_mass_bias: missing_mass_bias(&f),
        pass_density: f.pass_density,
        pass_means: f.pass_means,
        allocations: f.allocations,
        interrupted: f.interrupted,
        memory: f.memory,
        peak_memory_bytes: peak_memory(),
        vpl_bytes: uses_vpls.then_some(f.plan.vpl_bytes),
        plan: Some(f.plan),
    }
}

/// The implied missing-mass bias above which a weighted render warns, as a share of the image.
pub const MISSING_MASS_WARNING: f64 = 0.03;

/// The share of the gathering mass a weighted render's denominators cover: the mean of `D`
/// over shading points, plus the escaped share where `--normalize escape` adds it (`None`
/// for unweighted methods and for `--normalize object`, whose per-object division this mean
/// does not see).
fn coverage(f: &Finished) -> Option<f64> {
    let (c, config) = (&f.counters, f.config);
    if !config.method.is_weighted() || config.vpl.normalize == Normalize::Object {
        return None;
    }
    let points = (c.gather_points > 0).then_some(c.gather_points as f64)?;
    let escaped = if config.vpl.normalize == Normalize::Escape {
        c.escaped_sum
    } else {
        0.0
    };
    Some((c.density_sum + escaped) / points)
}

/// The image's relative bias that the measured coverage implies ([`implied_bias`]).
fn missing_mass_bias(f: &Finished) -> Option<f64> {
    let m = coverage(f)?;
    let lum = |c: [f64; 3]| luminance(Vec3::new(c[0] as f32, c[1] as f32, c[2] as f32)) as f64;
    let weighted = lum(f.accumulator.indirect_image().mean());
    let total = lum(f.accumulator.image().mean());
    Some(implied_bias(weighted, total, m))
}

/// The relative bias of an image of mean `total` whose weighted part of mean `weighted`
/// estimates `F / m` instead of `F` (`E[D] = m`, docs/design.md 6.2a): the excess is
/// `b = weighted (1 - m)`, against the true mean `total - b`; infinite when nearly all of the
/// image is excess. Where `m` varies over the image this is a first-order estimate.
pub fn implied_bias(weighted: f64, total: f64, m: f64) -> f64 {
    if !(total > 0.0) || !(m > 0.0) {
        return 0.0;
    }
    let excess = (weighted * (1.0 - m)).max(0.0);
    let truth = total - excess;
    if truth > 0.0 {
        excess / truth
    } else {
        f64::INFINITY
    }
}

/// "12% too bright", "about 15 times too bright".
fn too_bright(bias: f64) -> String {
    if bias < 1.0 {
        format!("{:.0}% too bright", 100.0 * bias)
    } else if bias.is_finite() {
        format!("about {:.0} times too bright", 1.0 + bias)
    } else {
        "many times too bright".into()
    }
}

/// A share as a percentage that a small share does not round to 0: "12%", "0.031%".
fn share(x: f64) -> String {
    let percent = 100.0 * x;
    if percent >= 1.0 || percent <= 0.0 {
        format!("{percent:.0}%")
    } else {
        // Two significant digits.
        let digits = (1.0 - percent.log10().floor()).clamp(1.0, 12.0) as usize;
        format!("{percent:.digits$}%")
    }
}

/// What a user should hear about this render.
fn warnings(f: &Finished, vpls_per_pass: f64) -> Vec<String> {
    let (scene, config) = (f.scene, f.config);
    let mut out = Vec::new();
    if !f.has_lights && !config.method.is_debug_view() {
        out.push(format!(
            "{}: the scene has no emitters: the image is black",
            scene.name
        ));
    }
    if config.method == Method::WisPath
        && config.vpl.gather_model == GatherModel::NoRr
        && !scene.point_lights.is_empty()
    {
        out.push(format!(
            "{}: wis-path --gather-model no-rr cannot weight light from point lights (a \
             BSDF-sampled walk never hits one): that indirect light gets D = 0 and is lost \
             (counted as zero_denominator); use rr-connect",
            scene.name
        ));
    }
    if let Some(bias) = missing_mass_bias(f) {
        if bias > MISSING_MASS_WARNING {
            out.push(format!(
                "{}: {}'s denominators cover only {:.0}% of the gathering mass (mean D{}): the \
                 image is likely {} (docs/design.md 6.2a); vpl --glimit 30 --compensate is \
                 unbiased{}",
                scene.name,
                config.method.name(),
                100.0 * coverage(f).unwrap_or(0.0),
                if config.vpl.normalize == Normalize::Escape {
                    " plus the escaped share"
                } else {
                    ""
                },
                too_bright(bias),
                if config.method == Method::WisHybrid {
                    ""
                } else {
                    ", and wis-hybrid confines this bias to the singular part"
                }
            ));
        }
    }
    // Non-finite samples are dropped (counted as zero): an image missing them is darker than
    // the scene, by as much as they would have added.
    let nonfinite = f.counters.nonfinite;
    if nonfinite > 0 {
        let samples = f.counters.rays.camera.max(nonfinite);
        out.push(format!(
            "{}: {nonfinite} of {samples} camera samples ({}) were not finite and were dropped \
             (counted as zero): the image lacks their light; an emission near f32's largest \
             value overflows in the estimator",
            scene.name,
            share(nonfinite as f64 / samples as f64)
        ));
    }
    // Fewer VPLs than light paths: most light paths never reach the scene (a light far larger
    // than the scene, or one facing away from it). Against the light paths the passes shot,
    // which the automatic allocation may set below `--light-paths`.
    let passes = f.accumulator.passes().max(1) as f64;
    let light_paths = f.counters.light_paths as f64 / passes;
    if config.method.uses_vpls() && f.has_lights && vpls_per_pass < 0.1 * light_paths {
        out.push(format!(
            "{}: only {:.1} VPLs per pass of {:.0} light paths: most of the light never \
             reaches the scene, so the VPL methods have little to gather; pt does not \
             depend on it",
            scene.name, vpls_per_pass, light_paths
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::{implied_bias, share, too_bright};

    #[test]
    fn a_small_share_keeps_two_significant_digits() {
        assert_eq!(share(0.12), "12%");
        assert_eq!(share(0.00031), "0.031%");
        assert_eq!(share(0.005), "0.50%");
        assert_eq!(share(1e-9), "0.00000010%");
    }

    /// A weighted part of half the image estimating `F / m` with `m = 0.8` has an excess of
    /// `0.5 * 0.2 = 0.1` over a true image of 0.9; an image all weighted with `m = 0.1` is ten
    /// times too bright; full coverage, an empty image or no coverage imply nothing.
    #[test]
    fn the_implied_bias_is_the_excess_of_the_missing_mass_over_the_truth() {
        assert!((implied_bias(0.5, 1.0, 0.8) - 0.1 / 0.9).abs() < 1e-12);
        assert!((implied_bias(1.0, 1.0, 0.1) - 9.0).abs() < 1e-12);
        assert_eq!(implied_bias(0.5, 1.0, 1.0), 0.0);
        assert_eq!(implied_bias(0.5, 1.0, 1.2), 0.0);
        assert_eq!(implied_bias(0.5, 0.0, 0.5), 0.0);
        assert_eq!(implied_bias(0.5, 1.0, 0.0), 0.0);
        assert_eq!(too_bright(0.12), "12% too bright");
        assert_eq!(too_bright(9.0), "about 10 times too bright");
    }
}
