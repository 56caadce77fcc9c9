//! The [`Scheme`] trait every beam-estimation scheme implements, and what it returns for a block ([`SchemeOutput`]).
use super::context::BlockContext;
use crate::array::CandidateSet;
use crate::frontend::{FrontEnd, FrontEndError};

/// A scheme's estimate for one block.
#[derive(Debug, Clone, PartialEq)]
pub struct SchemeOutput {
    /// Estimated direction (û, v̂).
    pub uv: [f64; 2],
    /// Ascent / search iterations spent.
    pub iterations: usize,
    /// The span the estimate must lie in (the candidate set's bounding box),
    /// for the position update's rejection check; `None` = no constraint.
    pub span: Option<[[f64; 2]; 2]>,
    /// Estimated received magnitude at the estimate (absolute units), if the
    /// scheme measured pilots: used for predicted SE.
    pub peak_magnitude: Option<f64>,
    /// Per-axis error standard deviation the scheme expects (spatial units),
    /// if it can say: feeds the Kalman predictor and the predicted gain.
    pub angle_std: Option<[f64; 2]>,
    /// The scheme's model of the pilots failed (the GP fit) and it fell back
    /// to a cruder estimate: the tracker flags the block and does not trust
    /// `angle_std` for the predicted gain.
    pub fit_failed: bool,
}

impl SchemeOutput {
    pub fn span_of(cs: &CandidateSet) -> Option<[[f64; 2]; 2]> {
        Some([[cs.us[0], cs.vs[0]], [cs.us[cs.us.len() - 1], cs.vs[cs.vs.len() - 1]]])
    }
}

/// A pattern fit a scheme made from this block's pilots, for the tracker's
/// calibration: the direction the pilots say (array frame, as the array
/// itself measures it), its covariance, and how well the residuals fit the
/// pattern against the reported noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PilotFit {
    pub uv: [f64; 2],
    /// The fit's covariance (the CRB), already inflated by the residual
    /// ratio when the residuals say the pattern is not the ideal one. +∞
    /// variance (no correlation) on an axis the array does not resolve: not
    /// measured, and its NIS (below) leaves it out (one dof on a ULA).
    pub cov_uv: [[f64; 2]; 2],
    /// Running residual noise variance over the reported one (1 = the
    /// reported noise floor explains the residuals), with its effective
    /// degrees of freedom; `None` without a reported noise.
    pub resid_ratio: Option<(f64, f64)>,
    /// The fit's normalised innovation squared (two degrees of freedom)
    /// against the scheme's own prediction from the flight data, before
    /// fusing it: the model check's evidence; `None` if the scheme has no
    /// prediction with a covariance.
    pub nis: Option<f64>,
}

/// A beam-estimation scheme. Implementations keep their own state across
/// blocks (warm starts, rate estimates) and must not assume anything about
/// the front end beyond the trait.
pub trait Scheme: Send {
    /// The CLI/config name.
    fn name(&self) -> &'static str;
    /// Whether the data beam is formed by l-bit analog phase shifters
    /// (quantised) rather than exactly (hybrid/digital baseband).
    fn analog(&self) -> bool;
    /// Estimate the direction for this block.
    fn estimate(&mut self, ctx: &BlockContext, fe: &mut dyn FrontEnd) -> Result<SchemeOutput, FrontEndError>;
    /// Forget cross-block state (e.g. after a long telemetry loss).
    fn reset(&mut self) {}
    /// The detected pattern fit of the last block, if the scheme made one
    /// (fused or not): the calibration's measurement.
    fn pilot_fit(&self) -> Option<PilotFit> {
        None
    }
}

/// Index and value of the largest element (first on ties; NaN-safe since
/// the front end guarantees finite magnitudes).
pub(crate) fn argmax(y: &[f64]) -> (usize, f64) {
    y.iter().copied().enumerate().fold((0, f64::NEG_INFINITY), |best, (i, v)| if v > best.1 { (i, v) } else { best })
}

