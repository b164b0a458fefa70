//! `wisp merge`: partial renders (`render --shard I/N`) into one image.

use anyhow::Result;
use clap::Args;
use std::path::PathBuf;
use wisp::report::output;

#[derive(Args, Clone)]
pub struct MergeArgs {
    /// Partial files written by `render --shard I/N`.
    #[arg(required = true)]
    parts: Vec<PathBuf>,
    /// Output EXR (a PNG preview is written beside it).
    #[arg(short, long)]
    output: PathBuf,
    /// Exposure of the PNG preview in stops.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true,
          value_parser = super::common::exposure)]
    exposure: f32,
    /// Merge even when shards or passes of the render are missing (saying which).
    #[arg(long)]
    allow_partial: bool,
}

pub fn run(args: MergeArgs) -> Result<()> {
    say!(
        "{}",
        output::merge(&args.parts, &args.output, args.exposure, args.allow_partial)?
    );
    Ok(())
}
