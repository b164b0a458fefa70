//! Helpers the integration tests share: the shipped scenes, their references, one render call,
//! and the statistics of independent estimates. Each test file uses a part of it.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use wisp::film::Image;
use wisp::options::{Method, VplOptions};
use wisp::render::{render, render_with, PassMeans, RenderConfig, RenderOutput};
use wisp::report::reference::ReferenceInfo;
use wisp::scene::{load_scene, Scene};
use wisp::transport::classes::{ClassEstimator, PathClass};
use wisp::transport::estimator::Stateless;

/// Bitterli's public test scene files, relative to [`shared_scenes`].
pub const BITTERLI_FILES: [&str; 6] = [
    "bitterli-cornell-box/scene.xml",
    "bitterli-cornell-box/scene_v0.6.xml",
    "bitterli-veach-bidir/scene.xml",
    "bitterli-veach-ajar/scene.xml",
    "bitterli-living-room/scene.xml",
    "bitterli-living-room/scene_v3.xml",
];

/// The directory of the public test scenes beside the repository.
pub fn shared_scenes() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/scenes")
}

/// Runs the `wisp` binary with `args` in `dir`.
pub fn wisp(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_wisp"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("the binary runs")
}

/// `scenes/` of the repository.
pub fn scenes_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes")
}

/// Fewest shipped scene directories under `scenes/` and `scenes/stiff/` together: a listing
/// that finds fewer has lost them (and a test over "every scene" would pass over none).
pub const MIN_SHIPPED_SCENES: usize = 24;

/// The shipped scene directories (those with a `scene.toml`) under `scenes/` and, with
/// `stiff`, `scenes/stiff/`, sorted; panics if there are fewer than expected.
pub fn shipped_scenes(stiff: bool) -> Vec<PathBuf> {
    let mut roots = vec![scenes_root()];
    if stiff {
        roots.push(scenes_root().join("stiff"));
    }
    let mut dirs: Vec<PathBuf> = roots
        .iter()
        .flat_map(|root| std::fs::read_dir(root).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("scene.toml").is_file())
        .collect();
    dirs.sort();
    let least = if stiff {
        MIN_SHIPPED_SCENES
    } else {
        MIN_SHIPPED_SCENES - 10
    };
    assert!(
        dirs.len() >= least,
        "found {} shipped scenes, expected at least {least}: {dirs:?}",
        dirs.len()
    );
    dirs
}

/// The directory of a shipped scene (`"cornell-box"`, `"stiff/crease"`).
pub fn scene_dir(name: &str) -> PathBuf {
    scenes_root().join(name)
}

/// A shipped scene at its own resolution.
pub fn scene(name: &str) -> Scene {
    load_scene(&scene_dir(name)).unwrap_or_else(|e| panic!("{name}: {e:#}"))
}

/// A shipped scene rendered at `size x size` (same camera and field of view).
pub fn scene_at(name: &str, size: u32) -> Scene {
    let mut scene = scene(name);
    scene.camera = scene.camera.with_resolution(size, size).unwrap();
    scene
}

