//! The `wisp` command line: parses arguments, builds the configuration, calls the library.

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU32, Ordering};
use std::sync::Arc;
use std::time::Instant;
use wisp::accel::BackendKind;
use wisp::options::{
    GatherMode, GatherModel, LightSelection, Method, Normalize, Sampler, Shard, TileOrder,
    VplOptions,
};
use wisp::render::config::DEFAULT_LIGHT_PATHS;
use wisp::render::shard::{read_checkpoint, Provenance};
use wisp::render::Resume;
use wisp::render::{render_observed, RenderConfig};
use wisp::report::convergence::Recorder;
use wisp::report::output::{self, RenderFiles};
use wisp::scene::{builtin_cornell_box, load_scene_with, RenderDefaults, Scene};

/// Prints a line to stdout, ignoring a closed pipe (`wisp render | head` must not panic).
macro_rules! say {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($arg)*);
    }};
}

#[derive(Parser)]
#[command(
    name = "wisp",
    version,
    about = "Indirect photon mapping with weighted importance sampling, on Embree"
)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene (the built-in Cornell box when no scene is given).
    Render(RenderArgs),
    /// Render a converged path-traced reference into the scene's directory.
    Reference(ReferenceArgs),
    /// Measure ray throughput on the same rays (raw Embree against the gather), print key=value.
    Bench(BenchArgs),
    /// Merge partial renders (`render --shard I/N`) into one image.
    Merge(MergeArgs),
    /// Run several methods with one time budget each against the scene's reference.
    Compare(CompareArgs),
    /// HDR-FLIP of a test EXR against a reference EXR: print the mean (key=value), write the map.
    Flip(FlipArgs),
    /// Write a scene (TOML or Mitsuba XML) as a Mitsuba 3 scene: DIR/scene.xml and its meshes.
    Export(ExportArgs),
}

#[derive(Args, Clone)]
struct ExportArgs {
    /// A scene directory, its scene.toml, or a Mitsuba XML file.
    scene: PathBuf,
    /// The directory to write scene.xml and meshes/ into (created if missing).
    #[arg(long, value_name = "DIR")]
    mitsuba: PathBuf,
    /// Read a Mitsuba scene's unsupported parts approximately (with a warning for each).
    #[arg(long)]
    approximate: bool,
}

#[derive(Args, Clone)]
struct RenderArgs {
    /// A scene directory, its scene.toml or a Mitsuba XML file (default: the built-in Cornell box).
    scene: Option<PathBuf>,
    /// Rendering method (default: the scene's, else pt).
    #[arg(long, value_enum)]
    method: Option<Method>,
    /// Passes, one sample per pixel each (default: the scene's, else 16).
    #[arg(long)]
    passes: Option<u32>,
    /// Time budget in seconds (stops after the pass that exceeds it).
    #[arg(long, allow_hyphen_values = true)]
    time: Option<f64>,
    /// Light paths per pass, VPL methods (default: the scene's, else 1024).
    #[arg(long)]
    light_paths: Option<u32>,
    /// Camera samples per pixel and pass; the VPL methods gather each from one interleaved
    /// subset of the pass's VPLs (default: the scene's, else chosen per pass with the light
    /// paths from the measured noise and cost).
    #[arg(long)]
    samples_per_pass: Option<u32>,
    /// Render at WxH instead of the scene camera's resolution (same camera and field of view).
    #[arg(long, value_name = "WxH")]
    resolution: Option<wisp::scene::camera::Resolution>,
    /// Reference image to measure the error against after every pass (writes
    /// OUT.convergence.csv and OUT.report.json), and the final image's HDR-FLIP (OUT.flip.png).
    #[arg(long)]
    reference: Option<PathBuf>,
    /// Stop once the relMSE estimated from the even and odd half buffers falls below this.
    #[arg(long, allow_hyphen_values = true)]
    target_error: Option<f64>,
    /// Write statistics as JSON.
    #[arg(long)]
    stats: Option<PathBuf>,
    /// Output EXR (a PNG preview is written beside it).
    #[arg(short, long)]
    output: Option<PathBuf>,
    #[command(flatten)]
    vpl: VplArgs,
    /// Exposure of the PNG preview in stops.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    exposure: f32,
    /// Render passes I, I+N, ... only and write a partial file for `wisp merge` (as -o, default
    /// <scene>.part-I-of-N.exr).
    #[arg(long, value_name = "I/N")]
    shard: Option<Shard>,
    /// Write a checkpoint (OUT.checkpoint.exr) every S seconds and when interrupted; removed
    /// when the render completes.
    #[arg(long, value_name = "S")]
    checkpoint: Option<f64>,
    /// Refuse to start a render whose predicted peak memory exceeds SIZE (512M, 8G, ...;
    /// default: the memory available).
    #[arg(long, value_name = "SIZE", value_parser = wisp::render::memory::parse_size)]
    max_memory: Option<u64>,
    /// Continue the render of a checkpoint (same scene, options and seed); the result is
    /// bit-identical to the uninterrupted render. --time then counts this run's seconds.
    #[arg(long, value_name = "FILE")]
    resume: Option<PathBuf>,
    #[command(flatten)]
    common: CommonArgs,
}

