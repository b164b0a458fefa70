//! The render loop: passes over tiles in parallel, accumulation, budgets, progress, statistics.
//!
//! Determinism (DESIGN.md section 2): a pixel's random stream is seeded from
//! `(seed, pass, pixel)`, tiles are rendered in any order on any thread, and their samples are
//! accumulated in pixel order, so a render is bit-identical for any thread count.

use crate::accel::{self, Accel, BackendKind};
use crate::film::Image;
use crate::plan::plan;
use crate::sampling::{Purpose, Rng};
use crate::scene::{Lights, Scene};
use crate::shard::Shard;
use crate::stats::{Counters, PassMeans, Stats};
use crate::transport::ao::{AmbientOcclusion, Normals};
use crate::transport::estimator::VplMethod;
use crate::transport::path_ratio::GatherModel;
use crate::transport::pt::PathTracer;
use crate::transport::{Context, PixelEstimator, PixelSample, Scratch};
use anyhow::{bail, Result};
use glam::Vec3;
use rayon::prelude::*;
use std::time::Instant;

/// A rendering method (`--method`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Reference path tracer (NEE + BSDF sampling with MIS).
    Pt,
    /// Plain VPL sum (optionally clamped with --clamp).
    Vpl,
    /// VPLs with single-step weighted importance sampling (kNN densities).
    WisStep,
    /// VPLs with full-path weighted importance sampling.
    WisPath,
    /// Ambient occlusion (debug view).
    Ao,
    /// Geometric normals (debug view).
    Normals,
}

impl Method {
    /// The name used on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            Method::Pt => "pt",
            Method::Vpl => "vpl",
            Method::WisStep => "wis-step",
            Method::WisPath => "wis-path",
            Method::Ao => "ao",
            Method::Normals => "normals",
        }
    }

    /// Whether the method shoots photons and gathers from VPLs.
    pub fn uses_vpls(&self) -> bool {
        matches!(self, Method::Vpl | Method::WisStep | Method::WisPath)
    }

    /// Whether the method divides by a denominator (weighted importance sampling).
    pub fn is_weighted(&self) -> bool {
        matches!(self, Method::WisStep | Method::WisPath)
    }
}

/// The order in which tiles are handed to the worker threads (`--tile-order`). Every pixel's
/// random numbers depend only on the seed, the pass and the pixel, and per-pass sums are formed
/// per pixel, so the image is bit-identical for every order (tested); the order only changes
/// which part of the image finishes first.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum TileOrder {
    /// Rows of tiles from the top.
    #[default]
    Scanline,
    /// Nearest the image centre first.
    CenterOut,
    /// A random permutation drawn from the seed.
    Shuffled,
}

impl TileOrder {
    /// Reorders `tiles` (top-left corners, in scanline order) for an image of `w x h`.
    pub fn arrange(self, tiles: &mut [(u32, u32)], w: u32, h: u32, seed: u64) {
        match self {
            TileOrder::Scanline => {}
            TileOrder::CenterOut => {
                let centre = |&(x, y): &(u32, u32)| {
                    let dx = (2 * x + TILE) as i64 - w as i64;
                    let dy = (2 * y + TILE) as i64 - h as i64;
                    dx * dx + dy * dy
                };
                tiles.sort_by_key(centre);
            }
            TileOrder::Shuffled => {
                let mut rng = Rng::new(seed, 0, 0, Purpose::Tiles);
                for i in (1..tiles.len()).rev() {
                    let j = (rng.next_u32() as usize) % (i + 1);
                    tiles.swap(i, j);
                }
            }
        }
    }
}

/// Missing-mass normalisation of the WIS methods (`--normalize`, DESIGN.md 6.2a and 6.3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Normalize {
    /// The paper's estimators as they are: too bright by `1/m(x)` where mass is missing.
    None,
    /// Add the escaped share of gathering samples to the denominator (unbiased estimate).
    #[default]
    Escape,
    /// Divide the denominator by the covered share of gathering walks per object (biased).
    Object,
}

