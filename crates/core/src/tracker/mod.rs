//! The tracker: one synchronous, I/O-free implementation that the live service, tlog replay and the experiments all call.
//!
//! Events in — position fixes, attitude, and a pilot block against a
//! [`FrontEnd`] at a given time — and out comes a [`BlockReport`]: the beam
//! decision, its phase codes, pilots and iterations spent, and the updated
//! position estimate. Time is always passed in (seconds on the caller's
//! monotonic clock); nothing here reads a clock or touches a socket.
use crate::airtime::effective_se;
use crate::array::Beam;
use crate::fov::Coverage;
use crate::frames::ArrayFrame;
use crate::frontend::{CountingFrontEnd, FrontEnd, FrontEndError, SteerAck};
use crate::schemes::{self, BlockContext, Scheme, SchemeOutput, UnknownScheme};
use calibration::{Correction, FitObservation};
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

pub mod block;
pub mod calibration;
pub mod estimate;
pub mod event;
pub mod integrity;
pub mod kalman;
pub mod params;
pub mod position_update;
pub mod predictor;

pub use calibration::{Calibration, CalibrationParams, CalibrationReport};
pub use estimate::Estimate;
pub use integrity::IntegrityParams;
pub use event::TrackerEvent;
pub use kalman::{KalmanParams, KalmanPredictor};
pub use params::{PredictorKind, TrackerParams};
pub use position_update::Rejection;
pub use predictor::{BeamPosition, PaperPredictor, PositionFix, Prediction, Predictor};

#[derive(Debug, thiserror::Error)]
pub enum TrackerError {
    #[error("no position fix yet: nothing to predict from")]
    NoFix,
    #[error(transparent)]
    FrontEnd(#[from] FrontEndError),
}

/// The outcome of one pilot block.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BlockReport {
    /// Block index (1-based, per tracker).
    pub k: u64,
    pub t: f64,
    pub scheme: &'static str,
    /// Predicted direction (ũ, ṽ).
    pub pred_uv: [f64; 2],
    /// Estimated direction (û, v̂): the data beam's direction.
    pub uv: [f64; 2],
    pub data_beam: Beam,
    /// The l-bit phase code of every element for the data beam.
    pub phase_codes: Vec<u32>,
    pub pilots: usize,
    /// Measurement rounds (batches sent to the front end and answered).
    pub rounds: usize,
    /// Pilot air time over the block period, and rounds·turnaround +
    /// pilots·symbol (µs) ([`Airtime::cost`]).
    pub overhead: f64,
    pub air_latency_us: f64,
    pub iterations: usize,
    /// Position estimate after the update (ENU, m).
    pub pos_enu: [f64; 3],
    /// The prediction (ENU, m).
    pub pred_enu: [f64; 3],
    /// Why the beam estimate did not update the position, if it did not.
    pub rejection: Option<Rejection>,
    /// What the beam direction rests on; `gain_pred` is honest about it.
    pub estimate: Estimate,
    /// Expected normalised gain of the data beam and the SE it implies,
    /// and that SE on the air time the pilots leave, (1 − overhead)·SE.
    pub gain_pred: f64,
    pub se_pred: f64,
    pub se_eff_pred: f64,
    /// Age of the newest fix at block time (s).
    pub gps_age: Option<f64>,
    /// Search widening used (1 = nominal D_s).
    pub widen: f64,
    /// What the front end reported for the steer (achieved gain/SE in simulation).
    pub ack: Option<SteerAck>,
    /// The block's pilots: beam (u, v) and magnitude, in measurement order.
    pub measured: Vec<([f64; 2], f64)>,
    /// The calibration's estimates, the GPS σ in use and the model check
    /// after this block (`None` with `calibration.enabled = false`).
    pub calibration: Option<CalibrationReport>,
}

/// Per-vehicle tracker state.
pub struct Tracker {
    pub params: TrackerParams,
    frame: ArrayFrame,
    scheme: Box<dyn Scheme>,
    predictor: Box<dyn Predictor>,
    k: u64,
    last_fix: Option<PositionFix>,
    /// Latest attitude (roll, pitch, yaw rad, NED) with its time; the GS does
    /// not need it for its own beam, but publishes and records it.
    pub attitude: Option<(f64, [f64; 3])>,
    consecutive_rejections: u32,
    link_lost: bool,
    /// Rejections by reason since creation.
    pub rejections: std::collections::BTreeMap<&'static str, u64>,
    /// Systematic errors learnt from the pilots (`None`: disabled).
    calibration: Option<Calibration>,
}

