//! Helpers the integration tests share: the shipped scenes, their references, one render call,
//! and the statistics of independent estimates. Each test file uses a part of it.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use wisp::film::Image;
use wisp::options::{Method, VplOptions};
use wisp::render::{render, RenderConfig, RenderOutput};
use wisp::report::reference::ReferenceInfo;
use wisp::scene::{load_scene, Scene};

/// `scenes/` of the repository.
pub fn scenes_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes")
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
