//! The files a render writes, named and checked before it starts and written when it ends:
//! the EXR and its PNG preview (or a partial file for `merge`), with a reference the
//! convergence CSV, the JSON report and the relMSE plot, and the statistics JSON.
//!
//! Every file is written under a temporary name and renamed ([`write_atomically`]), and every
//! destination is checked before anything renders, so a bad path fails in a second, not after
//! the render, and never leaves a partial file.

use super::convergence::{write_csv, write_report, Recorder};
use super::flip::{hdr_flip, write_map_png, DEFAULT_PPD};
use super::metrics::errors;
use super::plot::{plot_relmse, Curve};
use crate::film::{preview_path, write_atomically, Image};
use crate::options::Shard;
use crate::render::shard::{write_partial, Provenance};
use crate::render::{RenderConfig, RenderOutput};
use crate::scene::Scene;
use anyhow::{bail, Result};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Where one `wisp render` writes.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderFiles {
    /// The EXR (or the partial file of a shard).
    pub image: PathBuf,
    /// The PNG preview beside it (not written for a shard).
    pub preview: PathBuf,
    /// The statistics JSON (`--stats`).
    pub stats: Option<PathBuf>,
    /// The shard this render is, if any.
    pub shard: Option<Shard>,
}

impl RenderFiles {
    /// Names the outputs of a render of the scene `scene_name`: `output`, else
    /// `<scene>.exr` (`<scene>.part-I-of-N.exr` for a shard) in the current directory. Fails
    /// if a destination cannot be written ([`check_writable`]), if two destinations are one
    /// file, or if one would overwrite `reference` or one of the scene's `inputs`.
    pub fn new(
        scene_name: &str,
        output: Option<&Path>,
        shard: Option<Shard>,
        stats: Option<&Path>,
        reference: Option<&Path>,
        inputs: &[PathBuf],
    ) -> Result<RenderFiles> {
        let image = output
            .map(Path::to_path_buf)
            .unwrap_or_else(|| match shard {
                Some(s) => {
                    PathBuf::from(format!("{scene_name}.part-{}-of-{}.exr", s.index, s.count))
                }
                None => PathBuf::from(format!("{scene_name}.exr")),
            });
        check_writable(&image, "output")?;
        let preview = preview_path(&image);
        if let Some(stats) = stats {
            check_writable(stats, "statistics file")?;
        }
        if let Some(r) = reference {
            if same_file(r, &image) || same_file(r, &preview) {
                bail!(
                    "the output {} would overwrite the reference {}",
                    image.display(),
                    r.display()
                );
            }
        }
        let files = RenderFiles {
            image,
            preview,
            stats: stats.map(Path::to_path_buf),
            shard,
        };
        let mut destinations = vec![(files.image.as_path(), "output")];
        if shard.is_none() {
            destinations.push((files.preview.as_path(), "PNG preview"));
        }
        if let Some(s) = &files.stats {
            destinations.push((s.as_path(), "statistics file"));
        }
        check_destinations(&destinations, inputs)?;
        Ok(files)
    }

    /// The error-against-time files beside the image: CSV, JSON report, PNG and SVG plot.
    pub fn convergence(&self) -> [PathBuf; 4] {
        [
            "convergence.csv",
            "report.json",
            "convergence.png",
            "convergence.svg",
        ]
        .map(|ext| self.image.with_extension(ext))
    }

    /// The HDR-FLIP map against the reference, beside the image: `OUT.flip.png`.
    pub fn flip_map(&self) -> PathBuf {
        self.image.with_extension("flip.png")
    }
}