impl Tracker {
    pub fn new(params: TrackerParams, scheme: &str) -> Result<Self, UnknownScheme> {
        let scheme = schemes::build(scheme, &params.scheme)?;
        let predictor: Box<dyn Predictor> = match params.predictor {
            PredictorKind::Paper => Box::new(PaperPredictor::default()),
            PredictorKind::Kalman => Box::new(KalmanPredictor::new(params.kalman.clone())),
        };
        let calibration = params.calibration.enabled.then(|| Calibration::new(&params.calibration));
        Ok(Tracker {
            frame: params.mount.frame(),
            calibration,
            params,
            scheme,
            predictor,
            k: 0,
            last_fix: None,
            attitude: None,
            consecutive_rejections: 0,
            link_lost: false,
            rejections: Default::default(),
        })
    }

    pub fn scheme_name(&self) -> &'static str {
        self.scheme.name()
    }

    pub fn predictor_name(&self) -> &'static str {
        self.predictor.name()
    }

    /// Blocks run so far.
    pub fn blocks(&self) -> u64 {
        self.k
    }

    pub fn last_fix(&self) -> Option<&PositionFix> {
        self.last_fix.as_ref()
    }

    /// A validated position fix (as received: the calibration's correction
    /// is applied to what the predictor and the scheme see, never stored).
    pub fn on_fix(&mut self, fix: PositionFix) {
        self.predictor.on_fix(&self.correction().fix(&fix));
        self.last_fix = Some(fix);
    }

    /// The calibration's current correction of the flight data.
    pub fn correction(&self) -> Correction {
        self.calibration.as_ref().map_or_else(Correction::default, Calibration::correction)
    }

    /// The calibration's state (`None` when disabled).
    pub fn calibration(&self) -> Option<CalibrationReport> {
        self.calibration.as_ref().map(|c| c.report(self.params.gps_sigma_h))
    }

    /// A validated attitude sample (roll, pitch, yaw in rad, NED).
    pub fn on_attitude(&mut self, t: f64, rpy: [f64; 3]) {
        self.attitude = Some((t, rpy));
    }

    /// Telemetry link state from the shell: while lost the track coasts and
    /// the search widens.
    pub fn set_link_lost(&mut self, lost: bool) {
        self.link_lost = lost;
    }

    /// Forget the track: predictor state, the scheme's warm start (GP
    /// hyperparameters) and the last fix — a fresh start, as for a new
    /// vehicle. A vehicle *reboot* does not call this: SPEC §4 keeps the
    /// track across it, and the shell only re-times the telemetry.
    pub fn reset(&mut self) {
        self.predictor.reset();
        self.scheme.reset();
        self.last_fix = None;
        self.calibration = self.params.calibration.enabled.then(|| Calibration::new(&self.params.calibration));
        self.consecutive_rejections = 0;
    }

    fn widen(&self) -> f64 {
        let p = &self.params;
        let w = 1.0 + p.widen_per_rejection * self.consecutive_rejections as f64;
        let w = if self.link_lost { w.max(p.widen_link_lost) } else { w };
        w.min(p.widen_max).max(1.0)
    }

    /// Run pilot block k at time `t` against a front end, in stages
    /// ([`block`]): the scheme's context, its estimate, the fallback checks,
    /// the position update, the data beam and its expected gain.
    pub fn run_block(&mut self, t: f64, fe: &mut dyn FrontEnd) -> Result<BlockReport, TrackerError> {
        let prediction = self.predictor.predict(t).ok_or(TrackerError::NoFix)?;
        let raw_fix = self.last_fix.ok_or(TrackerError::NoFix)?;
        // The flight data as calibrated: the fix corrected, the frame the
        // physical array's as far as the pilots have shown it.
        let correction = self.correction();
        let (fix, frame) = (correction.fix(&raw_fix), correction.frame(&self.frame));
        let scale = self.calibration.as_ref().map_or(1.0, Calibration::flight_scale);
        let d_arr = frame.enu_to_array(&prediction.pos);
        let range = d_arr.norm();
        let pred_uv = if range > 0.0 { [d_arr.x / range, d_arr.y / range] } else { [0.0, 0.0] };
        self.k += 1;
        let widen = self.widen();
        let probe = self.calibration.as_ref().is_some_and(|c| c.wants_fit(t));
        let ctx = BlockContext { probe, ..block::context(&self.params, &frame, &fix, scale, self.k, t, pred_uv, widen) };

        // Outside the field of view the pilots cannot say anything (behind
        // the plane they would fit the mirror image): none are spent, and the
        // beam waits at the nearest direction the array serves.
        let coverage = self.params.fov.coverage(&d_arr);
        let element = self.params.fov.element_gain(&d_arr);
        let mut counting = CountingFrontEnd::new(fe);
        let out = if coverage != Coverage::Inside { Ok(None) } else { block::run_scheme(self.scheme.as_mut(), &ctx, &mut counting)? };
        let ran = matches!(out, Ok(Some(_)));
        let (pilots, rounds, noise_var) = (counting.pilots, counting.batches, counting.noise_var);
        let evidence = counting.evidence;
        let measured = std::mem::take(&mut counting.measured);
        let p = &self.params;
        let cost = p.airtime.cost(pilots, rounds, p.pilot_period_s);
        let fallback = block::fallback(&out, &evidence, ctx.flight.as_ref(), t - fix.t, p);
        let contradicted = block::contradicted(&out, fallback, &evidence, ctx.nominal_rho, &p.upa, pred_uv);
        let out = block::unmeasured_axes(block::resolve(out, fallback, coverage, pred_uv, &p.fov), &p.upa);
        if ran {
            self.calibrate(t, &raw_fix);
        }

        let (pos, rejection, geometric) = self.update_position(t, &frame, &prediction, fix.pos_enu.z, &out, fallback, pilots);

        // The data beam: toward the estimate, or the prediction if rejected.
        let p = &self.params;
        let rejected = rejection.is_some() && !geometric;
        let uv = if rejected { pred_uv } else { out.uv };
        let bits = p.scheme.bits;
        let analog = self.scheme.analog();
        let data_beam = if analog { Beam::quantised(uv[0], uv[1], bits) } else { Beam::exact(uv[0], uv[1]) };
        let phase_codes = p.upa.phase_codes(uv[0], uv[1], bits);
        let estimate = block::classify(fallback, rejected, pilots, &out);
        let array_gain = block::array_gain(p, estimate, out.angle_std, range, uv, pred_uv, contradicted);
        // Rounded phases lose gain even on target (1 bit: (2/π)² ≈ 0.41), and
        // the elements give only their pattern's share toward the UAV.
        let rounding = if analog { p.upa.normalised_gain(&data_beam, uv[0], uv[1]) } else { 1.0 };
        let gain_pred = array_gain * rounding * element;
        let se_pred = block::predicted_se(p, out.peak_magnitude, noise_var, gain_pred);
        let ack = fe.steer(&data_beam).ok();
        Ok(BlockReport {
            k: self.k,
            t,
            scheme: self.scheme.name(),
            pred_uv,
            uv,
            data_beam,
            phase_codes,
            pilots,
            rounds,
            overhead: cost.overhead,
            air_latency_us: cost.air_latency_us,
            iterations: out.iterations,
            pos_enu: [pos.x, pos.y, pos.z],
            pred_enu: [prediction.pos.x, prediction.pos.y, prediction.pos.z],
            rejection,
            estimate,
            gain_pred,
            se_pred,
            se_eff_pred: effective_se(se_pred, cost.overhead),
            gps_age: Some(t - fix.t),
            widen,
            ack,
            measured,
            calibration: self.calibration(),
        })
    }

    /// Feed the block's pattern fit, if the scheme made one, to the
    /// calibration against the raw fix carried to the block time.
    fn calibrate(&mut self, t: f64, fix: &PositionFix) {
        let (Some(cal), Some(fit)) = (self.calibration.as_mut(), self.scheme.pilot_fit()) else { return };
        let s = self.params.gps_sigma_h;
        let obs = FitObservation {
            t,
            pos: fix.pos_enu + fix.vel_enu * (t - fix.t),
            vel: fix.vel_enu,
            fix_age_s: t - fix.t,
            uv: fit.uv,
            cov_uv: fit.cov_uv,
            // SPEC §9: vertical GPS error ≈ 1.5 σ.
            gps_sigma: [s, s, 1.5 * s],
            scheme_nis: fit.nis,
        };
        cal.update(&obs, &self.frame, fit.resid_ratio);
    }

    /// Position: the update from the estimate (SPEC §5), falling back to the
    /// prediction; the predictor is told, and rejections are counted. Also
    /// says whether a rejection is geometric: a UAV that really is low (its
    /// prediction below the minimum elevation too) cannot be located from
    /// angles; that says nothing about the beam, so it neither widens the
    /// search nor moves the beam.
    #[allow(clippy::too_many_arguments)]
    fn update_position(
        &mut self,
        t: f64,
        frame: &ArrayFrame,
        prediction: &Prediction,
        dh: f64,
        out: &SchemeOutput,
        fallback: Option<Estimate>,
        pilots: usize,
    ) -> (Vector3<f64>, Option<Rejection>, bool) {
        let min_el = self.params.min_elevation_deg.to_radians();
        let updated = match fallback {
            None => position_update::update_position(out.uv, out.span, frame, dh, min_el).map(Some),
            Some(_) => Ok(None),
        };
        let (pos, rejection) = match updated {
            Ok(Some(pos)) => (pos, None),
            Ok(None) => (prediction.pos, None),
            Err(r) => (prediction.pos, Some(r)),
        };
        let geometric = rejection == Some(Rejection::BelowHorizon) && prediction.pos.z <= min_el.sin() * prediction.pos.norm();
        let beam_fix = if rejection.is_none() && fallback.is_none() && pilots > 0 {
            Some(BeamPosition { t, pos, cov: out.angle_std.map(|s| angle_to_position_cov(frame, &pos, s)) })
        } else {
            None
        };
        self.predictor.update(t, beam_fix.as_ref());
        self.count_rejection(rejection, geometric, fallback);
        (pos, rejection, geometric)
    }

    /// Count the block's rejection and fallback; a rejection for the beam's
    /// sake widens the next search, a good estimate resets the widening.
    fn count_rejection(&mut self, rejection: Option<Rejection>, geometric: bool, fallback: Option<Estimate>) {
        match rejection {
            Some(r) => {
                if !geometric {
                    self.consecutive_rejections += 1;
                }
                *self.rejections.entry(r.as_str()).or_default() += 1;
            }
            // A fallback keeps the widening as it was: no signal is no
            // evidence that the search region missed the UAV.
            None if fallback.is_none() => self.consecutive_rejections = 0,
            None => {}
        }
        if let Some(f) = fallback {
            *self.rejections.entry(f.as_str()).or_default() += 1;
        }
    }
}

