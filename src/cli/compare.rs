//! `wisp compare`: several methods with one time budget each against the scene's reference.

use super::choice::choice;
use super::common::{load, CommonArgs};
use super::heading;
use super::vpl::VplArgs;
use anyhow::Result;
use clap::{Args, Parser};
use std::path::PathBuf;
use wisp::options::Method;
use wisp::render::config::DEFAULT_LIGHT_PATHS;
use wisp::render::RenderConfig;
use wisp::report::compare::{self, CompareConfig, Variant};

#[derive(Args, Clone)]
pub struct CompareArgs {
    /// A scene directory (its reference.exr is the reference) or its scene.toml or Mitsuba XML file.
    scene: PathBuf,
    /// Methods, comma-separated.
    #[arg(
        long,
        value_parser = choice::<Method>(),
        value_delimiter = ',',
        default_value = "pt,vpl,wis-step,wis-path"
    )]
    methods: Vec<Method>,
    /// A further configuration with VPL options of its own, as METHOD and options, e.g.
    /// --with "vpl --glimit 30 --compensate" (repeatable; named by the string).
    #[arg(long = "with", value_name = "METHOD [OPTIONS]")]
    with: Vec<String>,
    /// Time budget per method and seed, seconds (each render ends within about half a pass of
    /// it, as for render --time).
    #[arg(long, default_value_t = 10.0, help_heading = heading::TIME)]
    time: f64,
    /// Seeds per method (curves show their spread; 2+ give a bias estimate).
    #[arg(long, default_value_t = 1, help_heading = heading::TIME)]
    seeds: u32,
    /// Light paths per pass (VPL methods).
    #[arg(long, default_value_t = DEFAULT_LIGHT_PATHS, help_heading = heading::TIME)]
    light_paths: u32,
    /// The relMSE whose reaching time the summary reports (default: the median final one).
    #[arg(long, help_heading = heading::ERROR)]
    target_relmse: Option<f64>,
    /// Reference (default: reference.exr in the scene's directory).
    #[arg(long, help_heading = heading::ERROR)]
    reference: Option<PathBuf>,
    /// Output directory (default: compare-<scene>).
    #[arg(short, long, help_heading = heading::OUTPUT)]
    output: Option<PathBuf>,
    #[command(flatten)]
    vpl: VplArgs,
    #[command(flatten)]
    common: CommonArgs,
}

/// One `compare --with` configuration: a method and VPL options of its own.
#[derive(Parser)]
#[command(no_binary_name = true, name = "wisp compare --with")]
struct VariantArgs {
    #[arg(value_parser = choice::<Method>())]
    method: Method,
    #[command(flatten)]
    vpl: VplArgs,
}

/// The configuration of a `compare --with` string.
fn variant(text: &str) -> Result<Variant> {
    let args = VariantArgs::try_parse_from(text.split_whitespace())
        .map_err(|e| anyhow::anyhow!("--with \"{text}\": {}", e.to_string().trim()))?;
    Ok(Variant {
        label: text.split_whitespace().collect::<Vec<_>>().join(" "),
        method: args.method,
        vpl: Some(args.vpl.options()),
    })
}

pub fn run(args: CompareArgs) -> Result<()> {
    let scene = load(Some(&args.scene), args.common.approximate)?;
    let reference =
        wisp::report::reference::of_scene(&args.scene, args.reference.as_deref(), &scene)?;
    let out_dir = args
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("compare-{}", scene.name)));
    let mut methods: Vec<Variant> = args.methods.iter().map(|&m| m.into()).collect();
    for text in &args.with {
        methods.push(variant(text)?);
    }
    let config = CompareConfig {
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
    let summary = compare::compare(&scene, &reference, &config, &out_dir)?;
    say!("{}", compare::markdown(&summary));
    let maps: Vec<String> = config
        .methods
        .iter()
        .map(|m| compare::flip_map_name(&m.label))
        .collect();
    say!(
        "wrote {0}/convergence.png, {0}/convergence.svg, {0}/images.png, {0}/summary.md, {0}/summary.json and the FLIP maps {0}/{{{1}}}",
        out_dir.display(),
        maps.join(",")
    );
    Ok(())
}
