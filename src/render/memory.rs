//! The memory a render will need, predicted before it starts, and the check against what the
//! machine has (`--max-memory`, else the kernel's `MemAvailable`).
//!
//! The model's constants are measured on this renderer (peak resident memory, `VmHWM`, at the
//! end of the render, before the outputs are written):
//! - a process floor of [`BASE_BYTES`] (binary, Embree device, thread stacks);
//! - [`SCENE_BYTES_PER_TRIANGLE`] for the loaded scene and its BVH at their peak (the loader's
//!   buffers, the triangle data, Embree's build);
//! - the film: the accumulator's two halves and one pass's samples per pixel;
//! - the VPLs of a pass at their size (shooting holds two waves of blocks besides the pass's
//!   set: one appended while the next is shot), plus [`KD_TREE_BYTES_PER_VPL`] for the kd-tree and densities of single-step
//!   weighting, [`RESAMPLE_BYTES_PER_VPL`] per shot VPL for resampling's importances and
//!   [`LIGHT_TREE_BYTES_PER_VPL`] for a light tree and its build.
//!
//! The VPLs per light path are measured on a pilot of [`PILOT_LIGHT_PATHS`] paths.

use super::allocate;
use super::config::RenderConfig;
use crate::film::Accumulator;
use crate::film::PixelSample;
use crate::stats::Counters;
use crate::transport::plan::Plan;
use crate::transport::shoot::{shoot, ShootSettings};
use crate::transport::Context;
use anyhow::{bail, Result};
use serde::Serialize;

/// Resident memory of a render that holds almost nothing (measured 11.7 to 12.2 MB).
pub const BASE_BYTES: u64 = 12 << 20;

/// Bytes per triangle of a loaded scene and its BVH (measured 181 on the 1.3M-triangle sphere).
pub const SCENE_BYTES_PER_TRIANGLE: u64 = 180;

/// The kd-tree and densities of `wis-step`, per VPL (measured 26 to 49 beyond the VPL).
pub const KD_TREE_BYTES_PER_VPL: f64 = 32.0;

/// Resampling (`--oversample`), per VPL shot: its importance and keep probability (measured 16).
pub const RESAMPLE_BYTES_PER_VPL: f64 = 16.0;

/// A light tree (`--gather tree`), per VPL: its groups of four nodes (192 bytes each, about 17
/// per VPL), its clusters' prefix sums (2) and the build's transient Morton keys, order,
/// luminances, ranges and reordered field, less the shadow-ray target the build drops (measured
/// 40 at the peak beyond the 54-byte record, 3.9M VPLs on the Cornell box; 43 at 966k; but 85
/// at 1.9M VPLs, a peak the model does not explain and misses by a quarter).
pub const LIGHT_TREE_BYTES_PER_VPL: f64 = 44.0;

/// What a VPL costs besides its record.
#[derive(Clone, Copy, Debug)]
pub struct VplExtras {
    pub kd_tree: bool,
    pub resample: bool,
    pub light_tree: bool,
    /// The share of the shot VPLs that resampling keeps (`1 / --oversample`): the kd-tree and
    /// the light tree are built over those only.
    pub kept: f64,
}

impl Default for VplExtras {
    fn default() -> Self {
        VplExtras {
            kd_tree: false,
            resample: false,
            light_tree: false,
            kept: 1.0,
        }
    }
}

/// Light paths shot to measure the VPLs per path.
pub const PILOT_LIGHT_PATHS: u32 = 1024;

/// A render's predicted peak memory, by part.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct MemoryPlan {
    pub base: u64,
    pub scene: u64,
    pub film: u64,
    pub vpls: u64,
    /// Light paths per pass the VPL part is for (shot, oversampling included).
    pub light_paths_shot: u64,
    /// VPLs per light path, from the pilot.
    pub vpls_per_path: f64,
    /// The limit it was checked against, and where the limit came from.
    pub limit: Option<u64>,
    /// Why the VPL part is for `light_paths_shot` light paths, for a refusal's message: the
    /// option (or the automatic allocation) that set them, and the method and its origin.
    #[serde(skip)]
    pub why: Why,
}

/// Where a plan's light paths and method came from (for [`check`]'s message).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Why {
    /// The render allocates its light paths itself (up to the allocation's largest).
    pub auto_allocate: bool,
    /// Where the fixed light paths came from ("--light-paths", "the scene's ...").
    pub light_paths_origin: &'static str,
    pub oversample: u32,
    pub method: &'static str,
    pub method_origin: &'static str,
}

impl MemoryPlan {
    /// The predicted peak.
    pub fn total(&self) -> u64 {
        self.base + self.scene + self.film + self.vpls
    }
}

