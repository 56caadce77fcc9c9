//! Truth as MAVLink: the SIM_STATE message of a true state (quaternion, body rates, specific force, NED velocity).
use nalgebra::Vector3;
use mavlink::dialects::common::SIM_STATE_DATA;
use uavbeam_core::frames::Attitude;
use uavbeam_core::geodesy::LocalFrame;
use uavbeam_core::motion::TruthState;

/// Quaternion (w, x, y, z) of the ZYX Euler attitude (MAVLink convention).
pub fn quaternion(att: &Attitude) -> [f64; 4] {
    let (sr, cr) = (att.roll / 2.0).sin_cos();
    let (sp, cp) = (att.pitch / 2.0).sin_cos();
    let (sy, cy) = (att.yaw / 2.0).sin_cos();
    [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]
}

/// Body angular rates (p, q, r) [rad/s] of a truth state. The motion model
/// turns at its heading rate; its coordinated-turn roll is white from step to
/// step (see `uavbeam_core::motion`), which is not a rotation a body performs, so
/// the Euler rates used are ψ̇ = −φ̇_v and φ̇ = θ̇ = 0.
pub fn body_rates(s: &TruthState) -> [f64; 3] {
    let psi_dot = -s.heading_rate;
    let (sphi, cphi) = s.roll.sin_cos();
    let (sth, cth) = s.pitch.sin_cos();
    [-psi_dot * sth, psi_dot * sphi * cth, psi_dot * cphi * cth]
}

/// Velocity of a site-ENU state in the local-level NED frame at its position.
pub(super) fn local_ned(frame: &LocalFrame, pos_enu: &Vector3<f64>, vel_enu: &Vector3<f64>) -> Vector3<f64> {
    let v = frame.local_to_site_rotation(pos_enu).transpose() * vel_enu;
    Vector3::new(v.y, v.x, -v.z)
}

/// degE7, rounded.
pub(super) fn e7(deg: f64) -> i32 {
    (deg * 1e7).round() as i32
}

/// The SIM_STATE message of a true state (site frame `frame`).
pub fn sim_state(frame: &LocalFrame, s: &TruthState, gravity: f64) -> SIM_STATE_DATA {
    let g = frame.to_geodetic(&s.pos_enu);
    let att = s.attitude();
    let q = quaternion(&att);
    let rates = body_rates(s);
    // Specific force of level flight, (0, 0, −g) NED, in body axes.
    let f = att.dcm() * Vector3::new(0.0, 0.0, -gravity);
    let v = local_ned(frame, &s.pos_enu, &s.vel_enu);
    SIM_STATE_DATA {
        q1: q[0] as f32,
        q2: q[1] as f32,
        q3: q[2] as f32,
        q4: q[3] as f32,
        roll: s.roll as f32,
        pitch: s.pitch as f32,
        yaw: s.yaw as f32,
        xacc: f.x as f32,
        yacc: f.y as f32,
        zacc: f.z as f32,
        xgyro: rates[0] as f32,
        ygyro: rates[1] as f32,
        zgyro: rates[2] as f32,
        lat: g.lat_deg as f32,
        lon: g.lon_deg as f32,
        alt: g.alt_m as f32,
        std_dev_horz: 0.0,
        std_dev_vert: 0.0,
        vn: v.x as f32,
        ve: v.y as f32,
        vd: v.z as f32,
        lat_int: e7(g.lat_deg),
        lon_int: e7(g.lon_deg),
    }
}
