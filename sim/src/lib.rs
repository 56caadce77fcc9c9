//! The simulated world's processes for uavbeam.
//!
//! - [`vehicle`]: a simulated UAV as a sans-I/O state machine ([`SimVehicle`]):
//!   truth motion, GPS and EGI from the `uavbeam` library (SPEC §3); MAVLink 2
//!   telemetry to the ground station and the truth channel
//!   (`docs/truth-channel.md`) to the front-end emulator.
//! - [`fleet`]: the tokio runner for one or more vehicles ([`run_vehicles`],
//!   [`spawn_vehicles`]).
//! - [`frontend`]: the front-end emulator process: the front-end datagram
//!   protocol served from the library `Emulator` ([`run_frontend`],
//!   [`spawn_frontend`], sans-I/O [`FrontendServer`]).
//! - [`world`]: vehicle parameters and the `--config` world file.
//! - [`sweeps`]: a synthetic measured-beam-sweep campaign (`uavbeam-sim sweeps`).
//! - [`cli`]: the `uavbeam-sim` command line.
//!
//! The models themselves (motion, sensors, channel) live in the `uavbeam`
//! library so that experiments and these processes share them.

pub mod cli;
pub mod fleet;
pub mod frontend;
pub mod vehicle;
pub mod world;

pub use fleet::{
    run_vehicles, spawn_vehicles, FleetHandle, VehicleInfo, VehicleOptions, VehicleReport,
};
pub use frontend::{
    run_frontend, spawn_frontend, FrontendHandle, FrontendOptions, FrontendParams, FrontendServer,
    FrontendStats,
};
pub use vehicle::{Dest, Faults, OutKind, Outage, Outgoing, SimVehicle, VehicleStats};
pub use world::{VehicleParams, VehicleType, WorldFile};
pub mod demo;
pub mod sites;
pub mod capacity;
pub mod soak;
pub mod sweeps;
