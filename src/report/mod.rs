//! What a render is measured against and how it is reported (docs/design.md section 8): the
//! layer above the render loop, below the CLI.
//!
//! - [`metrics`]: RMSE, relMSE, MAPE and spikes of an image against a reference;
//! - [`convergence`]: a record after every pass (error against time), CSV and JSON;
//! - [`flip`]: HDR-FLIP, the perceptual error map and its mean, for the final reports;
//! - [`reference`]: converged path-traced references beside each scene, and their checks;
//! - [`compare`]: several methods on one scene at one time budget each;
//! - [`output`]: the files a render writes, named and written in one place;
//! - [`bench`]: throughput on the same rays, and scaling tables;
//! - [`plot`] draws relMSE against seconds on log-log axes, one line per method (with an optional
//!   shaded band for the spread over seeds), as PNG and SVG.
//! - [`montage`] puts rendered images side by side with their false-colour relative error maps
//!   against a reference, as one PNG.
//!
//! Text is drawn by `plotters` with its `ab_glyph` feature from DejaVu Sans, which is compiled into
//! the binary (`assets/DejaVuSans.ttf`, licence in `assets/DejaVuSans-LICENSE.txt`), so the output
//! does not depend on the fonts or fontconfig of the machine. PNGs are drawn into an in-memory RGB
//! buffer and encoded with the crate's `image` dependency; every file is written atomically with
//! [`crate::film::write_atomically`].

#[cfg(feature = "embree")]
pub mod bench;
pub mod checkpoint;
pub mod compare;
pub mod convergence;
pub mod flip;
pub mod metrics;
pub mod montage;
pub mod output;
pub mod page;
pub mod plot;
pub mod reference;

use anyhow::{anyhow, Result};
use std::sync::OnceLock;

/// The font family name under which the bundled font is registered with `plotters`.
pub(crate) const FONT: &str = "sans-serif";

/// DejaVu Sans, the only font the reports use.
static FONT_BYTES: &[u8] = include_bytes!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/assets/DejaVuSans.ttf"
));

/// Registers the bundled font with `plotters` as [`FONT`] (once per process; later calls return
/// the first call's result). Must be called before any text is drawn or measured.
pub(crate) fn register_font() -> Result<()> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            plotters::style::register_font(FONT, plotters::style::FontStyle::Normal, FONT_BYTES)
                .map_err(|_| "the bundled font assets/DejaVuSans.ttf is not a valid font".into())
        })
        .clone()
        .map_err(|e| anyhow!("{e}"))
}

/// Turns a `plotters` error (which is not always `Send + Sync + 'static`) into an `anyhow` one.
pub(crate) fn plot_error(e: impl std::fmt::Display) -> anyhow::Error {
    anyhow!("drawing failed: {e}")
}
