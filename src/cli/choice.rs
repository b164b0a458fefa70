//! The flags whose values are the library's named options (`wisp::options::Named`): their
//! possible values, each with the line `--help` shows for it.

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use wisp::options::{
    GatherMode, GatherModel, LightSelection, Method, Named, Normalize, Sampler, TileOrder,
};

/// A named option with a line of help for each value.
pub trait Described: Named + Send + Sync {
    /// What the value does, as `--help` lists it.
    fn help(&self) -> &'static str;
}

/// The value parser of a flag taking one of `T`'s names: clap lists them (with their help) and
/// refuses any other, as for a `clap::ValueEnum`.
pub fn choice<T: Described>() -> impl TypedValueParser<Value = T> {
    let values = T::ALL
        .iter()
        .map(|v| PossibleValue::new(v.name()).help(v.help()));
    PossibleValuesParser::new(values).map(|name: String| {
        *T::ALL
            .iter()
            .find(|v| v.name() == name)
            .expect("clap accepts only the listed names")
    })
}

/// `--method`: a method, or `auto` for the automatic choice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MethodArg {
    Auto,
    Named(Method),
}

impl MethodArg {
    /// The method named, if one is.
    pub fn method(self) -> Option<Method> {
        match self {
            MethodArg::Auto => None,
            MethodArg::Named(m) => Some(m),
        }
    }
}

/// The value parser of `--method`: `auto` or one of the methods' names, each listed with its
/// help.
pub fn method_arg() -> impl TypedValueParser<Value = MethodArg> {
    let auto = PossibleValue::new("auto").help(
        "Choose by a short pilot of pt, the compensated VPL sum and wis-step (the default where \
         the scene names no method)",
    );
    let values = std::iter::once(auto).chain(
        Method::ALL
            .iter()
            .map(|v| PossibleValue::new(v.name()).help(v.help())),
    );
    PossibleValuesParser::new(values).map(|name: String| {
        match Method::ALL.iter().find(|v| v.name() == name) {
            Some(&m) => MethodArg::Named(m),
            None => MethodArg::Auto,
        }
    })
}

impl Described for Method {
    fn help(&self) -> &'static str {
        match self {
            Method::Pt => "Reference path tracer (NEE + BSDF sampling with MIS)",
            Method::Vpl => "Plain VPL sum (optionally clamped with --clamp)",
            Method::WisStep => "VPLs with single-step weighted importance sampling (kNN densities)",
            Method::WisPath => "VPLs with full-path weighted importance sampling",
            Method::WisHybrid => {
                "VPLs with single-step weighting of the singular part of each connection only \
                 (where `G` exceeds a bound that grows with the passes); the bounded part is \
                 summed plainly"
            }
            Method::Vsl => {
                "Virtual spherical lights: each VPL spread over a sphere of its kNN radius \
                 (biased)"
            }
            Method::Ao => "Ambient occlusion (debug view)",
            Method::Normals => "Geometric normals (debug view)",
        }
    }
}

impl Described for Normalize {
    fn help(&self) -> &'static str {
        match self {
            Normalize::None => {
                "The paper's estimators as they are: too bright by `1/m(x)` where mass is missing"
            }
            Normalize::Escape => {
                "Add the escaped share of gathering samples to the denominator (unbiased estimate)"
            }
            Normalize::Object => {
                "Divide the denominator by the covered share of gathering walks per object \
                 (biased)"
            }
        }
    }
}

impl Described for GatherModel {
    fn help(&self) -> &'static str {
        match self {
            GatherModel::RrConnect => {
                "The paper's: continue with `q`, on termination connect to a light point \
                 sampled by `pL`"
            }
            GatherModel::ContinueOccluded => {
                "Terminate at `z` with `(1 - q) v(z)`, continue with `q + (1 - q)(1 - v(z))`; \
                 `v(z)` is the visibility of the lights from `z`, estimated at shooting time"
            }
            GatherModel::NoRr => {
                "Never terminate by roulette: the walk ends by hitting an emitter through BSDF \
                 sampling"
            }
        }
    }
}

impl Described for GatherMode {
    fn help(&self) -> &'static str {
        match self {
            GatherMode::Auto => {
                "`tree` where a camera sample would otherwise gather 4096 times --tree-samples \
                 VPLs or more (and --shadow-roulette is not given), else `all`"
            }
            GatherMode::All => "One shadow ray to every VPL of the sample's subset",
            GatherMode::Tree => {
                "--tree-samples VPLs drawn through a light tree, each weighted by its inverse \
                 probability (unbiased for the full sum)"
            }
        }
    }
}

impl Described for LightSelection {
    fn help(&self) -> &'static str {
        match self {
            LightSelection::Auto => "`tree` for a scene with at least 64 emitters, else `power`",
            LightSelection::Power => "By emitted power alone, the same for every shading point",
            LightSelection::Tree => {
                "Through a light tree over the emitters, by their importance at the shading point"
            }
        }
    }
}

impl Described for TileOrder {
    fn help(&self) -> &'static str {
        match self {
            TileOrder::Scanline => "Rows of tiles from the top",
            TileOrder::CenterOut => "Nearest the image centre first",
            TileOrder::Shuffled => "A random permutation drawn from the seed",
        }
    }
}

impl Described for Sampler {
    fn help(&self) -> &'static str {
        match self {
            Sampler::Sobol => {
                "Scrambled Sobol points for the pixel position and the first vertex's light and \
                 BSDF samples, stratified over all of a pixel's passes"
            }
            Sampler::Independent => "Everything from the pixel's random stream (for ablations)",
        }
    }
}