/// Writes what a finished render produced and returns what to tell the user, line by line.
/// `recorder` holds the per-pass records (against its reference, if it has one); `exposure` is
/// the PNG preview's, in stops.
pub fn write_render(
    files: &RenderFiles,
    scene: &Scene,
    config: &RenderConfig,
    out: &mut RenderOutput,
    recorder: &Recorder,
    exposure: f32,
) -> Result<Vec<String>> {
    let t_out = Instant::now();
    let mut lines = Vec::new();
    let render_seconds = out.stats.phases.get("render").copied().unwrap_or(0.0);
    if let Some(shard) = files.shard {
        let provenance = Provenance::of(scene, config, shard, out.stats.passes);
        write_partial(&out.accumulator, &provenance, &files.image)?;
        lines.push(format!(
            "{}: shard {}/{}: {} passes in {render_seconds:.2} s; wrote the partial render {} \
             (combine with wisp merge)",
            scene.name,
            shard.index,
            shard.count,
            out.stats.passes,
            files.image.display()
        ));
    } else {
        out.image.write_exr(&files.image)?;
        out.image.write_png(&files.preview, exposure)?;
        let mean = out.stats.image_mean;
        // Say so when the planner's `--gather auto` (or the user) drew VPLs through the tree.
        let tree = match out.stats.tree_passes {
            0 => String::new(),
            n if n == out.stats.passes as u64 => format!(
                " (light tree, {} VPLs per camera sample)",
                config.vpl.tree_samples
            ),
            n => format!(" ({n} through the light tree)"),
        };
        lines.push(format!(
            "{}: {} x {}, {}, {} passes{tree} in {render_seconds:.2} s ({:.1} M rays/s); mean \
             RGB ({:.5}, {:.5}, {:.5})",
            scene.name,
            scene.camera.width,
            scene.camera.height,
            config.method.name(),
            out.stats.passes,
            out.stats.rays_per_second * 1e-6,
            mean[0],
            mean[1],
            mean[2]
        ));
        // FLIP of the final image only: it filters every pixel with some twenty taps per
        // direction at each of several exposures, many times the cost of the per-pass
        // metrics, too much to repeat after every pass of a long render.
        let flip = recorder
            .reference
            .map(|r| hdr_flip(r, &out.image, DEFAULT_PPD))
            .transpose()?;
        if let (Some(reference), Some(f)) = (recorder.reference, &flip) {
            let e = errors(&out.image, reference);
            lines.push(format!(
                "against the reference: relMSE {:.3e}, RMSE {:.3e}, MAPE {:.3e}, spikes {:.2e}, \
                 HDR-FLIP {:.4}",
                e.relmse, e.rmse, e.mape, e.spikes, f.mean
            ));
        }
        lines.push(format!(
            "wrote {} and {}",
            files.image.display(),
            files.preview.display()
        ));
        if let Some(flip) = &flip {
            let [csv, json, png, svg] = files.convergence();
            write_csv(&recorder.records, &csv)?;
            let summary = flip.summary(DEFAULT_PPD);
            write_report(config, &out.stats, &recorder.records, Some(&summary), &json)?;
            let map = files.flip_map();
            write_map_png(flip, &map)?;
            let curve = Curve {
                label: config.method.name().into(),
                points: recorder.relmse_curve(),
                band: None,
            };
            let title = format!(
                "{}: {} relMSE against time",
                scene.name,
                config.method.name()
            );
            plot_relmse(&[curve], &title, &png, &svg)?;
            lines.push(format!(
                "wrote {}, {}, {}, {} and {}",
                csv.display(),
                json.display(),
                png.display(),
                svg.display(),
                map.display()
            ));
        }
    }
    out.stats
        .phases
        .insert("output".into(), t_out.elapsed().as_secs_f64());
    if let Some(path) = &files.stats {
        write_json(path, &out.stats)?;
        lines.push(format!("wrote {}", path.display()));
    }
    Ok(lines)
}

/// Merges the partial renders `parts` into the image `output` (and its PNG preview at
/// `exposure` stops) and returns what to tell the user.
pub fn merge(
    parts: &[PathBuf],
    output: &Path,
    exposure: f32,
    allow_partial: bool,
) -> Result<String> {
    check_writable(output, "output")?;
    if let Some(p) = parts.iter().find(|p| same_file(p, output)) {
        bail!(
            "the output {} would overwrite the partial file {}",
            output.display(),
            p.display()
        );
    }
    let (acc, missing) = crate::render::shard::merge(parts, allow_partial)?;
    let image: Image = acc.image();
    let preview = preview_path(output);
    image.write_exr(output)?;
    image.write_png(&preview, exposure)?;
    Ok(format!(
        "merged {} partial renders ({} passes{}); wrote {} and {}",
        parts.len(),
        acc.passes(),
        missing.map(|m| format!(", {m}")).unwrap_or_default(),
        output.display(),
        preview.display()
    ))
}

/// Writes `value` as pretty JSON to `path`, atomically.
pub fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<()> {
    let json = serde_json::to_string_pretty(value)?;
    write_atomically(path, |tmp| Ok(std::fs::write(tmp, json)?))
}

