//! The automatic method choice of a scene that names no method (a user's Mitsuba file, an OBJ
//! scene without a `[render]` table): a short pilot of each candidate configuration on a small
//! copy of the camera, judged by its error per unit of work; the render then goes on with the
//! winner (docs/design.md section 11).
//!
//! Each candidate renders two independent pilot images (different seeds) of [`PILOT_PASSES`]
//! passes. The relMSE of one image is estimated from their difference: for independent
//! unbiased images `E[relMSE(A, B)] = 2 relMSE(A)`, so `e = relMSE(A, B) / 2`. Its cost is the
//! work it did, counted in rays as the allocation counts them, the rays per pixel projected to
//! the render's camera ([`Work`]). A VPL method's error splits into its plain part, falling
//! with camera samples, and its VPL part, falling with light paths (the shares the half
//! buffers measure, [`super::allocate`]); the render will balance the two, so a candidate is
//! judged by the error times work of its best balance ([`error_work`]), which for an unbiased
//! method does not depend on how long the pilot ran. The smallest wins. Images and ray counts depend on the seed alone, not on the threads
//! or on the machine's load, so the choice is deterministic.
//!
//! The difference of two pilots sees a heavy-tailed estimator's spikes only where one of them
//! has one, and under-states its error (for unclamped VPL sums the half-buffer estimate is
//! about two times optimistic): the candidates are therefore the path tracer, the bounded and
//! compensated VPL sum with and without resampling (bounded contributions, unbiased), and
//! single-step weighting, whose ratio bounds every contribution by its own density.

use super::allocate::CAMERA_RAY_COST;
use super::candidates::{candidates, Candidate, Choice, Trial};
use super::config::RenderConfig;
use super::statistics::MISSING_MASS_WARNING;
use super::{render, RenderOutput};
use crate::film::{Image, RELMSE_EPSILON};
use crate::options::VplOptions;
use crate::scene::Scene;
use crate::stats::RayCounts;
use anyhow::Result;
use std::time::Instant;

/// Passes of each pilot image, allocated as a render allocates its first passes
/// ([`super::allocate`]).
pub const PILOT_PASSES: u32 = 4;

/// The longer side of the pilot's camera, in pixels.
pub const PILOT_SIZE: u32 = 64;

/// Camera samples per pass of the path tracer's pilot.
pub const PILOT_PT_SAMPLES: u32 = 4;

/// `mean((a - b)^2 / (m^2 + eps))` over pixels and channels, `m = (a + b) / 2`: the relMSE of
/// two independent images of the same expectation against each other (twice either's own).
pub fn relmse_between(a: &Image, b: &Image) -> f64 {
    let mut sum = 0.0;
    for (x, y) in a.pixels.iter().zip(&b.pixels) {
        for c in 0..3 {
            let (x, y) = (x[c] as f64, y[c] as f64);
            let m = 0.5 * (x + y);
            sum += (x - y) * (x - y) / (m * m + RELMSE_EPSILON);
        }
    }
    sum / (3 * a.pixels.len()).max(1) as f64
}

/// The work of a render at `scale` times its pixels, in the allocation's ray units
/// ([`super::allocate`]: a closest-hit ray [`CAMERA_RAY_COST`], a shadow ray 1): the camera
/// side's rays per camera sample and the gathers' per light path scale with the pixels, the
/// light paths' own rays (shooting, resampling, densities, visibility) do not.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Work {
    /// Camera-side work per camera sample per pixel (`a`), and per light path (`b`).
    pub per_sample: f64,
    pub per_light_path: f64,
    /// The whole pilot's.
    pub total: f64,
}

impl Work {
    /// The work of `rays`, traced for `samples` camera samples per pixel and `light_paths`
    /// light paths in all, projected to `scale` times the pixels.
    pub fn of(rays: &RayCounts, samples: f64, light_paths: f64, scale: f64) -> Work {
        let camera = CAMERA_RAY_COST
            * (rays.camera + rays.bounce + rays.compensation + rays.normalize) as f64
            + rays.shadow_direct as f64 * CAMERA_RAY_COST;
        let gather = rays.shadow_vpl as f64;
        let shooting = CAMERA_RAY_COST * (rays.shoot + rays.density) as f64
            + (rays.visibility + rays.resample) as f64;
        let total = (camera + gather) * scale + shooting;
        Work {
            per_sample: camera * scale / samples.max(1.0),
            per_light_path: (gather * scale + shooting) / light_paths.max(1.0),
            total,
        }
    }
}

/// The error times work of the best allocation of a candidate whose pilot image has relMSE
/// `e` after `samples` camera samples per pixel and `light_paths` light paths, the plain part
/// carrying the share `plain` of it: with `relMSE = v_d / S + k_i / L` and work
/// `a S + b L`, the best ratio of `L` to `S` leaves `(sqrt(v_d a) + sqrt(k_i b))^2` per unit
/// of work (`v_d a` for a method without VPLs).
pub fn error_work(e: f64, plain: f64, samples: f64, light_paths: f64, work: &Work) -> f64 {
    let v_d = e * plain * samples;
    let k_i = e * (1.0 - plain) * light_paths;
    ((v_d * work.per_sample).sqrt() + (k_i * work.per_light_path).sqrt()).powi(2)
}