/// Options shared by every command that renders.
#[derive(Args, Clone)]
struct CommonArgs {
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Ray-tracing backend.
    #[arg(long, default_value = "embree")]
    backend: BackendKind,
    /// Order in which tiles are handed to the threads (the image does not depend on it).
    #[arg(long, value_enum, default_value = "scanline")]
    tile_order: TileOrder,
    /// Where camera samples draw their first 2D samples from (independent: for ablations).
    #[arg(long, value_enum, default_value = "sobol")]
    sampler: Sampler,
    /// How next-event estimation picks an emitter: through a light tree by its importance at
    /// the shading point, or by power; auto: the tree from 64 emitters on.
    #[arg(long, value_enum, default_value = "auto")]
    light_selection: LightSelection,
    /// Do not show a progress bar.
    #[arg(long)]
    quiet: bool,
    /// Mitsuba XML scenes: substitute what wisp cannot render exactly (a warning says what)
    /// instead of refusing the scene.
    #[arg(long)]
    approximate: bool,
}

impl CommonArgs {
    /// The render settings these options set; the rest are defaults.
    fn config(&self) -> RenderConfig {
        RenderConfig {
            seed: self.seed,
            threads: self.threads,
            backend: self.backend,
            tile_order: self.tile_order,
            sampler: self.sampler,
            light_selection: self.light_selection,
            progress: !self.quiet,
            ..RenderConfig::default()
        }
    }
}

