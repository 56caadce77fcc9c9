//! Vehicles as the tracker knows them: their key (MAVLink system and component id) and their clock.
pub mod clock;

pub use clock::VehicleClock;

use serde::Serialize;

/// A vehicle (more exactly: a MAVLink component) is identified by its system
/// and component id.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub struct VehicleKey {
    pub sysid: u8,
    pub compid: u8,
}

impl std::fmt::Display for VehicleKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.sysid, self.compid)
    }
}

