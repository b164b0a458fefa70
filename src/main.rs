//! The `wisp` command line: parses arguments, builds the configuration, calls the library.

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::time::Instant;
use wisp::accel::BackendKind;
use wisp::film::{preview_path, write_atomically};
use wisp::render::{render, Method, Normalize, RenderConfig, TileOrder, VplOptions};
use wisp::scene::{builtin_cornell_box, load_scene, Scene};
use wisp::transport::path_ratio::GatherModel;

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
}

#[derive(Args, Clone)]
struct CompareArgs {
    /// A scene directory (its reference.exr is the reference) or its scene.toml.
    scene: PathBuf,
    /// Methods, comma-separated.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "pt,vpl,wis-step,wis-path"
    )]
    methods: Vec<Method>,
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
    #[arg(long, default_value_t = 1024)]
    light_paths: u32,
    /// Output directory (default: compare-<scene>).
    #[arg(short, long)]
    output: Option<PathBuf>,
    #[command(flatten)]
    vpl: VplArgs,
    #[command(flatten)]
    common: CommonArgs,
}

fn run_compare(args: CompareArgs) -> Result<()> {
    let scene = load_scene(&args.scene)?;
    let dir = scene_directory(&args.scene);
    let reference_path = args
        .reference
        .clone()
        .unwrap_or_else(|| dir.join("reference.exr"));
    if !reference_path.is_file() {
        bail!(
            "{}: no reference (render one with `wisp reference {}` or pass --reference)",
            reference_path.display(),
            args.scene.display()
        );
    }
    let reference = wisp::reference::load_for(&reference_path, &scene)?;
    if !(args.time.is_finite() && args.time > 0.0) {
        bail!(
            "--time must be a positive number of seconds, got {}",
            args.time
        );
    }
    let out_dir = args
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("compare-{}", scene.name)));
    let config = wisp::compare::CompareConfig {
        methods: args.methods.clone(),
        base: RenderConfig {
            light_paths: args.light_paths,
            vpl: args.vpl.options(),
            ..args.common.config()
        },
        seconds: args.time,
        seeds: args.seeds,
        target: args.target_relmse,
    };
    let summary = wisp::compare::compare(&scene, &reference, &config, &out_dir)?;
    say!("{}", wisp::compare::markdown(&summary));
    say!(
        "wrote {0}/convergence.png, {0}/convergence.svg, {0}/images.png, {0}/summary.md and {0}/summary.json",
        out_dir.display()
    );
    Ok(())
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
}

fn run_merge(args: MergeArgs) -> Result<()> {
    check_writable(&args.output, "output")?;
    if let Some(p) = args.parts.iter().find(|p| same_file(p, &args.output)) {
        bail!(
            "the output {} would overwrite the partial file {}",
            args.output.display(),
            p.display()
        );
    }
    let acc = wisp::shard::merge(&args.parts)?;
    let image = acc.image();
    let preview = preview_path(&args.output);
    image.write_exr(&args.output)?;
    image.write_png(&preview, args.exposure)?;
    say!(
        "merged {} partial renders ({} passes); wrote {} and {}",
        args.parts.len(),
        acc.passes,
        args.output.display(),
        preview.display()
    );
    Ok(())
}

#[derive(Args, Clone)]
struct BenchArgs {
    /// A scene directory or its scene.toml (default: the built-in Cornell box).
    scene: Option<PathBuf>,
    /// Light paths of the benchmark's VPL set.
    #[arg(long, default_value_t = 1024)]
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
}

fn run_bench(args: BenchArgs) -> Result<()> {
    let scene = load(args.scene.as_deref())?;
    let config = wisp::bench::BenchConfig {
        light_paths: args.light_paths,
        threads: args.threads,
        grid: args.grid,
        repeats: args.repeats,
        scaling: args.scaling,
    };
    for (key, value) in wisp::bench::run(&scene, &config)? {
        say!("{key}={value}");
    }
    Ok(())
}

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
    /// Do not show a progress bar.
    #[arg(long)]
    quiet: bool,
}

impl CommonArgs {
    /// The render settings these options set; the rest are defaults.
    fn config(&self) -> RenderConfig {
        RenderConfig {
            seed: self.seed,
            threads: self.threads,
            backend: self.backend,
            tile_order: self.tile_order,
            progress: !self.quiet,
            ..RenderConfig::default()
        }
    }
}