/// What a render of `triangles` triangles at `pixels` pixels needs, shooting `light_paths_shot`
/// light paths per pass with `vpls_per_path` VPLs each of `vpl_bytes` plus `extras`.
pub fn predict(
    triangles: usize,
    pixels: usize,
    light_paths_shot: u64,
    vpls_per_path: f64,
    vpl_bytes: usize,
    extras: VplExtras,
) -> MemoryPlan {
    let extra = |on: bool, bytes: f64| if on { bytes } else { 0.0 };
    // Per shot VPL: its record and resampling's importance; per kept VPL: the trees.
    let per_vpl = vpl_bytes as f64
        + extra(extras.resample, RESAMPLE_BYTES_PER_VPL)
        + extras.kept
            * (extra(extras.kd_tree, KD_TREE_BYTES_PER_VPL)
                + extra(extras.light_tree, LIGHT_TREE_BYTES_PER_VPL));
    let film_per_pixel = Accumulator::bytes_per_pixel() + std::mem::size_of::<PixelSample>();
    MemoryPlan {
        base: BASE_BYTES,
        scene: triangles as u64 * SCENE_BYTES_PER_TRIANGLE,
        film: (pixels * film_per_pixel) as u64,
        vpls: (light_paths_shot as f64 * vpls_per_path * per_vpl) as u64,
        light_paths_shot,
        vpls_per_path,
        limit: None,
        why: Why::default(),
    }
}

/// The predicted peak memory of a render with `config` and `plan` on `ctx`: for a VPL
/// method, from a pilot of [`PILOT_LIGHT_PATHS`] light paths (on streams of their own, so the
/// render's random numbers are untouched) and the most light paths a pass may shoot (an automatic allocation's
/// largest, oversampling included).
pub fn predict_render(ctx: &Context, config: &RenderConfig, plan: &Plan) -> MemoryPlan {
    let (w, h) = (ctx.scene.camera.width, ctx.scene.camera.height);
    let (light_paths, vpls_per_path) = match plan.vpls {
        false => (0, 0.0),
        true => {
            let settings = ShootSettings {
                light_paths: PILOT_LIGHT_PATHS,
                fields: plan.vpl_fields,
                model: config.vpl.gather_model,
                visibility_rays: 0,
                targets: true,
            };
            let mut counters = Counters::default();
            let pilot = shoot(ctx, &settings, config.seed, u32::MAX, &mut counters);
            let per_pass = match config.auto_allocate {
                true => *allocate::LIGHT_PATHS.end(),
                false => config.light_paths,
            };
            let oversample = if plan.resample {
                config.vpl.oversample
            } else {
                1
            };
            (
                per_pass as u64 * oversample as u64,
                pilot.len() as f64 / PILOT_LIGHT_PATHS as f64,
            )
        }
    };
    // The largest pass, at one camera sample per pixel (where `--gather auto` takes the tree
    // soonest): count the tree if it would take it.
    let resample = plan.resample && config.vpl.oversample > 1;
    let kept = if resample {
        1.0 / config.vpl.oversample as f64
    } else {
        1.0
    };
    let vpls = light_paths as f64 * vpls_per_path * kept;
    let extras = VplExtras {
        kd_tree: plan.kd_tree,
        resample,
        light_tree: plan.vpls && config.vpl.gathers_through_tree(vpls),
        kept,
    };
    let why = Why {
        auto_allocate: config.auto_allocate,
        light_paths_origin: config.light_paths_origin,
        oversample: if plan.resample {
            config.vpl.oversample
        } else {
            1
        },
        method: config.method.name(),
        method_origin: config.method_origin,
    };
    MemoryPlan {
        why,
        ..predict(
            ctx.scene.triangle_count(),
            (w * h) as usize,
            light_paths,
            vpls_per_path,
            plan.vpl_bytes,
            extras,
        )
    }
}

/// The kernel's estimate of the memory available to a new allocation (`MemAvailable`).
pub fn available_memory() -> Option<u64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

/// `12.3 GiB`, `512 MiB`.
pub fn format_bytes(bytes: u64) -> String {
    let b = bytes as f64;
    if b >= (1u64 << 30) as f64 {
        format!("{:.1} GiB", b / (1u64 << 30) as f64)
    } else {
        format!("{:.0} MiB", b / (1u64 << 20) as f64)
    }
}

/// Parses a `--max-memory` size: bytes, or a number with K, M, G or T (powers of 1024).
pub fn parse_size(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let (number, unit) = match t.char_indices().find(|(_, c)| c.is_ascii_alphabetic()) {
        Some((i, _)) => (&t[..i], t[i..].to_ascii_uppercase()),
        None => (t, String::new()),
    };
    let scale: u64 = match unit.trim_end_matches("IB").trim_end_matches('B') {
        "" => 1,
        "K" => 1 << 10,
        "M" => 1 << 20,
        "G" => 1 << 30,
        "T" => 1 << 40,
        _ => return Err(format!("'{s}': expected a size such as 512M or 8G")),
    };
    match number.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok((v * scale as f64) as u64),
        _ => Err(format!(
            "'{s}': expected a positive size such as 512M or 8G"
        )),
    }
}

