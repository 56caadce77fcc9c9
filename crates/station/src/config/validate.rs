//! Raw TOML → the validated [`Config`], one function per section; every error names the key and what it expected.
use super::error::{ConfigError, Result};
use super::parse::{bounds, first_udpin, float_in, int_in, millis, parse_frontend, parse_link, parse_scheme, positive, publish_target, udp_endpoint, validate_site};
use super::raw::{RawAirtime, RawArray, RawConfig, RawFrontend, RawGpr, RawMavlink, RawPublish, RawTracker};
use super::values::*;
use crate::link::{ClockRules, GsType, LinkConfig};
use std::time::Duration;

/// Validate every section.
pub(super) fn config(r: RawConfig) -> Result<Config> {
    let cfg = sections(r)?;
    schemes_can_work(&cfg)?;
    keys_agree(&cfg)?;
    Ok(cfg)
}

/// Checks across sections (also run after the command-line flags).
pub(super) fn keys_agree(cfg: &Config) -> Result<()> {
    // A front-end request that may outlast the pilot block misses the
    // block's deadline every time it is slow (1000 ms with T_p 10 ms:
    // every late reply a miss). The in-process simulator has no timeout.
    if matches!(cfg.frontend.kind, FrontendKind::Udp(_)) && cfg.frontend.timeout >= cfg.tracker.pilot_period {
        return Err(ConfigError::invalid(
            "frontend.timeout_ms",
            format!("less than tracker.pilot_period_ms ({} ms) with a udp front end", cfg.tracker.pilot_period.as_millis()),
            format!("{} ms", cfg.frontend.timeout.as_millis()),
        ));
    }
    Ok(())
}

/// The scheme settings must work on this array (the core's limits, from the
/// beam pattern); a refusal names the config key.
fn schemes_can_work(cfg: &Config) -> Result<()> {
    let tp = cfg.tracker_params();
    tp.scheme.check(&tp.upa).map_err(|e| {
        let key = match e.param {
            "bits" => "array.phase_bits",
            "eta" => "tracker.eta",
            "epsilon" => "tracker.epsilon",
            "max_iterations" => "tracker.max_iterations",
            "points_per_beamwidth" => "tracker.points_per_beamwidth",
            "half_width_factor" => "tracker.search_half_width",
            "gp_bounds.length_u" => "gpr.length_u",
            "gp_bounds.length_v" => "gpr.length_v",
            "nr.p1_points_per_beamwidth" => "tracker.nr_p1_points_per_beamwidth",
            "nr.p3_half_points" => "tracker.nr_p3_half_points",
            "nr.failure_threshold_db" => "tracker.nr_failure_threshold_db",
            "nr.failure_count" => "tracker.nr_failure_count",
            // Not in the config (core defaults): named as the core names them.
            other => other,
        };
        ConfigError::invalid(key, e.expected, e.found)
    })
}

fn sections(r: RawConfig) -> Result<Config> {
    Ok(Config {
        site: validate_site("site", r.site.lat, r.site.lon, r.site.alt_m)?,
        array: array(&r.array)?,
        uav: UavConfig { nu: int_in("uav.nu", r.uav.nu, 1, 64)? as usize },
        tracker: tracker(&r.tracker)?,
        airtime: airtime(&r.airtime)?,
        gpr: gpr(&r.gpr)?,
        mavlink: mavlink(&r.mavlink)?,
        frontend: frontend(&r.frontend)?,
        publish: publish(&r.publish)?,
        bus: super::bus::bus(&r.bus)?,
    })
}

fn array(a: &RawArray) -> Result<ArrayConfig> {
    Ok(ArrayConfig {
        // Below 2×2 the array has no beam to steer in one axis: the search
        // never converges (a 1×1 array spent 55,807 pilots per block).
        nx: int_in("array.nx", a.nx, 2, 64)? as usize,
        ny: int_in("array.ny", a.ny, 2, 64)? as usize,
        phase_bits: int_in("array.phase_bits", a.phase_bits, 1, 8)? as u8,
        yaw_deg: float_in("array.yaw_deg", a.yaw_deg, -360.0, 360.0)?,
        tilt_deg: float_in("array.tilt_deg", a.tilt_deg, 0.0, 90.0)?,
        // Beyond 90° off boresight is behind the plane, where the array's
        // pilots cannot tell a direction from its mirror image.
        fov_deg: float_in("array.fov_deg", a.fov_deg, 1.0, 90.0)?,
        element_exponent: float_in("array.element_exponent", a.element_exponent, 0.0, 10.0)?,
    })
}