/// Options of the VPL methods.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct VplOptions {
    /// `--clamp c`: clamp `|x-y|` to at least `c` times the scene diagonal (`vpl` only).
    pub clamp: Option<f32>,
    /// `--knn k` of single-step weighting.
    pub knn: usize,
    /// `--gather-model` of full-path weighting.
    pub gather_model: GatherModel,
    pub normalize: Normalize,
    /// `--norm-rays`: escape samples per shading point.
    pub norm_rays: u32,
    /// `--norm-walks`: gathering walks per visible object and pass.
    pub norm_walks: u32,
    /// `--visibility-rays`: light samples estimating `v(z)` per VPL (`continue-occluded`).
    pub visibility_rays: u32,
    /// `--boundary-probes`: probe rays per VPL correcting kNN areas at edges (`wis-step`; 0
    /// gives the paper's plain `A_y = pi r_k^2`).
    pub boundary_probes: u32,
}

impl Default for VplOptions {
    fn default() -> Self {
        VplOptions {
            clamp: None,
            knn: 16,
            gather_model: GatherModel::RrConnect,
            normalize: Normalize::Escape,
            norm_rays: 4,
            norm_walks: 64,
            visibility_rays: 4,
            boundary_probes: 16,
        }
    }
}

impl VplOptions {
    /// Rejects impossible settings.
    pub fn validate(&self) -> Result<()> {
        if let Some(c) = self.clamp {
            if !(c.is_finite() && c >= 0.0) {
                bail!("--clamp must be a non-negative fraction of the scene diagonal, got {c}");
            }
        }
        if self.knn == 0 {
            bail!("--knn must be at least 1");
        }
        if self.norm_rays == 0 {
            bail!("--norm-rays must be at least 1");
        }
        if self.visibility_rays == 0 {
            bail!("--visibility-rays must be at least 1");
        }
        Ok(())
    }
}

/// Everything a render needs besides the scene; the CLI builds it.
#[derive(Clone, Debug)]
pub struct RenderConfig {
    pub method: Method,
    /// Number of passes (one sample per pixel each).
    pub passes: u32,
    /// Wall-clock budget in seconds; the render stops after the pass that exceeds it.
    pub time: Option<f64>,
    /// Light paths per pass (VPL methods).
    pub light_paths: u32,
    pub seed: u64,
    /// Worker threads (0: all cores).
    pub threads: usize,
    pub backend: BackendKind,
    /// Order of the tiles (does not change the image).
    pub tile_order: TileOrder,
    /// Show a progress bar on renders that take longer than a second.
    pub progress: bool,
    pub vpl: VplOptions,
    /// Render only the passes of this shard (`--shard I/N`).
    pub shard: Option<Shard>,
    /// Reference to measure the error against after every pass (`--reference`).
    pub reference: Option<std::sync::Arc<Image>>,
    /// Stop once the half-buffer relMSE estimate falls below this (`--target-error`).
    pub target_error: Option<f64>,
    /// Seconds spent before the render started (load), counted in the records' total time.
    pub setup_seconds: f64,
}

impl Default for RenderConfig {
    fn default() -> Self {
        RenderConfig {
            method: Method::Pt,
            passes: 16,
            time: None,
            light_paths: 1024,
            seed: 0,
            threads: 0,
            backend: BackendKind::Embree,
            tile_order: TileOrder::Scanline,
            progress: false,
            vpl: VplOptions::default(),
            shard: None,
            reference: None,
            target_error: None,
            setup_seconds: 0.0,
        }
    }
}

/// Per-pixel sums over passes: the plain part, the weighted part's numerator and denominator,
/// for all passes and for the even and odd passes separately (for noise estimates).
#[derive(Clone, Debug)]
pub struct Accumulator {
    pub width: u32,
    pub height: u32,
    pub passes: u32,
    pub(crate) direct: [Vec<[f64; 3]>; 2],
    pub(crate) numerator: [Vec<[f64; 3]>; 2],
    pub(crate) denominator: [Vec<f64>; 2],
    pub(crate) pass_count: [u32; 2],
}

