//! Position prediction from flight data (SPEC §4, paper (pred)), and the [`Predictor`] trait both predictors implement.
use nalgebra::{Matrix3, Vector3};

/// A position fix as the tracker consumes it (from MAVLink
/// GLOBAL_POSITION_INT, a tlog, or the simulated GPS), already in the site's
/// ENU frame; `t` is the fix's own timestamp on the tracker clock (s).
pub use crate::sensors::GpsFix as PositionFix;

/// A prediction: position, velocity and (if the predictor tracks one) its
/// position covariance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    pub pos: Vector3<f64>,
    pub vel: Vector3<f64>,
    pub cov: Option<Matrix3<f64>>,
}

/// A beam-derived position measurement for the update step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamPosition {
    pub t: f64,
    pub pos: Vector3<f64>,
    /// Its covariance, when the scheme could estimate one.
    pub cov: Option<Matrix3<f64>>,
}

/// A position predictor with explicit state; time is always passed in.
pub trait Predictor: Send {
    fn name(&self) -> &'static str;
    /// A new fix arrived.
    fn on_fix(&mut self, fix: &PositionFix);
    /// Predict the position at block time `t` (None before the first fix).
    fn predict(&mut self, t: f64) -> Option<Prediction>;
    /// Close block `t`: the beam-derived position if the estimate was
    /// accepted, else `None` (the prediction stands).
    fn update(&mut self, t: f64, measured: Option<&BeamPosition>);
    /// Forget everything (e.g. the vehicle was replaced).
    fn reset(&mut self);
}

/// The paper's predictor: at a fix, p̂⁻ = p̃ (carried to the block time with
/// the fix velocity); between fixes p̂⁻(k) = p̂(k−1) + Δt·ṽ, where p̂(k−1) is
/// the updated position of the last block and Δt comes from timestamps.
#[derive(Debug, Clone, Default)]
pub struct PaperPredictor {
    fix: Option<PositionFix>,
    /// A fix newer than the last block: the next prediction restarts from it.
    fresh_fix: bool,
    /// Last block's time and updated position.
    last: Option<(f64, Vector3<f64>)>,
    /// The prediction made for the current block (kept for `update`).
    pending: Option<(f64, Vector3<f64>)>,
}

impl Predictor for PaperPredictor {
    fn name(&self) -> &'static str {
        "paper"
    }

    fn on_fix(&mut self, fix: &PositionFix) {
        self.fix = Some(*fix);
        self.fresh_fix = true;
    }

    fn predict(&mut self, t: f64) -> Option<Prediction> {
        let fix = self.fix?;
        let pos = match self.last {
            Some((t_last, p_last)) if !self.fresh_fix => p_last + fix.vel_enu * (t - t_last),
            _ => fix.pos_enu + fix.vel_enu * (t - fix.t),
        };
        self.pending = Some((t, pos));
        Some(Prediction { pos, vel: fix.vel_enu, cov: None })
    }

    fn update(&mut self, t: f64, measured: Option<&BeamPosition>) {
        let pos = match (measured, self.pending) {
            (Some(m), _) => m.pos,
            (None, Some((_, p))) => p,
            (None, None) => return,
        };
        self.last = Some((t, pos));
        self.fresh_fix = false;
        self.pending = None;
    }

    fn reset(&mut self) {
        *self = Self::default();
    }
}
