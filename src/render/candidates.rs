//! What the automatic method choice tries and what it found ([`super::choice`]): the
//! candidate configurations of a scene, each candidate's trial, the choice.

use crate::options::{Method, VplOptions};
use crate::scene::Scene;
use serde::Serialize;

/// One configuration the pilot tries.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Candidate {
    /// How the command line would ask for it.
    pub label: String,
    pub method: Method,
    #[serde(skip)]
    pub vpl: VplOptions,
}

/// What the pilot measured of a candidate.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Trial {
    pub candidate: Candidate,
    /// The estimated relMSE of one pilot image.
    pub relmse: f64,
    /// The pilot's work, in the allocation's ray units, projected to the render's pixels.
    pub cost: f64,
    /// The share of the relMSE in the plain part (the rest is the VPL sum's).
    pub plain_share: f64,
    /// The error times work of the best balance of camera samples and light paths (smaller
    /// is better).
    pub error_work: f64,
    /// Why the candidate cannot win, if it cannot (a weighted method whose denominators miss
    /// part of the gathering mass: a bias the difference of two pilots does not see).
    pub disqualified: Option<String>,
}

/// The pilot's outcome: the winner and every trial, for the statistics.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Choice {
    pub chosen: Candidate,
    pub trials: Vec<Trial>,
    /// Why a candidate was not tried, if one was not (the VPL methods on a scene they cannot
    /// render).
    pub left_out: Option<String>,
    /// Wall time the pilot took.
    pub seconds: f64,
}

impl Choice {
    /// One line for the progress output: what was chosen and how it compared.
    pub fn summary(&self) -> String {
        let best = self
            .trials
            .iter()
            .find(|t| t.candidate == self.chosen)
            .map_or(f64::NAN, |t| t.error_work);
        let others: Vec<String> = self
            .trials
            .iter()
            .filter(|t| t.candidate != self.chosen)
            .map(|t| match &t.disqualified {
                Some(why) => format!("{} left out: {why}", t.candidate.label),
                None => format!("{} {:.1}x", t.candidate.label, t.error_work / best),
            })
            .collect();
        format!(
            "chose {} by a {:.1} s pilot (error x work, against it: {})",
            self.chosen.label,
            self.seconds,
            others.join(", ")
        )
    }
}

/// The configurations the pilot tries on `scene`: the path tracer, and where the VPL methods
/// can render it the compensated sum with and without resampling and single-step weighting.
pub fn candidates(scene: &Scene) -> (Vec<Candidate>, Option<String>) {
    let pt = Candidate {
        label: "pt".into(),
        method: Method::Pt,
        vpl: VplOptions::default(),
    };
    if let Some(why) = scene.vpl_unsupported() {
        return (vec![pt], Some(format!("the VPL methods: {why}")));
    }
    let compensated = VplOptions {
        glimit: Some(30.0),
        compensate: true,
        ..VplOptions::default()
    };
    let resampled = VplOptions {
        oversample: 16,
        ..compensated.clone()
    };
    let vpl = |label: &str, method, vpl| Candidate {
        label: label.into(),
        method,
        vpl,
    };
    let list = vec![
        pt,
        vpl("vpl --glimit 30 --compensate", Method::Vpl, compensated),
        vpl(
            "vpl --glimit 30 --compensate --oversample 16",
            Method::Vpl,
            resampled,
        ),
        vpl("wis-step", Method::WisStep, VplOptions::default()),
    ];
    (list, None)
}
