//! The VPL methods' options (docs/design.md section 6), shared by `render`, `reference`,
//! `compare` and each `compare --with` configuration; all of them research knobs, which `-h`
//! leaves out and `--help` groups.

use super::choice::choice;
use super::heading;
use clap::parser::ValueSource;
use clap::{ArgMatches, Args};
use wisp::options::{GatherMode, GatherModel, Normalize, VplOptions};

/// Options of the VPL methods. The order of the fields is the order in which a warning names
/// the flags a method without VPLs ignores ([`given`]).
#[derive(Args, Clone)]
pub struct VplArgs {
    /// vpl: clamp |x-y| to at least this fraction of the scene diagonal (biased baseline).
    #[arg(long, allow_hyphen_values = true, help_heading = heading::REMEDIES,
          hide_short_help = true)]
    pub clamp: Option<f32>,
    /// vpl: bound the geometry term at G / diag^2 (diag the scene diagonal; biased alone);
    /// wis-hybrid: the bound above which a connection is weighted (default 100), grown as the
    /// square root of the passes; 0 turns off a scene's.
    #[arg(long, help_heading = heading::REMEDIES, hide_short_help = true)]
    pub glimit: Option<f32>,
    /// vpl --glimit: recover what the bound clips by Kollig-Keller compensation (unbiased);
    /// `--compensate false` turns off a scene's.
    #[arg(long, num_args = 0..=1, default_missing_value = "true",
          help_heading = heading::REMEDIES, hide_short_help = true)]
    pub compensate: Option<bool>,
    /// BSDF samples of the compensation at the camera vertex (1 at deeper vertices; default:
    /// the scene's, else 2).
    #[arg(long, help_heading = heading::REMEDIES, hide_short_help = true)]
    pub compensation_rays: Option<u32>,
    /// VPL methods: trace a connection contributing less than T times its gather's mean with
    /// probability 0.1, weighted by 10 (unbiased shadow-ray roulette).
    #[arg(long, help_heading = heading::REMEDIES, hide_short_help = true)]
    pub shadow_roulette: Option<f32>,
    /// wis-step, wis-hybrid, vsl: neighbours of the kNN VPL density (vsl: of its radius).
    #[arg(long, default_value_t = 16, help_heading = heading::WEIGHTING, hide_short_help = true)]
    pub knn: usize,
    /// wis-path: the gathering walk whose density the weights use.
    #[arg(long, value_parser = choice::<GatherModel>(), default_value = "rr-connect",
          help_heading = heading::WEIGHTING, hide_short_help = true)]
    pub gather_model: GatherModel,
    /// WIS: missing-mass normalisation (none gives the paper's estimators as they are).
    #[arg(long, value_parser = choice::<Normalize>(), default_value = "escape",
          help_heading = heading::WEIGHTING, hide_short_help = true)]
    pub normalize: Normalize,
    /// Escape samples per shading point (measured for WIS; used by --normalize escape).
    #[arg(long, default_value_t = 4, help_heading = heading::WEIGHTING, hide_short_help = true)]
    pub norm_rays: u32,
    /// Gathering walks per visible object and pass (--normalize object).
    #[arg(long, default_value_t = 64, help_heading = heading::WEIGHTING, hide_short_help = true)]
    pub norm_walks: u32,
    /// Light-visibility rays per VPL (--gather-model continue-occluded).
    #[arg(long, default_value_t = 4, help_heading = heading::WEIGHTING, hide_short_help = true)]
    pub visibility_rays: u32,
    /// wis-step: probe rays per VPL correcting kNN areas at edges and corners (0: the paper's
    /// plain pi r_k^2).
    #[arg(long, default_value_t = 16, help_heading = heading::WEIGHTING, hide_short_help = true)]
    pub boundary_probes: u32,
    /// vpl: shoot F times the light paths and keep about one VPL in F, by importance to what
    /// the camera sees, reweighted (unbiased); 1 keeps every VPL (default: the scene's, else 1).
    #[arg(long, help_heading = heading::REMEDIES, hide_short_help = true)]
    pub oversample: Option<u32>,
    /// VPL methods: gather every VPL (all), or --tree-samples VPLs per camera sample drawn
    /// through a light tree (tree, unbiased for the full sum); auto takes the tree once a
    /// sample would gather 4096 times --tree-samples VPLs or more, unless --shadow-roulette is
    /// given.
    #[arg(long, value_parser = choice::<GatherMode>(), default_value = "auto",
          help_heading = heading::TREES, hide_short_help = true)]
    pub gather: GatherMode,
    /// VPLs drawn per camera sample by --gather tree.
    #[arg(long, default_value_t = 32, help_heading = heading::TREES, hide_short_help = true)]
    pub tree_samples: u32,
}

impl VplArgs {
    /// The options these flags ask for; the rest are defaults.
    pub fn options(&self) -> VplOptions {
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

/// The VPL flags given on the command line that `matches` parsed (with any value, the default
/// one too), as `--name`, in the order [`VplArgs`] declares them: a method without VPLs
/// ignores them, and says so.
pub fn given(matches: &ArgMatches) -> Vec<String> {
    VplArgs::augment_args(clap::Command::new("vpl"))
        .get_arguments()
        .filter(|arg| matches.value_source(arg.get_id().as_str()) == Some(ValueSource::CommandLine))
        .filter_map(|arg| arg.get_long().map(|long| format!("--{long}")))
        .collect()
}
