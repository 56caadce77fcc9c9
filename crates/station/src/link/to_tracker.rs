//! A link event as a vehicle's tracker hears it, sans I/O: the vehicle's clock mapped onto the receive clock, then (given the site frame) the tracker's event — the one path of the live service and the replay.
use super::events::{LinkEvent, TelemetryData};
use super::validate::Position;
use std::collections::HashMap;
use uavbeam_core::geodesy::LocalFrame;
use uavbeam_core::telemetry::position_fix;
use uavbeam_core::tracker::TrackerEvent;
use uavbeam_core::vehicle::{VehicleClock, VehicleKey};

/// What a link event tells a vehicle's tracker; times are on the receive
/// clock (s), positions still geodetic (the replay picks its site after
/// reading the log).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Heard {
    /// A position fix at its own time `t`.
    Fix { t: f64, pos: Position },
    /// Roll, pitch, yaw (rad, NED, ZYX) at its own time `t`.
    Attitude { t: f64, rpy: [f64; 3] },
    Rebooted,
    LinkLost,
    LinkRestored,
}

impl Heard {
    /// The tracker's event in the site's frame; `None` for a position the
    /// frame refuses (the core's [`position_fix`]).
    pub fn to_tracker(&self, site: &LocalFrame) -> Option<TrackerEvent> {
        Some(match *self {
            Heard::Fix { t, pos } => TrackerEvent::Fix(position_fix(site, &pos, t)?),
            Heard::Attitude { t, rpy } => TrackerEvent::Attitude { t, rpy },
            Heard::Rebooted => TrackerEvent::Rebooted,
            Heard::LinkLost => TrackerEvent::LinkLost,
            Heard::LinkRestored => TrackerEvent::LinkRestored,
        })
    }
}

/// Every vehicle's clock: link events in, what each vehicle's tracker hears out.
#[derive(Debug, Default)]
pub struct ToTracker {
    clocks: HashMap<VehicleKey, VehicleClock>,
}

impl ToTracker {
    /// `ev`, received at `rx` (s on the receive clock): the vehicle and what
    /// its tracker hears, or `None` for an event that is not the tracker's
    /// (a new vehicle, an eviction, a rejection). A reboot starts the
    /// vehicle's clock afresh.
    pub fn on_event(&mut self, ev: &LinkEvent, rx: f64) -> Option<(VehicleKey, Heard)> {
        match ev {
            LinkEvent::Telemetry { vehicle, data, .. } => {
                let t = self.clocks.entry(*vehicle).or_default().map(data.time_boot_ms(), rx);
                let heard = match data {
                    TelemetryData::Position(pos) => Heard::Fix { t, pos: *pos },
                    TelemetryData::Attitude(a) => Heard::Attitude { t, rpy: [a.roll_rad, a.pitch_rad, a.yaw_rad] },
                };
                Some((*vehicle, heard))
            }
            LinkEvent::VehicleRebooted { vehicle } => {
                self.clocks.entry(*vehicle).or_default().reset();
                Some((*vehicle, Heard::Rebooted))
            }
            LinkEvent::LinkLost { vehicle, .. } => Some((*vehicle, Heard::LinkLost)),
            LinkEvent::LinkRestored { vehicle, .. } => Some((*vehicle, Heard::LinkRestored)),
            _ => None,
        }
    }

    /// The vehicle is gone (evicted, refused): its clock goes too.
    pub fn forget(&mut self, key: VehicleKey) {
        self.clocks.remove(&key);
    }
}
