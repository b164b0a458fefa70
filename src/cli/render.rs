//! `wisp render`: load the scene, plan the outputs, configure, render, write, summarize.

use super::choice::{method_arg, MethodArg};
use super::common::{load, CommonArgs};
use super::interrupt::Signals;
use super::vpl::{self, VplArgs};
use super::{heading, Outcome};
use anyhow::{bail, Result};
use clap::{ArgMatches, Args, Parser};
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;
use wisp::options::Shard;
use wisp::render::shard::{read_checkpoint, Provenance};
use wisp::render::{render_observed, RenderConfig, RenderOutput, Resume};
use wisp::report::checkpoint::{checkpoint_path, Checkpointer};
use wisp::report::convergence::Recorder;
use wisp::report::output::{self, RenderFiles};
use wisp::scene::{RenderDefaults, Scene};

#[derive(Args, Clone)]
pub struct RenderArgs {
    /// A scene directory, its scene.toml or a Mitsuba XML file (default: the built-in Cornell box).
    scene: Option<PathBuf>,
    /// Rendering method (default: the scene's, else chosen by a pilot: auto).
    #[arg(long, value_parser = method_arg())]
    method: Option<MethodArg>,
    /// Output EXR (a PNG preview is written beside it).
    #[arg(short, long, help_heading = heading::OUTPUT)]
    output: Option<PathBuf>,
    /// Write statistics as JSON.
    #[arg(long, help_heading = heading::OUTPUT)]
    stats: Option<PathBuf>,
    /// Exposure of the PNG preview in stops.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true,
          value_parser = super::common::exposure, help_heading = heading::OUTPUT)]
    exposure: f32,
    /// Render at WxH instead of the scene camera's resolution (same camera and field of view).
    #[arg(long, value_name = "WxH", help_heading = heading::OUTPUT)]
    resolution: Option<wisp::scene::camera::Resolution>,
    /// Passes to render (default: the scene's, else 16; with --time alone, no limit).
    ///
    /// A pass is --samples-per-pass camera samples per pixel and, for the VPL methods, one
    /// fresh set of --light-paths light paths. The render stops after --passes passes or at
    /// --time, whichever comes first; --passes alone is not cut short by the scene's time.
    #[arg(long, help_heading = heading::TIME)]
    passes: Option<u32>,
    /// Time budget of the passes in seconds; the render ends within about half a pass of it.
    ///
    /// Counted from the first pass (loading and the BVH build are not counted). After each
    /// pass (so at least one is rendered) the render stops if another pass as long as the last
    /// would end more than half a pass past the budget. --time alone is not cut short by the
    /// scene's pass count.
    #[arg(long, allow_hyphen_values = true, help_heading = heading::TIME)]
    time: Option<f64>,
    /// Light paths per pass, VPL methods (default: the scene's, else chosen per pass).
    ///
    /// Without --light-paths and --samples-per-pass (and the scene's light_paths and samples),
    /// each pass's light paths and camera samples are chosen from the noise and cost measured
    /// so far; with either fixed (or with --shard), the other defaults to 1024 light paths or
    /// 1 sample.
    #[arg(long, help_heading = heading::TIME)]
    light_paths: Option<u32>,
    /// Camera samples per pixel and pass (default: the scene's, else chosen per pass).
    ///
    /// The VPL methods gather each sample from one interleaved subset of the pass's VPLs.
    /// Chosen per pass, with the light paths, as --light-paths says.
    #[arg(long, help_heading = heading::TIME)]
    samples_per_pass: Option<u32>,
    /// Stop once the relMSE estimated from the even and odd half buffers falls below this
    /// (checked after each pass).
    #[arg(long, allow_hyphen_values = true, help_heading = heading::TIME, hide_short_help = true)]
    target_error: Option<f64>,
    /// Reference EXR: the error against it after every pass, and the final HDR-FLIP.
    ///
    /// Writes OUT.convergence.csv, OUT.report.json, OUT.convergence.png and .svg (relMSE
    /// against time), and the final image's HDR-FLIP map OUT.flip.png.
    #[arg(long, help_heading = heading::ERROR)]
    reference: Option<PathBuf>,
    #[command(flatten)]
    vpl: VplArgs,
    /// Render passes I, I+N, ... only and write a partial file for `wisp merge` (as -o, default
    /// <scene>.part-I-of-N.exr).
    #[arg(long, value_name = "I/N", help_heading = heading::BATCH, hide_short_help = true)]
    shard: Option<Shard>,
    /// Write a checkpoint (OUT.checkpoint.exr) every S seconds and when interrupted; removed
    /// when the render completes.
    #[arg(long, value_name = "S", help_heading = heading::BATCH, hide_short_help = true)]
    checkpoint: Option<f64>,
    /// Continue the render of a checkpoint (same scene, options and seed); the result is
    /// bit-identical to the uninterrupted render. --time then counts this run's seconds.
    #[arg(long, value_name = "FILE", help_heading = heading::BATCH, hide_short_help = true)]
    resume: Option<PathBuf>,
    /// Refuse to start a render whose predicted peak memory exceeds SIZE (512M, 8G, ...;
    /// default: the memory available).
    #[arg(long, value_name = "SIZE", value_parser = wisp::render::memory::parse_size,
          help_heading = heading::BATCH, hide_short_help = true)]
    max_memory: Option<u64>,
    #[command(flatten)]
    common: CommonArgs,
}

