//! wisp: indirect photon mapping with weighted importance sampling (Szirmay-Kalos and Szécsi,
//! 2003) on Embree. `README.md` is the tour; `docs/design.md` the contract (conventions,
//! materials, every estimator's formulas), cited by section throughout.
//!
//! The modules form layers; each imports only from its own layer and those below it, and no
//! files import each other in a circle (`tests/layering.rs` checks both):
//!
//! | layer | modules | what it holds |
//! | --- | --- | --- |
//! | foundation | [`geometry`], [`sampling`], [`stats`], [`options`], [`film`], [`texture`] | ray offsets and frames; counter-based random streams and warps; counters; what a render is asked to do; pixel sums and images; bitmaps and textures |
//! | ray tracing | [`accel`] | the `Accel` trait, Embree (the only `unsafe`) and obvhs |
//! | materials | [`material`] | one file per BSDF |
//! | scene | [`scene`] | TOML/OBJ/MTL and Mitsuba XML loading, camera, emitters, textures bound to materials |
//! | transport | [`transport`] | shooting, the path classes, the path tracer, one file per VPL estimator, the planner |
//! | render | [`render`] | configuration, passes over tiles, progress, statistics, shards |
//! | report | [`report`] | metrics, HDR-FLIP, convergence records, references, comparisons, plots, output files, benchmarks |
//! | CLI | `main.rs`, `cli/` (the binary) | one file per command: its clap arguments and its `run`; the library needs no clap |

#![deny(unsafe_code)]
// `!(x > 0.0)` is deliberate throughout: it also rejects NaN, which `x <= 0.0` would let through.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod accel;
pub mod film;
pub mod geometry;
pub mod input;
pub mod material;
pub mod options;
pub mod render;
pub mod report;
pub mod sampling;
pub mod scene;
pub mod stats;
pub mod texture;
pub mod transport;