/// Options of the VPL methods (docs/design.md section 6).
#[derive(Args, Clone)]
struct VplArgs {
    /// vpl: clamp |x-y| to at least this fraction of the scene diagonal (biased baseline).
    #[arg(long, allow_hyphen_values = true)]
    clamp: Option<f32>,
    /// vpl: bound the geometry term at G / diag^2 (diag the scene diagonal; biased alone);
    /// wis-hybrid: the bound above which a connection is weighted (default 100), grown as the
    /// square root of the passes; 0 turns off a scene's.
    #[arg(long)]
    glimit: Option<f32>,
    /// vpl --glimit: recover what the bound clips by Kollig-Keller compensation (unbiased);
    /// `--compensate false` turns off a scene's.
    #[arg(long, num_args = 0..=1, default_missing_value = "true")]
    compensate: Option<bool>,
    /// BSDF samples of the compensation at the camera vertex (1 at deeper vertices; default:
    /// the scene's, else 2).
    #[arg(long)]
    compensation_rays: Option<u32>,
    /// VPL methods: trace a connection contributing less than T times its gather's mean with
    /// probability 0.1, weighted by 10 (unbiased shadow-ray roulette).
    #[arg(long)]
    shadow_roulette: Option<f32>,
    /// wis-step, wis-hybrid, vsl: neighbours of the kNN VPL density (vsl: of its radius).
    #[arg(long, default_value_t = 16)]
    knn: usize,
    /// wis-path: the gathering walk whose density the weights use.
    #[arg(long, value_enum, default_value = "rr-connect")]
    gather_model: GatherModel,
    /// WIS: missing-mass normalisation (none gives the paper's estimators as they are).
    #[arg(long, value_enum, default_value = "escape")]
    normalize: Normalize,
    /// Escape samples per shading point (measured for WIS; used by --normalize escape).
    #[arg(long, default_value_t = 4)]
    norm_rays: u32,
    /// Gathering walks per visible object and pass (--normalize object).
    #[arg(long, default_value_t = 64)]
    norm_walks: u32,
    /// Light-visibility rays per VPL (--gather-model continue-occluded).
    #[arg(long, default_value_t = 4)]
    visibility_rays: u32,
    /// wis-step: probe rays per VPL correcting kNN areas at edges and corners (0: the paper's
    /// plain pi r_k^2).
    #[arg(long, default_value_t = 16)]
    boundary_probes: u32,
    /// vpl: shoot F times the light paths and keep about one VPL in F, by importance to what
    /// the camera sees, reweighted (unbiased); 1 keeps every VPL (default: the scene's, else 1).
    #[arg(long)]
    oversample: Option<u32>,
    /// VPL methods: gather every VPL (all), or --tree-samples VPLs per camera sample drawn
    /// through a light tree (tree, unbiased for the full sum); auto takes the tree once a
    /// sample would gather more than 4096 times --tree-samples VPLs.
    #[arg(long, value_enum, default_value = "auto")]
    gather: GatherMode,
    /// VPLs drawn per camera sample by --gather tree.
    #[arg(long, default_value_t = 32)]
    tree_samples: u32,
}

impl VplArgs {
    /// The VPL-only flags this command line sets (to a value other than their default): a
    /// method without VPLs ignores them, and says so.
    fn given(&self) -> Vec<&'static str> {
        let d = VplArgs::parse_from_defaults();
        [
            ("--clamp", self.clamp.is_some()),
            ("--glimit", self.glimit.is_some()),
            ("--compensate", self.compensate.is_some()),
            ("--compensation-rays", self.compensation_rays.is_some()),
            ("--shadow-roulette", self.shadow_roulette.is_some()),
            ("--knn", self.knn != d.knn),
            ("--gather-model", self.gather_model != d.gather_model),
            ("--normalize", self.normalize != d.normalize),
            ("--norm-rays", self.norm_rays != d.norm_rays),
            ("--norm-walks", self.norm_walks != d.norm_walks),
            (
                "--visibility-rays",
                self.visibility_rays != d.visibility_rays,
            ),
            (
                "--boundary-probes",
                self.boundary_probes != d.boundary_probes,
            ),
            ("--oversample", self.oversample.is_some()),
            ("--gather", self.gather != d.gather),
            ("--tree-samples", self.tree_samples != d.tree_samples),
        ]
        .into_iter()
        .filter_map(|(name, set)| set.then_some(name))
        .collect()
    }

    /// The flags' defaults, as clap gives them.
    fn parse_from_defaults() -> VplArgs {
        #[derive(Parser)]
        struct Only {
            #[command(flatten)]
            vpl: VplArgs,
        }
        Only::parse_from(["wisp"]).vpl
    }

    fn options(&self) -> VplOptions {
        VplOptions {
            clamp: self.clamp,
            glimit: self.glimit,
            compensate: self.compensate.unwrap_or(false),
            compensation_rays: self
                .compensation_rays
                .unwrap_or(VplOptions::default().compensation_rays),
            shadow_roulette: self.shadow_roulette,
            knn: self.knn,
            gather_model: self.gather_model,
            normalize: self.normalize,
            norm_rays: self.norm_rays,
            norm_walks: self.norm_walks,
            visibility_rays: self.visibility_rays,
            boundary_probes: self.boundary_probes,
            oversample: self.oversample.unwrap_or(1),
            gather: self.gather,
            tree_samples: self.tree_samples,
        }
    }
}