/// The directory of a scene given as a directory or as its `scene.toml`.
pub fn scene_directory(scene: &Path) -> PathBuf {
    if scene.is_dir() {
        scene.to_path_buf()
    } else {
        scene.parent().map(Path::to_path_buf).unwrap_or_default()
    }
}

/// Fails early, before any rendering, when an output cannot be written.
pub fn check_writable(path: &Path, what: &str) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        bail!(
            "{what} {}: the directory {} does not exist",
            path.display(),
            dir.display()
        );
    }
    if path.is_dir() {
        bail!("{what} {} is a directory", path.display());
    }
    // The file is written under a temporary name and renamed over the destination: that
    // would replace a link, a device or a pipe by a regular file.
    if let Ok(meta) = std::fs::symlink_metadata(path) {
        if meta.file_type().is_symlink() {
            bail!(
                "{what} {} is a symbolic link: wisp would replace the link, not write its target (give the target's path)",
                path.display()
            );
        }
        if !meta.is_file() {
            bail!(
                "{what} {} is not a regular file (a device, a pipe or a socket)",
                path.display()
            );
        }
    }
    // Permission is found now, not after the render: create and remove a probe file.
    let probe = dir.join(format!(".wisp-probe.{}", std::process::id()));
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
        }
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => bail!(
            "{what} {}: cannot write in the directory {}: {e}",
            path.display(),
            dir.display()
        ),
    }
    Ok(())
}

/// Refuses destinations that are one file (`-o out.png` and its preview, `--stats` onto the
/// image) or that are an input of the render (its scene file, a mesh, a texture).
pub fn check_destinations(destinations: &[(&Path, &str)], inputs: &[PathBuf]) -> Result<()> {
    for (i, (a, what_a)) in destinations.iter().enumerate() {
        for (b, what_b) in &destinations[..i] {
            if same_destination(a, b) {
                bail!(
                    "the {what_a} and the {what_b} would both be {}: give them different names",
                    a.display()
                );
            }
        }
        if let Some(input) = inputs.iter().find(|input| same_destination(a, input)) {
            bail!(
                "the {what_a} {} is an input of the render ({}): it would be overwritten",
                a.display(),
                input.display()
            );
        }
    }
    Ok(())
}

/// Whether two paths name one file: by their canonical paths where both exist, else by
/// their absolute paths (so `out.png` and `./out.png` collide before either is written).
fn same_destination(a: &Path, b: &Path) -> bool {
    if let (Ok(a), Ok(b)) = (a.canonicalize(), b.canonicalize()) {
        return a == b;
    }
    let abs = |p: &Path| {
        std::path::absolute(p)
            .map(|p| p.components().collect::<PathBuf>())
            .unwrap_or_else(|_| p.to_path_buf())
    };
    abs(a) == abs(b)
}

/// Whether two paths name the same file (by their canonical paths where both exist).
pub fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_are_named_from_the_scene_and_shard() {
        let plain = RenderFiles::new("box", None, None, None, None, &[]).unwrap();
        assert_eq!(plain.image, PathBuf::from("box.exr"));
        assert_eq!(plain.preview, PathBuf::from("box.png"));
        let shard = Shard { index: 2, count: 5 };
        let part = RenderFiles::new("box", None, Some(shard), None, None, &[]).unwrap();
        assert_eq!(part.image, PathBuf::from("box.part-2-of-5.exr"));
        let [csv, json, ..] = plain.convergence();
        assert_eq!(
            (csv, json),
            ("box.convergence.csv".into(), "box.report.json".into())
        );
        assert_eq!(plain.flip_map(), PathBuf::from("box.flip.png"));
    }

    #[test]
    fn unwritable_destinations_and_the_reference_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("no/such/dir/out.exr");
        let e = RenderFiles::new("box", Some(&missing), None, None, None, &[]).unwrap_err();
        assert!(e.to_string().contains("does not exist"), "{e}");
        let reference = dir.path().join("ref.exr");
        std::fs::write(&reference, "x").unwrap();
        let e = RenderFiles::new("box", Some(&reference), None, None, Some(&reference), &[])
            .unwrap_err();
        assert!(
            e.to_string().contains("would overwrite the reference"),
            "{e}"
        );
        let stats_dir = dir.path().to_path_buf();
        let e = RenderFiles::new("box", None, None, Some(&stats_dir), None, &[]).unwrap_err();
        assert!(e.to_string().contains("is a directory"), "{e}");
    }
}