impl Accumulator {
    /// An empty accumulator for `width x height` pixels.
    pub fn new(width: u32, height: u32) -> Accumulator {
        let n = width as usize * height as usize;
        Accumulator {
            width,
            height,
            passes: 0,
            direct: [vec![[0.0; 3]; n], vec![[0.0; 3]; n]],
            numerator: [vec![[0.0; 3]; n], vec![[0.0; 3]; n]],
            denominator: [vec![0.0; n], vec![0.0; n]],
            pass_count: [0; 2],
        }
    }

    /// Adds the sums of `other` (another shard of the same render) to these.
    pub fn merge(&mut self, other: &Accumulator) -> Result<()> {
        if (self.width, self.height) != (other.width, other.height) {
            bail!(
                "partial renders of different sizes: {} x {} and {} x {}",
                self.width,
                self.height,
                other.width,
                other.height
            );
        }
        for h in 0..2 {
            for (a, b) in self.direct[h].iter_mut().zip(&other.direct[h]) {
                for c in 0..3 {
                    a[c] += b[c];
                }
            }
            for (a, b) in self.numerator[h].iter_mut().zip(&other.numerator[h]) {
                for c in 0..3 {
                    a[c] += b[c];
                }
            }
            for (a, b) in self.denominator[h].iter_mut().zip(&other.denominator[h]) {
                *a += b;
            }
            self.pass_count[h] += other.pass_count[h];
        }
        self.passes += other.passes;
        Ok(())
    }

    /// Adds pass number `pass`; `samples` in pixel order.
    pub fn add_pass(&mut self, pass: u32, samples: &[PixelSample]) {
        let h = (pass % 2) as usize;
        for (i, s) in samples.iter().enumerate() {
            for c in 0..3 {
                self.direct[h][i][c] += s.direct[c] as f64;
                self.numerator[h][i][c] += s.indirect[c] as f64;
            }
            self.denominator[h][i] += s.weight;
        }
        self.pass_count[h] += 1;
        self.passes += 1;
    }

    fn resolve(&self, halves: &[usize]) -> Image {
        let mut img = Image::new(self.width, self.height);
        let passes: u32 = halves.iter().map(|&h| self.pass_count[h]).sum();
        if passes == 0 {
            return img;
        }
        for (i, p) in img.pixels.iter_mut().enumerate() {
            let mut direct = [0.0; 3];
            let mut num = [0.0; 3];
            let mut den = 0.0;
            for &h in halves {
                for c in 0..3 {
                    direct[c] += self.direct[h][i][c];
                    num[c] += self.numerator[h][i][c];
                }
                den += self.denominator[h][i];
            }
            // sum N / sum D (section 6.4); D = 0 means no visible sample: no indirect light.
            let ind = |c: usize| if den > 0.0 { num[c] / den } else { 0.0 };
            *p = Vec3::new(
                (direct[0] / passes as f64 + ind(0)) as f32,
                (direct[1] / passes as f64 + ind(1)) as f32,
                (direct[2] / passes as f64 + ind(2)) as f32,
            );
        }
        img
    }

    /// The weighted (VPL) part alone: `sum N / sum D` per pixel.
    pub fn indirect_image(&self) -> Image {
        let mut img = Image::new(self.width, self.height);
        for (i, p) in img.pixels.iter_mut().enumerate() {
            let den = self.denominator[0][i] + self.denominator[1][i];
            if den > 0.0 {
                let num = |c: usize| (self.numerator[0][i][c] + self.numerator[1][i][c]) / den;
                *p = Vec3::new(num(0) as f32, num(1) as f32, num(2) as f32);
            }
        }
        img
    }

    /// The image of all passes so far.
    pub fn image(&self) -> Image {
        self.resolve(&[0, 1])
    }