#[derive(Args, Clone)]
struct ReferenceArgs {
    /// A scene directory, its scene.toml or a Mitsuba XML file.
    scene: PathBuf,
    /// An unbiased method: pt, or vpl (far less noise at equal time on scenes lit through a
    /// gap).
    #[arg(long, value_enum, default_value = "pt")]
    method: Method,
    /// Passes.
    #[arg(long, default_value_t = 1024)]
    passes: u32,
    /// Time budget in seconds.
    #[arg(long)]
    time: Option<f64>,
    /// Light paths per pass (vpl).
    #[arg(long, default_value_t = DEFAULT_LIGHT_PATHS)]
    light_paths: u32,
    /// Camera samples per pixel and pass.
    #[arg(long, default_value_t = 1)]
    samples_per_pass: u32,
    #[command(flatten)]
    vpl: VplArgs,
    #[command(flatten)]
    common: CommonArgs,
}

#[derive(Args, Clone)]
struct BenchArgs {
    /// A scene directory, its scene.toml or a Mitsuba XML file (default: the built-in Cornell box).
    scene: Option<PathBuf>,
    /// Light paths of the benchmark's VPL set.
    #[arg(long, default_value_t = DEFAULT_LIGHT_PATHS)]
    light_paths: u32,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Receivers on a GRID x GRID raster.
    #[arg(long, default_value_t = 64)]
    grid: u32,
    /// Repetitions per timing (the fastest counts).
    #[arg(long, default_value_t = 3)]
    repeats: u32,
    /// Also measure render time against VPL count and resolution (tens of seconds).
    #[arg(long)]
    scaling: bool,
    /// Measure only the light tree's table: time per pass against VPL count, build against
    /// shooting, bytes per VPL (`--scaling` includes it).
    #[arg(long, conflicts_with = "scaling")]
    tree: bool,
}

#[derive(Args, Clone)]
struct MergeArgs {
    /// Partial files written by `render --shard I/N`.
    #[arg(required = true)]
    parts: Vec<PathBuf>,
    /// Output EXR (a PNG preview is written beside it).
    #[arg(short, long)]
    output: PathBuf,
    /// Exposure of the PNG preview in stops.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    exposure: f32,
    /// Merge even when shards or passes of the render are missing (saying which).
    #[arg(long)]
    allow_partial: bool,
}

#[derive(Args, Clone)]
struct CompareArgs {
    /// A scene directory (its reference.exr is the reference) or its scene.toml or Mitsuba XML file.
    scene: PathBuf,
    /// Methods, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "pt,vpl,wis-step,wis-path"
    )]
    methods: Vec<Method>,
    /// A further configuration with VPL options of its own, as METHOD and options, e.g.
    /// --with "vpl --glimit 30 --compensate" (repeatable; named by the string).
    #[arg(long = "with", value_name = "METHOD [OPTIONS]")]
    with: Vec<String>,
    /// Time budget per method and seed, seconds.
    #[arg(long, default_value_t = 10.0)]
    time: f64,
    /// Seeds per method (curves show their spread; 2+ give a bias estimate).
    #[arg(long, default_value_t = 1)]
    seeds: u32,
    /// The relMSE whose reaching time the summary reports (default: the median final one).
    #[arg(long)]
    target_relmse: Option<f64>,
    /// Reference (default: reference.exr in the scene's directory).
    #[arg(long)]
    reference: Option<PathBuf>,
    /// Light paths per pass (VPL methods).
    #[arg(long, default_value_t = DEFAULT_LIGHT_PATHS)]
    light_paths: u32,
    /// Output directory (default: compare-<scene>).
    #[arg(short, long)]
    output: Option<PathBuf>,
    #[command(flatten)]
    vpl: VplArgs,
    #[command(flatten)]
    common: CommonArgs,
}