/// The arguments of `wisp` alone: `render` with every default.
#[derive(Parser)]
struct DefaultRender {
    #[command(flatten)]
    args: RenderArgs,
}

impl RenderArgs {
    /// `render` with every default (what `wisp` alone renders).
    pub fn defaults() -> RenderArgs {
        DefaultRender::parse_from(["wisp"]).args
    }
}

/// Runs `render`; `matches` are the ones `args` came from (none: every flag is a default).
pub fn run(args: RenderArgs, matches: Option<&ArgMatches>) -> Result<Outcome> {
    let signals = Signals::install();
    let t_load = Instant::now();
    let scene = load_scene(&args)?;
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
    let mut config = configure(&args, &scene, t_load.elapsed().as_secs_f64())?;
    let automatic = match args.method {
        Some(m) => m == MethodArg::Auto,
        None => scene.defaults.method.is_none(),
    };
    if automatic {
        let choice = wisp::render::choice::choose(&scene, &config)?;
        if !args.common.quiet {
            eprintln!("{}: {}", scene.name, choice.summary());
        }
        config = config.with_choice(choice);
    }
    warn_ignored(&config, matches.map(vpl::given).unwrap_or_default());
    let config = resume(&args, &scene, config)?;
    let mut recorder = Recorder::new(reference.as_ref());
    recorder.stop = Some(signals.stop.clone());
    recorder.checkpoint = checkpointer(&args, &scene, &config, &files)?;
    let mut out = render(&scene, &config, &mut recorder)?;
    if out.stats.interrupted && out.stats.passes == 0 {
        eprintln!("interrupted before the first pass was done: nothing written");
        return Ok(Outcome::Interrupted);
    }
    signals.writing();
    write(&files, &scene, &config, &mut out, &recorder, args.exposure)?;
    Ok(summarize(&out))
}

/// The scene, at `--resolution` if given.
fn load_scene(args: &RenderArgs) -> Result<Scene> {
    let mut scene = load(args.scene.as_deref(), args.common.approximate)?;
    if let Some(r) = args.resolution {
        scene.camera =
            (scene.camera.with_resolution(r.width, r.height)).map_err(anyhow::Error::msg)?;
    }
    Ok(scene)
}

