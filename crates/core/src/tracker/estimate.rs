//! What a block's beam direction rests on (measured, the prediction, or a failed estimate) and the predicted gain that is honest about it.
use crate::array::{Beam, Upa};
use serde::Serialize;

/// Where a block's beam direction came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Estimate {
    /// The scheme's estimate from this block's pilots, trusted.
    Measured,
    /// The prediction from flight data (no pilots, or the estimate was
    /// rejected by the position update).
    Prediction,
    /// No pilots this block: the scheme's filter carried its last
    /// measurement forward with the flight data, and says how sure it is.
    Carried,
    /// The scheme's model of the pilots failed (GP fit) and it fell back to
    /// a cruder estimate.
    FitFailed,
    /// The estimate ended on the edge of the search region: the peak is
    /// probably outside it, so the estimate is a bound, not a measurement.
    AtEdge,
    /// The pilots carried no usable signal (all-zero or flat magnitudes,
    /// or far below the expected SNR): the path is blocked; the beam is the
    /// prediction.
    Blockage,
    /// The pilots' peak is too weak to be a detection: the beam is the
    /// prediction.
    LowSnr,
    /// The pilot estimate disagrees with the prediction beyond what their
    /// uncertainties allow (innovation test): the beam is the prediction.
    Inconsistent,
    /// The vehicle is outside the array's field of view: no pilots, the
    /// beam points at the prediction clamped to the field of view.
    OutsideFov,
    /// The front end had no time left in the slot for a first measurement
    /// round: the beam is the prediction.
    OutOfTime,
}

impl Estimate {
    /// Every kind, in declaration order (the states /metrics lists).
    pub const ALL: [Estimate; 10] = [
        Estimate::Measured,
        Estimate::Prediction,
        Estimate::Carried,
        Estimate::FitFailed,
        Estimate::AtEdge,
        Estimate::Blockage,
        Estimate::LowSnr,
        Estimate::Inconsistent,
        Estimate::OutsideFov,
        Estimate::OutOfTime,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            Estimate::Measured => "measured",
            Estimate::Prediction => "prediction",
            Estimate::Carried => "carried",
            Estimate::FitFailed => "fit-failed",
            Estimate::AtEdge => "at-edge",
            Estimate::Blockage => "blockage",
            Estimate::LowSnr => "low-snr",
            Estimate::Inconsistent => "inconsistent",
            Estimate::OutsideFov => "outside-fov",
            Estimate::OutOfTime => "out-of-time",
        }
    }

    /// Whether the scheme's own error estimate may be trusted.
    pub fn trusted(self) -> bool {
        matches!(self, Estimate::Measured | Estimate::Carried)
    }
}

/// Whether `uv` lies on the boundary of `span` (within a relative 1e-9 of
/// its width): where a clamped ascent or an edge beam of the grid ends.
pub fn on_edge(uv: [f64; 2], span: [[f64; 2]; 2]) -> bool {
    (0..2).any(|a| {
        let (lo, hi) = (span[0][a], span[1][a]);
        // A span of no width is an axis not searched (a one-element axis,
        // one grid point): the estimate sits on it by construction.
        if hi == lo {
            return false;
        }
        let tol = 1e-9 * (hi - lo).abs().max(1e-12);
        (uv[a] - lo).abs() <= tol || (uv[a] - hi).abs() <= tol
    })
}

/// The expected normalised gain of a beam steered at an angular offset
/// `offset` from where the UAV is believed to be, with per-axis uncertainty
/// `std` about that belief: the gain at the root-sum-square offset per axis
/// (exact for `offset` = 0 to the order the pattern's curvature holds).
pub fn expected_gain(upa: &Upa, offset: [f64; 2], std: [f64; 2]) -> f64 {
    let e = |a: usize| offset[a].hypot(std[a]);
    upa.normalised_gain(&Beam::exact(e(0), e(1)), 0.0, 0.0)
}
