//! The tracker: one synchronous, I/O-free implementation that the live service, tlog replay and the experiments all call.
//!
//! Events in — position fixes, attitude, and a pilot block against a
//! [`FrontEnd`] at a given time — and out comes a [`BlockReport`]: the beam
//! decision, its phase codes, pilots and iterations spent, and the updated
//! position estimate. Time is always passed in (seconds on the caller's
//! monotonic clock); nothing here reads a clock or touches a socket.
use crate::airtime::{effective_se, Airtime};
use crate::array::{Beam, Upa};
use crate::fov::{Coverage, FieldOfView};
use crate::frames::{ArrayFrame, ArrayMount};
use crate::frontend::{CountingFrontEnd, FrontEnd, FrontEndError, SteerAck};
use crate::schemes::{self, BlockContext, FlightNoise, FlightPrior, Scheme, SchemeParams, UnknownScheme};
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

pub mod estimate;
pub mod event;
pub mod integrity;
pub mod kalman;
pub mod position_update;
pub mod predictor;

pub use estimate::Estimate;
pub use integrity::IntegrityParams;
pub use event::TrackerEvent;
pub use kalman::{KalmanParams, KalmanPredictor};
pub use position_update::Rejection;
pub use predictor::{BeamPosition, PaperPredictor, PositionFix, Prediction, Predictor};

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
        }
    }
}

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
}