/// The render's configuration: the command line, else the scene's `[render]` table, else the
/// built-in defaults.
fn configure(args: &RenderArgs, scene: &Scene, setup_seconds: f64) -> Result<RenderConfig> {
    let requested = RenderDefaults {
        method: args.method.and_then(MethodArg::method),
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
    Ok(RenderConfig {
        vpl: args.vpl.options(),
        shard: args.shard,
        target_error: args.target_error,
        max_memory: args.max_memory,
        setup_seconds,
        ..args.common.config()
    }
    .resolve(requested, &scene.defaults))
}

/// Names the VPL flags given (`given`) in a warning if the method has no VPLs.
fn warn_ignored(config: &RenderConfig, given: Vec<String>) {
    if !config.method.uses_vpls() && !given.is_empty() {
        eprintln!(
            "warning: {} ({}) has no VPLs and ignores {}",
            config.method.name(),
            config.method_origin,
            given.join(", ")
        );
    }
}

/// The shard this render is (the whole render: 0/1).
fn shard(args: &RenderArgs) -> Shard {
    args.shard.unwrap_or(Shard { index: 0, count: 1 })
}

/// `config`, continuing the checkpoint `--resume` names (refused if it is another render's).
fn resume(args: &RenderArgs, scene: &Scene, config: RenderConfig) -> Result<RenderConfig> {
    let Some(path) = &args.resume else {
        return Ok(config);
    };
    let (accumulator, provenance, state) = read_checkpoint(path)?;
    provenance.check_resumable_by(&Provenance::of(scene, &config, shard(args), 0), path)?;
    Ok(RenderConfig {
        resume: Some(Arc::new(Resume { accumulator, state })),
        ..config
    })
}

/// The checkpoint writer of `--checkpoint S`.
fn checkpointer(
    args: &RenderArgs,
    scene: &Scene,
    config: &RenderConfig,
    files: &RenderFiles,
) -> Result<Option<Checkpointer>> {
    let Some(every) = args.checkpoint else {
        return Ok(None);
    };
    if !(every >= 0.0 && every.is_finite()) {
        bail!("--checkpoint {every}: expected a number of seconds, 0 or more");
    }
    let path = checkpoint_path(&files.image);
    let provenance = Provenance::of(scene, config, shard(args), 0);
    Ok(Some(Checkpointer::new(path, every, provenance)))
}

/// Renders, with the load's phases in the statistics; prints the render's warnings.
fn render(scene: &Scene, config: &RenderConfig, recorder: &mut Recorder) -> Result<RenderOutput> {
    let mut out = render_observed(scene, config, recorder)?;
    out.stats.phases.insert("load".into(), config.setup_seconds);
    for (phase, seconds) in &scene.load_phases {
        out.stats.phases.insert(phase.clone(), *seconds);
    }
    for w in &out.stats.warnings {
        eprintln!("warning: {w}");
    }
    Ok(out)
}

/// Writes the outputs (and, if interrupted, the checkpoint; once complete, removes it).
fn write(
    files: &RenderFiles,
    scene: &Scene,
    config: &RenderConfig,
    out: &mut RenderOutput,
    recorder: &Recorder,
    exposure: f32,
) -> Result<()> {
    let interrupted = out.stats.interrupted;
    if let (Some(c), true) = (&recorder.checkpoint, interrupted) {
        c.write(&out.accumulator, &out.state)?;
        eprintln!(
            "wrote the checkpoint {} (continue with --resume)",
            c.path.display()
        );
    }
    for line in output::write_render(files, scene, config, out, recorder, exposure)? {
        say!("{line}");
    }
    if let (Some(c), false) = (&recorder.checkpoint, interrupted) {
        c.remove()?;
    }
    Ok(())
}

/// How the render ended, said if by an interrupt.
fn summarize(out: &RenderOutput) -> Outcome {
    if !out.stats.interrupted {
        return Outcome::Done;
    }
    eprintln!(
        "interrupted: the outputs hold the {} passes done",
        out.stats.passes
    );
    Outcome::Interrupted
}
