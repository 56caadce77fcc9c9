//! The settings of `nr-beam-mgmt` ([`NrParams`]) and the sweep-size caps they are checked against.
use serde::{Deserialize, Serialize};

/// Most beams of one sweep (P1 or P3): NR's FR2 SSB burst holds at most 64.
pub const MAX_SWEEP_BEAMS: usize = 64;

/// Most grid points either side of the centre of a sweep, per axis: the
/// largest m with (2m + 1)² ≤ [`MAX_SWEEP_BEAMS`] (7 × 7 = 49; 9 × 9 = 81).
pub const MAX_HALF_POINTS: usize = 3;

/// The settings of `nr-beam-mgmt` ([`crate::schemes::SchemeParams::nr`]; config
/// `tracker.nr_*`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NrParams {
    /// P1 codebook points per main-lobe half-width 2/N, per axis: spacing
    /// (2/N)/this (2: 1/N, a 5 × 5 sweep over B_s = 2/N).
    pub p1_points_per_beamwidth: f64,
    /// P3 neighbourhood: fine-grid steps either side of the serving beam
    /// (1: 3 × 3 beams).
    pub p3_half_points: usize,
    /// A failure instance: the serving magnitude this far below the
    /// reference (dB, < 0; −6 dB is half the amplitude).
    pub failure_threshold_db: f64,
    /// Consecutive failure instances that start recovery (NR's
    /// beamFailureInstanceMaxCount).
    pub failure_count: u32,
}

impl Default for NrParams {
    fn default() -> Self {
        NrParams { p1_points_per_beamwidth: 2.0, p3_half_points: 1, failure_threshold_db: -6.0, failure_count: 4 }
    }
}

impl NrParams {
    /// P1 grid points either side of the centre, per axis, for a search
    /// half-width of `half_width` × 2/N, before the [`MAX_HALF_POINTS`] cap.
    pub fn p1_half_points(&self, half_width: f64) -> usize {
        (half_width * self.p1_points_per_beamwidth).round().max(0.0) as usize
    }

    /// The failure threshold as an amplitude ratio.
    pub fn failure_ratio(&self) -> f64 {
        10f64.powf(self.failure_threshold_db / 20.0)
    }
}
