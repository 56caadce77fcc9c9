//! What the tracker is configured with ([`TrackerParams`]): the installation, the scheme and predictor settings, and the margins of its checks.
use super::calibration::CalibrationParams;
use super::integrity::IntegrityParams;
use super::kalman::KalmanParams;
use crate::airtime::Airtime;
use crate::array::Upa;
use crate::fov::FieldOfView;
use crate::frames::ArrayMount;
use crate::schemes::SchemeParams;
use serde::{Deserialize, Serialize};

/// Which predictor the tracker runs (`predictor = "paper" | "kalman"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PredictorKind {
    #[default]
    Paper,
    Kalman,
}

impl PredictorKind {
    pub fn as_str(self) -> &'static str {
        match self {
            PredictorKind::Paper => "paper",
            PredictorKind::Kalman => "kalman",
        }
    }
}

impl std::str::FromStr for PredictorKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "paper" => Ok(PredictorKind::Paper),
            "kalman" => Ok(PredictorKind::Kalman),
            other => Err(format!("unknown predictor {other:?} (expected paper or kalman)")),
        }
    }
}

/// Everything the tracker needs to know about the installation and the
/// algorithm. Defaults are the paper's settings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrackerParams {
    pub upa: Upa,
    /// UAV ULA size N_u.
    pub nu: usize,
    pub mount: ArrayMount,
    pub scheme: SchemeParams,
    pub predictor: PredictorKind,
    pub kalman: KalmanParams,
    /// Estimates below this elevation are rejected (deg).
    pub min_elevation_deg: f64,
    /// The directions the array serves and its element pattern.
    pub fov: FieldOfView,
    /// When a block's pilots may not steer the beam.
    pub integrity: IntegrityParams,
    /// SNR assumed for the predicted SE when no pilot tells better (dB).
    pub nominal_snr_db: f64,
    /// GPS σ per horizontal axis assumed for predicted gain without pilots (m).
    pub gps_sigma_h: f64,
    /// GPS velocity σ per horizontal axis (m/s), and how far the true
    /// velocity wanders from a held one between fixes (stationary σ, m/s,
    /// and correlation time, s): what a scheme filtering the flight data
    /// across blocks assumes (defaults: the simulated GPS and the SPEC §3
    /// Gauss–Markov speed, σ 10 km/h, ρ 0.95 per 10 ms).
    pub gps_vel_sigma: f64,
    pub wander_mps: f64,
    pub wander_tau_s: f64,
    /// Search widening per consecutive rejected estimate, and its cap.
    pub widen_per_rejection: f64,
    pub widen_max: f64,
    /// Widening applied while the telemetry link is lost.
    pub widen_link_lost: f64,
    /// Pilot block period T_p (s): the air time the pilots share with data.
    pub pilot_period_s: f64,
    /// What a pilot and a measurement round cost on the air.
    pub airtime: Airtime,
    /// The calibration from the pilots (GPS offset, latency, mount error,
    /// noise floor) and the check of the declared GPS model.
    pub calibration: CalibrationParams,
}

impl Default for TrackerParams {
    fn default() -> Self {
        TrackerParams {
            upa: Upa::default(),
            nu: 8,
            mount: ArrayMount::default(),
            scheme: SchemeParams::default(),
            predictor: PredictorKind::Paper,
            kalman: KalmanParams::default(),
            min_elevation_deg: 5.0,
            fov: FieldOfView::default(),
            integrity: IntegrityParams::default(),
            nominal_snr_db: 10.0,
            gps_sigma_h: 5.0,
            gps_vel_sigma: 0.1,
            wander_mps: 10.0 / 3.6,
            wander_tau_s: 0.2,
            widen_per_rejection: 0.25,
            widen_max: 2.0,
            widen_link_lost: 1.5,
            pilot_period_s: 0.010,
            airtime: Airtime::default(),
            calibration: CalibrationParams::default(),
        }
    }
}
