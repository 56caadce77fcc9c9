//! Missions of the simulated vehicles: a pattern (loiter, survey, patrol, corridor) flown by path-following guidance on top of the SPEC §3 Gauss–Markov motion, or the paper's free flight.
//!
//! A mission adds one thing to [`crate::motion`]: every step, the guidance
//! turns the vehicle's course towards its path (a commanded turn, rate-limited
//! like an autopilot's) and sets the speed the Gauss–Markov law reverts to.
//! The speed noise, the heading random walk and the coordinated-turn roll
//! are the motion model's own ([`TruthMotion::step_steered`]), so tracking
//! stays as hard as the paper's; [`PatternKind::Free`] is the paper's model
//! itself (the same states, draw for draw). Pure: state in, state out, time
//! passed in.
//!
//! Geometry is in the site's ENU frame (metres east, north of the array
//! element); altitudes are above ground as in [`MotionParams::uav_height_m`].

pub mod corridor;
pub mod loiter;
pub mod path;
pub mod patrol;
pub mod survey;

use crate::frames::wrap_pi;
use crate::motion::{MotionParams, TruthMotion, TruthState, KMH, TIME_EPS_S};
use nalgebra::{Vector2, Vector3};
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Why mission parameters were refused.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum MissionError {
    #[error("mission.{name}: {why}")]
    Invalid { name: &'static str, why: String },
    #[error("{0}")]
    Motion(#[from] crate::motion::MotionError),
}

fn invalid(name: &'static str, why: impl Into<String>) -> MissionError {
    MissionError::Invalid { name, why: why.into() }
}

/// The flight pattern.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PatternKind {
    /// The paper's free Gauss–Markov flight from the start box (SPEC §3).
    Free,
    /// A circle: `center_m`, `radius_m`, `clockwise`.
    #[default]
    Loiter,
    /// A lawnmower over the rectangle `area_m`, lines `spacing_m` apart.
    Survey,
    /// The closed polygon `waypoints_m`, round and round.
    Patrol,
    /// A straight leg `start_m` → `end_m`; back again if `turn_back`, else on
    /// along the same line.
    Corridor,
}

impl PatternKind {
    pub const ALL: [PatternKind; 5] = [Self::Free, Self::Loiter, Self::Survey, Self::Patrol, Self::Corridor];

    pub fn name(self) -> &'static str {
        match self {
            Self::Free => "free",
            Self::Loiter => "loiter",
            Self::Survey => "survey",
            Self::Patrol => "patrol",
            Self::Corridor => "corridor",
        }
    }

    pub fn parse(s: &str) -> Result<Self, String> {
        Self::ALL.into_iter().find(|p| p.name() == s).ok_or_else(|| {
            let all: Vec<_> = Self::ALL.iter().map(|p| p.name()).collect();
            format!("unknown pattern {s:?} (known: {})", all.join(", "))
        })
    }
}

/// Mission parameters (the world file's `[mission]`). Every pattern reads
/// only its own keys; the defaults keep each pattern within 10°–80° elevation
/// of the site at the default 200 m (the corridor excepted: it is a long leg
/// for multi-site runs and leaves the site's coverage by design).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MissionParams {
    pub pattern: PatternKind,
    /// Altitude above ground \[m\]; `None`: `[motion] uav_height_m`.
    pub altitude_m: Option<f64>,
    /// Speed the Gauss–Markov law reverts to [km/h]; `None`: `[motion] mean_speed_kmh`.
    pub speed_kmh: Option<f64>,
    /// Loiter: centre (east, north) \[m\], radius \[m\], direction.
    pub center_m: [f64; 2],
    pub radius_m: f64,
    pub clockwise: bool,
    /// Survey: rectangle [east_min, north_min, east_max, north_max] \[m\] and
    /// the spacing of its north–south lines \[m\].
    pub area_m: [f64; 4],
    pub spacing_m: f64,
    /// Patrol: the polygon's corners (east, north) \[m\], at least 2.
    pub waypoints_m: Vec<[f64; 2]>,
    /// Corridor: first and last point of the leg (east, north) \[m\].
    pub start_m: [f64; 2],
    pub end_m: [f64; 2],
    pub turn_back: bool,
    /// Guidance: the distance ahead on the path the course aims at \[m\]
    /// (larger: gentler convergence), the proportional gain from course
    /// error to turn rate [1/s] and the turn-rate limit [deg/s].
    pub lookahead_m: f64,
    pub turn_gain: f64,
    pub max_turn_deg_s: f64,
}

