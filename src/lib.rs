//! wisp: indirect photon mapping with weighted importance sampling (Szirmay-Kalos and Szécsi,
//! 2003) on Embree. See `README.md` for the tour and `DESIGN.md`-style contract.

#![deny(unsafe_code)]

pub mod accel;
pub mod geometry;
pub mod material;
pub mod sampling;
pub mod film;
pub mod progress;
pub mod render;
pub mod scene;
pub mod stats;
pub mod transport;
pub mod metrics;
pub mod reference;
