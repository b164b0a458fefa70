//! The `wisp` command line: one file per command, each with its arguments and its `run`;
//! [`common`] and [`vpl`] hold the options several commands share, [`choice`] the flags that
//! take the library's named options (the library itself needs no clap).
//!
//! `-h` lists the everyday flags; `--help` every flag, grouped under the [`heading`]s.

/// Prints a line to stdout, ignoring a closed pipe (`wisp render | head` must not panic); in
/// scope in every command's module below.
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

mod bench;
mod choice;
mod common;
mod compare;
mod export;
mod flip;
mod interrupt;
mod merge;
mod reference;
mod render;
mod vpl;

use anyhow::Result;
use clap::{ArgMatches, Parser, Subcommand};

pub use interrupt::EXIT_INTERRUPTED;

/// The headings `--help` groups the flags under (flags without one are listed first).
pub mod heading {
    pub const OUTPUT: &str = "Output";
    pub const TIME: &str = "Time and samples";
    pub const ERROR: &str = "Error measurement";
    pub const REMEDIES: &str = "VPL remedies";
    pub const WEIGHTING: &str = "Weighting";
    pub const TREES: &str = "Light trees";
    pub const BATCH: &str = "Batch and recovery";
    pub const ENGINE: &str = "Engine";
}

#[derive(Parser)]
#[command(
    name = "wisp",
    version,
    about = "Indirect photon mapping with weighted importance sampling, on Embree"
)]
pub struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Largest input file read (scene, mesh, MTL, texture), e.g. 64G.
    #[arg(long, global = true, value_name = "SIZE", value_parser = wisp::render::memory::parse_size,
          default_value = "16G", hide_short_help = true)]
    max_file_size: u64,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene (the built-in Cornell box when no scene is given).
    Render(render::RenderArgs),
    /// Render a converged path-traced reference into the scene's directory.
    Reference(reference::ReferenceArgs),
    /// Measure ray throughput on the same rays (raw Embree against the gather), print key=value.
    Bench(bench::BenchArgs),
    /// Merge partial renders (`render --shard I/N`) into one image.
    Merge(merge::MergeArgs),
    /// Run several methods with one time budget each against the scene's reference.
    Compare(compare::CompareArgs),
    /// HDR-FLIP of a test EXR against a reference EXR: print the mean (key=value), write the map.
    Flip(flip::FlipArgs),
    /// Write a scene (TOML or Mitsuba XML) as a Mitsuba 3 scene: DIR/scene.xml and its meshes.
    Export(export::ExportArgs),
}

/// How a command ended, when it did not fail.
pub enum Outcome {
    Done,
    /// A render ended by an interrupt (its outputs hold the passes done, if any).
    Interrupted,
}

/// Runs the command `cli` holds; `matches` are the ones it was parsed from (they tell which
/// flags were given on the command line).
pub fn run(cli: Cli, matches: &ArgMatches) -> Result<Outcome> {
    let done = |result: Result<()>| result.map(|()| Outcome::Done);
    wisp::input::set_max_file_size(cli.max_file_size);
    match cli.command {
        Some(Command::Render(args)) => render::run(args, matches.subcommand_matches("render")),
        Some(Command::Reference(args)) => done(reference::run(args)),
        Some(Command::Bench(args)) => done(bench::run(args)),
        Some(Command::Merge(args)) => done(merge::run(args)),
        Some(Command::Compare(args)) => done(compare::run(args)),
        Some(Command::Flip(args)) => done(flip::run(args)),
        Some(Command::Export(args)) => done(export::run(args)),
        None => render::run(render::RenderArgs::defaults(), None),
    }
}
