//! A progress bar that appears only once a render has run for a second, on a terminal only
//! (indicatif draws nothing where stderr is a file or a pipe, so logs stay clean). Without a
//! time budget it counts passes; with one it shows the share done, the larger of the time used
//! and the passes done, since whichever runs out first ends the render, and the seconds left.
//! Its message gives the passes done and the running error estimate.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::sync::atomic::{AtomicBool, Ordering};

/// Steps of the bar of a timed render.
const PER_MILLE: u64 = 1000;

/// The progress line's message after `done` passes of the kind of `pass` (without light
/// paths for the path tracer), saying whether the allocation was chosen, then `detail`.
pub fn describe(
    done: u32,
    pass: &crate::transport::estimator::PassSpec,
    camera_only: bool,
    chosen: bool,
    detail: &str,
) -> String {
    let per_pass = match camera_only {
        true => format!("{} samples", pass.samples),
        false => format!("{} samples, {} light paths", pass.samples, pass.light_paths),
    };
    let how = if chosen { "chosen" } else { "fixed" };
    format!("{done} passes ({per_pass} per pass, {how}), {detail}")
}

/// The seconds of a budget of `budget` left after `elapsed` ("0 s left" once it is spent: the
/// render ends with the pass under way).
pub fn time_left(elapsed: f64, budget: f64) -> String {
    let left = (budget - elapsed).max(0.0);
    if left >= 10.0 {
        format!("{left:.0} s left")
    } else {
        format!("{left:.1} s left")
    }
}

/// Progress of a render.
pub struct Progress {
    bar: Option<ProgressBar>,
    passes: u64,
    time: Option<f64>,
    done: std::sync::atomic::AtomicU64,
    shown: AtomicBool,
}

impl Progress {
    /// A bar over `passes` passes and, if given, a budget of `time` seconds; inert when
    /// `enabled` is false.
    pub fn new(enabled: bool, passes: u64, time: Option<f64>) -> Progress {
        let bar = enabled.then(|| {
            let (len, template) = match time {
                Some(_) => (
                    PER_MILLE,
                    "{bar:40} {percent}% of the budget, {elapsed} elapsed, {prefix} {msg}",
                ),
                None => (
                    passes,
                    "{bar:40} {pos}/{len} passes, {elapsed} elapsed, ETA {eta} {msg}",
                ),
            };
            let bar = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::hidden());
            if let Ok(style) = ProgressStyle::with_template(template) {
                bar.set_style(style);
            }
            bar
        });
        Progress {
            bar,
            passes: passes.max(1),
            time,
            done: 0.into(),
            shown: AtomicBool::new(false),
        }
    }

    /// One pass done, `elapsed` seconds into the work.
    pub fn tick(&self, elapsed: f64) {
        let done = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        if let Some(bar) = &self.bar {
            if elapsed > 1.0 && !self.shown.swap(true, Ordering::Relaxed) {
                bar.set_draw_target(ProgressDrawTarget::stderr());
            }
            match self.time {
                Some(t) => {
                    let share = (elapsed / t).max(done as f64 / self.passes as f64);
                    bar.set_position((share.min(1.0) * PER_MILLE as f64) as u64);
                    bar.set_prefix(time_left(elapsed, t));
                }
                None => bar.inc(1),
            }
        }
    }

    /// A message after the bar.
    pub fn message(&self, msg: String) {
        if let Some(bar) = &self.bar {
            bar.set_message(msg);
        }
    }

    /// Removes the bar.
    pub fn finish(&self) {
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::time_left;

    #[test]
    fn time_left_counts_down_to_zero() {
        assert_eq!(time_left(2.5, 30.0), "28 s left");
        assert_eq!(time_left(25.25, 30.0), "4.8 s left");
        assert_eq!(time_left(31.0, 30.0), "0.0 s left");
    }
}
