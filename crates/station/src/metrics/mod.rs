//! Prometheus/OpenMetrics `/metrics` and `/healthz` on the ground station (`[metrics] listen`, docs/metrics.md): the station's state at each status tick ([`snapshot`]), the families it exports ([`families`]), their samples ([`encode`]), the health rules ([`health`]) and the HTTP server ([`server`]).
//!
//! One statistics path: the station hands the snapshot the status line it
//! has just built and its vehicles' block figures; nothing here counts.
pub mod encode;
pub mod families;
pub mod health;
pub mod server;
pub mod snapshot;

pub use families::{sample_names, Family, Kind, FAMILIES};
pub use health::{HealthRules, Verdict};
pub use snapshot::{Shared, Snapshot, VehicleFigures};
