//! Counters gathered while rendering, and the statistics report.

use serde::Serialize;
use std::collections::BTreeMap;
use std::ops::AddAssign;

/// Rays traced, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct RayCounts {
    /// Closest-hit rays from the camera (and through its Dirac chain).
    pub camera: u64,
    /// Closest-hit rays continuing a path after a BSDF sample.
    pub bounce: u64,
    /// Shadow rays of next-event estimation.
    pub shadow_direct: u64,
    /// Closest-hit rays of light paths (photon shooting).
    pub shoot: u64,
    /// Shadow rays from shading points to VPLs.
    pub shadow_vpl: u64,
}

impl RayCounts {
    /// All rays.
    pub fn total(&self) -> u64 {
        self.camera + self.bounce + self.shadow_direct + self.shoot + self.shadow_vpl
    }
}

impl AddAssign for RayCounts {
    fn add_assign(&mut self, o: RayCounts) {
        self.camera += o.camera;
        self.bounce += o.bounce;
        self.shadow_direct += o.shadow_direct;
        self.shoot += o.shoot;
        self.shadow_vpl += o.shadow_vpl;
    }
}

/// Per-thread counters, summed after each pass.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Counters {
    pub rays: RayCounts,
    /// Paths cut by the safety cap on path length.
    pub depth_cap: u64,
    /// Camera or gathering Dirac chains cut at their length limit.
    pub dirac_cap: u64,
    /// Samples whose value was not finite and was dropped (should stay 0).
    pub nonfinite: u64,
}

impl AddAssign for Counters {
    fn add_assign(&mut self, o: Counters) {
        self.rays += o.rays;
        self.depth_cap += o.depth_cap;
        self.dirac_cap += o.dirac_cap;
        self.nonfinite += o.nonfinite;
    }
}

/// What a render reports (`--stats FILE.json`).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Stats {
    pub scene: String,
    pub method: String,
    pub backend: String,
    pub width: u32,
    pub height: u32,
    pub passes: u32,
    pub seed: u64,
    pub threads: usize,
    pub triangles: usize,
    pub skipped_degenerate_triangles: usize,
    /// Seconds per phase (load, build, render, output, ...).
    pub phases: BTreeMap<String, f64>,
    pub rays: RayCounts,
    pub rays_per_second: f64,
    pub depth_cap_hits: u64,
    pub dirac_cap_hits: u64,
    pub nonfinite_samples: u64,
    /// Mean of the image per channel.
    pub image_mean: [f64; 3],
    /// Warnings worth a user's attention (no emitters, ...).
    pub warnings: Vec<String>,
}
