//! Checkpoints of a running render (`--checkpoint S`): where they go and when they are written.

use crate::film::Accumulator;
use crate::options::Shard;
use crate::render::shard::{write_checkpoint, Provenance};
use crate::render::{PassReport, RenderState};
use anyhow::{bail, Result};
use std::path::{Path, PathBuf};

/// Where the checkpoint of a render writing `image` goes: `OUT.checkpoint.exr` beside it.
pub fn checkpoint_path(image: &Path) -> PathBuf {
    let stem = image.file_stem().unwrap_or_default().to_string_lossy();
    image.with_file_name(format!("{stem}.checkpoint.exr"))
}

/// Writes a render's checkpoint every so many seconds (`--checkpoint S`).
#[derive(Clone, Debug)]
pub struct Checkpointer {
    pub path: PathBuf,
    every: f64,
    last: f64,
    /// The render's provenance; the passes it holds are set at each write.
    provenance: Provenance,
}

impl Checkpointer {
    /// Checkpoints to `path` every `every` seconds of a render with `provenance`.
    pub fn new(path: PathBuf, every: f64, provenance: Provenance) -> Checkpointer {
        Checkpointer {
            path,
            every,
            last: 0.0,
            provenance,
        }
    }

    /// After a pass: writes a checkpoint once `every` seconds have passed since the last.
    pub fn pass_done(&mut self, report: &PassReport) -> Result<()> {
        if report.seconds - self.last >= self.every {
            self.last = report.seconds;
            self.write(report.accumulator, report.state)?;
        }
        Ok(())
    }

    /// Writes the checkpoint of the film `acc` and state `state` now.
    pub fn write(&self, acc: &Accumulator, state: &RenderState) -> Result<()> {
        let shard: Shard = self.provenance.shard.parse().map_err(anyhow::Error::msg)?;
        let provenance = self
            .provenance
            .clone()
            .with_passes_done(shard, state.passes_done);
        write_checkpoint(acc, &provenance, state, &self.path)
    }

    /// Removes the checkpoint (the render it was for has completed).
    pub fn remove(&self) -> Result<()> {
        match std::fs::remove_file(&self.path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                bail!("{}: cannot remove the checkpoint: {e}", self.path.display())
            }
            _ => Ok(()),
        }
    }
}
