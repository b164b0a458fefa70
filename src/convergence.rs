//! Error against run time (DESIGN.md section 8): a record after every pass.
//!
//! With a reference, each record holds RMSE, relMSE, MAPE and the spike fraction of the image
//! so far. Without one (and with one, for comparison) it holds the relMSE estimated from the two
//! half buffers of even and odd passes: for an unbiased method the halves are independent
//! estimates with twice the variance of the full image, so `relMSE(full) ~ relMSE(a, b) / 4`.
//! For a biased method (the WIS ratio estimators, clamped VPLs) the halves share the bias, so the
//! estimate measures only the noise, not the distance to the converged image.

use crate::film::{write_atomically, Image};
use crate::metrics::{errors, Errors};
use crate::render::Accumulator;
use crate::stats::RayCounts;
use anyhow::Result;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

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
    /// `relMSE(a, b) / 4` of the half buffers (see the module doc).
    pub relmse_estimate: f64,
}

/// relMSE of the two half images against each other, divided by four: the estimated relMSE
/// of the full image for an unbiased method.
pub fn halves_estimate(acc: &Accumulator) -> f64 {
    if acc.passes < 2 {
        return f64::INFINITY;
    }
    let (a, b) = acc.halves();
    let mut sum = 0.0;
    for (p, q) in a.pixels.iter().zip(&b.pixels) {
        for c in 0..3 {
            let m = 0.5 * (p[c] as f64 + q[c] as f64);
            sum += (p[c] as f64 - q[c] as f64).powi(2) / (m * m + 0.01);
        }
    }
    sum / (3 * a.pixels.len()).max(1) as f64 / 4.0
}

/// The record of the image `image` after `passes` passes.
pub fn record(
    acc: &Accumulator,
    image: &Image,
    reference: Option<&Image>,
    seconds_total: f64,
    seconds: f64,
    rays: RayCounts,
) -> Record {
    Record {
        passes: acc.passes,
        seconds_total,
        seconds,
        rays,
        reference: reference.map(|r| errors(image, r)),
        relmse_estimate: halves_estimate(acc),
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
    vpl: &'a crate::render::VplOptions,
    stats: &'a crate::stats::Stats,
    curve: &'a [Record],
}

/// Writes the JSON report of a render to `path`.
pub fn write_report(
    config: &crate::render::RenderConfig,
    out: &crate::render::RenderOutput,
    path: &Path,
) -> Result<()> {
    let report = Report {
        method: config.method.name(),
        passes: config.passes,
        time: config.time,
        light_paths: config.light_paths,
        seed: config.seed,
        threads: out.stats.threads,
        backend: out.stats.backend.clone(),
        vpl: &config.vpl,
        stats: &out.stats,
        curve: &out.curve,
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
    use crate::transport::PixelSample;
    use glam::Vec3;

    #[test]
    fn halves_estimate_by_hand() {
        // One pixel; even passes give 1, odd passes 3: halves 1 and 3, mean 2:
        // (1-3)^2 / (4 + 0.01) / 4 per channel.
        let mut acc = Accumulator::new(1, 1);
        for pass in 0..4 {
            let v = if pass % 2 == 0 { 1.0 } else { 3.0 };
            acc.add_pass(pass, &[PixelSample::plain(Vec3::splat(v))]);
        }
        let expected = 4.0 / 4.01 / 4.0;
        assert!((halves_estimate(&acc) - expected).abs() < 1e-12);
        assert_eq!(halves_estimate(&Accumulator::new(1, 1)), f64::INFINITY);
    }

    #[test]
    fn csv_has_a_line_per_pass() {
        let curve = vec![Record::default(); 3];
        let csv = to_csv(&curve);
        assert_eq!(csv.lines().count(), 4);
        assert!(csv.starts_with("passes,"));
    }
}
