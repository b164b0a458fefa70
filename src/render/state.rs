//! Where a render stands between two passes (`RenderState`), and a render to continue from it
//! (`Resume`, `--resume`).

use super::allocate::{self, Allocation};
use crate::film::Accumulator;
use crate::options::Method;
use crate::stats::Counters;
use serde::Serialize;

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
    /// The state before the first pass of a render by `method` whose passes take `fixed`
    /// samples and light paths, or choose them (`auto_allocate`).
    pub fn start(method: Method, auto_allocate: bool, fixed: Allocation) -> RenderState {
        let allocation = match auto_allocate {
            true => allocate::pilot(allocate::Kind::of(method)),
            false => fixed,
        };
        RenderState {
            passes_done: 0,
            allocation,
            half_samples: [0; 2],
            light_paths_done: 0.0,
            counters: Counters::default(),
            pass_means: Vec::new(),
            pass_density: Vec::new(),
            decisions: match auto_allocate {
                true => vec![allocate::Decision::pilot(allocation)],
                false => Vec::new(),
            },
            seconds: 0.0,
        }
    }
}

/// Image means of one pass.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct PassMeans {
    /// The plainly averaged part (emission, direct light, caustics).
    pub plain: [f64; 3],
    /// The weighted part, each pixel divided by its own denominator of the pass.
    pub weighted: [f64; 3],
    /// VPLs the pass stored (0 for methods without VPLs).
    pub vpls: u64,
}

impl PassMeans {
    /// The whole image mean.
    pub fn total(&self) -> [f64; 3] {
        [0, 1, 2].map(|c| self.plain[c] + self.weighted[c])
    }
}

/// A render to continue: its film and its state after the passes done (`--resume`).
#[derive(Clone, Debug)]
pub struct Resume {
    pub accumulator: Accumulator,
    pub state: RenderState,
}