#[derive(Args, Clone)]
struct RenderArgs {
    /// A scene directory or its scene.toml (default: the built-in Cornell box).
    scene: Option<PathBuf>,
    /// Rendering method.
    #[arg(long, value_enum)]
    method: Option<Method>,
    /// Passes (one sample per pixel each).
    #[arg(long)]
    passes: Option<u32>,
    /// Time budget in seconds (stops after the pass that exceeds it).
    #[arg(long, allow_hyphen_values = true)]
    time: Option<f64>,
    /// Light paths per pass (VPL methods).
    #[arg(long)]
    light_paths: Option<u32>,
    /// Render at WxH instead of the scene camera's resolution (same camera and field of view).
    #[arg(long, value_name = "WxH")]
    resolution: Option<wisp::scene::camera::Resolution>,
    /// Reference image to measure the error against after every pass (writes
    /// OUT.convergence.csv and OUT.report.json).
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
    shard: Option<wisp::shard::Shard>,
    #[command(flatten)]
    common: CommonArgs,
}

/// Options of the VPL methods (DESIGN.md section 6).
#[derive(Args, Clone)]
struct VplArgs {
    /// vpl: clamp |x-y| to at least this fraction of the scene diagonal (biased baseline).
    #[arg(long, allow_hyphen_values = true)]
    clamp: Option<f32>,
    /// wis-step: neighbours of the kNN VPL density.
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
}

impl VplArgs {
    fn options(&self) -> VplOptions {
        VplOptions {
            clamp: self.clamp,
            knn: self.knn,
            gather_model: self.gather_model,
            normalize: self.normalize,
            norm_rays: self.norm_rays,
            norm_walks: self.norm_walks,
            visibility_rays: self.visibility_rays,
            boundary_probes: self.boundary_probes,
        }
    }
}

#[derive(Args, Clone)]
struct ReferenceArgs {
    /// A scene directory or its scene.toml.
    scene: PathBuf,
    /// Passes (samples per pixel).
    #[arg(long, default_value_t = 1024)]
    passes: u32,
    /// Time budget in seconds.
    #[arg(long)]
    time: Option<f64>,
    #[command(flatten)]
    common: CommonArgs,
}

/// The arguments of `wisp` alone: `render` with every default.
#[derive(Parser)]
struct DefaultRender {
    #[command(flatten)]
    args: RenderArgs,
}

fn load(scene: Option<&Path>) -> Result<Scene> {
    match scene {
        Some(path) => load_scene(path),
        None => builtin_cornell_box(),
    }
}

/// The directory of a scene given as a directory or as its `scene.toml`.
fn scene_directory(scene: &Path) -> PathBuf {
    if scene.is_dir() {
        scene.to_path_buf()
    } else {
        scene.parent().map(Path::to_path_buf).unwrap_or_default()
    }
}

/// Fails early, before any rendering, when an output cannot be written.
fn check_writable(path: &Path, what: &str) -> Result<()> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        bail!(
            "{what} {}: the directory {} does not exist",
            path.display(),
            dir.display()
        );
    }
    if path.is_dir() {
        bail!("{what} {} is a directory", path.display());
    }
    Ok(())
}

fn same_file(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => a == b,
    }
}

