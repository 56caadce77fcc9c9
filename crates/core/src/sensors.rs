//! Sensor models (SPEC §3): the GPS fix the GS receives (GLOBAL_POSITION_INT) and the UAV's on-board EGI (position + attitude, also the source of ATTITUDE).
//!
//! Sensors are pure: a [`Schedule`] decides deterministically from its period and
//! phase when samples are due (no wall clock), and `measure` adds seeded noise to a
//! truth state sampled by the caller at the sample instant (e.g. with
//! [`crate::motion::TruthMotion::sample_at`]).
//!
//! Noise is white (independent per sample and per axis), zero-mean Gaussian, as in the
//! paper; positions in the site ENU frame \[m\], angles in the MAVLink NED convention
//! \[rad\]. Standard deviations in the params are per axis.
use crate::frames::{wrap_pi, Attitude};
use crate::motion::{TruthState, TIME_EPS_S};
use nalgebra::Vector3;
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Why sensor parameters were rejected.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SensorError {
    /// A parameter is out of its valid range.
    #[error("invalid sensor parameter {name} = {value}: {why}")]
    InvalidParam {
        /// Parameter name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is required.
        why: &'static str,
    },
}

fn check_sigma(name: &'static str, value: f64) -> Result<(), SensorError> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(SensorError::InvalidParam {
            name,
            value,
            why: "must be finite and ≥ 0",
        })
    }
}

/// A periodic sampling schedule: sample n is at `phase_s + n · period_s` (n ∈ ℤ).
/// Comparisons use a slack of [`TIME_EPS_S`] (1 ns) so that simulation clocks built
/// by repeated addition do not miss or duplicate samples.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Schedule {
    /// Period \[s\] (> 0).
    pub period_s: f64,
    /// Time of sample 0 \[s\].
    pub phase_s: f64,
}

impl Schedule {
    /// A validated schedule (finite, period > 0).
    pub fn new(period_s: f64, phase_s: f64) -> Result<Self, SensorError> {
        if !(period_s.is_finite() && period_s > 0.0) {
            return Err(SensorError::InvalidParam {
                name: "period_s",
                value: period_s,
                why: "must be finite and > 0",
            });
        }
        if !phase_s.is_finite() {
            return Err(SensorError::InvalidParam {
                name: "phase_s",
                value: phase_s,
                why: "must be finite",
            });
        }
        Ok(Schedule { period_s, phase_s })
    }

    /// Time of sample `n` \[s\].
    pub fn sample_time(&self, n: i64) -> f64 {
        self.phase_s + n as f64 * self.period_s
    }

    /// Index of the last sample at or before `t` (within the slack).
    pub fn index_at_or_before(&self, t: f64) -> i64 {
        ((t - self.phase_s + TIME_EPS_S) / self.period_s).floor() as i64
    }

    /// Is a sample due at exactly `t` (within the slack)?
    pub fn is_due(&self, t: f64) -> bool {
        let n = ((t - self.phase_s) / self.period_s).round() as i64;
        (t - self.sample_time(n)).abs() <= TIME_EPS_S
    }

    /// The first sample instant strictly after `t` (beyond the slack).
    pub fn next_after(&self, t: f64) -> f64 {
        self.sample_time(self.index_at_or_before(t) + 1)
    }

    /// Sample instants in the half-open interval (t0, t1], in order. Consecutive
    /// intervals (t0, t1], (t1, t2], … yield every instant exactly once.
    pub fn due_in(&self, t0: f64, t1: f64) -> impl Iterator<Item = f64> + '_ {
        let first = self.index_at_or_before(t0) + 1;
        let last = self.index_at_or_before(t1);
        (first..=last).map(move |n| self.sample_time(n))
    }
}

fn normal<R: Rng + ?Sized>(rng: &mut R, sigma: f64) -> f64 {
    let e: f64 = StandardNormal.sample(rng);
    sigma * e
}

