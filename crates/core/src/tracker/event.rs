//! What the shell tells a tracker between blocks, as one typed event, and the one function that delivers it.
use super::{PositionFix, Tracker};

/// An event for a vehicle's tracker, already on the tracker's clock (the
/// shell maps vehicle time to its own, SPEC §4). The live service's workers
/// and the tlog replay both deliver events through [`Tracker::apply`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TrackerEvent {
    /// A validated position fix in the site's ENU frame.
    Fix(PositionFix),
    /// A validated attitude sample at `t`: roll, pitch, yaw (rad, NED).
    Attitude { t: f64, rpy: [f64; 3] },
    /// The telemetry link went silent: coast and widen the search.
    LinkLost,
    /// Telemetry is back.
    LinkRestored,
    /// The vehicle rebooted. Its clock restarts (the shell re-times its
    /// telemetry); the track is kept (SPEC §4), so the tracker does nothing.
    Rebooted,
}

impl TrackerEvent {
    /// Whether this event can start tracking a vehicle the shell does not
    /// track yet (telemetry does; a bare state change does not).
    pub fn is_telemetry(&self) -> bool {
        matches!(self, TrackerEvent::Fix(_) | TrackerEvent::Attitude { .. })
    }
}

impl Tracker {
    /// Deliver one event.
    pub fn apply(&mut self, event: TrackerEvent) {
        match event {
            TrackerEvent::Fix(fix) => self.on_fix(fix),
            TrackerEvent::Attitude { t, rpy } => self.on_attitude(t, rpy),
            TrackerEvent::LinkLost => self.set_link_lost(true),
            TrackerEvent::LinkRestored => self.set_link_lost(false),
            TrackerEvent::Rebooted => {}
        }
    }
}
