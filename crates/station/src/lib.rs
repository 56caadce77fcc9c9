//! uavbeam-station — the ground-station shell around the pure core.
//!
//! The MAVLink link with its tlog recorder ([`link`]), the tokio
//! service that runs the tracker workers ([`service`]), the beam-command
//! publisher ([`publish`]), the configuration ([`config`]), the front-end
//! adapters ([`frontend`]: UDP client, datagram protocol, emulated front end
//! fed by the SIM_STATE truth channel) and the operator monitor
//! ([`monitor`]). Sockets, timers, files and logs live here, never in
//! `uavbeam-core`.

pub mod bus;
pub mod config;
pub mod frontend;
pub mod link;
pub mod logging;
pub mod monitor;
pub mod publish;
pub mod service;
