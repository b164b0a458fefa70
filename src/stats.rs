//! Counters gathered while rendering: rays by kind, guards that fired, phase timings, and the
//! process's peak memory. A leaf module, so materials and light transport can count without
//! importing the render loop; `render::statistics` turns the counters into the report.

use serde::{Deserialize, Serialize};
use std::ops::AddAssign;

/// Rays traced, by kind.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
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
    /// Shadow rays estimating light visibility `v(z)` at shooting time (`continue-occluded`).
    pub visibility: u64,
    /// Probe rays of the boundary-corrected kNN densities (`wis-step`).
    pub density: u64,
    /// Rays of the normalisations (`--normalize escape` samples, `object` walks).
    pub normalize: u64,
    /// Shadow rays measuring VPL importance for resampling (`vpl --oversample`).
    pub resample: u64,
    /// Closest-hit rays of Kollig-Keller compensation (`vpl --glimit G --compensate`).
    #[serde(default)]
    pub compensation: u64,
}

impl RayCounts {
    /// All rays.
    pub fn total(&self) -> u64 {
        self.camera
            + self.bounce
            + self.shadow_direct
            + self.shoot
            + self.shadow_vpl
            + self.visibility
            + self.normalize
            + self.density
            + self.resample
            + self.compensation
    }
}

impl AddAssign for RayCounts {
    fn add_assign(&mut self, o: RayCounts) {
        self.camera += o.camera;
        self.bounce += o.bounce;
        self.shadow_direct += o.shadow_direct;
        self.shoot += o.shoot;
        self.shadow_vpl += o.shadow_vpl;
        self.visibility += o.visibility;
        self.normalize += o.normalize;
        self.density += o.density;
        self.resample += o.resample;
        self.compensation += o.compensation;
    }
}

/// Internal guards that fired: places where a formula would have produced 0/0, a zero pdf or a
/// non-finite number, and the renderer took its defined fallback instead (docs/design.md
/// section 9).
/// On the shipped and stiff scenes these stay small; a regression shows up here first.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Guards {
    /// BSDF samples dropped because their pdf was not positive: a direction on a sharp Phong
    /// lobe whose `cos^n` underflowed, or one that rounding put on the horizon.
    pub zero_pdf: u64,
    /// BSDF samples dropped because their weight `f cos / pdf` was not finite.
    pub nonfinite_weight: u64,
    /// Weighted gather points with a VPL contribution but `D = 0` (nothing to normalise by).
    pub zero_denominator: u64,
    /// Path ratios `r_y` that were not finite (an overflow of the recurrence), stored as 0.
    pub nonfinite_ratio: u64,
    /// VPLs without a single-step density (no neighbour of agreeing normal), left out of
    /// `wis-step`'s numerator and denominator.
    pub no_density: u64,
}

impl Guards {
    /// All guards that fired.
    pub fn total(&self) -> u64 {
        self.zero_pdf
            + self.nonfinite_weight
            + self.zero_denominator
            + self.nonfinite_ratio
            + self.no_density
    }
}

impl AddAssign for Guards {
    fn add_assign(&mut self, o: Guards) {
        self.zero_pdf += o.zero_pdf;
        self.nonfinite_weight += o.nonfinite_weight;
        self.zero_denominator += o.zero_denominator;
        self.nonfinite_ratio += o.nonfinite_ratio;
        self.no_density += o.no_density;
    }
}

/// Per-thread counters, summed after each pass (in a fixed order, so sums are deterministic).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Counters {
    pub rays: RayCounts,
    /// Paths cut by the safety cap on path length.
    pub depth_cap: u64,
    /// Camera or gathering Dirac chains cut at their length limit.
    pub dirac_cap: u64,
    /// Compensation recursions cut at their depth limit (their share is lost, counted).
    #[serde(default)]
    pub compensation_cap: u64,
    /// VPL connections that shadow-ray roulette left untraced.
    #[serde(default)]
    pub roulette_skipped: u64,
    /// Samples whose value was not finite and was dropped (should stay 0).
    pub nonfinite: u64,
    /// Internal guards that fired.
    pub guards: Guards,
    /// VPLs shot (kept, where resampling thins them), over all passes.
    pub vpls: u64,
    /// Light paths those VPLs came from (per pass, the allocation's count), over all passes.
    #[serde(default)]
    pub light_paths: u64,
    /// Shading points that gathered with a denominator, and the sums of `D` and of the escaped
    /// share over them.
    pub gather_points: u64,
    pub density_sum: f64,
    pub escaped_sum: f64,
    /// Seconds spent per phase (wall time for shooting, density and normalisation; summed
    /// thread time for the per-pixel phases).
    pub seconds_shoot: f64,
    pub seconds_density: f64,
    pub seconds_normalize: f64,
    pub seconds_direct: f64,
    pub seconds_gather: f64,
    /// Seconds building light trees (wall time), and the passes that gathered through one.
    pub seconds_tree: f64,
    pub tree_passes: u64,
}

impl AddAssign for Counters {
    fn add_assign(&mut self, o: Counters) {
        self.rays += o.rays;
        self.depth_cap += o.depth_cap;
        self.dirac_cap += o.dirac_cap;
        self.compensation_cap += o.compensation_cap;
        self.roulette_skipped += o.roulette_skipped;
        self.nonfinite += o.nonfinite;
        self.guards += o.guards;
        self.vpls += o.vpls;
        self.light_paths += o.light_paths;
        self.gather_points += o.gather_points;
        self.density_sum += o.density_sum;
        self.escaped_sum += o.escaped_sum;
        self.seconds_shoot += o.seconds_shoot;
        self.seconds_density += o.seconds_density;
        self.seconds_normalize += o.seconds_normalize;
        self.seconds_direct += o.seconds_direct;
        self.seconds_gather += o.seconds_gather;
        self.seconds_tree += o.seconds_tree;
        self.tree_passes += o.tree_passes;
    }
}

/// Peak resident memory of the process in bytes (Linux), if known.
pub fn peak_memory() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}