    /// The images of the even and of the odd passes (independent for an unbiased method).
    pub fn halves(&self) -> (Image, Image) {
        (self.resolve(&[0]), self.resolve(&[1]))
    }
}

/// Supplies the pixel estimator of each pass (VPL methods shoot a new VPL set per pass).
pub trait Estimator: Sync {
    /// Prepares pass `pass` and returns its pixel estimator.
    fn begin_pass<'a>(
        &'a self,
        ctx: &Context,
        seed: u64,
        pass: u32,
        counters: &mut Counters,
    ) -> Box<dyn PixelEstimator + 'a>;
}

/// An estimator without per-pass state.
pub struct Stateless<E>(pub E);

impl<E: PixelEstimator> Estimator for Stateless<E> {
    fn begin_pass<'a>(
        &'a self,
        _ctx: &Context,
        _seed: u64,
        _pass: u32,
        _counters: &mut Counters,
    ) -> Box<dyn PixelEstimator + 'a> {
        Box::new(Borrowed(&self.0))
    }
}

struct Borrowed<'a, E>(&'a E);

impl<E: PixelEstimator> PixelEstimator for Borrowed<'_, E> {
    fn sample(
        &self,
        ctx: &Context,
        px: u32,
        py: u32,
        rng: &mut Rng,
        scratch: &mut Scratch,
        c: &mut Counters,
    ) -> PixelSample {
        self.0.sample(ctx, px, py, rng, scratch, c)
    }
}

/// The estimator of a configuration's method.
pub fn estimator_for(config: &RenderConfig, scene: &Scene) -> Box<dyn Estimator> {
    match config.method {
        Method::Pt => Box::new(Stateless(PathTracer)),
        m @ (Method::Vpl | Method::WisStep | Method::WisPath) => Box::new(VplMethod::new(
            m,
            config.vpl.clone(),
            plan(scene, m, &config.vpl),
            config.light_paths,
            scene.diagonal(),
        )),
        Method::Ao => Box::new(Stateless(AmbientOcclusion {
            radius: 0.1 * scene.diagonal(),
        })),
        Method::Normals => Box::new(Stateless(Normals)),
    }
}

/// The result of a render.
pub struct RenderOutput {
    pub image: Image,
    pub accumulator: Accumulator,
    pub stats: Stats,
    /// One record per pass (error against time).
    pub curve: Vec<crate::convergence::Record>,
}

const TILE: u32 = 16;

/// Image means of one pass's samples (`direct` and `indirect / weight` per pixel).
fn pass_mean(samples: &[PixelSample]) -> PassMeans {
    let mut m = PassMeans::default();
    let n = samples.len().max(1) as f64;
    for s in samples {
        for c in 0..3 {
            m.plain[c] += s.direct[c] as f64 / n;
            if s.weight > 0.0 {
                m.weighted[c] += s.indirect[c] as f64 / s.weight / n;
            }
        }
    }
    m
}

/// Renders `scene` with its method's estimator.
pub fn render(scene: &Scene, config: &RenderConfig) -> Result<RenderOutput> {
    let estimator = estimator_for(config, scene);
    render_with(scene, config, estimator.as_ref())
}

