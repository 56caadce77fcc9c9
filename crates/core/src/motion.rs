//! Truth motion of the simulated UAV (SPEC §3): constant altitude, first-order Gauss–Markov speed, random-walk heading, coordinated-turn roll.
//!
//! # Model (one step of length dt; at dt = `ref_step_s` = T_p this is exactly SPEC §3)
//! With ρ_dt = ρ^(dt/T_ref) and ε ~ N(0, 1) independent:
//! - speed: v' = ρ_dt v + (1 − ρ_dt) v̄ + σ_v √(1 − ρ_dt²) ε, then clamped to
//!   [v_min, v_max]. This is the exact discretisation of an Ornstein–Uhlenbeck process
//!   with mean v̄ and stationary std σ_v, so any dt gives the same statistics.
//! - heading (ENU course φ_v, from East counter-clockwise, unwrapped):
//!   φ' = φ + σ_φ √(1 − ρ²) √(dt/T_ref) ε (a random walk whose per-T_ref increment has
//!   the SPEC variance σ_φ²(1 − ρ²)).
//! - position: p' = p + dt · v(k) (paper position transition; constant altitude).
//! - velocity: v' (cos φ', sin φ', 0).
//! - heading rate φ̇' = (φ' − φ)/dt (the turn just flown; CCW/left positive).
//! - attitude (NED, MAVLink convention): yaw ψ = π/2 − φ (nose along the course),
//!   pitch 0, roll = atan(v·ψ̇/g) = −atan(v·φ̇/g): a right turn (ψ increasing, φ
//!   decreasing) banks right wing down, which is positive NED roll.
//!
//! The default σ_φ = 0.1° (per-step increment std 0.1°·√(1 − 0.95²) ≈ 0.031° every
//! 10 ms) gives a roll of ≈ 9° rms at 100 km/h and a slow heading wander
//! (≈ 0.3°/√s). Because heading is a random walk, φ̇ (and hence roll) is
//! white from step to step; roll does not affect the departure cosine of a body-x ULA
//! (see [`crate::frames`]), so this jitter is harmless to the link model.
use crate::frames::{wrap_pi, yaw_from_enu_heading, Attitude};
use nalgebra::Vector3;
use rand::{Rng, RngExt};
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// km/h → m/s.
pub const KMH: f64 = 1.0 / 3.6;

/// Slack used when comparing sample times \[s\].
pub const TIME_EPS_S: f64 = 1e-9;

/// Why a [`MotionParams`] or initial state was rejected.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MotionError {
    /// A parameter is out of its valid range.
    #[error("invalid motion parameter {name} = {value}: {why}")]
    InvalidParam {
        /// Parameter name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is required.
        why: &'static str,
    },
}

/// Truth-motion parameters (config). Defaults are SPEC §3 / §7 plus documented choices
/// for the Gauss–Markov constants, which the paper does not give.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MotionParams {
    /// UAV altitude above ground \[m\] (SPEC: 200).
    pub uav_height_m: f64,
    /// GS array reference-element height above ground \[m\] (SPEC: 25). The ENU origin
    /// is the array element, so the UAV flies at z = uav_height_m − gs_array_height_m.
    pub gs_array_height_m: f64,
    /// Start x and y are each uniform in [start_xy_min_m, start_xy_max_m] (SPEC: 10).
    pub start_xy_min_m: f64,
    /// (SPEC: 100.)
    pub start_xy_max_m: f64,
    /// Gauss–Markov correlation ρ per reference step (default 0.95).
    pub rho: f64,
    /// The step at which ρ and the heading increment are defined \[s\] (default
    /// T_p = 0.01 s, i.e. "per block" as in SPEC §3).
    pub ref_step_s: f64,
    /// Mean speed v̄ [km/h] (default 100).
    pub mean_speed_kmh: f64,
    /// Stationary speed standard deviation σ_v [km/h] (default 10).
    pub sigma_speed_kmh: f64,
    /// Heading noise σ_φ \[deg\] (default 0.1; per-T_ref increment std σ_φ√(1−ρ²)).
    pub sigma_heading_deg: f64,
    /// Speed clamp, lower [km/h] (SPEC: 40).
    pub min_speed_kmh: f64,
    /// Speed clamp, upper [km/h] (SPEC: 160).
    pub max_speed_kmh: f64,
    /// Initial ENU heading [deg from East, CCW]; `None` = uniform in [−180, 180).
    pub initial_heading_deg: Option<f64>,
    /// Initial speed [km/h]; `None` = drawn from the stationary law N(v̄, σ_v²), clamped.
    pub initial_speed_kmh: Option<f64>,
    /// Gravity for the coordinated-turn roll [m/s²].
    pub gravity_mps2: f64,
}