fn tracker(t: &RawTracker) -> Result<TrackerConfig> {
    Ok(TrackerConfig {
        scheme: parse_scheme("tracker.scheme", &t.scheme)?,
        predictor: match t.predictor.as_str() {
            "paper" => Predictor::Paper,
            "kalman" => Predictor::Kalman,
            other => return Err(ConfigError::invalid("tracker.predictor", "\"paper\" or \"kalman\"", format!("{other:?}"))),
        },
        // 1 ms missed 2,842 blocks in 6 s: a front-end round trip and the
        // GP schemes' fits take milliseconds.
        pilot_period: millis("tracker.pilot_period_ms", t.pilot_period_ms, 2, 1000)?,
        max_worker_load: float_in("tracker.max_worker_load", t.max_worker_load, 0.05, 1.0)?,
        eta: positive("tracker.eta", t.eta)?,
        epsilon: positive("tracker.epsilon", t.epsilon)?,
        max_iterations: int_in("tracker.max_iterations", t.max_iterations, 1, 10_000)? as u32,
        points_per_beamwidth: positive("tracker.points_per_beamwidth", t.points_per_beamwidth)?,
        search_half_width: positive("tracker.search_half_width", t.search_half_width)?,
        // Ranges here only bound the types; what works on the array is the
        // core's check (`schemes_can_work`).
        nr_p1_points_per_beamwidth: positive("tracker.nr_p1_points_per_beamwidth", t.nr_p1_points_per_beamwidth)?,
        nr_p3_half_points: int_in("tracker.nr_p3_half_points", t.nr_p3_half_points, 0, 64)? as u32,
        nr_failure_threshold_db: float_in("tracker.nr_failure_threshold_db", t.nr_failure_threshold_db, -100.0, 100.0)?,
        nr_failure_count: int_in("tracker.nr_failure_count", t.nr_failure_count, 0, 1000)? as u32,
    })
}

fn airtime(a: &RawAirtime) -> Result<uavbeam_core::airtime::Airtime> {
    Ok(uavbeam_core::airtime::Airtime {
        symbol_us: float_in("airtime.symbol_us", a.symbol_us, 0.1, 10_000.0)?,
        turnaround_us: float_in("airtime.turnaround_us", a.turnaround_us, 0.0, 1_000_000.0)?,
    })
}

fn gpr(g: &RawGpr) -> Result<GprConfig> {
    Ok(GprConfig {
        sigma_s: bounds("gpr.sigma_s", g.sigma_s)?,
        length_u: bounds("gpr.length_u", g.length_u)?,
        length_v: bounds("gpr.length_v", g.length_v)?,
        sigma_n: bounds("gpr.sigma_n", g.sigma_n)?,
        target: g.target.parse().map_err(|_| ConfigError::invalid("gpr.target", "\"power\" or \"magnitude\"", format!("{:?}", g.target)))?,
    })
}

