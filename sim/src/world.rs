//! World parameters of the simulated vehicle and the `--config FILE` world file.
//!
//! The world file is TOML with these sections, all optional, every key
//! optional (defaults: SPEC §3 / §7):
//!
//! ```toml
//! [site]      # lat, lon, alt_m — the GS array reference element (as in the GS file)
//! [motion]    # uavbeam_core::motion::MotionParams fields (uav_height_m, rho, mean_speed_kmh, …)
//! [mission]   # uavbeam_core::mission::MissionParams: pattern = "loiter" (default) |
//!             # "survey" | "patrol" | "corridor" | "free" (the paper's), and its keys
//!             # (radius_m, center_m, area_m, spacing_m, waypoints_m, start_m, end_m,
//!             # turn_back, altitude_m, speed_kmh, lookahead_m, …)
//! [gps]       # uavbeam_core::sensors::GpsParams fields (sigma_h_m, period_s, …)
//! [egi]       # uavbeam_core::sensors::EgiParams fields (sigma_pos_h_m, sigma_att_deg, period_s, …)
//! [impairments] # SPEC §9: profile = "typical-site" and/or its keys (uavbeam_core::impairments)
//! [vehicle]   # mav_type = "fixed-wing" | "quadrotor", compid, heartbeat_period_ms,
//!             # truth_period_ms, reboot_downtime_ms
//! ```
//!
//! A ground-station config file (`config/default.toml` layout) is accepted too:
//! its `[site]` is used and the GS-only sections
//! (`uavbeam_station::config::SECTIONS`) are ignored. Any other section or key
//! is an error naming it.

use mavlink::dialects::common::MavType;
use serde::Deserialize;
use std::path::Path;
use std::time::Duration;
use uavbeam_station::config::Site;
use uavbeam_core::impairments::Impairments;
use uavbeam_core::mission::MissionParams;
use uavbeam_core::motion::MotionParams;
use uavbeam_core::sensors::{EgiParams, GpsParams};

/// Whether `name` is a section of a GS config file that the vehicle ignores
/// (every GS section but `[site]`).
fn gs_only_section(name: &str) -> bool {
    name != "site" && uavbeam_station::config::SECTIONS.contains(&name)
}

/// What the vehicle announces in its HEARTBEAT.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VehicleType {
    /// MAV_TYPE_FIXED_WING (1).
    FixedWing,
    /// MAV_TYPE_QUADROTOR (2).
    Quadrotor,
}

impl VehicleType {
    pub fn mav_type(self) -> MavType {
        match self {
            Self::FixedWing => MavType::MAV_TYPE_FIXED_WING,
            Self::Quadrotor => MavType::MAV_TYPE_QUADROTOR,
        }
    }

    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "fixed-wing" => Ok(Self::FixedWing),
            "quadrotor" => Ok(Self::Quadrotor),
            other => Err(format!(
                "expected \"fixed-wing\" or \"quadrotor\", found {other:?}"
            )),
        }
    }
}

/// Everything that shapes one simulated vehicle except its identity, seed and
/// faults.
#[derive(Debug, Clone, PartialEq)]
pub struct VehicleParams {
    /// Truth motion (SPEC §3), relative to the site (ENU origin = array element).
    pub motion: MotionParams,
    /// What the vehicle flies: a pattern steered on top of `motion`, or the
    /// paper's free flight.
    pub mission: MissionParams,
    /// The GPS behind GLOBAL_POSITION_INT; `period_s` is the default stream
    /// interval (T_GPS).
    pub gps: GpsParams,
    /// The on-board EGI: the precoder's input and the source of ATTITUDE;
    /// `period_s` (T_INS) is the EGI rate and the default ATTITUDE interval.
    pub egi: EgiParams,
    pub vehicle_type: VehicleType,
    /// MAVLink component id of the vehicle (MAV_COMP_ID_AUTOPILOT1 = 1).
    pub compid: u8,
    /// Default HEARTBEAT interval.
    pub heartbeat_period: Duration,
    /// Truth-channel period (SIM_STATE + UA_HAT); at most T_p = 10 ms.
    pub truth_period: Duration,
    /// Silence on the telemetry link during a reboot (time_boot_ms restarts
    /// at the reboot instant, so the first message after it carries this).
    pub reboot_downtime: Duration,
    /// Shortest stream interval granted by SET_MESSAGE_INTERVAL.
    pub min_interval: Duration,
    /// How the world departs from the GS's model (SPEC §9): the vehicle
    /// applies the GPS error, the telemetry latency and the manoeuvres.
    pub impairments: Impairments,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            motion: MotionParams::default(),
            mission: MissionParams::default(),
            gps: GpsParams::default(),
            egi: EgiParams::default(),
            vehicle_type: VehicleType::FixedWing,
            compid: 1,
            heartbeat_period: Duration::from_secs(1),
            truth_period: Duration::from_millis(10),
            reboot_downtime: Duration::ZERO,
            min_interval: Duration::from_millis(1),
            impairments: Impairments::default(),
        }
    }
}

