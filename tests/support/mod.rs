//! Shared support of the integration tests, one module per concern; each test binary declares `mod support;` and uses what it needs.
//!
//! - [`prerequisites`]: `shared/` and the Python venv, skipped or (with
//!   `UAVBEAM_REQUIRE_ALL=1`) failed when missing;
//! - [`station`]: the ground station in process on loopback with simulated
//!   vehicles from `uavbeam-sim`, a truth relay and a published-line collector;
//! - [`links`]: the ground station on several MAVLink links with pymavlink
//!   vehicles and GCSs on any connection string (tests/link_*.rs);
//! - [`operator`]: a ground station and `uavbeam-sim` vehicle for the operator-tool tests;
//! - [`sites`]: several `uavbeam gs` sites on a real `nats-server` (tests/bus_*);
//! - [`faults`]: a fault-injecting UDP proxy and bad-frame builders (tests/rel_*);
//! - [`synth`]: synthetic beam-space GP data (a Dirichlet main lobe plus noise);
//! - [`argmin_reference`]: argmin's L-BFGS as the independent reference optimiser;
//! - [`browser`]: headless Chromium over WebDriver (chromedriver) and `uavbeam monitor --web` as a process.
#![allow(dead_code)]

pub mod argmin_reference;
pub mod browser;
pub mod faults;
pub mod links;
pub mod operator;
pub mod prerequisites;
pub mod sites;
pub mod station;
pub mod synth;