/// Renders `scene` with a given estimator (the library's entry point for custom estimators).
pub fn render_with(
    scene: &Scene,
    config: &RenderConfig,
    estimator: &dyn Estimator,
) -> Result<RenderOutput> {
    if config.passes == 0 {
        bail!("--passes must be at least 1");
    }
    if config.method.uses_vpls() && config.light_paths == 0 {
        bail!("--light-paths must be at least 1");
    }
    config.vpl.validate()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(config.threads)
        .build()?;
    let threads = pool.current_num_threads();
    let mut stats = Stats {
        scene: scene.name.clone(),
        method: config.method.name().into(),
        backend: format!("{:?}", config.backend).to_lowercase(),
        width: scene.camera.width,
        height: scene.camera.height,
        seed: config.seed,
        threads,
        triangles: scene.triangle_count(),
        skipped_degenerate_triangles: scene.skipped.degenerate,
        skipped_sliver_triangles: scene.skipped.sliver,
        skipped_duplicate_triangles: scene.skipped.duplicate,
        light_paths: if config.method.uses_vpls() {
            config.light_paths
        } else {
            0
        },
        plan: Some(plan(scene, config.method, &config.vpl)),
        ..Stats::default()
    };

    let skipped = scene.skipped;
    for (count, what) in [
        (skipped.degenerate, "zero-area"),
        (skipped.sliver, "sliver"),
        (skipped.duplicate, "duplicate"),
    ] {
        if count > 0 {
            stats.warnings.push(format!(
                "{}: {count} {what} triangles were dropped at load time",
                scene.name
            ));
        }
    }

    let t_build = Instant::now();
    let accel = accel::build(config.backend, &scene.soup(), threads)?;
    let lights = Lights::new(scene);
    let build_seconds = t_build.elapsed().as_secs_f64();
    stats.phases.insert("build".into(), build_seconds);
    if lights.is_empty() && !matches!(config.method, Method::Ao | Method::Normals) {
        stats.warnings.push(format!(
            "{}: the scene has no emitters: the image is black",
            scene.name
        ));
    }

    if config.method == Method::WisPath
        && config.vpl.gather_model == GatherModel::NoRr
        && !scene.point_lights.is_empty()
    {
        stats.warnings.push(format!(
            "{}: wis-path --gather-model no-rr cannot weight light from point lights (a \
             BSDF-sampled walk never hits one): that indirect light gets D = 0 and is lost \
             (counted as zero_denominator); use rr-connect",
            scene.name
        ));
    }

    let ctx = Context {
        scene,
        accel: accel.as_ref() as &dyn Accel,
        lights: &lights,
    };
    let (w, h) = (scene.camera.width, scene.camera.height);
    let mut tiles: Vec<(u32, u32)> = (0..h.div_ceil(TILE))
        .flat_map(|ty| (0..w.div_ceil(TILE)).map(move |tx| (tx * TILE, ty * TILE)))
        .collect();
    config.tile_order.arrange(&mut tiles, w, h, config.seed);
    let mut acc = Accumulator::new(w, h);
    let mut counters = Counters::default();
    let mut pass_samples = vec![PixelSample::default(); w as usize * h as usize];
    let mut curve = Vec::new();

    let owned = |pass: u32| config.shard.is_none_or(|s| s.owns(pass));
    let total = (0..config.passes).filter(|&p| owned(p)).count() as u64;
    let progress = crate::progress::Progress::new(config.progress, total, "passes");
    let t_render = Instant::now();
    pool.install(|| {
        for pass in (0..config.passes).filter(|&p| owned(p)) {
            let vpls_before = counters.vpls;
            let pixel_estimator = estimator.begin_pass(&ctx, config.seed, pass, &mut counters);
            let results: Vec<(Vec<PixelSample>, Counters)> = tiles
                .par_iter()
                .map(|&(x0, y0)| {
                    let mut local = Counters::default();
                    let mut scratch = Scratch::default();
                    let mut out = Vec::with_capacity((TILE * TILE) as usize);
                    for y in y0..(y0 + TILE).min(h) {
                        for x in x0..(x0 + TILE).min(w) {
                            let index = (y * w + x) as u64;
                            let mut rng =
                                Rng::new(config.seed, pass as u64, index, Purpose::Camera);
                            let mut s = pixel_estimator.sample(
                                &ctx,
                                x,
                                y,
                                &mut rng,
                                &mut scratch,
                                &mut local,
                            );
                            if !(s.direct.is_finite()
                                && s.indirect.is_finite()
                                && s.weight.is_finite())
                            {
                                local.nonfinite += 1;
                                s = PixelSample {
                                    weight: 0.0,
                                    ..PixelSample::default()
                                };
                            }
                            out.push(s);
                        }
                    }
                    (out, local)
                })
                .collect();
            let before = counters;
            for (&(x0, y0), (samples, local)) in tiles.iter().zip(results) {
                counters += local;
                let mut it = samples.into_iter();
                for y in y0..(y0 + TILE).min(h) {
                    for x in x0..(x0 + TILE).min(w) {
                        pass_samples[(y * w + x) as usize] = it.next().unwrap_or_default();
                    }
                }
            }
            acc.add_pass(pass, &pass_samples);
            stats.pass_means.push(PassMeans {
                vpls: counters.vpls - vpls_before,
                ..pass_mean(&pass_samples)
            });
            let points = counters.gather_points - before.gather_points;
            if points > 0 {
                stats
                    .pass_density
                    .push((counters.density_sum - before.density_sum) / points as f64);
            }
            let seconds = t_render.elapsed().as_secs_f64();
            let image = acc.image();
            let record = crate::convergence::record(
                &acc,
                &image,
                config.reference.as_deref(),
                config.setup_seconds + build_seconds + seconds,
                seconds,
                counters.rays,
            );
            progress.message(match record.reference {
                Some(e) => format!(
                    "relMSE {:.2e} (estimate {:.2e})",
                    e.relmse, record.relmse_estimate
                ),
                None if record.relmse_estimate.is_finite() => {
                    format!("relMSE estimate {:.2e}", record.relmse_estimate)
                }
                None => String::new(),
            });
            curve.push(record);
            progress.tick(seconds);
            if config.time.is_some_and(|t| seconds >= t)
                || config
                    .target_error
                    .is_some_and(|e| record.relmse_estimate < e)
            {
                break;
            }
        }
    });
    progress.finish();
    let render_seconds = t_render.elapsed().as_secs_f64();
    stats.phases.insert("render".into(), render_seconds);
    stats.passes = acc.passes;
    stats.rays = counters.rays;
    stats.rays_per_second = counters.rays.total() as f64 / render_seconds.max(1e-9);
    stats.depth_cap_hits = counters.depth_cap;
    stats.dirac_cap_hits = counters.dirac_cap;
    stats.nonfinite_samples = counters.nonfinite;
    stats.guards = counters.guards;
    if config.method.uses_vpls() {
        let t = threads as f64;
        stats
            .phases
            .insert("shooting".into(), counters.seconds_shoot);
        stats
            .phases
            .insert("density".into(), counters.seconds_density);
        stats
            .phases
            .insert("normalize".into(), counters.seconds_normalize);
        // Per-pixel phases are summed over threads; divide by the thread count for wall time.
        stats
            .phases
            .insert("direct".into(), counters.seconds_direct / t);
        stats
            .phases
            .insert("gather".into(), counters.seconds_gather / t);
        stats.vpls_per_pass = counters.vpls as f64 / acc.passes.max(1) as f64;
        // Fewer VPLs than light paths: most light paths never reach the scene (a light far
        // larger than the scene, or one facing away from it).
        if !lights.is_empty() && stats.vpls_per_pass < 0.1 * config.light_paths as f64 {
            stats.warnings.push(format!(
                "{}: only {:.1} VPLs per pass of {} light paths: most of the light never \
                 reaches the scene, so the VPL methods have little to gather; pt does not \
                 depend on it",
                scene.name, stats.vpls_per_pass, config.light_paths
            ));
        }
    }
    if counters.gather_points > 0 {
        stats.mean_density = Some(counters.density_sum / counters.gather_points as f64);
        stats.escaped_share = Some(counters.escaped_sum / counters.gather_points as f64);
    }
    let image = acc.image();
    stats.image_mean = image.mean();
    stats.peak_memory_bytes = crate::bench::peak_memory();
    if config.method.uses_vpls() {
        stats.vpl_bytes = stats.plan.as_ref().map(|p| p.vpl_bytes);
    }
    Ok(RenderOutput {
        image,
        accumulator: acc,
        stats,
        curve,
    })
}