/// Why a world file or parameter set was refused.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// (The OS error in the message only, so a printed chain shows it once.)
    #[error("cannot read {path}: {error}")]
    Read { path: String, error: std::io::Error },
    #[error("{origin}: {message}")]
    Parse { origin: String, message: String },
    #[error("{0}")]
    Invalid(String),
}

/// A parsed world file.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct WorldFile {
    /// `[site]`, if the file has one.
    pub site: Option<Site>,
    pub params: VehicleParams,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSite {
    lat: f64,
    lon: f64,
    alt_m: f64,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawVehicle {
    mav_type: Option<String>,
    compid: Option<i64>,
    heartbeat_period_ms: Option<i64>,
    truth_period_ms: Option<f64>,
    reboot_downtime_ms: Option<i64>,
}

/// The keys a `#[serde(default)]` params struct accepts: those of its
/// serialised default plus its `Option` fields (absent when `None`).
fn check_keys<T: serde::Serialize + Default>(
    origin: &str,
    section: &str,
    table: &toml::Table,
    optional: &[&str],
) -> Result<(), WorldError> {
    let known =
        toml::Table::try_from(T::default()).map_err(|e| WorldError::Invalid(e.to_string()))?;
    for k in table.keys() {
        if !known.contains_key(k) && !optional.contains(&k.as_str()) {
            let mut all: Vec<&str> = known
                .keys()
                .map(String::as_str)
                .chain(optional.iter().copied())
                .collect();
            all.sort_unstable();
            return Err(WorldError::Parse {
                origin: origin.to_string(),
                message: format!("unknown key {section}.{k} (known: {})", all.join(", ")),
            });
        }
    }
    Ok(())
}

fn section<T: for<'de> Deserialize<'de>>(
    origin: &str,
    name: &str,
    v: toml::Value,
) -> Result<T, WorldError> {
    v.try_into()
        .map_err(|e: toml::de::Error| WorldError::Parse {
            origin: origin.to_string(),
            message: format!("[{name}]: {}", e.to_string().trim_end().replace('\n', " ")),
        })
}

impl WorldFile {
    /// Parse world-file text (`origin` names it in errors).
    pub fn parse(origin: &str, text: &str) -> Result<Self, WorldError> {
        let table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| WorldError::Parse {
                origin: origin.to_string(),
                message: e.to_string().trim_end().to_string(),
            })?;
        let mut out = WorldFile::default();
        let mut vehicle = RawVehicle::default();
        for (name, value) in table {
            let sub = || match &value {
                toml::Value::Table(t) => Ok(t.clone()),
                _ => Err(WorldError::Parse {
                    origin: origin.to_string(),
                    message: format!("{name} must be a table"),
                }),
            };
            match name.as_str() {
                "site" => {
                    let s: RawSite = section(origin, "site", value)?;
                    let text = format!("{},{},{}", s.lat, s.lon, s.alt_m);
                    out.site = Some(
                        uavbeam_station::config::parse_site("site", &text)
                            .map_err(|e| WorldError::Invalid(e.to_string()))?,
                    );
                }
                "motion" => {
                    check_keys::<MotionParams>(
                        origin,
                        "motion",
                        &sub()?,
                        &["initial_heading_deg", "initial_speed_kmh"],
                    )?;
                    out.params.motion = section(origin, "motion", value)?;
                }
                "mission" => {
                    check_keys::<MissionParams>(origin, "mission", &sub()?, &["altitude_m", "speed_kmh"])?;
                    out.params.mission = section(origin, "mission", value)?;
                }
                "gps" => {
                    check_keys::<GpsParams>(origin, "gps", &sub()?, &[])?;
                    out.params.gps = section(origin, "gps", value)?;
                }
                "egi" => {
                    check_keys::<EgiParams>(origin, "egi", &sub()?, &[])?;
                    out.params.egi = section(origin, "egi", value)?;
                }
                "vehicle" => vehicle = section(origin, "vehicle", value)?,
                "impairments" => {
                    out.params.impairments = uavbeam_station::config::impairments::impairments_from_table(origin, sub()?)
                        .map_err(WorldError::Invalid)?;
                }
                gs if gs_only_section(gs) => {}
                other => {
                    return Err(WorldError::Parse {
                        origin: origin.to_string(),
                        message: format!(
                            "unknown section [{other}] (known: site, motion, mission, gps, egi, vehicle, impairments)"
                        ),
                    })
                }
            }
        }
        let p = &mut out.params;
        if let Some(t) = vehicle.mav_type {
            p.vehicle_type = VehicleType::parse(&t)
                .map_err(|e| WorldError::Invalid(format!("vehicle.mav_type: {e}")))?;
        }
        if let Some(c) = vehicle.compid {
            p.compid = u8::try_from(c).ok().filter(|&c| c > 0).ok_or_else(|| {
                WorldError::Invalid(format!("vehicle.compid: expected 1..=255, found {c}"))
            })?;
        }
        if let Some(ms) = vehicle.heartbeat_period_ms {
            if !(10..=60_000).contains(&ms) {
                return Err(WorldError::Invalid(format!(
                    "vehicle.heartbeat_period_ms: expected 10..=60000, found {ms}"
                )));
            }
            p.heartbeat_period = Duration::from_millis(ms as u64);
        }
        if let Some(ms) = vehicle.truth_period_ms {
            p.truth_period = Duration::try_from_secs_f64(ms * 1e-3)
                .map_err(|_| WorldError::Invalid(format!("vehicle.truth_period_ms: {ms}")))?;
        }
        if let Some(ms) = vehicle.reboot_downtime_ms {
            if !(0..=600_000).contains(&ms) {
                return Err(WorldError::Invalid(format!(
                    "vehicle.reboot_downtime_ms: expected 0..=600000, found {ms}"
                )));
            }
            p.reboot_downtime = Duration::from_millis(ms as u64);
        }
        out.params.validate()?;
        Ok(out)
    }

    /// Read and parse a world file.
    pub fn from_file(path: &Path) -> Result<Self, WorldError> {
        let text = std::fs::read_to_string(path).map_err(|error| WorldError::Read {
            path: path.display().to_string(),
            error,
        })?;
        Self::parse(&path.display().to_string(), &text)
    }
}

