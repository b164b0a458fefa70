//! wisp: indirect photon mapping with weighted importance sampling (Szirmay-Kalos and Szécsi,
//! 2003) on Embree. See `README.md` for the tour and `DESIGN.md`-style contract.

#![deny(unsafe_code)]
// `!(x > 0.0)` is deliberate throughout: it also rejects NaN, which `x <= 0.0` would let through.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod accel;
pub mod bench;
pub mod compare;
pub mod convergence;
pub mod film;
pub mod geometry;
pub mod material;
pub mod metrics;
pub mod plan;
pub mod progress;
pub mod reference;
pub mod render;
pub mod report;
pub mod sampling;
pub mod scene;
pub mod shard;
pub mod stats;
pub mod transport;