/// Refuses a render whose predicted peak exceeds `limit` (`from`: where the limit comes from),
/// naming what it needs, by part, and what to lower.
pub fn check(plan: &MemoryPlan, limit: u64, from: &str) -> Result<()> {
    let total = plan.total();
    if total <= limit {
        return Ok(());
    }
    let why = &plan.why;
    let mut advice = Vec::new();
    if plan.vpls > 0 && plan.light_paths_shot > 0 {
        let room = limit.saturating_sub(total - plan.vpls) as f64;
        let per_path = plan.vpls as f64 / plan.light_paths_shot as f64;
        let fit = (room / per_path).floor() as u64 / u64::from(why.oversample.max(1));
        advice.push(if why.auto_allocate {
            format!(
                "give --light-paths (and --samples-per-pass) to fix the passes: about {fit} \
                 light paths per pass fit"
            )
        } else if why.oversample > 1 {
            format!("lower --light-paths or --oversample: about {fit} light paths per pass fit")
        } else {
            format!("lower --light-paths: about {fit} light paths per pass fit")
        });
        if !why.method_origin.is_empty() && why.method_origin != "the command line" {
            advice.push("render with --method pt, which stores no VPLs".into());
        }
    }
    if plan.film > limit / 4 {
        advice.push("lower --resolution".into());
    }
    if advice.is_empty() {
        advice.push("raise --max-memory if the machine has more".into());
    }
    // Where the light paths came from: the user's option, the scene, or the allocation.
    let origin = if why.auto_allocate {
        "the most the automatic allocation may choose, as neither --light-paths nor \
         --samples-per-pass is given"
            .to_string()
    } else if why.light_paths_origin.is_empty() {
        String::new()
    } else {
        format!("from {}", why.light_paths_origin)
    };
    let origin = match (why.oversample > 1, origin.is_empty()) {
        (true, false) => format!(" ({origin}, times --oversample {})", why.oversample),
        (true, true) => format!(" (times --oversample {})", why.oversample),
        (false, false) => format!(" ({origin})"),
        (false, true) => String::new(),
    };
    let method = match (why.method, why.method_origin) {
        ("", _) => String::new(),
        (m, "") => format!("{m} "),
        (m, from) => format!("{m} (method from {from}) "),
    };
    bail!(
        "this {method}render needs about {} (VPLs {} for {} light paths per pass{origin} at \
         {:.2} VPLs each, film {}, scene {}, process {}), more than {} {from}; {}",
        format_bytes(total),
        format_bytes(plan.vpls),
        plan.light_paths_shot,
        plan.vpls_per_path,
        format_bytes(plan.film),
        format_bytes(plan.scene),
        format_bytes(plan.base),
        format_bytes(limit),
        advice.join(", or ")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_parse_with_binary_units() {
        assert_eq!(parse_size("512M"), Ok(512 << 20));
        assert_eq!(parse_size("8G"), Ok(8 << 30));
        assert_eq!(parse_size("1.5GiB"), Ok(3 << 29));
        assert_eq!(parse_size("4096"), Ok(4096));
        assert!(parse_size("0").is_err());
        assert!(parse_size("-1G").is_err());
        assert!(parse_size("8X").is_err());
        assert!(parse_size("lots").is_err());
    }

    #[test]
    fn the_prediction_adds_its_parts_and_the_check_names_what_to_lower() {
        let plan = predict(1000, 100, 1_000_000, 2.0, 54, VplExtras::default());
        assert_eq!(plan.scene, 180_000);
        assert_eq!(plan.vpls, 108_000_000);
        assert_eq!(plan.total(), plan.base + plan.scene + plan.film + plan.vpls);
        assert!(check(&plan, plan.total(), "allowed").is_ok());
        let err = check(&plan, plan.total() - 1, "allowed")
            .unwrap_err()
            .to_string();
        assert!(err.contains("--light-paths") && err.contains("light paths per pass fit"));
        // The trees are built over the VPLs resampling keeps.
        let kept = |kept| VplExtras {
            kd_tree: true,
            light_tree: true,
            kept,
            ..VplExtras::default()
        };
        let (all, some) = (
            predict(1000, 100, 1_000_000, 2.0, 54, kept(1.0)),
            predict(1000, 100, 1_000_000, 2.0, 54, kept(1.0 / 64.0)),
        );
        assert!(some.vpls < all.vpls && some.vpls > plan.vpls);
        // With the kd-tree, resampling or a light tree each VPL costs more.
        for extras in [
            VplExtras {
                kd_tree: true,
                ..VplExtras::default()
            },
            VplExtras {
                resample: true,
                ..VplExtras::default()
            },
            VplExtras {
                light_tree: true,
                ..VplExtras::default()
            },
        ] {
            assert!(predict(1000, 100, 1_000_000, 2.0, 54, extras).vpls > plan.vpls);
        }
    }
}