impl Default for MissionParams {
    fn default() -> Self {
        MissionParams {
            pattern: PatternKind::Loiter,
            altitude_m: None,
            speed_kmh: None,
            center_m: [0.0, 0.0],
            // 175 m above the array: 19.3° elevation on the circle.
            radius_m: 500.0,
            clockwise: false,
            // East of the site: 12°–49° elevation over the rectangle.
            area_m: [150.0, -500.0, 650.0, 500.0],
            spacing_m: 250.0,
            // A diamond around the site: 16° at its corners, 22° mid-edge.
            waypoints_m: vec![[600.0, 0.0], [0.0, 600.0], [-600.0, 0.0], [0.0, -600.0]],
            // West to east, 200 m north of the site, and back.
            start_m: [-3000.0, 200.0],
            end_m: [3000.0, 200.0],
            turn_back: true,
            lookahead_m: 150.0,
            turn_gain: 0.5,
            max_turn_deg_s: 15.0,
        }
    }
}

impl MissionParams {
    /// The defaults with another pattern.
    pub fn with_pattern(pattern: PatternKind) -> Self {
        MissionParams { pattern, ..Self::default() }
    }

    /// The motion parameters this mission flies with (its altitude and speed).
    pub fn motion(&self, base: &MotionParams) -> MotionParams {
        let mut m = *base;
        if self.pattern != PatternKind::Free {
            if let Some(a) = self.altitude_m {
                m.uav_height_m = a;
            }
            if let Some(v) = self.speed_kmh {
                m.mean_speed_kmh = v;
            }
        }
        m
    }

    /// Check the keys the pattern reads (and the guidance's).
    pub fn validate(&self, base: &MotionParams) -> Result<(), MissionError> {
        let m = self.motion(base);
        m.validate()?;
        if self.pattern == PatternKind::Free {
            return Ok(());
        }
        if m.z_enu() <= 0.0 {
            return Err(invalid("altitude_m", format!("must be above the array ({} m), found {} m", m.gs_array_height_m, m.uav_height_m)));
        }
        let finite = |name, v: &[f64]| if v.iter().all(|x| x.is_finite()) { Ok(()) } else { Err(invalid(name, "must be finite")) };
        let positive = |name, v: f64| if v.is_finite() && v > 0.0 { Ok(()) } else { Err(invalid(name, format!("must be > 0, found {v}"))) };
        positive("lookahead_m", self.lookahead_m)?;
        positive("turn_gain", self.turn_gain)?;
        positive("max_turn_deg_s", self.max_turn_deg_s)?;
        match self.pattern {
            PatternKind::Free => {}
            PatternKind::Loiter => {
                finite("center_m", &self.center_m)?;
                positive("radius_m", self.radius_m)?;
            }
            PatternKind::Survey => {
                finite("area_m", &self.area_m)?;
                let [e0, n0, e1, n1] = self.area_m;
                if !(e0 < e1 && n0 < n1) {
                    return Err(invalid("area_m", "expected [east_min, north_min, east_max, north_max] with min < max"));
                }
                positive("spacing_m", self.spacing_m)?;
            }
            PatternKind::Patrol => {
                if self.waypoints_m.len() < 2 {
                    return Err(invalid("waypoints_m", format!("expected at least 2 waypoints, found {}", self.waypoints_m.len())));
                }
                for w in &self.waypoints_m {
                    finite("waypoints_m", w)?;
                }
            }
            PatternKind::Corridor => {
                finite("start_m", &self.start_m)?;
                finite("end_m", &self.end_m)?;
                if self.start_m == self.end_m {
                    return Err(invalid("end_m", "must differ from start_m"));
                }
            }
        }
        Ok(())
    }
}

/// What steers: a circle or a polyline.
#[derive(Debug, Clone, PartialEq)]
enum Guide {
    Circle(loiter::Circle),
    Path(path::PathFollower),
}

impl Guide {
    fn new(p: &MissionParams) -> Option<Self> {
        Some(match p.pattern {
            PatternKind::Free => return None,
            PatternKind::Loiter => Guide::Circle(loiter::Circle::new(p)),
            PatternKind::Survey => Guide::Path(survey::path(p)),
            PatternKind::Patrol => Guide::Path(patrol::path(p)),
            PatternKind::Corridor => Guide::Path(corridor::path(p)),
        })
    }

    fn course(&mut self, pos: Vector2<f64>) -> f64 {
        match self {
            Guide::Circle(c) => c.course(pos),
            Guide::Path(f) => f.course(pos),
        }
    }