fn run_render(args: RenderArgs) -> Result<()> {
    let t_load = Instant::now();
    let mut scene = load(args.scene.as_deref())?;
    if let Some(r) = args.resolution {
        scene.camera = scene
            .camera
            .with_resolution(r.width, r.height)
            .map_err(anyhow::Error::msg)?;
    }
    let load_seconds = t_load.elapsed().as_secs_f64();
    let output = args.output.clone().unwrap_or_else(|| match args.shard {
        Some(s) => PathBuf::from(format!(
            "{}.part-{}-of-{}.exr",
            scene.name, s.index, s.count
        )),
        None => PathBuf::from(format!("{}.exr", scene.name)),
    });
    check_writable(&output, "output")?;
    let preview = preview_path(&output);
    if let Some(stats) = &args.stats {
        check_writable(stats, "statistics file")?;
    }
    let reference = match &args.reference {
        Some(r) => {
            if same_file(r, &output) || same_file(r, &preview) {
                bail!(
                    "the output {} would overwrite the reference {}",
                    output.display(),
                    r.display()
                );
            }
            Some(std::sync::Arc::new(wisp::reference::load_for(r, &scene)?))
        }
        None => None,
    };
    if let Some(e) = args.target_error {
        if !(e.is_finite() && e > 0.0) {
            bail!("--target-error must be a positive relMSE, got {e}");
        }
    }

    let method = match (args.method, &scene.defaults.method) {
        (Some(m), _) => m,
        (None, Some(name)) => <Method as clap::ValueEnum>::from_str(name, false).map_err(|_| {
            anyhow::anyhow!("{}: render.method '{name}' is not a method", scene.source)
        })?,
        (None, None) => Method::Pt,
    };
    let config = RenderConfig {
        method,
        passes: args.passes.or(scene.defaults.passes).unwrap_or(16),
        time: args.time.or(scene.defaults.time),
        light_paths: args
            .light_paths
            .or(scene.defaults.light_paths)
            .unwrap_or(1024),
        vpl: args.vpl.options(),
        shard: args.shard,
        reference: reference.clone(),
        target_error: args.target_error,
        setup_seconds: load_seconds,
        ..args.common.config()
    };
    if let Some(t) = config.time {
        if !(t.is_finite() && t > 0.0) {
            bail!("--time must be a positive number of seconds, got {t}");
        }
    }
    let mut out = render(&scene, &config)?;
    out.stats.phases.insert("load".into(), load_seconds);
    for w in &out.stats.warnings {
        eprintln!("warning: {w}");
    }

    let t_out = Instant::now();
    if let Some(shard) = args.shard {
        wisp::shard::write_partial(&out.accumulator, &output)?;
        say!(
            "{}: shard {}/{}: {} passes in {:.2} s; wrote the partial render {} (combine with wisp merge)",
            scene.name,
            shard.index,
            shard.count,
            out.stats.passes,
            out.stats.phases["render"],
            output.display()
        );
        return write_stats(&args, &mut out, t_out);
    }
    out.image.write_exr(&output)?;
    out.image.write_png(&preview, args.exposure)?;
    let mean = out.stats.image_mean;
    say!(
        "{}: {} x {}, {}, {} passes in {:.2} s ({:.1} M rays/s); mean RGB ({:.5}, {:.5}, {:.5})",
        scene.name,
        scene.camera.width,
        scene.camera.height,
        method.name(),
        out.stats.passes,
        out.stats.phases["render"],
        out.stats.rays_per_second * 1e-6,
        mean[0],
        mean[1],
        mean[2]
    );
    if let Some(reference) = &reference {
        let e = wisp::metrics::errors(&out.image, reference);
        say!(
            "against the reference: relMSE {:.3e}, RMSE {:.3e}, MAPE {:.3e}, spikes {:.2e}",
            e.relmse,
            e.rmse,
            e.mape,
            e.spikes
        );
    }
    say!("wrote {} and {}", output.display(), preview.display());
    if reference.is_some() {
        let csv = output.with_extension("convergence.csv");
        let json = output.with_extension("report.json");
        wisp::convergence::write_csv(&out.curve, &csv)?;
        wisp::convergence::write_report(&config, &out, &json)?;
        let curve = wisp::report::plot::Curve {
            label: method.name().into(),
            points: out
                .curve
                .iter()
                .filter_map(|r| r.reference.map(|e| (r.seconds, e.relmse)))
                .collect(),
            band: None,
        };
        let (png, svg) = (
            output.with_extension("convergence.png"),
            output.with_extension("convergence.svg"),
        );
        let title = format!("{}: {} relMSE against time", scene.name, method.name());
        wisp::report::plot::plot_relmse(&[curve], &title, &png, &svg)?;
        say!(
            "wrote {}, {}, {} and {}",
            csv.display(),
            json.display(),
            png.display(),
            svg.display()
        );
    }
    write_stats(&args, &mut out, t_out)
}

fn write_stats(
    args: &RenderArgs,
    out: &mut wisp::render::RenderOutput,
    t_out: Instant,
) -> Result<()> {
    out.stats
        .phases
        .insert("output".into(), t_out.elapsed().as_secs_f64());
    if let Some(path) = &args.stats {
        let json = serde_json::to_string_pretty(&out.stats)?;
        write_atomically(path, |tmp| Ok(std::fs::write(tmp, json)?))?;
        say!("wrote {}", path.display());
    }
    Ok(())
}

fn run_reference(args: ReferenceArgs) -> Result<()> {
    let scene = load_scene(&args.scene)?;
    let dir = scene_directory(&args.scene);
    let config = RenderConfig {
        method: Method::Pt,
        passes: args.passes,
        time: args.time,
        light_paths: 0,
        ..args.common.config()
    };
    let summary = wisp::reference::render_reference(&scene, &config, &dir)
        .with_context(|| format!("reference for {}", scene.source))?;
    say!("{summary}");
    Ok(())
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Some(Command::Render(args)) => run_render(args),
        Some(Command::Reference(args)) => run_reference(args),
        Some(Command::Bench(args)) => run_bench(args),
        Some(Command::Merge(args)) => run_merge(args),
        Some(Command::Compare(args)) => run_compare(args),
        None => run_render(DefaultRender::parse_from(["wisp"]).args),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