impl VehicleParams {
    /// Fly the corridor mission: a straight leg east along a row of sites,
    /// 30 m north of them, from x = 0 to `end_east_m` at `speed_kmh`, no
    /// turn back, starting heading east 10–20 m from the first site (SPEC
    /// §3's speed and heading noise on top). The multi-site demo and tests fly it.
    pub fn fly_corridor(&mut self, end_east_m: f64, speed_kmh: f64) {
        let m = &mut self.mission;
        m.pattern = uavbeam_core::mission::PatternKind::Corridor;
        m.start_m = [0.0, 30.0];
        m.end_m = [end_east_m, 30.0];
        m.turn_back = false;
        m.speed_kmh = Some(speed_kmh);
        self.motion.initial_heading_deg = Some(0.0);
        self.motion.start_xy_min_m = 10.0;
        self.motion.start_xy_max_m = 20.0;
    }

    /// Check every parameter (motion, sensors, periods).
    pub fn validate(&self) -> Result<(), WorldError> {
        self.motion
            .validate()
            .map_err(|e| WorldError::Invalid(format!("motion: {e}")))?;
        self.mission
            .validate(&self.motion)
            .map_err(|e| WorldError::Invalid(e.to_string()))?;
        uavbeam_core::sensors::GpsSensor::new(self.gps)
            .map_err(|e| WorldError::Invalid(format!("gps: {e}")))?;
        self.impairments.check().map_err(|e| WorldError::Invalid(e.to_string()))?;
        uavbeam_core::sensors::EgiSensor::new(self.egi)
            .map_err(|e| WorldError::Invalid(format!("egi: {e}")))?;
        let period = |name: &str, s: f64| {
            if (1e-3..=60.0).contains(&s) {
                Ok(())
            } else {
                Err(WorldError::Invalid(format!(
                    "{name}: expected a period in [0.001, 60] s, found {s}"
                )))
            }
        };
        period("gps.period_s", self.gps.period_s)?;
        period("egi.period_s", self.egi.period_s)?;
        if self.truth_period.is_zero() || self.truth_period > Duration::from_millis(10) {
            return Err(WorldError::Invalid(format!(
                "vehicle.truth_period_ms: expected (0, 10] ms (at least every T_p), found {:?}",
                self.truth_period
            )));
        }
        if self.heartbeat_period.is_zero() {
            return Err(WorldError::Invalid(
                "vehicle.heartbeat_period_ms must be > 0".into(),
            ));
        }
        if self.compid == 0 {
            return Err(WorldError::Invalid("vehicle.compid must be 1..=255".into()));
        }
        if self.min_interval.is_zero() {
            return Err(WorldError::Invalid("min_interval must be > 0".into()));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_file_is_the_defaults() {
        let w = WorldFile::parse("t", "").expect("parse");
        assert_eq!(w, WorldFile::default());
    }

    #[test]
    fn sections_and_keys() {
        let w = WorldFile::parse(
            "t",
            "[site]\nlat = 1.0\nlon = 2.0\nalt_m = 30.0\n[motion]\nmean_speed_kmh = 80.0\ninitial_heading_deg = 45.0\n[gps]\nsigma_h_m = 5.0\n[egi]\nsigma_att_deg = 0.05\n[vehicle]\nmav_type = \"quadrotor\"\ntruth_period_ms = 5\n",
        )
        .expect("parse");
        assert_eq!(w.site.map(|s| s.alt_m), Some(30.0));
        assert_eq!(w.params.motion.mean_speed_kmh, 80.0);
        assert_eq!(w.params.motion.initial_heading_deg, Some(45.0));
        assert_eq!(w.params.motion.rho, 0.95);
        assert_eq!(w.params.gps.sigma_h_m, 5.0);
        assert_eq!(w.params.egi.sigma_att_deg, 0.05);
        assert_eq!(w.params.vehicle_type, VehicleType::Quadrotor);
        assert_eq!(w.params.truth_period, Duration::from_millis(5));
    }

    #[test]
    fn unknown_keys_and_bad_values_are_named() {
        let e = WorldFile::parse("t", "[motion]\nspeeed = 1.0\n").expect_err("typo");
        assert!(e.to_string().contains("motion.speeed"), "{e}");
        let e = WorldFile::parse("t", "[wind]\nx = 1\n").expect_err("section");
        assert!(e.to_string().contains("[wind]"), "{e}");
        let e = WorldFile::parse("t", "[gps]\nsigma_h_m = -1.0\n").expect_err("range");
        assert!(e.to_string().contains("sigma_h_m"), "{e}");
        let e =
            WorldFile::parse("t", "[vehicle]\ntruth_period_ms = 20\n").expect_err("truth period");
        assert!(e.to_string().contains("truth_period_ms"), "{e}");
        let e =
            WorldFile::parse("t", "[site]\nlat = 91.0\nlon = 0.0\nalt_m = 0.0\n").expect_err("lat");
        assert!(e.to_string().contains("lat"), "{e}");
    }

    #[test]
    fn mission_section() {
        let w = WorldFile::parse("t", "[mission]\npattern = \"patrol\"\nwaypoints_m = [[0.0, 500.0], [500.0, 0.0], [0.0, -500.0]]\nspeed_kmh = 80.0\n").expect("parse");
        assert_eq!(w.params.mission.pattern, uavbeam_core::mission::PatternKind::Patrol);
        assert_eq!(w.params.mission.waypoints_m.len(), 3);
        assert_eq!(w.params.mission.speed_kmh, Some(80.0));
        let e = WorldFile::parse("t", "[mission]\npattern = \"zigzag\"\n").expect_err("pattern");
        assert!(e.to_string().contains("zigzag"), "{e}");
        let e = WorldFile::parse("t", "[mission]\nradius = 3.0\n").expect_err("key");
        assert!(e.to_string().contains("mission.radius"), "{e}");
        let e = WorldFile::parse("t", "[mission]\nradius_m = -3.0\n").expect_err("range");
        assert!(e.to_string().contains("radius_m"), "{e}");
    }

    #[test]
    fn gs_config_file_is_accepted_for_its_site() {
        let w = WorldFile::parse("default.toml", uavbeam_station::config::DEFAULT_TOML).expect("GS file");
        assert_eq!(w.site.map(|s| s.alt_m), Some(609.0));
    }
}