/// Covariance of the position implied by per-axis angular std (û, v̂) at
/// fixed height: the Jacobian of p = Δh·r̂/r̂_z, evaluated numerically (the
/// map is smooth and this is off the hot path).
fn angle_to_position_cov(frame: &ArrayFrame, pos: &Vector3<f64>, std: [f64; 2]) -> Matrix3<f64> {
    let d = frame.enu_to_array(pos);
    let r = d.norm();
    let uv = [d.x / r, d.y / r];
    let dh = pos.z;
    let f = |u: f64, v: f64| position_update::position_from_uv([u, v], frame, dh, 0.0).ok();
    let h = 1e-6;
    let mut cov = Matrix3::zeros();
    for (axis, s) in std.iter().enumerate() {
        let (mut a, mut b) = (uv, uv);
        a[axis] += h;
        b[axis] -= h;
        if let (Some(pa), Some(pb)) = (f(a[0], a[1]), f(b[0], b[1])) {
            let j = (pa - pb) / (2.0 * h);
            if s.is_finite() {
                cov += j * j.transpose() * (s * s);
            } else {
                // An axis the beam says nothing about (a one-element axis):
                // the uninformative 1e6 m² along the direction it moves the
                // position, so the predictor keeps its own there.
                let n = j.norm();
                if n > 0.0 {
                    cov += (j / n) * (j / n).transpose() * 1e6;
                }
            }
        } else {
            return Matrix3::identity() * 1e6;
        }
    }
    cov
}
