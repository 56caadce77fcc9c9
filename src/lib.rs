//! uavbeam — keep a millimetre-wave beam locked on moving UAVs.
//!
//! The library is a pure, synchronous core (geometry, arrays, channel, Gaussian
//! process, tracker, metrics: state in, state out, time passed in) plus the thin
//! tokio shell of the ground-station service. The same tracker code runs live,
//! in tlog replay and in Monte Carlo experiments.

// Index loops read better than iterator chains in the numerical kernels.
#![allow(clippy::needless_range_loop)]

pub mod array;
pub mod bench;
pub mod channel;
pub mod crb;
pub mod frames;
pub mod geodesy;
pub mod gpr;
pub mod metrics;
pub mod motion;
pub mod sensors;
pub mod testdata;
pub mod config;
pub mod frontend;
pub mod link;
pub mod ml_fit;
pub mod monitor;
pub mod publish;
pub mod replay;
pub mod scenario;
pub mod service;
pub mod schemes;
pub mod tlog;
pub mod tracker;
pub mod experiments;
