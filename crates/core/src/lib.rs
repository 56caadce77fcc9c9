//! uavbeam-core — the pure core of the beam tracker: state in, state out, time passed in.
//!
//! Geometry and frames, array and channel models, Gaussian process
//! regression, the beam-tracking schemes, the tracker with its predictors,
//! metrics and the Cramér–Rao bound, and the in-process simulated world.
//! Nothing here performs I/O, reads a clock or logs: the crate's
//! dependencies contain no async runtime, MAVLink, socket or logging crate,
//! so the compiler enforces it. Diagnostics come back as values and counters.
//! The live service, the tlog replay and the Monte Carlo experiments all run
//! this code.

// Index loops read better than iterator chains in the numerical kernels.
#![allow(clippy::needless_range_loop)]

pub mod airtime;
pub mod array;
pub mod channel;
pub mod crb;
pub mod frames;
pub mod fov;
pub mod frontend;
pub mod geodesy;
pub mod gpr;
pub mod handover;
pub mod impairments;
pub mod legend;
pub mod metrics;
pub mod ml_fit;
pub mod mission;
pub mod motion;
pub mod scenario;
pub mod schedule;
pub mod schemes;
pub mod sensors;
pub mod stats;
pub mod telemetry;
pub mod tracker;
pub mod vehicle;
