//! The calibration's settings ([`CalibrationParams`]): priors of the systematic errors, how fast the offset may drift, when an estimate is applied, and the model check's window and thresholds.
use serde::{Deserialize, Serialize};

/// `TrackerParams::calibration`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CalibrationParams {
    /// Off: no estimate, no correction, the declared model as it is (the
    /// ablation knob).
    pub enabled: bool,
    /// Prior σ of the GPS offset (plus site-survey error), ENU (m), and its
    /// correlation time (s): a long Gauss–Markov, so the estimate follows a
    /// slowly drifting GPS error as well as a constant offset.
    pub offset_sigma_m: [f64; 3],
    pub offset_tau_s: f64,
    /// Prior σ of the telemetry latency (s) and of the mount error per axis
    /// (deg).
    pub latency_sigma_s: f64,
    pub mount_sigma_deg: f64,
    /// Gate (σ) of a fit against the calibrated GPS direction.
    pub gate_sigma: f64,
    /// A group of estimates is applied in part from this Mahalanobis
    /// distance from zero and in full from `apply_full`: an estimate within
    /// its noise of zero corrects nothing.
    pub apply_from: f64,
    pub apply_full: f64,
    /// Fits before any correction is applied.
    pub min_fits: u64,
    /// Fits in the model check's window, and the mean NIS per degree of
    /// freedom above which the declared GPS model is called wrong.
    pub window: usize,
    pub mismatch_nis: f64,
    /// The mean NIS per dof from which the GPS σ in use is scaled up.
    pub inflate_nis: f64,
    /// Consecutive mutually consistent fits beyond the gate after which the
    /// pilots win: the offset is re-seeded from them.
    pub reacquire_fits: usize,
    /// Without a fit for this long (s) the tracker asks the scheme for one
    /// (a scheme that trusts its flight data would otherwise never check
    /// it); once `verify_fits` fits found the declared model consistent,
    /// only every `verified_probe_s`.
    pub probe_s: f64,
    pub verified_probe_s: f64,
    pub verify_fits: u64,
    /// A fit is compared only with a fix at most this old (s): over a
    /// telemetry gap the fix carried by its velocity errs by the vehicle's
    /// manoeuvres, which no offset, latency or mount explains (a site whose
    /// latency nears this needs it raised).
    pub max_fix_age_s: f64,
}

impl Default for CalibrationParams {
    fn default() -> Self {
        CalibrationParams {
            enabled: true,
            offset_sigma_m: [5.0, 5.0, 5.0],
            offset_tau_s: 3600.0,
            latency_sigma_s: 0.3,
            mount_sigma_deg: 3.0,
            gate_sigma: 5.0,
            apply_from: 3.5,
            apply_full: 5.0,
            min_fits: 10,
            window: 30,
            mismatch_nis: 2.0,
            inflate_nis: 1.5,
            reacquire_fits: 3,
            probe_s: 0.5,
            verified_probe_s: 10.0,
            verify_fits: 20,
            max_fix_age_s: 0.5,
        }
    }
}
