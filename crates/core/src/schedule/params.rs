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
    pub const NAMES: [&'static str; 2] = ["per-chain", "mmse"];

    pub fn name(self) -> &'static str {
        match self {
            Combiner::PerChain => "per-chain",
            Combiner::Mmse => "mmse",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "per-chain" => Some(Combiner::PerChain),
            "mmse" => Some(Combiner::Mmse),
            _ => None,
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

impl Policy {
    pub const NAMES: [&'static str; 2] = ["round-robin", "proportional-fair"];

    pub fn name(self) -> &'static str {
        match self {
            Policy::RoundRobin => "round-robin",
            Policy::ProportionalFair => "proportional-fair",
        }
    }

    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "round-robin" => Some(Policy::RoundRobin),
            "proportional-fair" => Some(Policy::ProportionalFair),
            _ => None,
        }
    }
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
    /// The first setting out of range, as `name: why`.
    pub fn check(&self) -> Result<(), String> {
        if self.rf_chains == 0 || self.rf_chains > 64 {
            return Err(format!("rf_chains: {} is not in 1..=64", self.rf_chains));
        }
        if !(self.min_share > 0.0 && self.min_share <= 1.0) {
            return Err(format!("min_share: {} is not in (0, 1]", self.min_share));
        }
        if !(self.min_separation >= 0.0 && self.min_separation.is_finite()) {
            return Err(format!("min_separation: {} is not a finite number ≥ 0", self.min_separation));
        }
        if !(self.pf_time_constant_frames >= 1.0 && self.pf_time_constant_frames.is_finite()) {
            return Err(format!("pf_time_constant_frames: {} is not a finite number ≥ 1", self.pf_time_constant_frames));
        }
        Ok(())
    }

    /// Vehicles one frame admits: ⌊R / min_share⌋ (a small tolerance so
    /// that 1/0.02 is 50, not 49).
    pub fn max_vehicles(&self) -> usize {
        ((self.rf_chains as f64 / self.min_share) + 1e-9).floor() as usize
    }
}

/// Symbols in a frame of `period_s` of `symbol_us` each (1120 for 10 ms of
/// NR numerology 3).
pub fn symbols_per_frame(period_s: f64, symbol_us: f64) -> usize {
    ((period_s * 1e6 / symbol_us) + 1e-9).floor() as usize
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ten_ms_of_numerology_3_is_1120_symbols_and_admission_follows_min_share() {
        assert_eq!(symbols_per_frame(0.010, 125.0 / 14.0), 1120);
        let p = FrameParams::default();
        assert_eq!(p.max_vehicles(), 50);
        assert_eq!(FrameParams { rf_chains: 4, min_share: 0.1, ..p }.max_vehicles(), 40);
        assert!(FrameParams { rf_chains: 0, ..p }.check().is_err());
        assert!(FrameParams { min_share: 0.0, ..p }.check().is_err());
        for n in Policy::NAMES {
            assert_eq!(Policy::parse(n).map(Policy::name), Some(n));
        }
    }
}
