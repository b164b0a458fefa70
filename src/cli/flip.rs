//! `wisp flip`: HDR-FLIP of a test EXR against a reference EXR.

use anyhow::Result;
use clap::Args;
use std::path::{Path, PathBuf};
use wisp::film::Image;
use wisp::report::flip::{self, FlipResult};
use wisp::report::output;

#[derive(Args, Clone)]
pub struct FlipArgs {
    /// The reference EXR (it sets the exposure range).
    reference: PathBuf,
    /// The EXR to measure against it.
    test: PathBuf,
    /// Write the FLIP map: a PNG in the magma colour map, or, for a name ending in .exr, the
    /// values themselves (in all three channels).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Pixels per degree of visual angle (default: FLIP's, a 3840-pixel monitor 0.7 m wide seen
    /// from 0.7 m).
    #[arg(long, default_value_t = flip::DEFAULT_PPD)]
    ppd: f32,
}

/// Prints the mean FLIP and the exposure range (key=value), and writes the map if asked.
pub fn run(args: FlipArgs) -> Result<()> {
    if let Some(o) = &args.output {
        output::check_writable(o, "output")?;
    }
    let reference = Image::read_exr(&args.reference)?;
    let test = Image::read_exr(&args.test)?;
    let result = flip::hdr_flip(&reference, &test, args.ppd)?;
    say!("mean_flip={:.6}", result.mean);
    say!("ppd={}", args.ppd);
    if let Some(e) = result.exposures {
        say!("start_exposure={:.6}", e.start);
        say!("stop_exposure={:.6}", e.stop);
        say!("exposures={}", e.count);
    }
    if let Some(o) = &args.output {
        write_map(&result, o)?;
        say!("wrote={}", o.display());
    }
    Ok(())
}

/// The FLIP map as an EXR of its values (for a name ending in .exr), else as a magma PNG.
fn write_map(result: &FlipResult, path: &Path) -> Result<()> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("exr"))
    {
        let map = Image {
            width: result.width,
            height: result.height,
            pixels: result.map.iter().map(|&v| glam::Vec3::splat(v)).collect(),
        };
        map.write_exr(path)?;
    } else {
        flip::write_map_png(result, path)?;
    }
    Ok(())
}
