//! The world as it is (SPEC §9): the errors a real site has, owned by the world (vehicle simulator, front-end emulator, in-process scenario) and never read by the tracker.
pub mod array_errors;
pub mod blockage;
pub mod gps_error;
pub mod installation;
pub mod latency;
pub mod manoeuvres;
pub mod multipath;
pub mod params;
pub mod peak;
pub mod telemetry;
pub mod profiles;
pub mod rf_channel;
pub mod rf_world;

pub use gps_error::{GpsError, ImpairedGps};
pub use latency::TelemetryDelay;
pub use manoeuvres::Manoeuvres;
pub use telemetry::ImpairedTelemetry;
pub use params::{Impairments, ImpairmentError};
pub use profiles::{profile, PROFILES};
pub use rf_channel::{ImpairedBlock, RfChannel};
pub use rf_world::RfWorld;
