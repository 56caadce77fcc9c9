//! uavbeam-station — the ground-station shell around the pure core.
//!
//! The MAVLink link with its tlog recorder ([`link`]), the tokio
//! service that runs the tracker workers ([`service`]), the beam-command
//! publisher and the schema of its lines ([`publish`]), the configuration
//! ([`config`]), the front-end adapters ([`frontend`]: UDP client, datagram
//! protocol, emulated front end fed by the SIM_STATE truth channel) and the
//! NATS bus ([`bus`]) and the Prometheus `/metrics` and `/healthz`
//! ([`metrics`]). Sockets, timers, files and logs live here, never in
//! `uavbeam-core`. The operator monitor, which reads the published lines,
//! is its own crate (`uavbeam-monitor`).

pub mod bus;
pub mod clock;
pub mod config;
pub mod frontend;
pub mod link;
pub mod logging;
pub mod metrics;
pub mod publish;
pub mod service;
