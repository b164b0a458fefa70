//! `wisp export`: a scene (TOML or Mitsuba XML) as a Mitsuba 3 scene.

use super::common::load;
use anyhow::Result;
use clap::Args;
use std::path::PathBuf;
use wisp::scene::export::{check_export_dir, export_mitsuba};

#[derive(Args, Clone)]
pub struct ExportArgs {
    /// A scene directory, its scene.toml, or a Mitsuba XML file.
    scene: PathBuf,
    /// The directory to write scene.xml and meshes/ into (created if missing).
    #[arg(long, value_name = "DIR")]
    mitsuba: PathBuf,
    /// Read a Mitsuba scene's unsupported parts approximately (with a warning for each).
    #[arg(long)]
    approximate: bool,
}

pub fn run(args: ExportArgs) -> Result<()> {
    check_export_dir(&args.mitsuba)?;
    let scene = load(Some(&args.scene), args.approximate)?;
    let (written, warnings) = export_mitsuba(&scene, &args.mitsuba)?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    say!(
        "wrote {} ({} meshes, {} triangles)",
        args.mitsuba.join("scene.xml").display(),
        written.len() - 1,
        scene.triangle_count()
    );
    Ok(())
}
