//! What the station does with the bus: every block becomes this site's candidate (score and shared estimate), only blocks inside the site's serve window are published, a vehicle new here starts warm from the owner's record, and the status line says who serves what.
use crate::bus::shared::{Fresh, Shared};
use crate::publish::{BeamCommand, BusLine, VehicleLine};
use nalgebra::Vector3;
use std::collections::HashMap;
use uavbeam_core::geodesy::LocalFrame;
use uavbeam_core::handover::{score_db, Candidate, SharedEstimate};
use uavbeam_core::telemetry::{position_fix, Position};
use uavbeam_core::tracker::PositionFix;
use uavbeam_core::tracker::{BlockReport, Estimate};
use uavbeam_core::vehicle::VehicleKey;

/// A record's estimate older than this does not start a tracker (µs).
const WARM_MAX_AGE_US: u64 = 1_000_000;

/// The station's side of the bus.
pub(super) struct Sites {
    pub site: String,
    pub shared: Shared,
    /// 1σ of a GPS position (m): the estimate's uncertainty we share.
    pos_sigma_m: f64,
    /// A block's length (µs).
    block_us: u64,
    /// Latest reported velocity of each vehicle (NED, m/s).
    vel_ned: HashMap<VehicleKey, [f64; 3]>,
}

impl Sites {
    pub(super) fn new(site: &str, shared: Shared, pos_sigma_m: f64, block: std::time::Duration) -> Self {
        Sites { site: site.to_string(), shared, pos_sigma_m, block_us: block.as_micros() as u64, vel_ned: HashMap::new() }
    }

    pub(super) fn on_position(&mut self, key: VehicleKey, p: &Position) {
        self.vel_ned.insert(key, p.vel_ned_mps);
    }

    pub(super) fn forget(&mut self, key: VehicleKey) {
        self.vel_ned.remove(&key);
        let mut st = self.shared.lock();
        st.candidates.remove(&key);
    }

    /// A fix from the owner's record for a vehicle this site starts to
    /// track (`t` on the service clock from its Unix time), if it is fresh.
    pub(super) fn warm_fix(&self, site: &LocalFrame, key: VehicleKey, now_us: u64, epoch_unix_us: u64) -> Option<PositionFix> {
        let st = self.shared.lock();
        let (rec, _) = st.records.get(&key)?;
        let e = &rec.estimate;
        if now_us.saturating_sub(e.t_unix_us) > WARM_MAX_AGE_US || e.t_unix_us < epoch_unix_us {
            return None;
        }
        let p = Position { time_boot_ms: 0, lat_deg: e.lat_deg, lon_deg: e.lon_deg, alt_msl_m: e.alt_m, rel_alt_m: 0.0, vel_ned_mps: e.vel_ned_mps, heading_rad: None };
        position_fix(site, &p, (e.t_unix_us - epoch_unix_us) as f64 * 1e-6)
    }

    /// A block: this site's candidate for the vehicle; whether it serves
    /// the block (then `cmd` names the site).
    pub(super) fn on_block(&mut self, key: VehicleKey, r: &BlockReport, cmd: &mut BeamCommand) -> bool {
        let pos = Vector3::new(r.pos_enu[0], r.pos_enu[1], r.pos_enu[2]);
        let in_view = r.estimate != Estimate::OutsideFov;
        let estimate = SharedEstimate {
            t_unix_us: cmd.t_us,
            lat_deg: cmd.lat_deg,
            lon_deg: cmd.lon_deg,
            alt_m: cmd.alt_m,
            vel_ned_mps: self.vel_ned.get(&key).copied().unwrap_or([0.0; 3]),
            pos_sigma_m: self.pos_sigma_m,
            bearing_deg: cmd.bearing_deg,
            elevation_deg: cmd.elevation_deg,
            angle_std_deg: None,
            gain_pred: r.gain_pred,
        };
        let candidate = Candidate { score_db: score_db(pos.norm(), r.gain_pred, in_view), estimate };
        let mut st = self.shared.lock();
        st.candidates.insert(key, Fresh { candidate, at_us: cmd.t_us });
        let serves = uavbeam_core::handover::serves(st.windows.get(&key).copied(), cmd.t_us, self.block_us);
        if serves {
            cmd.site = Some(self.site.clone());
        } else {
            st.counters.standby_blocks += 1;
        }
        serves
    }

    /// The status line's bus part, and each vehicle's owner and role.
    pub(super) fn status(&self, vehicles: &mut [VehicleLine], now_us: u64) -> BusLine {
        let st = self.shared.lock();
        let serving_now = |k: &VehicleKey| st.windows.get(k).is_some_and(|&(f, u)| f <= now_us && now_us < u);
        for v in vehicles.iter_mut() {
            let key = VehicleKey { sysid: v.sysid, compid: v.compid };
            if let Some((rec, _)) = st.records.get(&key) {
                v.owner = Some(rec.owner.clone());
                v.lease_age_ms = Some(now_us.saturating_sub(rec.updated_us) / 1000);
            }
            v.serving = Some(serving_now(&key));
        }
        let serving = st.windows.keys().filter(|k| serving_now(k)).count() as u64;
        let standby = st.candidates.keys().filter(|k| !serving_now(k)).count() as u64;
        BusLine { site: self.site.clone(), connected: st.connected, serving, standby, counters: st.counters.clone() }
    }
}
