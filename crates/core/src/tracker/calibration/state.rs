//! What the calibration holds and says: one fit observation, the correction applied to the flight data, the per-block report (estimates with σ, the model check), and the mount-error rotation convention.
use crate::frames::{mount_rotation, ArrayFrame};
use crate::sensors::GpsFix;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};


/// One pilot fit against the fix of the same instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitObservation {
    /// Block time (s).
    pub t: f64,
    /// The raw fix carried to `t` with its velocity (ENU, m), and that
    /// velocity (m/s).
    pub pos: Vector3<f64>,
    pub vel: Vector3<f64>,
    /// How old that fix is at `t` (s).
    pub fix_age_s: f64,
    /// The pilots' direction (array frame) and its covariance (+∞ variance
    /// on an axis not measured: the calibration takes nothing from it).
    pub uv: [f64; 2],
    pub cov_uv: [[f64; 2]; 2],
    /// Declared GPS σ per horizontal axis and vertically (m).
    pub gps_sigma: [f64; 3],
    /// The scheme's NIS of the fit against its own prediction (one dof per
    /// measured axis: 2 on a UPA).
    pub scheme_nis: Option<f64>,
}

/// What the tracker applies to the flight data: the fix corrected by the
/// offset and latency, the frame by the mount error (each as far as its
/// estimate is significant).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Correction {
    pub offset_enu: Vector3<f64>,
    pub latency_s: f64,
    pub mount_rad: [f64; 3],
}

impl Default for Correction {
    fn default() -> Self {
        Correction { offset_enu: Vector3::zeros(), latency_s: 0.0, mount_rad: [0.0; 3] }
    }
}

impl Correction {
    pub fn is_identity(&self) -> bool {
        *self == Correction::default()
    }

    /// The fix as the truth it measured: pos − b + v·L at the same time.
    pub fn fix(&self, fix: &GpsFix) -> GpsFix {
        if self.is_identity() {
            return *fix;
        }
        GpsFix { pos_enu: fix.pos_enu - self.offset_enu + fix.vel_enu * self.latency_s, ..*fix }
    }

    /// The configured frame turned into the physical array's.
    pub fn frame(&self, configured: &ArrayFrame) -> ArrayFrame {
        if self.mount_rad == [0.0; 3] {
            return *configured;
        }
        configured.rotated(&mount_rotation(self.mount_rad))
    }
}

/// The calibration's state for the block report (serialisable for the
/// status line, the monitor and the dashboard). The offset is the GPS offset
/// plus the site-survey error (the pilots cannot tell them apart), its part
/// along the line of sight unobservable from one geometry: its σ says how
/// much of it the flight has shown.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CalibrationReport {
    pub offset_enu_m: [f64; 3],
    pub offset_sigma_m: [f64; 3],
    pub latency_ms: f64,
    pub latency_sigma_ms: f64,
    /// Mount error yaw, tilt, roll (deg; [`mount_rotation`]'s convention).
    pub mount_deg: [f64; 3],
    pub mount_sigma_deg: [f64; 3],
    /// Reported noise floor minus the pilots' residual noise (dB; > 0: the
    /// receiver reports more noise than there is). Pattern errors (element
    /// errors, multipath) raise the residuals too and show here as a
    /// negative value.
    pub noise_floor_db: Option<f64>,
    pub noise_floor_sigma_db: Option<f64>,
    /// The GPS σ per horizontal axis the tracker now uses (m): the declared
    /// one, scaled up while the pilots say the filter is overconfident.
    pub gps_sigma_m: f64,
    /// Windowed mean NIS per degree of freedom of the fits against the
    /// prediction the beam rests on (1 when the model is right).
    pub nis: f64,
    /// The declared sensor model is wrong (the NIS is beyond its bound, the
    /// pilots re-seeded the offset, or the offset is significant and larger
    /// than the declared σ).
    pub model_mismatch: bool,
    /// Fits used, fits gated out, and re-seedings of the offset from the pilots.
    pub fits: u64,
    pub gated: u64,
    pub reacquired: u64,
    /// Whether the correction is being applied (any group significant).
    pub applied: bool,
}
