//! Vehicle time → service time: a vehicle clock mapped onto the receiver's monotonic clock.
//! Telemetry carries the vehicle's `time_boot_ms`; the tracker needs message times on
//! the service's monotonic clock (SPEC §4: use message timestamps, not arrival order).
//!
//! offset = min over messages of (receive time − boot time): the minimum
//! tracks the smallest transit delay, so t = boot + offset never lies in the
//! future and jitter in arrival does not jitter the timestamps. A reboot
//! (the link reports it) resets the offset: a new time base, same track.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VehicleClock {
    offset: Option<f64>,
}

impl VehicleClock {
    /// Map a message's boot time (ms) received at service time `rx` (s).
    pub fn map(&mut self, time_boot_ms: u32, rx: f64) -> f64 {
        let boot = time_boot_ms as f64 * 1e-3;
        let o = rx - boot;
        let offset = match self.offset {
            Some(prev) if prev <= o => prev,
            _ => o,
        };
        self.offset = Some(offset);
        boot + offset
    }

    /// The vehicle rebooted: its clock restarts.
    pub fn reset(&mut self) {
        self.offset = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_offset_removes_jitter_and_resets() {
        let mut c = VehicleClock::default();
        // Messages every 50 ms with 2–9 ms jitter in transit.
        let jitter = [0.005, 0.002, 0.009, 0.004];
        let mut t = vec![];
        for (i, j) in jitter.iter().enumerate() {
            let boot = 1000 + 50 * i as u32;
            t.push(c.map(boot, 10.0 + 0.05 * i as f64 + j));
        }
        // After the 2 ms message the spacing is exact.
        assert!((t[3] - t[2] - 0.05).abs() < 1e-9);
        assert!(t.iter().zip(jitter).all(|(ti, _)| *ti <= 10.0 + 0.2));
        c.reset();
        let t0 = c.map(10, 20.0);
        assert!((t0 - 20.0).abs() < 1e-12);
    }
}
