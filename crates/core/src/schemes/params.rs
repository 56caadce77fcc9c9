//! The settings every scheme reads ([`SchemeParams`], config `[tracker]`/`[gpr]`), with the grid they imply.
use super::flank_track::params::FlankParams;
use super::gp::settings::{GpFit, GpTarget};
use super::nr_beam_mgmt::params::NrParams;
use crate::array::Upa;
use crate::gpr::{Bounds, Hyper};
use serde::{Deserialize, Serialize};

/// The default perturbation size δ and gradient step η (`SchemeParams`),
/// tuned by `experiment hybrid --sweep-perturbation` over 0–30 dB with the
/// GP schemes' ε and t_max (docs/RESULTS.md §3.1); the paper gives none.
/// Here, with the settings they are defaults of; `perturbation` re-exports them.
pub const TUNED_DELTA: f64 = 0.125;
pub const TUNED_ETA: f64 = 0.02;

/// Tunable parameters shared by the schemes (config `[tracker]`/`[gpr]`;
/// defaults are the paper's settings where it gives them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SchemeParams {
    /// Phase-shifter bits l of the array (pilot and analog data beams are
    /// realised with them; they do not define the candidate set).
    pub bits: u8,
    /// Half-width B_s of D_s as a multiple of the paper's 2/N.
    pub half_width_factor: f64,
    /// Candidate-grid points per main-lobe half-width 2/N (peak to first
    /// null), per axis: the grid spacing is (2/N)/this on every array (8 is
    /// the paper's 6-bit lattice on 8×8: 17 × 17 beams over B_s = 2/N).
    pub points_per_beamwidth: f64,
    /// Ascent step η on the normalised posterior mean (paper: 0.01, 0.005),
    /// for the reference aperture (scaled by [`crate::schemes::BlockContext::step`]).
    pub eta: f64,
    /// Convergence threshold ε on the normalised magnitude.
    pub epsilon: f64,
    /// Iteration cap t_max for ascents.
    pub max_iterations: usize,
    /// Perturbation baseline: perturbation size δ (spatial units, reference
    /// aperture; scaled by [`crate::schemes::BlockContext::aperture_scale`]).
    pub perturbation_delta: f64,
    /// Perturbation baseline: gradient step (reference aperture, like η).
    pub perturbation_eta: f64,
    /// Codebook tracking: half-width of the local search in grid steps.
    pub tracking_window: usize,
    /// Codebook tracking: smoothing of the angular-rate estimate (0…1).
    pub tracking_rate_gain: f64,
    /// GP hyperparameter start (also the first block's warm start); length
    /// scales for the reference aperture ([`crate::schemes::BlockContext::scale_hyper`]).
    pub gp_init: Hyper,
    /// GP hyperparameter bounds; lower length-scale bounds for the reference
    /// aperture ([`crate::schemes::BlockContext::scale_bounds`]).
    pub gp_bounds: Bounds,
    /// How the GP schemes fit the GP each block (backend, optimiser stops).
    pub gp_fit: GpFit,
    /// What the GP schemes fit: the pilot magnitudes (paper) or powers.
    pub gp_target: GpTarget,
    /// `flank-track`: its loss bound, budget and acquisition settings.
    pub flank: FlankParams,
    /// NR beam management: P1 and P3 sizes, beam-failure detection.
    pub nr: NrParams,
}

impl Default for SchemeParams {
    fn default() -> Self {
        SchemeParams {
            bits: 6,
            half_width_factor: 1.0,
            points_per_beamwidth: 8.0,
            eta: 0.01,
            epsilon: 1e-4,
            max_iterations: 30,
            perturbation_delta: TUNED_DELTA,
            perturbation_eta: TUNED_ETA,
            tracking_window: 2,
            tracking_rate_gain: 0.5,
            gp_init: Hyper::beam_default(),
            gp_bounds: Bounds::beam_default(),
            gp_fit: GpFit::default(),
            gp_target: GpTarget::default(),
            flank: FlankParams::default(),
            nr: NrParams::default(),
        }
    }
}

impl SchemeParams {
    /// The candidate grid's spacing per axis on `upa`: (2/N)/points_per_beamwidth.
    pub fn grid_step(&self, upa: &Upa) -> [f64; 2] {
        let s = |n: usize| 2.0 / n as f64 / self.points_per_beamwidth;
        [s(upa.nx), s(upa.ny)]
    }

    /// Grid points either side of the centre of D_s, per axis, with the
    /// search widened by `widen` (the paper's m = B_s/Δ: 8 by default).
    pub fn half_points(&self, widen: f64) -> usize {
        (self.half_width_factor * widen * self.points_per_beamwidth).round().max(0.0) as usize
    }
}