/// Camera samples and light paths per pixel that `out`'s passes took, and the share of its
/// relMSE in the plain part (from the allocation's last measurement; all of it without VPLs).
fn budget_of(out: &RenderOutput, config: &RenderConfig) -> (f64, f64, f64) {
    let decisions = &out.stats.allocations;
    let (mut samples, mut light_paths) = (0.0, 0.0);
    for pass in 0..out.stats.passes {
        let allocation = decisions
            .iter()
            .rev()
            .find(|d| d.from_pass <= pass)
            .map(|d| d.allocation);
        let (s, l) = match allocation {
            Some(a) => (a.samples, a.light_paths),
            None => (config.samples, config.light_paths),
        };
        samples += s as f64;
        if config.method.uses_vpls() {
            light_paths += l as f64;
        }
    }
    let plain = match decisions.last() {
        Some(d) if d.v_d > 0.0 && d.k_i > 0.0 && samples > 0.0 && light_paths > 0.0 => {
            let (p, i) = (d.v_d / samples, d.k_i / light_paths);
            p / (p + i)
        }
        _ if config.method.uses_vpls() && light_paths > 0.0 => 0.5,
        _ => 1.0,
    };
    (samples, light_paths, plain)
}

/// The configuration of candidate `c`'s pilot image `image` (0 or 1) from the render's own.
fn pilot_config(base: &RenderConfig, c: &Candidate, image: u64) -> RenderConfig {
    RenderConfig {
        method: c.method,
        method_origin: "the pilot of the automatic choice",
        vpl: VplOptions {
            // The render's own VPL knobs stay (`--knn`, `--gather`, ...) where the candidate
            // does not set them.
            glimit: c.vpl.glimit,
            compensate: c.vpl.compensate,
            oversample: c.vpl.oversample,
            ..base.vpl.clone()
        },
        passes: PILOT_PASSES,
        time: None,
        samples: PILOT_PT_SAMPLES,
        auto_allocate: c.method.uses_vpls(),
        seed: base.seed ^ (0x9e37_79b9_7f4a_7c15u64.wrapping_mul(image + 1)),
        progress: false,
        shard: None,
        target_error: None,
        resume: None,
        choice: None,
        ..base.clone()
    }
}

impl RenderConfig {
    /// `self` rendering the candidate `choice` chose, its pilot's seconds taken from the time
    /// budget.
    pub fn with_choice(self, choice: Choice) -> RenderConfig {
        let c = &choice.chosen;
        let vpl = VplOptions {
            glimit: c.vpl.glimit,
            compensate: c.vpl.compensate,
            oversample: c.vpl.oversample,
            ..self.vpl.clone()
        };
        RenderConfig {
            method: c.method,
            method_origin: "the automatic choice (the scene names no method)",
            vpl,
            time: self.time.map(|t| (t - choice.seconds).max(0.1 * t)),
            choice: Some(choice),
            ..self
        }
    }
}

/// Runs the pilot of every candidate on a small copy of `scene`'s camera and returns the
/// choice; `base` is the render's configuration (its seed, threads, backend and VPL knobs).
pub fn choose(scene: &Scene, base: &RenderConfig) -> Result<Choice> {
    let t = Instant::now();
    let camera = &scene.camera;
    let scale = PILOT_SIZE as f64 / camera.width.max(camera.height) as f64;
    let small = if scale < 1.0 {
        let w = ((camera.width as f64 * scale).round() as u32).max(1);
        let h = ((camera.height as f64 * scale).round() as u32).max(1);
        let mut s = scene.clone();
        s.camera = camera.with_resolution(w, h).map_err(anyhow::Error::msg)?;
        std::borrow::Cow::Owned(s)
    } else {
        std::borrow::Cow::Borrowed(scene)
    };
    // The pilot's work is projected to the render's pixels.
    let scale = (camera.width as f64 * camera.height as f64)
        / (small.camera.width as f64 * small.camera.height as f64);
    let (list, left_out) = candidates(scene);
    let mut trials = Vec::new();
    for c in list {
        let pilots = render(&small, &pilot_config(base, &c, 0))
            .and_then(|a| Ok((a, render(&small, &pilot_config(base, &c, 1))?)));
        let (a, b): (RenderOutput, RenderOutput) = match pilots {
            Ok(pair) => pair,
            // The path tracer is the fallback: its failure is the render's.
            Err(e) if c.method == crate::options::Method::Pt => return Err(e),
            // A candidate that cannot render here (its memory, say) is left out, with why.
            Err(e) => {
                trials.push(Trial {
                    candidate: c,
                    relmse: f64::NAN,
                    cost: f64::NAN,
                    plain_share: f64::NAN,
                    error_work: f64::NAN,
                    disqualified: Some(format!("{e:#}")),
                });
                continue;
            }
        };
        let relmse = relmse_between(&a.image, &b.image) / 2.0;
        let config = pilot_config(base, &c, 0);
        let (samples, light_paths, plain) = budget_of(&a, &config);
        let work = Work::of(&a.stats.rays, samples, light_paths, scale);
        let product = error_work(relmse, plain, samples, light_paths, &work);
        let bias = a.stats.missing_mass_bias.unwrap_or(0.0);
        let disqualified = (bias > MISSING_MASS_WARNING).then(|| {
            format!(
                "its denominators miss gathering mass (implied bias {:+.0}%)",
                100.0 * bias
            )
        });
        trials.push(Trial {
            candidate: c,
            relmse,
            cost: work.total,
            plain_share: plain,
            error_work: product,
            disqualified,
        });
    }
    let chosen = trials
        .iter()
        .filter(|t| t.error_work.is_finite() && t.disqualified.is_none())
        .min_by(|a, b| a.error_work.total_cmp(&b.error_work))
        .map_or_else(|| trials[0].candidate.clone(), |t| t.candidate.clone());
    Ok(Choice {
        chosen,
        trials,
        left_out,
        seconds: t.elapsed().as_secs_f64(),
    })
}
