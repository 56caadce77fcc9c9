//! Validated vehicle telemetry in SI units (what the link accepts) and its conversion to a tracker position fix.
use crate::geodesy::{ned_to_enu, Geodetic, LocalFrame};
use crate::tracker::PositionFix;
use nalgebra::Vector3;
use serde::Serialize;

/// GLOBAL_POSITION_INT in SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Position {
    /// Vehicle clock (ms since its boot).
    pub time_boot_ms: u32,
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// Altitude above mean sea level, m.
    pub alt_msl_m: f64,
    /// Altitude above home, m.
    pub rel_alt_m: f64,
    /// Ground velocity, m/s, north-east-down.
    pub vel_ned_mps: [f64; 3],
    /// Heading (yaw), rad in [0, 2π), clockwise from north; `None` when the
    /// vehicle reports it unknown (UINT16_MAX).
    pub heading_rad: Option<f64>,
}

/// ATTITUDE in SI units (aeronautical NED, ZYX Euler angles).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Attitude {
    pub time_boot_ms: u32,
    /// Roll, rad in [−π, π].
    pub roll_rad: f64,
    /// Pitch, rad in [−π/2, π/2].
    pub pitch_rad: f64,
    /// Yaw, rad normalised to (−π, π].
    pub yaw_rad: f64,
    /// Body rates (roll, pitch, yaw), rad/s.
    pub rates_rps: [f64; 3],
}

/// GLOBAL_POSITION_INT (validated, SI) → a fix in the site's ENU frame.
pub fn position_fix(site: &LocalFrame, p: &Position, t: f64) -> Option<PositionFix> {
    let g = Geodetic::new(p.lat_deg, p.lon_deg, p.alt_msl_m).ok()?;
    let pos_enu = site.try_to_enu(&g).ok()?;
    // NED in the vehicle's local level frame → ENU there → the site's ENU.
    let v_local = ned_to_enu(&Vector3::new(p.vel_ned_mps[0], p.vel_ned_mps[1], p.vel_ned_mps[2]));
    let vel_enu = site.local_to_site_rotation(&pos_enu) * v_local;
    Some(PositionFix { t, pos_enu, vel_enu })
}

