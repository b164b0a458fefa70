//! The render loop: passes over tiles in parallel, accumulation, budgets, progress.
//!
//! Determinism (docs/design.md section 2): a pixel's random stream is seeded from
//! `(seed, pass, pixel)`, tiles are rendered in any order on any thread, and their samples are
//! accumulated in pixel order, so a render is bit-identical for any thread count.
//!
//! The loop knows the film and the estimator's two traits, nothing of light transport's
//! insides and nothing of references: an [`Observer`] sees the film after every pass (the
//! report layer's error-against-time records are one).

pub mod allocate;
pub mod candidates;
pub mod choice;
pub mod config;
pub mod memory;
pub mod progress;
pub mod shard;
pub mod state;
pub mod statistics;
pub mod tiles;

pub use config::RenderConfig;
pub use state::PassMeans;
pub use statistics::Stats;

pub use self::state::{RenderState, Resume};
use self::statistics::{assemble, Finished};
use crate::accel::{self, Accel};
use crate::film::{Accumulator, Image, PixelSample};
use crate::options::{Method, Sampler};
use crate::sampling::sobol::SobolPixel;
use crate::sampling::{Purpose, Rng};
use crate::scene::{Lights, Scene};
use crate::stats::{Counters, RayCounts};
use crate::transport::estimator::{estimator_for, Estimator, PassSpec};
use crate::transport::plan::plan;
use crate::transport::{Context, Worker};
use anyhow::Result;
use glam::DVec3;
use rayon::prelude::*;
use std::time::Instant;

/// The result of a render.
pub struct RenderOutput {
    pub image: Image,
    pub accumulator: Accumulator,
    pub stats: Stats,
    /// The state after the last pass (with the accumulator, a checkpoint).
    pub state: RenderState,
}

/// The film after a pass, as an [`Observer`] sees it.
pub struct PassReport<'a> {
    pub accumulator: &'a Accumulator,
    /// Where the render stands (with the film, enough to resume it).
    pub state: &'a RenderState,
    /// Wall time of the passes so far.
    pub seconds: f64,
    /// Wall time since the command started (load and BVH build included).
    pub seconds_total: f64,
    /// Rays traced so far.
    pub rays: RayCounts,
    /// The half-buffer relMSE estimate of the image so far.
    pub relmse_estimate: f64,
}

/// Watches a render pass by pass.
pub trait Observer: Send {
    /// Called after every pass; may return a message for the progress bar.
    fn pass_done(&mut self, report: &PassReport) -> Option<String>;

    /// Whether the render should end after the pass it is rendering (an interrupt): the
    /// passes done are kept, and the statistics say that the render was interrupted.
    fn stop_requested(&self) -> bool {
        false
    }
}

/// An observer that watches nothing.
struct Unobserved;

impl Observer for Unobserved {
    fn pass_done(&mut self, _: &PassReport) -> Option<String> {
        None
    }
}

/// Renders `scene` with the estimator of its configured method.
pub fn render(scene: &Scene, config: &RenderConfig) -> Result<RenderOutput> {
    run(scene, config, None, &mut Unobserved)
}

/// Renders `scene` and shows `observer` the film after every pass.
pub fn render_observed(
    scene: &Scene,
    config: &RenderConfig,
    observer: &mut dyn Observer,
) -> Result<RenderOutput> {
    run(scene, config, None, observer)
}

/// Renders `scene` with a given estimator (the library's entry point for custom estimators;
/// `config.method` still names the render in its statistics and plan).
pub fn render_with(
    scene: &Scene,
    config: &RenderConfig,
    estimator: &dyn Estimator,
) -> Result<RenderOutput> {
    run(scene, config, Some(estimator), &mut Unobserved)
}