#[derive(Args, Clone)]
struct FlipArgs {
    /// The reference EXR (it sets the exposure range).
    reference: PathBuf,
    /// The EXR to measure against it.
    test: PathBuf,
    /// Write the FLIP map: a PNG in the magma colour map, or, for a name ending in .exr, the
    /// values themselves (in all three channels).
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Pixels per degree of visual angle (default: FLIP's, a 3840-pixel monitor 0.7 m wide seen
    /// from 0.7 m).
    #[arg(long, default_value_t = wisp::report::flip::DEFAULT_PPD)]
    ppd: f32,
}

/// One `compare --with` configuration: a method and VPL options of its own.
#[derive(Parser)]
#[command(no_binary_name = true, name = "wisp compare --with")]
struct VariantArgs {
    #[arg(value_enum)]
    method: Method,
    #[command(flatten)]
    vpl: VplArgs,
}

/// The configuration of a `compare --with` string.
fn variant(text: &str) -> Result<wisp::report::compare::Variant> {
    let args = VariantArgs::try_parse_from(text.split_whitespace())
        .map_err(|e| anyhow::anyhow!("--with \"{text}\": {}", e.to_string().trim()))?;
    Ok(wisp::report::compare::Variant {
        label: text.split_whitespace().collect::<Vec<_>>().join(" "),
        method: args.method,
        vpl: Some(args.vpl.options()),
    })
}

/// The arguments of `wisp` alone: `render` with every default.
#[derive(Parser)]
struct DefaultRender {
    #[command(flatten)]
    args: RenderArgs,
}

/// The scene at `path`, or the built-in Cornell box; prints the approximations made.
fn load(path: Option<&Path>, approximate: bool) -> Result<Scene> {
    let Some(path) = path else {
        return builtin_cornell_box();
    };
    let (scene, warnings) = load_scene_with(path, approximate)?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    for n in &scene.notes {
        eprintln!("note: {n}");
    }
    Ok(scene)
}

fn run_export(args: ExportArgs) -> Result<()> {
    wisp::scene::export::check_export_dir(&args.mitsuba)?;
    let scene = load(Some(&args.scene), args.approximate)?;
    let (written, warnings) = wisp::scene::export::export_mitsuba(&scene, &args.mitsuba)?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    say!(
        "wrote {} ({} meshes, {} triangles)",
        args.mitsuba.join("scene.xml").display(),
        written.len() - 1,
        scene.triangle_count()
    );
    Ok(())
}

/// Exit status of a render ended by SIGINT or SIGTERM (after writing the passes done, if any).
const EXIT_INTERRUPTED: i32 = 130;

/// Installs the SIGINT/SIGTERM/SIGHUP handler of a render: the first signal raises `stop`
/// (the render ends after its current pass and writes what it has); a second one exits at
/// once, unless the outputs are being written (each is written to a temporary file and
/// renamed, so an exit then could leave a temporary file behind; writing takes moments).
fn install_interrupt_handler(stop: Arc<AtomicBool>, writing: Arc<AtomicBool>) {
    let signals = AtomicU32::new(0);
    let handler = move || match signals.fetch_add(1, Ordering::SeqCst) {
        0 => {
            stop.store(true, Ordering::SeqCst);
            eprintln!(
                "\ninterrupted: finishing the current pass, then writing the passes done \
                 (interrupt again to exit without writing)"
            );
        }
        _ if !writing.load(Ordering::SeqCst) => {
            eprintln!("\ninterrupted again: exiting without writing anything");
            std::process::exit(EXIT_INTERRUPTED);
        }
        _ => {}
    };
    if let Err(e) = ctrlc::set_handler(handler) {
        eprintln!("warning: no interrupt handler ({e}): an interrupt ends the render at once");
    }
}

fn run_render(args: RenderArgs) -> Result<bool> {
    let stop = Arc::new(AtomicBool::new(false));
    let writing = Arc::new(AtomicBool::new(false));
    install_interrupt_handler(stop.clone(), writing.clone());
    let t_load = Instant::now();
    let mut scene = load(args.scene.as_deref(), args.common.approximate)?;
    if let Some(r) = args.resolution {
        scene.camera =
            (scene.camera.with_resolution(r.width, r.height)).map_err(anyhow::Error::msg)?;
    }
    let files = RenderFiles::new(
        &scene.name,
        args.output.as_deref(),
        args.shard,
        args.stats.as_deref(),
        args.reference.as_deref(),
        &scene.inputs,
    )?;
    let reference = match &args.reference {
        Some(r) => Some(wisp::report::reference::load_for(r, &scene)?),
        None => None,
    };
    let requested = RenderDefaults {
        method: args.method,
        passes: args.passes,
        time: args.time,
        light_paths: args.light_paths,
        samples: args.samples_per_pass,
        oversample: args.vpl.oversample,
        clamp: args.vpl.clamp,
        glimit: args.vpl.glimit,
        compensate: args.vpl.compensate,
        compensation_rays: args.vpl.compensation_rays,
    };
    let config = RenderConfig {
        vpl: args.vpl.options(),
        shard: args.shard,
        target_error: args.target_error,
        max_memory: args.max_memory,
        setup_seconds: t_load.elapsed().as_secs_f64(),
        ..args.common.config()
    }
    .resolve(requested, &scene.defaults);
    let ignored = args.vpl.given();
    if !config.method.uses_vpls() && !ignored.is_empty() {
        eprintln!(
            "warning: {} ({}) has no VPLs and ignores {}",
            config.method.name(),
            config.method_origin,
            ignored.join(", ")
        );
    }
    let shard = args.shard.unwrap_or(Shard { index: 0, count: 1 });
    let config = match &args.resume {
        Some(path) => {
            let (accumulator, provenance, state) = read_checkpoint(path)?;
            provenance.check_resumable_by(&Provenance::of(&scene, &config, shard, 0), path)?;
            RenderConfig {
                resume: Some(Arc::new(Resume { accumulator, state })),
                ..config
            }
        }
        None => config,
    };
    let mut recorder = Recorder::new(reference.as_ref());
    recorder.stop = Some(stop);
    if let Some(every) = args.checkpoint {
        if !(every >= 0.0 && every.is_finite()) {
            bail!("--checkpoint {every}: expected a number of seconds, 0 or more");
        }
        let path = output::checkpoint_path(&files.image);
        let provenance = Provenance::of(&scene, &config, shard, 0);
        recorder.checkpoint = Some(output::Checkpointer::new(path, every, provenance));
    }
    let mut out = render_observed(&scene, &config, &mut recorder)?;
    out.stats.phases.insert("load".into(), config.setup_seconds);
    for (phase, seconds) in &scene.load_phases {
        out.stats.phases.insert(phase.clone(), *seconds);
    }
    for w in &out.stats.warnings {
        eprintln!("warning: {w}");
    }
    let interrupted = out.stats.interrupted;
    if interrupted && out.stats.passes == 0 {
        eprintln!("interrupted before the first pass was done: nothing written");
        return Ok(true);
    }
    writing.store(true, Ordering::SeqCst);
    if let Some(c) = &recorder.checkpoint {
        if interrupted {
            c.write(&out.accumulator, &out.state)?;
            eprintln!(
                "wrote the checkpoint {} (continue with --resume)",
                c.path.display()
            );
        }
    }
    for line in output::write_render(&files, &scene, &config, &mut out, &recorder, args.exposure)? {
        say!("{line}");
    }
    if let (Some(c), false) = (&recorder.checkpoint, interrupted) {
        c.remove()?;
    }
    if interrupted {
        eprintln!(
            "interrupted: the outputs hold the {} passes done",
            out.stats.passes
        );
    }
    Ok(interrupted)
}

fn run_reference(args: ReferenceArgs) -> Result<()> {
    let scene = load(Some(&args.scene), args.common.approximate)?;
    let config = RenderConfig {
        method: args.method,
        passes: args.passes,
        time: args.time,
        light_paths: args.light_paths,
        samples: args.samples_per_pass,
        vpl: args.vpl.options(),
        ..args.common.config()
    };
    let dir = output::scene_directory(&args.scene);
    let summary = wisp::report::reference::render_reference(&scene, &config, &dir)
        .with_context(|| format!("reference for {}", scene.source))?;
    say!("{summary}");
    Ok(())
}

fn run_bench(args: BenchArgs) -> Result<()> {
    let scene = load(args.scene.as_deref(), false)?;
    let config = wisp::report::bench::BenchConfig {
        light_paths: args.light_paths,
        threads: args.threads,
        grid: args.grid,
        repeats: args.repeats,
        scaling: args.scaling,
        tree_only: args.tree,
    };
    for (key, value) in wisp::report::bench::run(&scene, &config)? {
        say!("{key}={value}");
    }
    Ok(())
}

fn run_merge(args: MergeArgs) -> Result<()> {
    say!(
        "{}",
        output::merge(&args.parts, &args.output, args.exposure, args.allow_partial)?
    );
    Ok(())
}

fn run_compare(args: CompareArgs) -> Result<()> {
    let scene = load(Some(&args.scene), args.common.approximate)?;
    let reference =
        wisp::report::reference::of_scene(&args.scene, args.reference.as_deref(), &scene)?;
    let out_dir = args
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("compare-{}", scene.name)));
    let mut methods: Vec<wisp::report::compare::Variant> =
        args.methods.iter().map(|&m| m.into()).collect();
    for text in &args.with {
        methods.push(variant(text)?);
    }
    let config = wisp::report::compare::CompareConfig {
        methods,
        base: RenderConfig {
            light_paths: args.light_paths,
            vpl: args.vpl.options(),
            ..args.common.config()
        },
        seconds: args.time,
        seeds: args.seeds,
        target: args.target_relmse,
    };
    let summary = wisp::report::compare::compare(&scene, &reference, &config, &out_dir)?;
    say!("{}", wisp::report::compare::markdown(&summary));
    let maps: Vec<String> = config
        .methods
        .iter()
        .map(|m| wisp::report::compare::flip_map_name(&m.label))
        .collect();
    say!(
        "wrote {0}/convergence.png, {0}/convergence.svg, {0}/images.png, {0}/summary.md, {0}/summary.json and the FLIP maps {0}/{{{1}}}",
        out_dir.display(),
        maps.join(",")
    );
    Ok(())
}