    /// A start point and course on the pattern, `u` ∈ [0, 1) along it.
    fn start(&mut self, u: f64) -> (Vector2<f64>, f64) {
        match self {
            Guide::Circle(c) => c.start(u),
            Guide::Path(f) => f.start(u),
        }
    }

    /// Distance from the pattern \[m\].
    fn offset(&self, pos: Vector2<f64>) -> f64 {
        match self {
            Guide::Circle(c) => c.offset(pos),
            Guide::Path(f) => f.offset(pos),
        }
    }
}

/// A vehicle's true flight: the motion model, steered by a mission's guidance
/// (none for the free flight). Same sampling interface as [`TruthMotion`].
#[derive(Debug, Clone, PartialEq)]
pub struct Flight {
    motion: TruthMotion,
    guide: Option<Guide>,
    speed_mps: f64,
    turn_gain: f64,
    max_turn_rad_s: f64,
}

impl Flight {
    /// Start at t = 0: the free flight as [`TruthMotion::new`]; a mission at
    /// a random point of its pattern (the corridor: at its start), on course,
    /// at the configured initial speed or the mission's.
    pub fn new<R: Rng + ?Sized>(base: MotionParams, mission: &MissionParams, rng: &mut R) -> Result<Self, MissionError> {
        mission.validate(&base)?;
        let params = mission.motion(&base);
        let mut guide = Guide::new(mission);
        let speed_mps = params.mean_speed_kmh * KMH;
        let motion = match &mut guide {
            None => TruthMotion::new(params, rng)?,
            Some(g) => {
                let u = if mission.pattern == PatternKind::Corridor { 0.0 } else { rng.random::<f64>() };
                let (p, heading) = g.start(u);
                let speed = params.initial_speed_kmh.map_or(speed_mps, |v| v * KMH);
                let heading = params.initial_heading_deg.map_or(heading, f64::to_radians);
                TruthMotion::from_state(params, TruthState::level(0.0, Vector3::new(p.x, p.y, params.z_enu()), speed, heading))?
            }
        };
        Ok(Flight {
            motion,
            guide,
            speed_mps,
            turn_gain: mission.turn_gain,
            max_turn_rad_s: mission.max_turn_deg_s.to_radians(),
        })
    }

    pub fn params(&self) -> &MotionParams {
        self.motion.params()
    }

    pub fn state(&self) -> &TruthState {
        self.motion.state()
    }

    pub fn previous(&self) -> &TruthState {
        self.motion.previous()
    }

    /// Distance of the current position from the pattern \[m\] (`None`: free flight).
    pub fn offset_m(&self) -> Option<f64> {
        let p = self.motion.state().pos_enu;
        self.guide.as_ref().map(|g| g.offset(Vector2::new(p.x, p.y)))
    }

    /// Advance by `dt` seconds: the guidance's turn (proportional to the
    /// course error, rate-limited) on top of the Gauss–Markov step.
    pub fn step<R: Rng + ?Sized>(&mut self, dt: f64, rng: &mut R) {
        let Some(g) = &mut self.guide else {
            self.motion.step(dt, rng);
            return;
        };
        if !(dt.is_finite() && dt > 0.0) {
            return;
        }
        let s = self.motion.state();
        let course = g.course(Vector2::new(s.pos_enu.x, s.pos_enu.y));
        let rate = (self.turn_gain * wrap_pi(course - s.heading)).clamp(-self.max_turn_rad_s, self.max_turn_rad_s);
        self.motion.step_steered(dt, rate * dt, self.speed_mps, rng);
    }

    /// As [`TruthMotion::advance_to`].
    pub fn advance_to<R: Rng + ?Sized>(&mut self, t: f64, rng: &mut R) {
        if !t.is_finite() {
            return;
        }
        let dt = self.motion.params().ref_step_s;
        while self.motion.state().t < t - TIME_EPS_S {
            self.step(dt, rng);
        }
    }

