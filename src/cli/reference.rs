//! `wisp reference`: a converged path-traced (or VPL) reference in the scene's directory.

use super::choice::choice;
use super::common::{load, CommonArgs};
use super::heading;
use super::vpl::VplArgs;
use anyhow::{Context, Result};
use clap::Args;
use std::path::PathBuf;
use wisp::options::Method;
use wisp::render::config::DEFAULT_LIGHT_PATHS;
use wisp::render::RenderConfig;
use wisp::report::output;

#[derive(Args, Clone)]
pub struct ReferenceArgs {
    /// A scene directory, its scene.toml or a Mitsuba XML file.
    scene: PathBuf,
    /// An unbiased method: pt, or vpl (far less noise at equal time on scenes lit through a
    /// gap).
    #[arg(long, value_parser = choice::<Method>(), default_value = "pt")]
    method: Method,
    /// Passes (each --samples-per-pass camera samples per pixel and, for vpl, --light-paths
    /// light paths).
    #[arg(long, default_value_t = 1024, help_heading = heading::TIME)]
    passes: u32,
    /// Time budget of the passes in seconds: the render stops after --passes passes or within
    /// about half a pass of the budget, whichever comes first (as for render --time).
    #[arg(long, help_heading = heading::TIME)]
    time: Option<f64>,
    /// Light paths per pass (vpl).
    #[arg(long, default_value_t = DEFAULT_LIGHT_PATHS, help_heading = heading::TIME)]
    light_paths: u32,
    /// Camera samples per pixel and pass.
    #[arg(long, default_value_t = 1, help_heading = heading::TIME)]
    samples_per_pass: u32,
    #[command(flatten)]
    vpl: VplArgs,
    #[command(flatten)]
    common: CommonArgs,
}

pub fn run(args: ReferenceArgs) -> Result<()> {
    let scene = load(Some(&args.scene), args.common.approximate)?;
    let config = RenderConfig {
        method: args.method,
        passes: args.passes,
        time: args.time,
        light_paths: args.light_paths,
        samples: args.samples_per_pass,
        vpl: args.vpl.options(),
        ..args.common.config()
    };
    let dir = output::scene_directory(&args.scene);
    let summary = wisp::report::reference::render_reference(&scene, &config, &dir)
        .with_context(|| format!("reference for {}", scene.source))?;
    say!("{summary}");
    Ok(())
}