fn mavlink(m: &RawMavlink) -> Result<MavlinkConfig> {
    let heartbeat_period = millis("mavlink.heartbeat_period_ms", m.heartbeat_period_ms, 100, 60_000)?;
    let link = LinkConfig {
        gs_sysid: int_in("mavlink.gs_sysid", m.gs_sysid, 1, 255)? as u8,
        gs_compid: int_in("mavlink.gs_compid", m.gs_compid, 1, 255)? as u8,
        gs_type: match m.gs_type.as_str() {
            "antenna-tracker" => GsType::AntennaTracker,
            "gcs" => GsType::Gcs,
            other => return Err(ConfigError::invalid("mavlink.gs_type", "\"antenna-tracker\" or \"gcs\"", format!("{other:?}"))),
        },
        position_interval: millis("mavlink.position_interval_ms", m.position_interval_ms, 1, 60_000)?,
        attitude_interval: millis("mavlink.attitude_interval_ms", m.attitude_interval_ms, 1, 60_000)?,
        heartbeat_period,
        link_loss_heartbeats: int_in("mavlink.link_loss_heartbeats", m.link_loss_heartbeats, 1, 1000)? as u32,
        command_retry: millis("mavlink.command_retry_ms", m.command_retry_ms, 10, 60_000)?,
        clock: ClockRules {
            reboot_backstep: millis("mavlink.reboot_backstep_ms", m.reboot_backstep_ms, 1, 3_600_000)?,
            stale_after: millis("mavlink.stale_after_ms", m.stale_after_ms, 1, 3_600_000)?,
            ..ClockRules::default()
        },
        max_vehicles: int_in("mavlink.max_vehicles", m.max_vehicles, 1, 65_536)? as usize,
        evict_after: Duration::from_secs(int_in("mavlink.evict_after_s", m.evict_after_s, 1, 7 * 86_400)? as u64),
        require_signed: m.require_signed,
        // Read from `signing_key_file` when the service starts.
        signing_key: None,
        ..LinkConfig::default()
    };
    if link.require_signed && m.signing_key_file.is_none() {
        return Err(ConfigError::invalid(
            "mavlink.require_signed",
            "mavlink.signing_key_file to be set when signing is required",
            "require_signed = true without a key file",
        ));
    }
    if link.evict_after < heartbeat_period * link.link_loss_heartbeats {
        return Err(ConfigError::invalid(
            "mavlink.evict_after_s",
            "at least heartbeat_period_ms × link_loss_heartbeats",
            format!("{} s", link.evict_after.as_secs()),
        ));
    }
    let items = m.listen.items();
    let many = items.len() > 1;
    let links = items
        .iter()
        .enumerate()
        .map(|(i, s)| parse_link(&if many { format!("mavlink.listen[{i}]") } else { "mavlink.listen".into() }, s))
        .collect::<Result<Vec<_>>>()?;
    if links.is_empty() {
        return Err(ConfigError::invalid("mavlink.listen", "at least one MAVLink link", "[]"));
    }
    let forward = m
        .forward
        .iter()
        .enumerate()
        .map(|(i, s)| parse_link(&format!("mavlink.forward[{i}]"), s))
        .collect::<Result<Vec<_>>>()?;
    Ok(MavlinkConfig {
        listen: first_udpin(&links),
        links,
        forward,
        link,
        signing_key_file: m.signing_key_file.clone(),
        tlog: m.tlog.clone(),
        tlog_rotate: m
            .tlog_rotate
            .as_deref()
            .map(|s| crate::link::tlog::Rotate::parse(s).map_err(|_| ConfigError::invalid("mavlink.tlog_rotate", crate::link::tlog::Rotate::EXPECTED, format!("{s:?}"))))
            .transpose()?,
    })
}

fn frontend(f: &RawFrontend) -> Result<FrontendConfig> {
    Ok(FrontendConfig {
        kind: parse_frontend("frontend.kind", &f.kind)?,
        timeout: millis("frontend.timeout_ms", f.timeout_ms, 1, 10_000)?,
        truth: udp_endpoint("frontend.truth", Direction::In, &f.truth)?,
        snr_db: float_in("frontend.snr_db", f.snr_db, -50.0, 100.0)?,
        seed: int_in("frontend.seed", f.seed, 0, i64::MAX)? as u64,
    })
}

fn publish(p: &RawPublish) -> Result<PublishConfig> {
    Ok(PublishConfig {
        targets: p
            .targets
            .iter()
            .enumerate()
            .map(|(i, s)| publish_target(&format!("publish.targets[{i}]"), s, p.allow_broadcast))
            .collect::<Result<_>>()?,
        allow_broadcast: p.allow_broadcast,
        stdout: p.stdout,
        status_period: millis("publish.status_period_ms", p.status_period_ms, 100, 3_600_000)?,
        block_detail_hz: float_in("publish.block_detail_hz", p.block_detail_hz, 0.0, 100.0)?,
    })
}
