//! The wall clock, read in one place: microseconds since the Unix epoch (tlog stamps, leases, status lines, latency probes).
use std::time::{SystemTime, UNIX_EPOCH};

/// Microseconds since the Unix epoch, now (0 for a clock set before 1970).
pub fn unix_time_us() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_micros() as u64).unwrap_or(0)
}

/// Milliseconds since the Unix epoch, now, as the dashboard stamps alerts.
pub fn unix_time_ms() -> f64 {
    unix_time_us() as f64 / 1e3
}
