//! The truth channel (SPEC §8): MAVLink SIM_STATE and NAMED_VALUE_FLOAT `UA_HAT` frames decoded into the emulator's input.
//!
//! One decoder for both emulators that read the channel: the in-process
//! one behind `--frontend sim` ([`super::emulated`]) and the
//! `uavbeam-sim frontend` process.
use crate::link::codec::{scan, RawFrame, Scanned};
use mavlink::dialects::common::{MavMessage, SIM_STATE_DATA};
use nalgebra::Vector3;
use uavbeam_core::frames::Attitude;
use uavbeam_core::frontend::emulator::{Emulator, TruthError, TruthSample};
use uavbeam_core::geodesy::{Geodetic, LocalFrame};

/// NAMED_VALUE_FLOAT name of the UAV precoder direction û_a.
pub const UA_HAT_NAME: &str = "UA_HAT";

/// What one truth-channel frame said.
#[derive(Debug, Clone, PartialEq)]
pub enum TruthItem {
    /// The vehicle's true state (or why it could not be used).
    State(Result<TruthSample, TruthError>),
    /// The UAV's precoder direction û_a.
    Precoder(f64),
    /// A valid frame the channel does not use.
    Ignored,
    /// A frame whose payload does not decode.
    Bad,
}

/// SIM_STATE received at `t` (emulator clock) → a truth sample in `site`'s ENU frame.
pub fn sim_state_sample(site: &LocalFrame, t: f64, s: &SIM_STATE_DATA) -> Result<TruthSample, TruthError> {
    let finite = |x: f32, name| if x.is_finite() { Ok(x as f64) } else { Err(TruthError::BadField(name)) };
    let (roll, pitch, yaw) = (finite(s.roll, "roll")?, finite(s.pitch, "pitch")?, finite(s.yaw, "yaw")?);
    let alt = finite(s.alt, "alt")?;
    let (vn, ve, vd) = (finite(s.vn, "vn")?, finite(s.ve, "ve")?, finite(s.vd, "vd")?);
    if s.lat_int == 0 && s.lon_int == 0 {
        return Err(TruthError::NoPosition);
    }
    let g = Geodetic::new(s.lat_int as f64 * 1e-7, s.lon_int as f64 * 1e-7, alt).map_err(|_| TruthError::BadField("lat_int/lon_int/alt"))?;
    let pos_enu = site.try_to_enu(&g).map_err(|_| TruthError::BadField("position"))?;
    // NED velocity in the vehicle's local level frame, rotated to the site's ENU.
    let vel_local_enu = Vector3::new(ve, vn, -vd);
    let vel_enu = site.local_to_site_rotation(&pos_enu) * vel_local_enu;
    Ok(TruthSample { t, pos_enu, vel_enu, attitude: Attitude::new(roll, pitch, yaw) })
}

/// Decode one frame received at `t`.
pub fn decode(site: &LocalFrame, t: f64, frame: &RawFrame) -> TruthItem {
    match frame.parse() {
        Ok(MavMessage::SIM_STATE(s)) => TruthItem::State(sim_state_sample(site, t, &s)),
        Ok(MavMessage::NAMED_VALUE_FLOAT(nv)) if nv.name.to_str().map(|s| s.trim_end_matches('\0')) == Ok(UA_HAT_NAME) => {
            TruthItem::Precoder(f64::from(nv.value))
        }
        Ok(_) => TruthItem::Ignored,
        Err(_) => TruthItem::Bad,
    }
}

/// Decode every frame of a datagram received at `t`: (sysid, item) pairs in
/// order; regions that are not frames come back as `Ignored` (unknown
/// message) or `Bad` (noise, truncation, checksum).
pub fn decode_datagram(site: &LocalFrame, t: f64, data: &[u8], out: &mut Vec<(u8, TruthItem)>) {
    for item in scan(data) {
        match item {
            Scanned::Frame(f) => out.push((f.sysid, decode(site, t, &f))),
            Scanned::Unknown(_) => out.push((0, TruthItem::Ignored)),
            Scanned::Bad { .. } => out.push((0, TruthItem::Bad)),
        }
    }
}

/// Apply a decoded item to the emulator. `Ok(true)` if it changed the
/// truth, `Ok(false)` if there was nothing to apply, `Err` if refused
/// (counted in the emulator's rejections).
pub fn apply(emu: &mut Emulator, sysid: u8, item: TruthItem) -> Result<bool, TruthError> {
    match item {
        TruthItem::State(Ok(sample)) => emu.on_truth(sysid, sample).map(|()| true),
        TruthItem::State(Err(e)) => {
            emu.on_bad_truth();
            Err(e)
        }
        TruthItem::Precoder(ua_hat) => {
            emu.on_precoder(sysid, ua_hat);
            Ok(true)
        }
        TruthItem::Ignored | TruthItem::Bad => Ok(false),
    }
}