    /// As [`TruthMotion::sample_at`].
    pub fn sample_at(&self, t: f64) -> Option<TruthState> {
        self.motion.sample_at(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn elevation_deg(s: &TruthState) -> f64 {
        s.pos_enu.z.atan2(s.pos_enu.xy().norm()).to_degrees()
    }

    #[test]
    fn free_is_the_papers_motion_draw_for_draw() {
        let (mut r1, mut r2) = (ChaCha8Rng::seed_from_u64(3), ChaCha8Rng::seed_from_u64(3));
        let mut paper = TruthMotion::new(MotionParams::default(), &mut r1).unwrap();
        let mut f = Flight::new(MotionParams::default(), &MissionParams::with_pattern(PatternKind::Free), &mut r2).unwrap();
        paper.advance_to(30.0, &mut r1);
        f.advance_to(30.0, &mut r2);
        assert_eq!(paper.state(), f.state());
        assert!(f.offset_m().is_none());
    }

    #[test]
    fn default_mission_stays_between_10_and_80_degrees_for_an_hour() {
        for seed in 0..4 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let mut f = Flight::new(MotionParams::default(), &MissionParams::default(), &mut rng).unwrap();
            let (mut lo, mut hi) = (90.0f64, 0.0f64);
            for k in 1..=3600 {
                f.advance_to(k as f64, &mut rng);
                let e = elevation_deg(f.state());
                lo = lo.min(e);
                hi = hi.max(e);
            }
            assert!(lo >= 10.0 && hi <= 80.0, "seed {seed}: elevation {lo:.1}°–{hi:.1}°");
        }
    }

    /// Each pattern keeps the vehicle near its path, with the Gauss–Markov
    /// noise still there (speed varies, the roll jitters).
    #[test]
    fn every_pattern_follows_its_path_with_the_noise_on_top() {
        for pattern in [PatternKind::Loiter, PatternKind::Survey, PatternKind::Patrol, PatternKind::Corridor] {
            let mut rng = ChaCha8Rng::seed_from_u64(11);
            let m = MissionParams::with_pattern(pattern);
            let mut f = Flight::new(MotionParams::default(), &m, &mut rng).unwrap();
            let (mut worst, mut sum, mut n) = (0.0f64, 0.0, 0);
            let (mut vmin, mut vmax, mut roll_max) = (f64::MAX, 0.0f64, 0.0f64);
            for k in 1..=12_000 {
                f.advance_to(k as f64 * 0.05, &mut rng);
                let o = f.offset_m().unwrap();
                worst = worst.max(o);
                sum += o;
                n += 1;
                let s = f.state();
                vmin = vmin.min(s.speed);
                vmax = vmax.max(s.speed);
                roll_max = roll_max.max(s.roll.abs());
            }
            let mean = sum / n as f64;
            // Corners overshoot by about a turn radius (v/ω_max ≈ 106 m).
            assert!(worst < 250.0 && mean < 40.0, "{pattern:?}: worst {worst:.0} m, mean {mean:.1} m");
            assert!(vmax - vmin > 5.0, "{pattern:?}: speed {vmin:.1}–{vmax:.1} m/s, no Gauss–Markov noise?");
            assert!(roll_max > 0.05, "{pattern:?}: roll never above {roll_max} rad");
        }
    }

    #[test]
    fn corridor_flies_west_to_east_then_back() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut f = Flight::new(MotionParams::default(), &MissionParams::with_pattern(PatternKind::Corridor), &mut rng).unwrap();
        assert!((f.state().pos_enu.x + 3000.0).abs() < 1e-9);
        let mut max_x = f64::MIN;
        let mut t_end = None;
        for k in 1..=600 {
            f.advance_to(k as f64, &mut rng);
            let x = f.state().pos_enu.x;
            if x > max_x {
                max_x = x;
            } else if t_end.is_none() && x < max_x - 300.0 {
                t_end = Some(k);
            }
        }
        // 6 km at ≈ 27.8 m/s ≈ 216 s, then the turn back.
        assert!(max_x > 2900.0 && max_x < 3300.0, "max east {max_x:.0}");
        let t = t_end.expect("turned back");
        assert!((200..300).contains(&t), "turned back at {t} s");
    }

    #[test]
    fn bad_parameters_are_named() {
        let base = MotionParams::default();
        let cases: [(MissionParams, &str); 5] = [
            (MissionParams { radius_m: 0.0, ..Default::default() }, "radius_m"),
            (MissionParams { pattern: PatternKind::Survey, area_m: [1.0, 0.0, 0.0, 1.0], ..Default::default() }, "area_m"),
            (MissionParams { pattern: PatternKind::Patrol, waypoints_m: vec![[0.0, 0.0]], ..Default::default() }, "waypoints_m"),
            (MissionParams { pattern: PatternKind::Corridor, end_m: [-3000.0, 200.0], ..Default::default() }, "end_m"),
            (MissionParams { altitude_m: Some(10.0), ..Default::default() }, "altitude_m"),
        ];
        for (m, name) in cases {
            let e = m.validate(&base).expect_err(name).to_string();
            assert!(e.contains(name), "{e}");
        }
        assert!(MissionParams { speed_kmh: Some(500.0), ..Default::default() }.validate(&base).is_err());
    }
}
