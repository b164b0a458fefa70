//! Where a render stands between two passes (`RenderState`), and a render to continue from it
//! (`Resume`, `--resume`).

use super::allocate;
use super::config::RenderConfig;
use super::statistics::PassMeans;
use crate::film::Accumulator;
use crate::stats::Counters;

/// Where a render stands between two passes: besides the film, everything its later passes
/// depend on, so that the film and this state resume it bit for bit (`--resume`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RenderState {
    /// Passes of the render's (or shard's) sequence done.
    pub passes_done: u32,
    /// The allocation of the next pass.
    pub allocation: allocate::Allocation,
    /// Camera samples per pixel drawn so far in each half (even and odd passes), for the
    /// Sobol numbering and the allocation model.
    pub half_samples: [u64; 2],
    /// Light paths of the passes done, for the allocation model.
    pub light_paths_done: f64,
    pub counters: Counters,
    pub pass_means: Vec<PassMeans>,
    /// Mean of `D` over the shading points of each pass (weighted methods).
    pub pass_density: Vec<f64>,
    /// The automatic allocations chosen (with `config.auto_allocate`).
    pub decisions: Vec<allocate::Decision>,
    /// Render seconds of the passes done.
    pub seconds: f64,
}

impl RenderState {
    /// The state before the first pass of a render with `config`.
    pub fn start(config: &RenderConfig) -> RenderState {
        let kind = allocate::Kind::of(config.method);
        let allocation = match config.auto_allocate {
            true => allocate::pilot(kind),
            false => allocate::Allocation {
                samples: config.samples,
                light_paths: config.light_paths,
            },
        };
        RenderState {
            passes_done: 0,
            allocation,
            half_samples: [0; 2],
            light_paths_done: 0.0,
            counters: Counters::default(),
            pass_means: Vec::new(),
            pass_density: Vec::new(),
            decisions: match config.auto_allocate {
                true => vec![allocate::Decision::pilot(allocation)],
                false => Vec::new(),
            },
            seconds: 0.0,
        }
    }
}

/// A render to continue: its film and its state after the passes done (`--resume`).
#[derive(Clone, Debug)]
pub struct Resume {
    pub accumulator: Accumulator,
    pub state: RenderState,
}