/// What a sensor's parameters define: their validity, the sampling
/// schedule's period and phase, and one noisy sample of the truth.
pub trait SensorModel {
    /// What one sample reports.
    type Sample;
    /// Refuse noise parameters that are not finite and ≥ 0.
    fn validate(&self) -> Result<(), SensorError>;
    /// Period and phase of the schedule \[s\].
    fn timing(&self) -> (f64, f64);
    /// A noisy sample of `truth` (time stamped `truth.t`).
    fn sample<R: Rng + ?Sized>(&self, truth: &TruthState, rng: &mut R) -> Self::Sample;
}

/// A periodic sensor ([`GpsSensor`], [`EgiSensor`]): validated parameters
/// and the schedule they define.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor<P> {
    params: P,
    schedule: Schedule,
}

impl<P: SensorModel> Sensor<P> {
    /// A sensor with validated parameters.
    pub fn new(params: P) -> Result<Self, SensorError> {
        params.validate()?;
        let (period_s, phase_s) = params.timing();
        let schedule = Schedule::new(period_s, phase_s)?;
        Ok(Sensor { params, schedule })
    }

    /// The parameters.
    pub fn params(&self) -> &P {
        &self.params
    }

    /// When samples are due.
    pub fn schedule(&self) -> &Schedule {
        &self.schedule
    }

    /// A noisy sample of `truth` (time stamped `truth.t`).
    pub fn measure<R: Rng + ?Sized>(&self, truth: &TruthState, rng: &mut R) -> P::Sample {
        self.params.sample(truth, rng)
    }

    /// Samples for every due instant in (t0, t1], using `truth_at` (e.g.
    /// `|t| motion.sample_at(t)`); instants where `truth_at` returns `None` are skipped.
    pub fn measure_between<R: Rng + ?Sized>(
        &self,
        t0: f64,
        t1: f64,
        truth_at: impl Fn(f64) -> Option<TruthState>,
        rng: &mut R,
    ) -> Vec<P::Sample> {
        self.schedule
            .due_in(t0, t1)
            .filter_map(|t| truth_at(t).map(|s| self.measure(&TruthState { t, ..s }, rng)))
            .collect()
    }
}

// ---------------------------------------------------------------------------
// GPS
// ---------------------------------------------------------------------------

/// GPS fix parameters (config). Defaults: SPEC §3 / §7 (σ_G = 2 m, T_GPS = 50 ms).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GpsParams {
    /// Position noise σ_G per horizontal axis (east, north) \[m\] (SPEC: 2, 4 or 5).
    pub sigma_h_m: f64,
    /// Vertical position noise \[m\] (default 0: the paper perturbs x, y only).
    pub sigma_vert_m: f64,
    /// Velocity noise per horizontal axis [m/s] (default 0.1, a typical receiver
    /// speed accuracy; over one 50 ms fix interval this adds ≈ 5 mm to the prediction).
    pub vel_sigma_h_mps: f64,
    /// Vertical velocity noise [m/s] (default 0).
    pub vel_sigma_vert_mps: f64,
    /// T_GPS \[s\] (SPEC: 0.05).
    pub period_s: f64,
    /// Time of the first fix \[s\] (default 0).
    pub phase_s: f64,
}

impl Default for GpsParams {
    fn default() -> Self {
        GpsParams {
            sigma_h_m: 2.0,
            sigma_vert_m: 0.0,
            vel_sigma_h_mps: 0.1,
            vel_sigma_vert_mps: 0.0,
            period_s: 0.05,
            phase_s: 0.0,
        }
    }
}

/// One GPS fix as the GS sees it (site ENU; convert with
/// [`crate::geodesy::LocalFrame::to_geodetic`] to build a GLOBAL_POSITION_INT).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GpsFix {
    /// Measurement time \[s\].
    pub t: f64,
    /// Measured position, ENU \[m\].
    pub pos_enu: Vector3<f64>,
    /// Measured velocity, ENU [m/s].
    pub vel_enu: Vector3<f64>,
}

/// The GPS sensor model.
pub type GpsSensor = Sensor<GpsParams>;

impl SensorModel for GpsParams {
    type Sample = GpsFix;

    fn validate(&self) -> Result<(), SensorError> {
        check_sigma("sigma_h_m", self.sigma_h_m)?;
        check_sigma("sigma_vert_m", self.sigma_vert_m)?;
        check_sigma("vel_sigma_h_mps", self.vel_sigma_h_mps)?;
        check_sigma("vel_sigma_vert_mps", self.vel_sigma_vert_mps)
    }

