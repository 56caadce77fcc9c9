//! The frame's settings (config `[array] rf_chains` and `[frame]`): RF chains, the sharing policy, the minimum data share that admission guarantees, the angular separation below which two vehicles are never served at once.
use serde::{Deserialize, Serialize};

/// How the chains' outputs are decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Combiner {
    /// Each chain alone (an analog receive beam per stream).
    PerChain,
    /// MMSE across the chains on the air.
    #[default]
    Mmse,
}

impl Combiner {
    /// Its name in the config and the experiment's rows.
    pub fn name(self) -> &'static str {
        match self {
            Combiner::PerChain => "per-chain",
            Combiner::Mmse => "mmse",
        }
    }
}

/// How the data symbols are shared among the admitted vehicles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Policy {
    /// Equal data symbols for every vehicle (each capped by what it can use).
    #[default]
    RoundRobin,
    /// Shares in proportion to each vehicle's expected SE over its average
    /// throughput (an exponential average over `pf_time_constant_frames`):
    /// a vehicle in a fade waits, one at a peak goes first; with steady SEs
    /// it settles at equal time, like round-robin.
    ProportionalFair,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FrameParams {
    /// RF chains: beams the array forms at once (1: analog).
    pub rf_chains: usize,
    /// How streams on the air together are decoded (R ≥ 2).
    pub combiner: Combiner,
    pub policy: Policy,
    /// The least share of the frame's symbols an admitted vehicle's data
    /// gets; admission refuses vehicles beyond ⌊rf_chains / min_share⌋.
    pub min_share: f64,
    /// Vehicles closer than this many beamwidths (the main lobe's half
    /// width to its first null, 2/n in u per axis of n elements) are never
    /// given data symbols at the same time on two chains.
    pub min_separation: f64,
    /// Proportional-fair's averaging time (frames).
    pub pf_time_constant_frames: f64,
}

impl Default for FrameParams {
    fn default() -> Self {
        FrameParams { rf_chains: 1, combiner: Combiner::Mmse, policy: Policy::RoundRobin, min_share: 0.02, min_separation: 0.25, pf_time_constant_frames: 100.0 }
    }
}

impl FrameParams {
    /// Vehicles one frame admits: ⌊R / min_share⌋ (a small tolerance so
    /// that 1/0.02 is 50, not 49).
    pub fn max_vehicles(&self) -> usize {
        ((self.rf_chains as f64 / self.min_share) + 1e-9).floor() as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn admission_follows_min_share() {
        let p = FrameParams::default();
        assert_eq!(p.max_vehicles(), 50);
        assert_eq!(FrameParams { rf_chains: 4, min_share: 0.1, ..p }.max_vehicles(), 40);
    }
}