impl Default for MotionParams {
    fn default() -> Self {
        MotionParams {
            uav_height_m: 200.0,
            gs_array_height_m: 25.0,
            start_xy_min_m: 10.0,
            start_xy_max_m: 100.0,
            rho: 0.95,
            ref_step_s: 0.01,
            mean_speed_kmh: 100.0,
            sigma_speed_kmh: 10.0,
            sigma_heading_deg: 0.1,
            min_speed_kmh: 40.0,
            max_speed_kmh: 160.0,
            initial_heading_deg: None,
            initial_speed_kmh: None,
            gravity_mps2: 9.80665,
        }
    }
}

impl MotionParams {
    /// The constant ENU altitude of the UAV above the array element \[m\].
    pub fn z_enu(&self) -> f64 {
        self.uav_height_m - self.gs_array_height_m
    }

    /// Check ranges: finite values, 0 ≤ ρ < 1, positive step and gravity, non-negative
    /// noise, 0 < v_min ≤ v̄ ≤ v_max, start_xy_min ≤ start_xy_max.
    pub fn validate(&self) -> Result<(), MotionError> {
        let bad = |name, value, why| Err(MotionError::InvalidParam { name, value, why });
        let all = [
            ("uav_height_m", self.uav_height_m),
            ("gs_array_height_m", self.gs_array_height_m),
            ("start_xy_min_m", self.start_xy_min_m),
            ("start_xy_max_m", self.start_xy_max_m),
            ("rho", self.rho),
            ("ref_step_s", self.ref_step_s),
            ("mean_speed_kmh", self.mean_speed_kmh),
            ("sigma_speed_kmh", self.sigma_speed_kmh),
            ("sigma_heading_deg", self.sigma_heading_deg),
            ("min_speed_kmh", self.min_speed_kmh),
            ("max_speed_kmh", self.max_speed_kmh),
            ("gravity_mps2", self.gravity_mps2),
            (
                "initial_heading_deg",
                self.initial_heading_deg.unwrap_or(0.0),
            ),
            (
                "initial_speed_kmh",
                self.initial_speed_kmh.unwrap_or(self.mean_speed_kmh),
            ),
        ];
        for (name, value) in all {
            if !value.is_finite() {
                return bad(name, value, "must be finite");
            }
        }
        if !(0.0..1.0).contains(&self.rho) {
            return bad("rho", self.rho, "must be in [0, 1)");
        }
        if self.ref_step_s <= 0.0 {
            return bad("ref_step_s", self.ref_step_s, "must be > 0");
        }
        if self.gravity_mps2 <= 0.0 {
            return bad("gravity_mps2", self.gravity_mps2, "must be > 0");
        }
        if self.sigma_speed_kmh < 0.0 {
            return bad("sigma_speed_kmh", self.sigma_speed_kmh, "must be ≥ 0");
        }
        if self.sigma_heading_deg < 0.0 {
            return bad("sigma_heading_deg", self.sigma_heading_deg, "must be ≥ 0");
        }
        if self.min_speed_kmh <= 0.0 {
            return bad("min_speed_kmh", self.min_speed_kmh, "must be > 0");
        }
        if !(self.min_speed_kmh..=self.max_speed_kmh).contains(&self.mean_speed_kmh) {
            return bad(
                "mean_speed_kmh",
                self.mean_speed_kmh,
                "must be within [min, max] speed",
            );
        }
        if self.start_xy_min_m > self.start_xy_max_m {
            return bad(
                "start_xy_min_m",
                self.start_xy_min_m,
                "must be ≤ start_xy_max_m",
            );
        }
        if let Some(v) = self.initial_speed_kmh {
            if !(self.min_speed_kmh..=self.max_speed_kmh).contains(&v) {
                return bad("initial_speed_kmh", v, "must be within [min, max] speed");
            }
        }
        Ok(())
    }