fn run(
    scene: &Scene,
    config: &RenderConfig,
    estimator: Option<&dyn Estimator>,
    observer: &mut dyn Observer,
) -> Result<RenderOutput> {
    config.validate()?;
    if config.method.uses_vpls() {
        let beyond = (config.method == Method::WisPath)
            .then(|| scene.beyond_own_model())
            .flatten();
        if let Some(why) = scene.vpl_unsupported().or(beyond) {
            anyhow::bail!(
                "{}: method {} cannot render this scene: {why} (--method pt renders it)",
                scene.source,
                config.method.name()
            );
        }
    }
    let plan = plan(scene, config.method, &config.vpl, config.light_selection);
    let own;
    let estimator = match estimator {
        Some(e) => e,
        None => {
            own = estimator_for(config.method, &config.vpl, &plan, scene);
            own.as_ref()
        }
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(config.threads)
        .build()?;
    let threads = pool.current_num_threads();

    let t_build = Instant::now();
    let accel = accel::build(config.backend, &scene.soup(), threads)?;
    let lights = Lights::new(scene, config.light_selection);
    let build_seconds = t_build.elapsed().as_secs_f64();
    let ctx = Context {
        scene,
        accel: accel.as_ref() as &dyn Accel,
        lights: &lights,
    };
    let memory = pool.install(|| memory::predict_render(&ctx, config, &plan));
    let limit = match config.max_memory {
        Some(limit) => Some((limit, "the --max-memory limit")),
        // A tenth of what the kernel calls available stays free: a render that filled it would
        // push the machine into reclaiming its caches and swapping.
        None => memory::available_memory().map(|a| {
            (
                a / 10 * 9,
                "nine tenths of the memory available (MemAvailable)",
            )
        }),
    };
    if let Some((limit, from)) = limit {
        memory::check(&memory, limit, from)?;
    }
    let memory = memory::MemoryPlan {
        limit: limit.map(|(l, _)| l),
        ..memory
    };
    let passes = Passes::render(&ctx, config, estimator, build_seconds, &pool, observer);
    Ok(RenderOutput {
        image: passes.accumulator.image(),
        stats: assemble(Finished {
            scene,
            config,
            plan,
            threads,
            has_lights: !lights.is_empty() || scene.environment.is_some(),
            counters: passes.state.counters,
            accumulator: &passes.accumulator,
            pass_means: passes.state.pass_means.clone(),
            pass_density: passes.state.pass_density.clone(),
            allocations: passes.state.decisions.clone(),
            interrupted: passes.interrupted,
            memory,
            build_seconds,
            render_seconds: passes.state.seconds,
        }),
        accumulator: passes.accumulator,
        state: passes.state,
    })
}

/// What the pass loop leaves behind.
struct Passes {
    accumulator: Accumulator,
    state: RenderState,
    /// Whether the observer ended the render early.
    interrupted: bool,
}

impl Passes {
    /// Renders the passes of `config` (those of its shard) until a budget runs out.
    fn render(
        ctx: &Context,
        config: &RenderConfig,
        estimator: &dyn Estimator,
        build_seconds: f64,
        pool: &rayon::ThreadPool,
        observer: &mut dyn Observer,
    ) -> Passes {
        let (w, h) = (ctx.scene.camera.width, ctx.scene.camera.height);
        let tiles = tiles::tiles(config.tile_order, w, h, config.seed);
        let mut out = match &config.resume {
            Some(r) => Passes {
                accumulator: r.accumulator.clone(),
                state: r.state.clone(),
                interrupted: false,
            },
            None => Passes {
                accumulator: Accumulator::new(w, h),
                state: RenderState::start(
                    config.method,
                    config.auto_allocate,
                    allocate::Allocation {
                        samples: config.samples,
                        light_paths: config.light_paths,
                    },
                ),
                interrupted: false,
            },
        };
        let kind = allocate::Kind::of(config.method);
        let seconds_before = out.state.seconds;
        let mut samples = vec![PixelSample::default(); w as usize * h as usize];
        // The passes of this render (or shard), counted and stepped through without visiting
        // the others (with --time alone there are 2^31 of them).
        let (first, step) = config.shard.map_or((0, 1), |s| (s.index, s.count));
        let owned = || (first..config.passes).step_by(step as usize);
        let done_before = out.state.passes_done as usize;
        let total = (config.passes.saturating_sub(first) as u64)
            .div_ceil(step as u64)
            .saturating_sub(done_before as u64);
        let progress = progress::Progress::new(config.progress, total, config.time);
        let t_render = Instant::now();
        pool.install(|| {
            for pass in owned().skip(done_before) {
                if observer.stop_requested() {
                    out.interrupted = true;
                    break;
                }
                let pass_start = t_render.elapsed().as_secs_f64();
                let before = out.state.counters;
                let done = out.accumulator.passes();
                if config.auto_allocate && allocate::replans_at(done) {
                    if let Some(noise) = out.accumulator.noise_parts() {
                        let measured = allocate::Measured::new(
                            &out.state.counters.rays,
                            (w * h) as f64,
                            [
                                (out.state.half_samples[0] + out.state.half_samples[1]) as f64,
                                out.state.light_paths_done,
                            ],
                            noise,
                        );
                        let decision = allocate::decide(&measured, kind, pass);
                        out.state.allocation = decision.allocation;
                        out.state.decisions.push(decision);
                    }
                }
                let spec = PassSpec {
                    seed: config.seed,
                    index: pass,
                    light_paths: out.state.allocation.light_paths,
                    samples: out.state.allocation.samples,
                    // Each half of the accumulator has its own Sobol points, so that the halves
                    // stay independent estimates (the error estimate compares them). Fixed
                    // allocations number samples by pass, so that a shard's passes draw the
                    // same points as in one render.
                    first_sample: match config.auto_allocate {
                        true => out.state.half_samples[(pass % 2) as usize],
                        false => (pass / 2) as u64 * out.state.allocation.samples as u64,
                    },
                };
                out.state.half_samples[(pass % 2) as usize] += spec.samples as u64;
                out.state.light_paths_done += spec.light_paths as f64;
                let pixel_estimator = estimator.begin_pass(ctx, &spec, &mut out.state.counters);
                let results: Vec<(Vec<PixelSample>, Counters)> = tiles
                    .par_iter()
                    .map(|&(x0, y0)| {
                        let estimator = pixel_estimator.as_ref();
                        render_tile(ctx, estimator, &spec, config.sampler, x0, y0)
                    })
                    .collect();
                for (&(x0, y0), (tile, local)) in tiles.iter().zip(results) {
                    out.state.counters += local;
                    for ((x, y), s) in tiles::pixels(x0, y0, w, h).zip(tile) {
                        samples[(y * w + x) as usize] = s;
                    }
                }
                out.accumulator.add_pass(pass, &samples);
                let vpls = out.state.counters.vpls - before.vpls;
                out.state.pass_means.push(PassMeans::of(&samples, vpls));
                let points = out.state.counters.gather_points - before.gather_points;
                if points > 0 {
                    let density = out.state.counters.density_sum - before.density_sum;
                    out.state.pass_density.push(density / points as f64);
                }
                let seconds = t_render.elapsed().as_secs_f64();
                out.state.passes_done += 1;
                out.state.seconds = seconds_before + seconds;
                let relmse_estimate = out.accumulator.relmse_estimate();
                let report = PassReport {
                    accumulator: &out.accumulator,
                    state: &out.state,
                    seconds,
                    seconds_total: config.setup_seconds + build_seconds + seconds,
                    rays: out.state.counters.rays,
                    relmse_estimate,
                };
                let message = observer.pass_done(&report).or_else(|| {
                    relmse_estimate
                        .is_finite()
                        .then(|| format!("relMSE estimate {relmse_estimate:.2e}"))
                });
                progress.message(progress::describe(
                    out.accumulator.passes(),
                    &spec,
                    kind == allocate::Kind::Camera,
                    config.auto_allocate,
                    &message.unwrap_or_default(),
                ));
                progress.tick(seconds);
                let pass_seconds = seconds - pass_start;
                if config
                    .time
                    .is_some_and(|t| out_of_time(seconds, pass_seconds, t))
                    || config.target_error.is_some_and(|e| relmse_estimate < e)
                {
                    break;
                }
            }
        });
        progress.finish();
        out.state.seconds = seconds_before + t_render.elapsed().as_secs_f64();
        out
    }
}

/// Whether a render `seconds` into a budget of `budget` seconds, whose last pass took
/// `pass_seconds`, should stop: when another pass like it would end more than half a pass past
/// the budget. The render then ends within about half a pass of the budget, on either side.
pub fn out_of_time(seconds: f64, pass_seconds: f64, budget: f64) -> bool {
    seconds + 0.5 * pass_seconds >= budget
}

/// The samples of one tile, in pixel order, and the counters they raised: per pixel the mean
/// of the pass's samples (of the plain part, the numerator and the denominator alike, so
/// that the ratio of the film's sums is unchanged).
fn render_tile(
    ctx: &Context,
    estimator: &dyn crate::transport::PixelEstimator,
    pass: &PassSpec,
    sampler: Sampler,
    x0: u32,
    y0: u32,
) -> (Vec<PixelSample>, Counters) {
    let (w, h) = (ctx.scene.camera.width, ctx.scene.camera.height);
    let stream = |index: u64| Rng::new(pass.seed, pass.index as u64, index, Purpose::Camera);
    let mut worker = Worker::new(stream(0));
    let mut out = Vec::with_capacity((tiles::TILE * tiles::TILE) as usize);
    for (x, y) in tiles::pixels(x0, y0, w, h) {
        let pixel = ctx.scene.camera.frame_index(x, y);
        worker.rng = stream(pixel);
        if sampler == Sampler::Sobol {
            let half = (pass.index % 2) as u64;
            worker.start_pixel(SobolPixel::new(
                Rng::new(pass.seed, half, pixel, Purpose::Sobol).next_u32(),
            ));
        }
        // Summed in f64: samples near f32's largest value (a light of 3e38) sum past it, and
        // their mean is finite again.
        let mut sum: Option<(DVec3, DVec3, f64)> = None;
        for sample in 0..pass.samples {
            // (Sample numbers past 2^32 wrap around: a new run of the same points.)
            let index = (pass.first_sample + sample as u64) as u32;
            worker.start_sample(index);
            let s = estimator.sample(ctx, x, y, sample, &mut worker);
            if !s.is_finite() {
                worker.counters.nonfinite += 1;
                continue;
            }
            let (d, i) = (s.direct.as_dvec3(), s.indirect.as_dvec3());
            sum = Some(match sum {
                None => (d, i, s.weight),
                Some((sd, si, sw)) => (sd + d, si + i, sw + s.weight),
            });
        }
        let mean = match sum {
            None => PixelSample {
                weight: 0.0,
                ..PixelSample::default()
            },
            // As before: divided by all the pass's samples, the dropped ones counting as zero.
            Some((d, i, w)) => {
                let n = f64::from(pass.samples.max(1));
                PixelSample {
                    direct: (d / n).as_vec3(),
                    indirect: (i / n).as_vec3(),
                    weight: w / n,
                }
            }
        };
        out.push(mean);
    }
    (out, worker.counters)
}