    fn timing(&self) -> (f64, f64) {
        (self.period_s, self.phase_s)
    }

    fn sample<R: Rng + ?Sized>(&self, truth: &TruthState, rng: &mut R) -> GpsFix {
        let p = self;
        let dp = Vector3::new(
            normal(rng, p.sigma_h_m),
            normal(rng, p.sigma_h_m),
            normal(rng, p.sigma_vert_m),
        );
        let dv = Vector3::new(
            normal(rng, p.vel_sigma_h_mps),
            normal(rng, p.vel_sigma_h_mps),
            normal(rng, p.vel_sigma_vert_mps),
        );
        GpsFix {
            t: truth.t,
            pos_enu: truth.pos_enu + dp,
            vel_enu: truth.vel_enu + dv,
        }
    }
}

// ---------------------------------------------------------------------------
// On-board EGI
// ---------------------------------------------------------------------------

/// On-board EGI parameters (config). Defaults: SPEC §7 experiment 1
/// (σ_G,ins = 0, σ_I = 0.01°, T_INS = 20 ms).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct EgiParams {
    /// Position noise σ_G,ins per horizontal axis \[m\] (SPEC: 0, 1 or 5).
    pub sigma_pos_h_m: f64,
    /// Vertical position noise \[m\] (default 0).
    pub sigma_pos_vert_m: f64,
    /// Attitude noise σ_I per angle (roll, pitch, yaw) \[deg\] (SPEC: 0.01 or 0.05).
    pub sigma_att_deg: f64,
    /// T_INS \[s\] (SPEC: 0.02).
    pub period_s: f64,
    /// Time of the first sample \[s\] (default 0).
    pub phase_s: f64,
}

impl Default for EgiParams {
    fn default() -> Self {
        EgiParams {
            sigma_pos_h_m: 0.0,
            sigma_pos_vert_m: 0.0,
            sigma_att_deg: 0.01,
            period_s: 0.02,
            phase_s: 0.0,
        }
    }
}

/// One EGI sample (what the UAV's precoder uses; the attitude is also what it sends
/// as ATTITUDE).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EgiSample {
    /// Measurement time \[s\].
    pub t: f64,
    /// Measured position, ENU \[m\].
    pub pos_enu: Vector3<f64>,
    /// Measured roll \[rad\] (NED, right wing down positive).
    pub roll: f64,
    /// Measured pitch \[rad\] (nose up positive).
    pub pitch: f64,
    /// Measured yaw \[rad\] (from North clockwise), in (−π, π].
    pub yaw: f64,
}

impl EgiSample {
    /// The measured attitude.
    pub fn attitude(&self) -> Attitude {
        Attitude::new(self.roll, self.pitch, self.yaw)
    }
}

/// The on-board EGI model.
pub type EgiSensor = Sensor<EgiParams>;

impl SensorModel for EgiParams {
    type Sample = EgiSample;

    fn validate(&self) -> Result<(), SensorError> {
        check_sigma("sigma_pos_h_m", self.sigma_pos_h_m)?;
        check_sigma("sigma_pos_vert_m", self.sigma_pos_vert_m)?;
        check_sigma("sigma_att_deg", self.sigma_att_deg)
    }

    fn timing(&self) -> (f64, f64) {
        (self.period_s, self.phase_s)
    }

    fn sample<R: Rng + ?Sized>(&self, truth: &TruthState, rng: &mut R) -> EgiSample {
        let p = self;
        let dp = Vector3::new(
            normal(rng, p.sigma_pos_h_m),
            normal(rng, p.sigma_pos_h_m),
            normal(rng, p.sigma_pos_vert_m),
        );
        let sa = p.sigma_att_deg.to_radians();
        EgiSample {
            t: truth.t,
            pos_enu: truth.pos_enu + dp,
            roll: truth.roll + normal(rng, sa),
            pitch: truth.pitch + normal(rng, sa),
            yaw: wrap_pi(truth.yaw + normal(rng, sa)),
        }
    }
}
