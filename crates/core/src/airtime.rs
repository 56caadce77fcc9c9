//! The air-interface cost of pilots: each pilot is one beam-swept OFDM symbol, each measurement round a front-end turnaround; pilot overhead, air latency and the effective spectral efficiency (1 − overhead)·SE.
use serde::{Deserialize, Serialize};

/// Symbol and turnaround times (config `[airtime]`). Defaults: 5G NR FR2
/// numerology 3 — 120 kHz subcarriers, 14 OFDM symbols per 125 µs slot, so
/// 8.93 µs a symbol; an analog array forms one beam per symbol; one slot for
/// a batch to go to the front end and its reply to come back.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Airtime {
    /// Air time of one pilot (µs).
    pub symbol_us: f64,
    /// Air time of one measurement round trip (µs).
    pub turnaround_us: f64,
}

impl Default for Airtime {
    fn default() -> Self {
        Airtime { symbol_us: 125.0 / 14.0, turnaround_us: 125.0 }
    }
}

/// What one block's pilots cost on the air.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PilotCost {
    pub pilots: usize,
    /// Batches sent to the front end and answered (the hybrid ascent needs
    /// one per iteration).
    pub rounds: usize,
    /// Fraction of the block's air time spent on pilots: pilots·symbol / T_p.
    pub overhead: f64,
    /// rounds·turnaround + pilots·symbol (µs).
    pub air_latency_us: f64,
}

impl Airtime {
    /// Symbols in a block (frame) of `period_s`: 1120 for 10 ms of NR
    /// numerology 3 (a small tolerance so that 10 ms / 8.93 µs is 1120, not 1119).
    pub fn symbols_per_frame(&self, period_s: f64) -> usize {
        ((period_s * 1e6 / self.symbol_us) + 1e-9).floor() as usize
    }

    /// The cost of `pilots` pilots in `rounds` rounds in a block of `period_s`.
    pub fn cost(&self, pilots: usize, rounds: usize, period_s: f64) -> PilotCost {
        let pilot_us = pilots as f64 * self.symbol_us;
        PilotCost {
            pilots,
            rounds,
            overhead: pilot_us / (period_s * 1e6),
            air_latency_us: rounds as f64 * self.turnaround_us + pilot_us,
        }
    }
}

/// Effective spectral efficiency: the SE of the data symbols times the
/// fraction of the block left for them, (1 − overhead)·SE; 0 when the pilots
/// take the whole block.
pub fn effective_se(se: f64, overhead: f64) -> f64 {
    (1.0 - overhead).max(0.0) * se
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_papers_302_pilots_are_27_percent_of_a_10_ms_block() {
        let a = Airtime::default();
        assert!((a.symbol_us - 8.928_571_428_571_429).abs() < 1e-12);
        assert_eq!(a.symbols_per_frame(0.010), 1120);
        let c = a.cost(302, 9, 0.010);
        assert!((c.overhead - 0.269_642_857).abs() < 1e-6, "{c:?}");
        assert!((c.air_latency_us - (9.0 * 125.0 + 302.0 * 125.0 / 14.0)).abs() < 1e-9);
        // RESULTS: gpr-hybrid SE 12.280 → 8.97 once its pilots are counted.
        assert!((effective_se(12.280, c.overhead) - 8.9688).abs() < 1e-3);
        assert_eq!(effective_se(12.0, a.cost(2000, 1, 0.010).overhead), 0.0);
        assert_eq!(a.cost(0, 0, 0.010), PilotCost { pilots: 0, rounds: 0, overhead: 0.0, air_latency_us: 0.0 });
    }
}
