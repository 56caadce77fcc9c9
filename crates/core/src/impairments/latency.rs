//! Telemetry latency (SPEC §9): each message keeps its sample time and arrives L ± J later, in the order it was sent.
use super::params::Impairments;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

const STREAM: u64 = 0x6c61_7465_6e63_7931;

/// When messages sampled at given times arrive.
#[derive(Debug, Clone)]
pub struct TelemetryDelay {
    latency_s: f64,
    jitter_s: f64,
    last_arrival: f64,
    rng: ChaCha8Rng,
}

impl TelemetryDelay {
    pub fn new(imp: &Impairments, stream: u64) -> Self {
        TelemetryDelay {
            latency_s: imp.telemetry_latency_ms * 1e-3,
            jitter_s: imp.telemetry_jitter_ms * 1e-3,
            last_arrival: f64::NEG_INFINITY,
            rng: imp.rng(STREAM, stream),
        }
    }

    /// No delay at all (the ideal link).
    pub fn is_zero(&self) -> bool {
        self.latency_s == 0.0 && self.jitter_s == 0.0
    }

    /// The arrival time of a message sampled at `t` (calls in sample
    /// order): t + L + U(−J, J), never before the previous arrival (a
    /// serial link keeps order).
    pub fn arrival(&mut self, t: f64) -> f64 {
        let j = if self.jitter_s > 0.0 { self.rng.random_range(-self.jitter_s..=self.jitter_s) } else { 0.0 };
        let a = (t + self.latency_s + j).max(self.last_arrival);
        self.last_arrival = a;
        a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Delays lie in [L − J, L + J] (or later to keep order), average L,
    /// and arrivals never reorder.
    #[test]
    fn delay_law_and_order() {
        let imp = Impairments { telemetry_latency_ms: 150.0, telemetry_jitter_ms: 30.0, seed: 9, ..Default::default() };
        let mut d = TelemetryDelay::new(&imp, 0);
        let mut prev = f64::NEG_INFINITY;
        let mut sum = 0.0;
        let n = 20_000;
        for k in 0..n {
            let t = k as f64 * 0.05;
            let a = d.arrival(t);
            assert!(a >= prev && a - t >= 0.12 - 1e-12 && a - t <= 0.18 + 1e-12, "{k}: {}", a - t);
            prev = a;
            sum += a - t;
        }
        assert!((sum / n as f64 - 0.150).abs() < 1e-3, "{}", sum / n as f64);
        let mut z = TelemetryDelay::new(&Impairments::default(), 0);
        assert!(z.is_zero() && z.arrival(1.25) == 1.25);
    }
}