impl Tracker {
    pub fn new(params: TrackerParams, scheme: &str) -> Result<Self, UnknownScheme> {
        let scheme = schemes::build(scheme, &params.scheme)?;
        let predictor: Box<dyn Predictor> = match params.predictor {
            PredictorKind::Paper => Box::new(PaperPredictor::default()),
            PredictorKind::Kalman => Box::new(KalmanPredictor::new(params.kalman.clone())),
        };
        Ok(Tracker {
            frame: params.mount.frame(),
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

    /// A validated position fix.
    pub fn on_fix(&mut self, fix: PositionFix) {
        self.predictor.on_fix(&fix);
        self.last_fix = Some(fix);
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
        self.consecutive_rejections = 0;
    }

    fn widen(&self) -> f64 {
        let p = &self.params;
        let w = 1.0 + p.widen_per_rejection * self.consecutive_rejections as f64;
        let w = if self.link_lost { w.max(p.widen_link_lost) } else { w };
        w.min(p.widen_max).max(1.0)
    }

    /// Run pilot block k at time `t` against a front end.
    pub fn run_block(&mut self, t: f64, fe: &mut dyn FrontEnd) -> Result<BlockReport, TrackerError> {
        let prediction = self.predictor.predict(t).ok_or(TrackerError::NoFix)?;
        let fix = self.last_fix.ok_or(TrackerError::NoFix)?;
        let p = &self.params;
        let d_arr = self.frame.enu_to_array(&prediction.pos);
        let range = d_arr.norm();
        let pred_uv = if range > 0.0 { [d_arr.x / range, d_arr.y / range] } else { [0.0, 0.0] };
        self.k += 1;
        let widen = self.widen();
        let noise = FlightNoise {
            pos_m: p.gps_sigma_h,
            vel_mps: p.gps_vel_sigma,
            wander_mps: p.wander_mps,
            wander_tau_s: p.wander_tau_s,
        };
        let flight = FlightPrior::from_fix(&self.frame, &fix, t, noise);
        let pilot_cost = p.airtime.cost(1, 0, p.pilot_period_s).overhead;
        let nominal_rho = 10f64.powf(p.nominal_snr_db / 10.0) * (p.upa.len() * p.nu) as f64;
        let ctx = BlockContext {
            k: self.k,
            t,
            pred: pred_uv,
            upa: p.upa,
            params: &p.scheme,
            widen,
            flight,
            period_s: p.pilot_period_s,
            pilot_cost,
            nominal_rho,
        };

        // Outside the field of view the pilots cannot say anything (behind
        // the plane they would fit the mirror image): none are spent, and the
        // beam waits at the nearest direction the array serves.
        let coverage = p.fov.coverage(&d_arr);
        let element = p.fov.element_gain(&d_arr);
        let mut counting = CountingFrontEnd::new(fe);
        let out = if coverage != Coverage::Inside {
            Ok(None)
        } else {
            match self.scheme.estimate(&ctx, &mut counting) {
                Ok(out) => Ok(Some(out)),
                // Not even a first round fits in the slot: the beam is the
                // prediction (a multi-round scheme that runs out later keeps
                // what it measured and returns Ok).
                Err(FrontEndError::OutOfTime) => Err(Estimate::OutOfTime),
                Err(e) => return Err(e.into()),
            }
        };
        let (pilots, rounds, noise_var) = (counting.pilots, counting.batches, counting.noise_var);
        let evidence = counting.evidence;
        let measured = std::mem::take(&mut counting.measured);
        let cost = p.airtime.cost(pilots, rounds, p.pilot_period_s);
        // Pilots that carry no signal, or an estimate the flight data rules
        // out, fall back to the prediction (for every scheme, here).
        let fallback = match &out {
            Ok(None) => Some(Estimate::OutsideFov),
            Err(flag) => Some(*flag),
            Ok(Some(o)) => integrity::check(&evidence, o.uv, o.angle_std, flight.as_ref(), t - fix.t, &p.integrity),
        };
        // Where the rejected pilots put the UAV, if they saw its main lobe
        // there: their strongest pilot within 6 dB of the nominal aligned
        // power, on a beam nearer the estimate than the prediction. Then the
        // flight data may be what is wrong, and the gain is in doubt.
        let strong = match evidence.noise_var {
            Some(nv) if nv > 0.0 => evidence.max * evidence.max / nv >= 0.25 * nominal_rho,
            _ => true,
        };
        let contradicted = match (&out, fallback) {
            (Ok(Some(o)), Some(Estimate::Inconsistent)) if strong => {
                let d = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
                let b = evidence.max_beam;
                // Within half the main lobe (1/N per axis) of the estimate.
                let on_lobe = (b[0] - o.uv[0]).abs() < 1.0 / p.upa.nx as f64 && (b[1] - o.uv[1]).abs() < 1.0 / p.upa.ny as f64;
                // …and that lobe does not cover the prediction as well.
                let apart = (o.uv[0] - pred_uv[0]).abs() > 1.0 / p.upa.nx as f64 || (o.uv[1] - pred_uv[1]).abs() > 1.0 / p.upa.ny as f64;
                (on_lobe && apart && d(b, o.uv) < d(b, pred_uv)).then_some(o.uv)
            }
            _ => None,
        };
        let out = out.ok().flatten().filter(|_| fallback.is_none()).unwrap_or(schemes::SchemeOutput {
            uv: if coverage == Coverage::Inside { pred_uv } else { p.fov.clamp_uv(pred_uv) },
            iterations: 0,
            span: None,
            peak_magnitude: None,
            angle_std: None,
            fit_failed: false,
        });

        // Position update (SPEC §5), falling back to the prediction.
        let dh = fix.pos_enu.z;
        let min_el = p.min_elevation_deg.to_radians();
        let updated = match fallback {
            None => position_update::update_position(out.uv, out.span, &self.frame, dh, min_el).map(Some),
            Some(_) => Ok(None),
        };
        let (pos, rejection) = match updated {
            Ok(Some(pos)) => (pos, None),
            Ok(None) => (prediction.pos, None),
            Err(r) => (prediction.pos, Some(r)),
        };
        // A UAV that really is low (its prediction below the minimum
        // elevation too) cannot be located from angles; that says nothing
        // about the beam, so it neither widens the search nor moves the beam.
        let geometric = rejection == Some(Rejection::BelowHorizon) && prediction.pos.z <= min_el.sin() * prediction.pos.norm();
        let beam_fix = if rejection.is_none() && fallback.is_none() && pilots > 0 {
            Some(BeamPosition { t, pos, cov: out.angle_std.map(|s| angle_to_position_cov(&self.frame, &pos, s)) })
        } else {
            None
        };
        self.predictor.update(t, beam_fix.as_ref());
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

        // The data beam: toward the estimate, or the prediction if rejected.
        let uv = if rejection.is_some() && !geometric { pred_uv } else { out.uv };
        let bits = p.scheme.bits;
        let data_beam = if self.scheme.analog() { Beam::quantised(uv[0], uv[1], bits) } else { Beam::exact(uv[0], uv[1]) };
        let phase_codes = p.upa.phase_codes(uv[0], uv[1], bits);

        let estimate = if let Some(f) = fallback {
            f
        } else if rejection.is_some() && !geometric {
            Estimate::Prediction
        } else if pilots == 0 {
            // A filtering scheme carries its last measurement forward and
            // says how far it trusts it; otherwise the beam is the prediction.
            if out.angle_std.is_some() { Estimate::Carried } else { Estimate::Prediction }
        } else if out.fit_failed {
            Estimate::FitFailed
        } else if out.span.is_some_and(|span| estimate::on_edge(out.uv, span)) {
            Estimate::AtEdge
        } else {
            Estimate::Measured
        };
        // Expected gain from the expected angular error: the scheme's own
        // when its estimate is trusted; otherwise the flight data's, about
        // the prediction, and the beam's offset from it counts against it.
        let gps_std = {
            let s = p.gps_sigma_h / range.max(1.0);
            [s, s]
        };
        let offset = [uv[0] - pred_uv[0], uv[1] - pred_uv[1]];
        let array_gain = match (estimate, out.angle_std) {
            (Estimate::Measured | Estimate::Carried, Some(s)) => estimate::expected_gain(&p.upa, [0.0, 0.0], s),
            (Estimate::Measured | Estimate::Carried | Estimate::Prediction, _) => estimate::expected_gain(&p.upa, [0.0, 0.0], gps_std),
            (Estimate::Blockage | Estimate::LowSnr | Estimate::Inconsistent | Estimate::OutOfTime | Estimate::OutsideFov, _) => {
                let g = estimate::expected_gain(&p.upa, offset, gps_std);
                // Strong pilots elsewhere: the beam may be that far off.
                contradicted.map_or(g, |e| g.min(estimate::expected_gain(&p.upa, [uv[0] - e[0], uv[1] - e[1]], gps_std)))
            }
            (Estimate::FitFailed | Estimate::AtEdge, s) => {
                // A scheme that knows it lost the UAV may say it is less
                // sure than the flight data alone.
                let s = s.map_or(gps_std, |s| [s[0].max(gps_std[0]), s[1].max(gps_std[1])]);
                estimate::expected_gain(&p.upa, offset, s)
            }
        };
        // Rounded phases lose gain even on target (1 bit: (2/π)² ≈ 0.41), and
        // the elements give only their pattern's share toward the UAV.
        let rounding = if self.scheme.analog() { p.upa.normalised_gain(&data_beam, uv[0], uv[1]) } else { 1.0 };
        let gain_pred = array_gain * rounding * element;
        let se_pred = match (out.peak_magnitude, noise_var) {
            (Some(peak), Some(nv)) if nv > 0.0 => {
                // Peak magnitude² ≈ aligned received power + noise.
                let snr_rx = ((peak * peak - nv) / nv).max(0.0);
                (1.0 + snr_rx * gain_pred).log2()
            }
            _ => {
                let snr = 10f64.powf(p.nominal_snr_db / 10.0);
                (1.0 + snr * (p.upa.len() * p.nu) as f64 * gain_pred).log2()
            }
        };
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
        })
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
            cov += j * j.transpose() * (s * s);
        } else {
            return Matrix3::identity() * 1e6;
        }
    }
    cov
}
