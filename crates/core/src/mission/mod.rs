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
pub mod params;
pub mod path;
pub mod patrol;
pub mod survey;

pub use params::{MissionError, MissionParams, PatternKind};

use crate::frames::wrap_pi;
use crate::motion::{MotionParams, TruthMotion, TruthState, KMH, TIME_EPS_S};
use nalgebra::{Vector2, Vector3};
use rand::{Rng, RngExt};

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
    /// The world's manoeuvres on top (SPEC §9), if any.
    manoeuvres: Option<crate::impairments::Manoeuvres>,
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
            manoeuvres: None,
        })
    }

    /// Fly the world's manoeuvres on top of the mission (or the free flight).
    pub fn with_manoeuvres(mut self, m: Option<crate::impairments::Manoeuvres>) -> Self {
        self.manoeuvres = m;
        self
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
        if self.guide.is_none() && self.manoeuvres.is_none() {
            self.motion.step(dt, rng);
            return;
        }
        if !(dt.is_finite() && dt > 0.0) {
            return;
        }
        let s = *self.motion.state();
        let (mut rate, mut speed) = (0.0, self.motion.params().mean_speed_kmh * KMH);
        if let Some(g) = &mut self.guide {
            let course = g.course(Vector2::new(s.pos_enu.x, s.pos_enu.y));
            rate = (self.turn_gain * wrap_pi(course - s.heading)).clamp(-self.max_turn_rad_s, self.max_turn_rad_s);
            speed = self.speed_mps;
        }
        if let Some(m) = &mut self.manoeuvres {
            let p = *self.motion.params();
            (rate, speed) = m.steer(s.t, rate, self.max_turn_rad_s, speed, &p);
        }
        self.motion.step_steered(dt, rate * dt, speed, rng);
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
