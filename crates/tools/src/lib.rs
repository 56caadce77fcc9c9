//! uavbeam-tools — offline tools on the core: replay, experiments, benchmarks.
//!
//! [`replay`] runs every scheme over a recorded flight (tlog), [`experiments`]
//! reproduces the paper's figures by Monte Carlo, [`bench`] measures the
//! tracker's per-block compute time and the running service's MAVLink
//! ingest. They use the core's tracker and the station's one config mapping
//! and tlog reader, never the service's internals.

pub mod bench;
pub mod experiments;
pub mod palette;
pub mod replay;
pub mod sweeps;
