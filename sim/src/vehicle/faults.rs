//! Fault injection for the simulated vehicle: GPS outages, telemetry loss and reboots.
use serde::Serialize;

/// A GPS outage: no GLOBAL_POSITION_INT in `[start_s, start_s + duration_s)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Outage {
    pub start_s: f64,
    pub duration_s: f64,
}

impl Outage {
    /// Parse `START_S:DURATION_S`.
    pub fn parse(s: &str) -> Result<Self, String> {
        let (a, b) = s.split_once(':').ok_or("START_S:DURATION_S")?;
        let num = |x: &str| {
            x.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v >= 0.0)
        };
        match (num(a), num(b)) {
            (Some(start_s), Some(duration_s)) => Ok(Self {
                start_s,
                duration_s,
            }),
            _ => Err(format!(
                "START_S:DURATION_S with two non-negative numbers, found {s:?}"
            )),
        }
    }

    pub(super) fn contains(&self, t: f64) -> bool {
        t >= self.start_s && t < self.start_s + self.duration_s
    }
}

/// Fault injection for tests.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Faults {
    /// GPS outage windows (GLOBAL_POSITION_INT suppressed; nothing else).
    pub gps_outages: Vec<Outage>,
    /// Fraction of telemetry-link datagrams lost, each direction independently
    /// (seeded). The truth channel is never lossy.
    pub loss: f64,
    /// Reboot instants [s since start]: time_boot_ms restarts at 0, the MAVLink
    /// sequence restarts, stream intervals return to their defaults.
    pub reboot_at: Vec<f64>,
}
