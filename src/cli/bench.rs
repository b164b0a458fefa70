//! `wisp bench`: ray throughput on the same rays (raw Embree against the gather), as key=value.

#[cfg(feature = "embree")]
use super::common::load;
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;
use wisp::render::config::DEFAULT_LIGHT_PATHS;

#[derive(Args, Clone)]
pub struct BenchArgs {
    /// A scene directory, its scene.toml or a Mitsuba XML file (default: the built-in Cornell box).
    scene: Option<PathBuf>,
    /// Light paths of the benchmark's VPL set.
    #[arg(long, default_value_t = DEFAULT_LIGHT_PATHS)]
    light_paths: u32,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Receivers on a GRID x GRID raster.
    #[arg(long, default_value_t = 64)]
    grid: u32,
    /// Repetitions per timing (the fastest counts).
    #[arg(long, default_value_t = 3)]
    repeats: u32,
    /// Also measure render time against VPL count and resolution (tens of seconds).
    #[arg(long)]
    scaling: bool,
    /// Measure only the light tree's table: time per pass against VPL count, build against
    /// shooting, bytes per VPL (`--scaling` includes it).
    #[arg(long, conflicts_with = "scaling")]
    tree: bool,
}

#[cfg(not(feature = "embree"))]
pub fn run(_: BenchArgs) -> Result<()> {
    anyhow::bail!(
        "wisp bench measures against raw Embree, which this build leaves out: rebuild with the default features"
    )
}

#[cfg(feature = "embree")]
pub fn run(args: BenchArgs) -> Result<()> {
    use wisp::report::bench::BenchConfig;
    let scene = load(args.scene.as_deref(), false)?;
    let config = BenchConfig {
        light_paths: args.light_paths,
        threads: args.threads,
        grid: args.grid,
        repeats: args.repeats,
        scaling: args.scaling,
        tree_only: args.tree,
    };
    for (key, value) in wisp::report::bench::run(&scene, &config)? {
        say!("{key}={value}");
    }
    Ok(())
}
