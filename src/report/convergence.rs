//! Error against run time (docs/design.md section 8): a record after every pass, taken by a
//! [`Recorder`] that watches the render loop.
//!
//! With a reference, each record holds RMSE, relMSE, MAPE and the spike fraction of the image
//! so far. Without one (and with one, for comparison) it holds the relMSE estimated from the two
//! half buffers of even and odd passes: for an unbiased method the halves are independent
//! estimates with twice the variance of the full image ([`crate::film::Accumulator::noise`]).
//! For a biased method (the WIS ratio estimators, clamped VPLs) the halves share the bias, so the
//! estimate measures only the noise, not the distance to the converged image.

use super::flip::FlipSummary;
use super::metrics::{errors, Errors};
use crate::film::{write_atomically, Image};
use crate::options::VplOptions;
use crate::render::{Observer, PassReport, RenderConfig, Stats};
use crate::stats::RayCounts;
use anyhow::Result;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The state of a render after one pass.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Record {
    /// Passes done so far.
    pub passes: u32,
    /// Wall time since the start of the command (load and BVH build included).
    pub seconds_total: f64,
    /// Wall time of the passes alone.
    pub seconds: f64,
    pub rays: RayCounts,
    /// Errors against the reference, when there is one.
    pub reference: Option<Errors>,
    /// The relMSE estimated from the half buffers (see the module doc).
    pub relmse_estimate: f64,
}

/// Takes a [`Record`] after every pass of a render, against `reference` where there is one.
#[derive(Clone, Debug, Default)]
pub struct Recorder<'a> {
    pub reference: Option<&'a Image>,
    pub records: Vec<Record>,
    /// Raised (by a signal handler) to end the render after the current pass.
    pub stop: Option<Arc<AtomicBool>>,
    /// Writes checkpoints as the render goes (`--checkpoint`).
    pub checkpoint: Option<super::checkpoint::Checkpointer>,
}

impl<'a> Recorder<'a> {
    /// A recorder measuring against `reference` (if any).
    pub fn new(reference: Option<&'a Image>) -> Recorder<'a> {
        Recorder {
            reference,
            records: Vec::new(),
            stop: None,
            checkpoint: None,
        }
    }

    /// `(seconds, relMSE against the reference)` after every pass.
    pub fn relmse_curve(&self) -> Vec<(f64, f64)> {
        self.records
            .iter()
            .filter_map(|r| r.reference.map(|e| (r.seconds, e.relmse)))
            .collect()
    }
}

impl Observer for Recorder<'_> {
    fn pass_done(&mut self, report: &PassReport) -> Option<String> {
        let reference = self
            .reference
            .map(|r| errors(&report.accumulator.image(), r));
        self.records.push(Record {
            passes: report.accumulator.passes(),
            seconds_total: report.seconds_total,
            seconds: report.seconds,
            rays: report.rays,
            reference,
            relmse_estimate: report.relmse_estimate,
        });
        if let Some(c) = &mut self.checkpoint {
            if let Err(e) = c.pass_done(report) {
                eprintln!("warning: no checkpoint written: {e:#}");
            }
        }
        reference.map(|e| {
            format!(
                "relMSE {:.2e} (estimate {:.2e})",
                e.relmse, report.relmse_estimate
            )
        })
    }

    fn stop_requested(&self) -> bool {
        self.stop.as_ref().is_some_and(|s| s.load(Ordering::SeqCst))
    }
}

/// The curve as CSV, one line per pass.
pub fn to_csv(curve: &[Record]) -> String {
    let mut s =
        String::from("passes,seconds_total,seconds,rays,rmse,relmse,mape,spikes,relmse_estimate\n");
    for r in curve {
        let e = r.reference.unwrap_or(Errors {
            rmse: f64::NAN,
            relmse: f64::NAN,
            mape: f64::NAN,
            spikes: f64::NAN,
        });
        let _ = writeln!(
            s,
            "{},{:.6},{:.6},{},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e}",
            r.passes,
            r.seconds_total,
            r.seconds,
            r.rays.total(),
            e.rmse,
            e.relmse,
            e.mape,
            e.spikes,
            r.relmse_estimate
        );
    }
    s
}

/// The JSON report of a render: its settings, statistics and curve.
#[derive(Serialize)]
struct Report<'a> {
    method: &'a str,
    passes: u32,
    time: Option<f64>,
    light_paths: u32,
    seed: u64,
    threads: usize,
    backend: String,
    vpl: &'a VplOptions,
    stats: &'a Stats,
    /// HDR-FLIP of the final image against the reference (not per pass: see `write_render`).
    flip: Option<&'a FlipSummary>,
    curve: &'a [Record],
}

/// Writes the JSON report of a render (its settings, statistics, the final image's HDR-FLIP
/// against the reference where given, and the curve) to `path`.
pub fn write_report(
    config: &RenderConfig,
    stats: &Stats,
    curve: &[Record],
    flip: Option<&FlipSummary>,
    path: &Path,
) -> Result<()> {
    let report = Report {
        method: config.method.name(),
        passes: config.passes,
        time: config.time,
        light_paths: config.light_paths,
        seed: config.seed,
        threads: stats.threads,
        backend: stats.backend.clone(),
        vpl: &config.vpl,
        stats,
        flip,
        curve,
    };
    let text = serde_json::to_string_pretty(&report)?;
    write_atomically(path, |tmp| Ok(std::fs::write(tmp, text)?))
}

/// Writes the CSV of `curve` to `path`.
pub fn write_csv(curve: &[Record], path: &Path) -> Result<()> {
    let text = to_csv(curve);
    write_atomically(path, |tmp| Ok(std::fs::write(tmp, text)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_has_a_line_per_pass() {
        let curve = vec![Record::default(); 3];
        let csv = to_csv(&curve);
        assert_eq!(csv.lines().count(), 4);
        assert!(csv.starts_with("passes,"));
    }
}
