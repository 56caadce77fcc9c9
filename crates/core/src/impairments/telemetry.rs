//! The world's telemetry path to the GS in process (`Scenario`): the impaired GPS, the delay, and the GS's clock alignment of the arriving fixes — the same `VehicleClock` the live service uses.
use super::gps_error::ImpairedGps;
use super::latency::TelemetryDelay;
use super::params::Impairments;
use crate::motion::TruthState;
use crate::sensors::{GpsFix, GpsParams};
use crate::vehicle::clock::VehicleClock;
use rand::Rng;
use std::collections::VecDeque;

/// Fixes from sampling to the tracker: sampled with the world's errors,
/// held until they arrive, stamped as the GS would stamp them.
#[derive(Debug, Clone)]
pub struct ImpairedTelemetry {
    gps: ImpairedGps,
    delay: TelemetryDelay,
    clock: VehicleClock,
    /// (arrival time, fix stamped with its sample time), in arrival order.
    pending: VecDeque<(f64, GpsFix)>,
}

impl ImpairedTelemetry {
    pub fn new(gps: GpsParams, imp: &Impairments, stream: u64) -> Self {
        ImpairedTelemetry {
            gps: ImpairedGps::new(gps, imp, stream),
            delay: TelemetryDelay::new(imp, stream),
            clock: VehicleClock::default(),
            pending: VecDeque::new(),
        }
    }

    /// A fix falls due now (`truth.t` is its sample time).
    pub fn sample<R: Rng + ?Sized>(&mut self, truth: &TruthState, rng: &mut R) {
        let fix = self.gps.measure(truth, rng);
        let arrival = self.delay.arrival(fix.t);
        self.pending.push_back((arrival, fix));
    }

    /// The fixes that have arrived by `t`, each stamped on the GS clock:
    /// its sample time (time_boot_ms, whole ms) mapped by the minimum
    /// transit delay seen so far — a constant latency stays invisible, as
    /// it does to a real GS.
    pub fn arrived(&mut self, t: f64) -> Vec<GpsFix> {
        let mut out = Vec::new();
        while self.pending.front().is_some_and(|(a, _)| *a <= t + 1e-9) {
            let Some((arrival, fix)) = self.pending.pop_front() else { break };
            let boot_ms = (fix.t * 1e3).round().clamp(0.0, u32::MAX as f64) as u32;
            out.push(GpsFix { t: self.clock.map(boot_ms, arrival), ..fix });
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    /// With a constant 150 ms latency the fixes arrive 150 ms after their
    /// sample and are stamped at their arrival: the GS sees a fix whose
    /// position is the truth 150 ms before its stamp.
    #[test]
    fn constant_latency_is_invisible_to_the_stamp() {
        let imp = Impairments { telemetry_latency_ms: 150.0, gps_sigma_m: Some(0.0), ..Default::default() };
        let gps = GpsParams { vel_sigma_h_mps: 0.0, ..GpsParams::default() };
        let mut tel = ImpairedTelemetry::new(gps, &imp, 0);
        let mut rng = <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
        let truth = |t: f64| TruthState::level(t, Vector3::new(20.0 * t, 0.0, 175.0), 20.0, 0.0);
        let mut got = Vec::new();
        for k in 0..100 {
            let t = k as f64 * 0.01;
            if k % 5 == 0 {
                tel.sample(&truth(t), &mut rng);
            }
            got.extend(tel.arrived(t).into_iter().map(|f| (t, f)));
        }
        assert!(!got.is_empty());
        for (t, f) in &got {
            assert!((t - f.t).abs() < 1e-9, "arrived at {t}, stamped {}", f.t);
            // 20 m/s × 0.15 s = 3 m behind the truth at its stamp.
            assert!((truth(f.t).pos_enu.x - f.pos_enu.x - 3.0).abs() < 1e-6, "{}", f.pos_enu.x);
        }
    }
}
