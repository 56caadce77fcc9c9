//! A mission's parameters (the world file's `[mission]`): the pattern, its geometry and the guidance gains, with their validation.
use crate::motion::MotionParams;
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