    fn clamp_speed(&self, v_mps: f64) -> f64 {
        v_mps.clamp(self.min_speed_kmh * KMH, self.max_speed_kmh * KMH)
    }
}

/// The UAV's true state at time `t`.
///
/// Units: SI (s, m, m/s, rad). Positions/velocities in the site ENU frame (origin at
/// the array element). Attitude in the MAVLink `ATTITUDE` convention (NED, ZYX).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthState {
    /// Time \[s\].
    pub t: f64,
    /// Position, ENU \[m\].
    pub pos_enu: Vector3<f64>,
    /// Velocity, ENU [m/s] (horizontal).
    pub vel_enu: Vector3<f64>,
    /// Ground speed [m/s].
    pub speed: f64,
    /// ENU course φ_v \[rad\], from East counter-clockwise, **unwrapped** (continuous).
    pub heading: f64,
    /// dφ_v/dt over the last step [rad/s]; positive = turning left (CCW).
    pub heading_rate: f64,
    /// NED roll \[rad\], right wing down positive (coordinated turn).
    pub roll: f64,
    /// NED pitch \[rad\] (0 in level flight).
    pub pitch: f64,
    /// NED yaw \[rad\] from North clockwise, in (−π, π].
    pub yaw: f64,
}

impl TruthState {
    /// A level, unaccelerated state at `pos_enu` with the given speed [m/s] and ENU
    /// heading \[rad\].
    pub fn level(t: f64, pos_enu: Vector3<f64>, speed: f64, heading: f64) -> Self {
        TruthState {
            t,
            pos_enu,
            vel_enu: speed * Vector3::new(heading.cos(), heading.sin(), 0.0),
            speed,
            heading,
            heading_rate: 0.0,
            roll: 0.0,
            pitch: 0.0,
            yaw: yaw_from_enu_heading(heading),
        }
    }

    /// The attitude (roll, pitch, yaw).
    pub fn attitude(&self) -> Attitude {
        Attitude::new(self.roll, self.pitch, self.yaw)
    }
}

/// Linear interpolation between two states at time `t` (extrapolates outside
/// [a.t, b.t]). Position, velocity, speed, heading, heading rate, roll and pitch are
/// interpolated linearly; yaw along the shorter arc. If a.t == b.t, returns `b`.
pub fn interpolate(a: &TruthState, b: &TruthState, t: f64) -> TruthState {
    let span = b.t - a.t;
    if span.abs() <= 0.0 || !span.is_finite() {
        return *b;
    }
    let s = (t - a.t) / span;
    let lerp = |x: f64, y: f64| x + s * (y - x);
    TruthState {
        t,
        pos_enu: a.pos_enu + s * (b.pos_enu - a.pos_enu),
        vel_enu: a.vel_enu + s * (b.vel_enu - a.vel_enu),
        speed: lerp(a.speed, b.speed),
        heading: lerp(a.heading, b.heading),
        heading_rate: lerp(a.heading_rate, b.heading_rate),
        roll: lerp(a.roll, b.roll),
        pitch: lerp(a.pitch, b.pitch),
        yaw: wrap_pi(a.yaw + s * wrap_pi(b.yaw - a.yaw)),
    }
}

/// The truth-motion simulator: holds the current and the previous state so it can be
/// sampled at any time in between.
#[derive(Debug, Clone, PartialEq)]
pub struct TruthMotion {
    params: MotionParams,
    prev: TruthState,
    cur: TruthState,
}

impl TruthMotion {
    /// Start at t = 0 at a random position (x, y uniform in the start box, z =
    /// [`MotionParams::z_enu`]) with the configured or random speed and heading.
    pub fn new<R: Rng + ?Sized>(params: MotionParams, rng: &mut R) -> Result<Self, MotionError> {
        params.validate()?;
        let (lo, hi) = (params.start_xy_min_m, params.start_xy_max_m);
        let x = lo + (hi - lo) * rng.random::<f64>();
        let y = lo + (hi - lo) * rng.random::<f64>();
        let heading = match params.initial_heading_deg {
            Some(h) => h.to_radians(),
            None => rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        };
        let speed = match params.initial_speed_kmh {
            Some(v) => v * KMH,
            None => {
                let e: f64 = StandardNormal.sample(rng);
                params.clamp_speed((params.mean_speed_kmh + params.sigma_speed_kmh * e) * KMH)
            }
        };
        let s0 = TruthState::level(0.0, Vector3::new(x, y, params.z_enu()), speed, heading);
        Ok(TruthMotion {
            params,
            prev: s0,
            cur: s0,
        })
    }

