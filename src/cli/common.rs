//! What every command that renders shares: the engine's options and loading the scene.

use super::choice::choice;
use super::heading;
use anyhow::Result;
use clap::Args;
use std::path::Path;
use wisp::accel::BackendKind;
use wisp::options::{LightSelection, Sampler, TileOrder};
use wisp::render::RenderConfig;
use wisp::scene::{builtin_cornell_box, load_scene_with, Scene};

/// Embree where it is compiled in.
const DEFAULT_BACKEND: &str = if cfg!(feature = "embree") {
    "embree"
} else {
    "obvhs"
};

/// Options shared by every command that renders.
#[derive(Args, Clone)]
pub struct CommonArgs {
    /// Do not show a progress bar.
    #[arg(long, help_heading = heading::OUTPUT)]
    pub quiet: bool,
    /// Random seed.
    #[arg(long, default_value_t = 0, help_heading = heading::ENGINE, hide_short_help = true)]
    pub seed: u64,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0, help_heading = heading::ENGINE)]
    pub threads: usize,
    /// Ray-tracing backend (embree, or obvhs with `--features obvhs`).
    #[arg(long, default_value = DEFAULT_BACKEND, help_heading = heading::ENGINE, hide_short_help = true)]
    pub backend: BackendKind,
    /// Order in which tiles are handed to the threads (the image does not depend on it).
    #[arg(long, value_parser = choice::<TileOrder>(), default_value = "scanline",
          help_heading = heading::ENGINE, hide_short_help = true)]
    pub tile_order: TileOrder,
    /// Where camera samples draw their first 2D samples from (independent: for ablations).
    #[arg(long, value_parser = choice::<Sampler>(), default_value = "sobol",
          help_heading = heading::ENGINE, hide_short_help = true)]
    pub sampler: Sampler,
    /// How next-event estimation picks an emitter: through a light tree by its importance at
    /// the shading point, or by power; auto: the tree from 64 emitters on.
    #[arg(long, value_parser = choice::<LightSelection>(), default_value = "auto",
          help_heading = heading::TREES, hide_short_help = true)]
    pub light_selection: LightSelection,
    /// Mitsuba XML: substitute what wisp cannot render exactly instead of refusing the scene.
    ///
    /// A warning names each substitution.
    #[arg(long)]
    pub approximate: bool,
}

impl CommonArgs {
    /// The render settings these options set; the rest are defaults.
    pub fn config(&self) -> RenderConfig {
        RenderConfig {
            seed: self.seed,
            threads: self.threads,
            backend: self.backend,
            tile_order: self.tile_order,
            sampler: self.sampler,
            light_selection: self.light_selection,
            progress: !self.quiet,
            ..RenderConfig::default()
        }
    }
}

/// The scene at `path`, or the built-in Cornell box; prints the approximations made.
pub fn load(path: Option<&Path>, approximate: bool) -> Result<Scene> {
    let Some(path) = path else {
        return builtin_cornell_box();
    };
    let (scene, warnings) = load_scene_with(path, approximate)?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    for n in &scene.notes {
        eprintln!("note: {n}");
    }
    Ok(scene)
}

/// The largest `--exposure`, in stops either way: the preview's scale `2^exposure` is then a
/// normal f32 (beyond, it is 0 or infinite and every pixel black or white).
pub const MAX_EXPOSURE: f32 = 126.0;

/// The value parser of `--exposure`: a finite number of stops within [`MAX_EXPOSURE`].
pub fn exposure(s: &str) -> std::result::Result<f32, String> {
    let e: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("'{s}' is not a number of stops"))?;
    if !e.is_finite() || e.abs() > f64::from(MAX_EXPOSURE) {
        return Err(format!(
            "{s} stops: the exposure must be a finite number of stops within \u{b1}{MAX_EXPOSURE} \
             (2^exposure scales the preview; beyond, every pixel is black or white)"
        ));
    }
    Ok(e as f32)
}
