//! A validated [`Config`] written back as the TOML it validates from (`uavbeam config --print`).
//!
//! It goes through the same raw mirror of the file (`raw.rs`) the parser
//! reads, so every key is printed and a printed config parses back to the
//! same [`Config`] (tests/config.rs checks the round trip).
use super::error::{ConfigError, Result};
use super::raw::*;
use super::values::*;
use crate::link::GsType;
use std::time::Duration;

impl Config {
    /// The whole configuration as a TOML file (every key, canonical
    /// connection strings).
    pub fn to_toml(&self) -> Result<String> {
        let raw = to_raw(self)?;
        toml::to_string(&raw).map_err(|e| ConfigError::Parse { origin: "config --print".into(), message: e.to_string() })
    }
}

fn ms(d: Duration) -> i64 {
    i64::try_from(d.as_millis()).unwrap_or(i64::MAX)
}

fn pair(i: Interval) -> [f64; 2] {
    [i.lo, i.hi]
}

fn to_raw(c: &Config) -> Result<RawConfig> {
    let t = &c.tracker;
    let l = &c.mavlink.link;
    let gp_target = match c.gpr.target {
        uavbeam_core::schemes::GpTarget::Magnitude => "magnitude",
        uavbeam_core::schemes::GpTarget::Power => "power",
    };
    Ok(RawConfig {
        site: RawSite { lat: c.site.lat_deg, lon: c.site.lon_deg, alt_m: c.site.alt_m },
        array: RawArray {
            nx: c.array.nx as i64,
            ny: c.array.ny as i64,
            phase_bits: i64::from(c.array.phase_bits),
            yaw_deg: c.array.yaw_deg,
            tilt_deg: c.array.tilt_deg,
            fov_deg: c.array.fov_deg,
            element_exponent: c.array.element_exponent,
        },
        uav: RawUav { nu: c.uav.nu as i64 },
        tracker: RawTracker {
            scheme: t.scheme.as_str().to_string(),
            predictor: t.predictor.as_str().to_string(),
            pilot_period_ms: ms(t.pilot_period),
            max_worker_load: t.max_worker_load,
            eta: t.eta,
            epsilon: t.epsilon,
            max_iterations: i64::from(t.max_iterations),
            points_per_beamwidth: t.points_per_beamwidth,
            search_half_width: t.search_half_width,
            nr_p1_points_per_beamwidth: t.nr_p1_points_per_beamwidth,
            nr_p3_half_points: i64::from(t.nr_p3_half_points),
            nr_failure_threshold_db: t.nr_failure_threshold_db,
            nr_failure_count: i64::from(t.nr_failure_count),
        },
        airtime: RawAirtime { symbol_us: c.airtime.symbol_us, turnaround_us: c.airtime.turnaround_us },
        gpr: RawGpr {
            sigma_s: pair(c.gpr.sigma_s),
            length_u: pair(c.gpr.length_u),
            length_v: pair(c.gpr.length_v),
            sigma_n: pair(c.gpr.sigma_n),
            target: gp_target.to_string(),
        },
        mavlink: RawMavlink {
            listen: match c.mavlink.links.as_slice() {
                [one] => OneOrMany::One(one.to_string()),
                many => OneOrMany::Many(many.iter().map(ToString::to_string).collect()),
            },
            forward: c.mavlink.forward.iter().map(ToString::to_string).collect(),
            gs_sysid: i64::from(l.gs_sysid),
            gs_compid: i64::from(l.gs_compid),
            gs_type: match l.gs_type {
                GsType::AntennaTracker => "antenna-tracker",
                GsType::Gcs => "gcs",
            }
            .to_string(),
            position_interval_ms: ms(l.position_interval),
            attitude_interval_ms: ms(l.attitude_interval),
            heartbeat_period_ms: ms(l.heartbeat_period),
            link_loss_heartbeats: i64::from(l.link_loss_heartbeats),
            command_retry_ms: ms(l.command_retry),
            stale_after_ms: ms(l.clock.stale_after),
            reboot_backstep_ms: ms(l.clock.reboot_backstep),
            max_vehicles: l.max_vehicles as i64,
            evict_after_s: i64::try_from(l.evict_after.as_secs()).unwrap_or(i64::MAX),
            signing_key_file: c.mavlink.signing_key_file.clone(),
            require_signed: l.require_signed,
            tlog: c.mavlink.tlog.clone(),
            tlog_rotate: c.mavlink.tlog_rotate.map(|r| r.to_string()),
        },
        frontend: RawFrontend {
            kind: match &c.frontend.kind {
                FrontendKind::Sim => "sim".to_string(),
                FrontendKind::Udp(hp) => hp.canonical(Direction::Out),
            },
            timeout_ms: ms(c.frontend.timeout),
            truth: c.frontend.truth.canonical(Direction::In),
            snr_db: c.frontend.snr_db,
            seed: i64::try_from(c.frontend.seed).map_err(|_| ConfigError::invalid("frontend.seed", "at most 2^63 − 1", c.frontend.seed))?,
        },
        publish: RawPublish {
            targets: c.publish.targets.iter().map(|t| t.canonical(Direction::Out)).collect(),
            allow_broadcast: c.publish.allow_broadcast,
            stdout: c.publish.stdout,
            status_period_ms: ms(c.publish.status_period),
            block_detail_hz: c.publish.block_detail_hz,
        },
        bus: super::bus::to_raw(&c.bus),
    })
}