    /// Start from an explicit state (its speed is clamped into the configured range and
    /// its altitude is kept as given).
    pub fn from_state(params: MotionParams, mut state: TruthState) -> Result<Self, MotionError> {
        params.validate()?;
        state.speed = params.clamp_speed(state.speed);
        state.vel_enu = state.speed * Vector3::new(state.heading.cos(), state.heading.sin(), 0.0);
        Ok(TruthMotion {
            params,
            prev: state,
            cur: state,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &MotionParams {
        &self.params
    }

    /// The current state.
    pub fn state(&self) -> &TruthState {
        &self.cur
    }

    /// The state before the last step (equal to the current one before any step).
    pub fn previous(&self) -> &TruthState {
        &self.prev
    }

    /// Advance by `dt` seconds. A non-positive or non-finite `dt` is ignored.
    pub fn step<R: Rng + ?Sized>(&mut self, dt: f64, rng: &mut R) {
        let vbar = self.params.mean_speed_kmh * KMH;
        self.step_steered(dt, 0.0, vbar, rng);
    }

    /// One step of the same Gauss–Markov law with a commanded heading change
    /// `turn_rad` added to the random-walk increment and the speed reverting to
    /// `mean_speed_mps` (clamped into the speed range) instead of v̄: how a
    /// mission steers (`crate::mission`). `step` is this with no turn at v̄, so
    /// the free flight and a mission share one rule and the same random draws.
    pub fn step_steered<R: Rng + ?Sized>(&mut self, dt: f64, turn_rad: f64, mean_speed_mps: f64, rng: &mut R) {
        if !(dt.is_finite() && dt > 0.0) {
            return;
        }
        let turn_rad = if turn_rad.is_finite() { turn_rad } else { 0.0 };
        let p = &self.params;
        let s = &self.cur;
        let ratio = dt / p.ref_step_s;
        let rho_dt = p.rho.powf(ratio);
        let e_v: f64 = StandardNormal.sample(rng);
        let e_h: f64 = StandardNormal.sample(rng);
        let vbar = p.clamp_speed(mean_speed_mps);
        let sigma_v = p.sigma_speed_kmh * KMH;
        let speed = p.clamp_speed(
            rho_dt * s.speed
                + (1.0 - rho_dt) * vbar
                + sigma_v * (1.0 - rho_dt * rho_dt).sqrt() * e_v,
        );
        let dphi = turn_rad
            + p.sigma_heading_deg.to_radians() * (1.0 - p.rho * p.rho).sqrt() * ratio.sqrt() * e_h;
        let heading = s.heading + dphi;
        let heading_rate = dphi / dt;
        let next = TruthState {
            t: s.t + dt,
            pos_enu: s.pos_enu + dt * s.vel_enu,
            vel_enu: speed * Vector3::new(heading.cos(), heading.sin(), 0.0),
            speed,
            heading,
            heading_rate,
            roll: -(speed * heading_rate / p.gravity_mps2).atan(),
            pitch: 0.0,
            yaw: yaw_from_enu_heading(heading),
        };
        self.prev = self.cur;
        self.cur = next;
    }

    /// Step by `ref_step_s` until the current time reaches `t` (within
    /// [`TIME_EPS_S`]); afterwards [`TruthMotion::sample_at`]`(t)` is available if `t`
    /// was not before the previous state.
    pub fn advance_to<R: Rng + ?Sized>(&mut self, t: f64, rng: &mut R) {
        if !t.is_finite() {
            return;
        }
        while self.cur.t < t - TIME_EPS_S {
            self.step(self.params.ref_step_s, rng);
        }
    }

    /// The state at time `t` ∈ [previous.t, current.t] (± [`TIME_EPS_S`]) by linear
    /// interpolation; `None` outside that interval.
    pub fn sample_at(&self, t: f64) -> Option<TruthState> {
        if !(t >= self.prev.t - TIME_EPS_S && t <= self.cur.t + TIME_EPS_S) {
            return None;
        }
        Some(interpolate(&self.prev, &self.cur, t))
    }
}
