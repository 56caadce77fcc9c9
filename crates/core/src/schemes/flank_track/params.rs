//! `flank-track`'s settings ([`FlankParams`]): its loss bound, budget and acquisition limits.
use serde::{Deserialize, Serialize};

/// `flank-track`'s settings (`SchemeParams::flank`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FlankParams {
    /// The expected gain loss 1 − E[G] the beam may reach before a
    /// measurement is forced, whatever the air-time rule says (1e-4: gain
    /// 0.9999, 0.0004 dB).
    pub max_loss: f64,
    /// Most crosses (of four pilots) in one block.
    pub max_crosses: usize,
    /// The longest measurement cycle the budget looks at (blocks).
    pub horizon_blocks: usize,
    /// The cross is used while 3σ of the direction is within this fraction
    /// of the flank offset; beyond, an acquisition grid.
    pub capture: f64,
    /// The acquisition grid's largest half-width (grid points per side).
    pub max_grid_half: usize,
    /// Gate (σ) of a fit against the prediction.
    pub gate_sigma: f64,
    /// Aligned receive SNR below which a fit is not a detection (dB):
    /// noise alone fits a cross at ≈ 6.4 dB (Rayleigh magnitudes read as
    /// the flanks of a weak beam), so the threshold sits well above it.
    pub detect_snr_db: f64,
    /// Spend pilots at all (false: the same filter on the flight data
    /// alone, never measuring — the ablation `experiment airtime` runs).
    pub pilots: bool,
}

impl Default for FlankParams {
    fn default() -> Self {
        FlankParams {
            max_loss: 1e-4,
            max_crosses: 4,
            horizon_blocks: 200,
            capture: 0.6,
            max_grid_half: 8,
            gate_sigma: 5.0,
            detect_snr_db: 12.0,
            pilots: true,
        }
    }
}