/// The description of a scene's reference (`reference.json`).
pub fn reference_info(name: &str) -> ReferenceInfo {
    let text = std::fs::read_to_string(scene_dir(name).join("reference.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// A scene's reference box-filtered to `size x size`.
pub fn reference_image(name: &str, size: u32) -> Image {
    Image::read_exr(&scene_dir(name).join("reference.exr"))
        .unwrap()
        .box_downsample(size, size)
        .unwrap()
}

/// What a test renders: the method, its budget and seed; everything else is the default.
#[derive(Clone, Debug)]
pub struct Run {
    pub method: Method,
    pub passes: u32,
    pub light_paths: u32,
    pub seed: u64,
    pub vpl: VplOptions,
}

impl Run {
    /// `passes` passes of `light_paths` light paths of `method`, seed 0, default options.
    pub fn new(method: Method, passes: u32, light_paths: u32) -> Run {
        Run {
            method,
            passes,
            light_paths,
            seed: 0,
            vpl: VplOptions::default(),
        }
    }

    /// The same run with seed `seed`.
    pub fn seed(self, seed: u64) -> Run {
        Run { seed, ..self }
    }

    /// The same run with the VPL options `vpl`.
    pub fn vpl(self, vpl: VplOptions) -> Run {
        Run { vpl, ..self }
    }

    /// The render configuration of this run.
    pub fn config(&self) -> RenderConfig {
        RenderConfig {
            method: self.method,
            passes: self.passes,
            light_paths: self.light_paths,
            seed: self.seed,
            vpl: self.vpl.clone(),
            ..RenderConfig::default()
        }
    }

    /// Renders `scene`.
    pub fn render(&self, scene: &Scene) -> RenderOutput {
        render(scene, &self.config()).unwrap_or_else(|e| panic!("{}: {e:#}", scene.name))
    }
}

/// Mean and standard error of independent estimates.
pub fn mean_and_standard_error(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// A mean per channel with its standard error.
#[derive(Clone, Copy, Debug)]
pub struct Estimate {
    pub mean: [f64; 3],
    pub se: [f64; 3],
}

/// The mean over passes of a per-pass image mean, with its standard error from the spread of
/// the passes (an overestimate where Sobol points stratify a half's passes: conservative).
pub fn over_passes(out: &RenderOutput, part: impl Fn(&PassMeans) -> [f64; 3]) -> Estimate {
    let mut e = Estimate {
        mean: [0.0; 3],
        se: [0.0; 3],
    };
    for c in 0..3 {
        let values: Vec<f64> = out.stats.pass_means.iter().map(|m| part(m)[c]).collect();
        (e.mean[c], e.se[c]) = mean_and_standard_error(&values);
    }
    e
}

/// The path-traced mean of the indirect class (paths with at least one bounce between the
/// light and the first non-Dirac vertex), the quantity the VPL part estimates.
pub fn pt_indirect(scene: &Scene, passes: u32) -> Estimate {
    let config = RenderConfig {
        method: Method::Pt,
        passes,
        seed: 99,
        ..RenderConfig::default()
    };
    let estimator = Stateless(ClassEstimator {
        only: Some(PathClass::Indirect),
    });
    let out = render_with(scene, &config, &estimator).unwrap();
    over_passes(&out, |m| m.plain)
}

/// Checks that the VPL part of `out` converges to `expected`: its mean within four combined
/// standard errors (plus 0.2% for the ratio estimators' bias at finite counts), and the test
/// able to tell, with a combined standard error below 1% (a bias of 4% would be four of them;
/// the unclamped sum's heavy tail makes a tighter bound cost minutes: 0.9% after 128 passes of
/// 1024 light paths at 32x32).
pub fn assert_indirect_converges(label: &str, out: &RenderOutput, expected: Estimate) {
    let got = over_passes(out, |m| m.weighted);
    let image = out.accumulator.indirect_image().mean();
    for (c, m) in image.into_iter().enumerate() {
        let se = got.se[c].hypot(expected.se[c]);
        let off = m - expected.mean[c];
        println!(
            "{label}, channel {c}: VPL part {m:.5} against {:.5} ({:+.2}%, standard error {:.2}%)",
            expected.mean[c],
            100.0 * off / expected.mean[c],
            100.0 * se / expected.mean[c]
        );
        assert!(
            off.abs() < 4.0 * se + 0.002 * expected.mean[c],
            "{label}: channel {c} off by {:.2}% ({:.1} standard errors)",
            100.0 * off / expected.mean[c],
            off.abs() / se
        );
        assert!(
            se < 0.01 * expected.mean[c],
            "{label}: the budget is too small (standard error {:.2}%)",
            100.0 * se / expected.mean[c]
        );
    }
}

/// Luminance of an RGB mean.
pub fn luminance(c: [f64; 3]) -> f64 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}
