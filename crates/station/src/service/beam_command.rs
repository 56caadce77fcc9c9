//! A tracker block report as the published beam command (site geodesy, array-frame and compass angles, phase codes, predictions, pilot air time and what the front end achieved).
use crate::publish::{BeamCommand, SCHEMA_VERSION};
use nalgebra::Vector3;
use std::time::Duration;
use uavbeam_core::frames::{array_az_el_deg, az_el_deg};
use uavbeam_core::geodesy::LocalFrame;
use uavbeam_core::tracker::BlockReport;
use uavbeam_core::vehicle::VehicleKey;

/// A beam command's angles (see [`BeamCommand`]): the steered (u, v) in the
/// array frame, and the estimated position's compass bearing and elevation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamAngles {
    pub az_array_deg: f64,
    pub el_array_deg: f64,
    pub bearing_deg: f64,
    pub elevation_deg: f64,
}

/// The angles of a beam steered at `uv` towards a vehicle estimated at
/// `pos_enu` (m from the site); bearing and elevation are NaN (null in JSON)
/// for a position at the site itself.
pub fn beam_angles(uv: [f64; 2], pos_enu: [f64; 3]) -> BeamAngles {
    let (az_array_deg, el_array_deg) = array_az_el_deg(uv[0], uv[1]);
    let (bearing_deg, elevation_deg) = az_el_deg(&Vector3::new(pos_enu[0], pos_enu[1], pos_enu[2])).unwrap_or((f64::NAN, f64::NAN));
    BeamAngles { az_array_deg, el_array_deg, bearing_deg, elevation_deg }
}

/// A block report's pilots as the published block detail line.
pub fn block_detail(key: VehicleKey, r: &BlockReport, t_us: u64) -> crate::publish::BlockDetail {
    crate::publish::BlockDetail {
        schema: SCHEMA_VERSION,
        t_us,
        sysid: key.sysid,
        compid: key.compid,
        k: r.k,
        beams: r.measured.iter().map(|(b, _)| *b).collect(),
        magnitudes: r.measured.iter().map(|(_, m)| *m).collect(),
        peak_uv: r.uv,
        pred_uv: r.pred_uv,
        estimate: r.estimate.as_str().to_string(),
    }
}

/// A block report as the published beam command.
pub fn beam_command(site: &LocalFrame, key: VehicleKey, r: &BlockReport, epoch_unix_us: u64, compute: Option<Duration>) -> BeamCommand {
    let pos = Vector3::new(r.pos_enu[0], r.pos_enu[1], r.pos_enu[2]);
    let geo = site.to_geodetic(&pos);
    let a = beam_angles(r.uv, r.pos_enu);
    BeamCommand {
        schema: SCHEMA_VERSION,
        t_us: epoch_unix_us + (r.t * 1e6).max(0.0) as u64,
        sysid: key.sysid,
        compid: key.compid,
        k: r.k,
        scheme: r.scheme.to_string(),
        u: r.uv[0],
        v: r.uv[1],
        az_array_deg: a.az_array_deg,
        el_array_deg: a.el_array_deg,
        bearing_deg: a.bearing_deg,
        elevation_deg: a.elevation_deg,
        phase_codes: r.phase_codes.iter().map(|&c| c as u16).collect(),
        pilots: r.pilots as u32,
        iterations: r.iterations as u32,
        gain_pred: Some(r.gain_pred),
        se_pred: Some(r.se_pred),
        estimate: Some(r.estimate.as_str().to_string()),
        gps_age_ms: r.gps_age.map(|a| a * 1e3),
        enu_m: r.pos_enu,
        lat_deg: geo.lat_deg,
        lon_deg: geo.lon_deg,
        alt_m: geo.alt_m,
        gain_achieved: r.ack.and_then(|a| a.gain_achieved),
        se_achieved: r.ack.and_then(|a| a.se_achieved),
        compute_us: compute.map(|c| c.as_secs_f64() * 1e6),
        rounds: Some(r.rounds as u32),
        overhead: Some(r.overhead),
        se_eff_pred: Some(r.se_eff_pred),
        se_eff_achieved: r.ack.and_then(|a| a.se_achieved).map(|se| uavbeam_core::airtime::effective_se(se, r.overhead)),
        site: None,
        pred_enu_m: Some(r.pred_enu),
        // The frame schedule's (filled in by the station).
        share: None,
        throughput: None,
    }
}