fn run_flip(args: FlipArgs) -> Result<()> {
    use wisp::report::flip;
    if let Some(o) = &args.output {
        output::check_writable(o, "output")?;
    }
    let reference = wisp::film::Image::read_exr(&args.reference)?;
    let test = wisp::film::Image::read_exr(&args.test)?;
    let result = flip::hdr_flip(&reference, &test, args.ppd)?;
    say!("mean_flip={:.6}", result.mean);
    say!("ppd={}", args.ppd);
    if let Some(e) = result.exposures {
        say!("start_exposure={:.6}", e.start);
        say!("stop_exposure={:.6}", e.stop);
        say!("exposures={}", e.count);
    }
    if let Some(o) = &args.output {
        if o.extension().is_some_and(|e| e.eq_ignore_ascii_case("exr")) {
            let map = wisp::film::Image {
                width: result.width,
                height: result.height,
                pixels: result.map.iter().map(|&v| glam::Vec3::splat(v)).collect(),
            };
            map.write_exr(o)?;
        } else {
            flip::write_map_png(&result, o)?;
        }
        say!("wrote={}", o.display());
    }
    Ok(())
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Render(args)) => run_render(args),
        Some(Command::Reference(args)) => run_reference(args).map(|()| false),
        Some(Command::Bench(args)) => run_bench(args).map(|()| false),
        Some(Command::Merge(args)) => run_merge(args).map(|()| false),
        Some(Command::Compare(args)) => run_compare(args).map(|()| false),
        Some(Command::Flip(args)) => run_flip(args).map(|()| false),
        Some(Command::Export(args)) => run_export(args).map(|()| false),
        None => run_render(DefaultRender::parse_from(["wisp"]).args),
    };
    match result {
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::exit(1);
        }
        Ok(true) => std::process::exit(EXIT_INTERRUPTED),
        Ok(false) => {}
    }
}
