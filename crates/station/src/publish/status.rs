//! Status lines from cumulative counts: [`StatusBuilder`] turns the link's and the service's totals into the per-second rates and per-period losses of each status line.

use super::schema::{FrontendStatus, LinkLine, Rates, StatusLine, VehicleLine, SCHEMA_VERSION};
use crate::link::{LinkCounters, RejectReason, VehicleStatus};
use std::collections::HashMap;
use std::time::Duration;

/// Cumulative totals the status line computes rates from.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Totals {
    pub datagrams: u64,
    pub frames: u64,
    pub position: u64,
    pub attitude: u64,
    pub rejected: u64,
    pub blocks: u64,
    /// Pilot measurements.
    pub pilots: u64,
}

impl Totals {
    pub fn from_link(c: &LinkCounters, blocks: u64, pilots: u64) -> Self {
        Self {
            datagrams: c.datagrams,
            frames: c.frames,
            position: c.position_accepted,
            attitude: c.attitude_accepted,
            rejected: c.rejected_total(),
            blocks,
            pilots,
        }
    }
}

/// A vehicle's or link's cumulative counts at the last status line.
#[derive(Debug, Clone, Copy, Default)]
struct Seen {
    frames: u64,
    lost: u64,
    position: u64,
    attitude: u64,
}

/// Fraction lost between two counts: lost / (lost + received).
fn loss(now: Seen, before: Seen) -> f64 {
    let lost = now.lost.saturating_sub(before.lost) as f64;
    let got = now.frames.saturating_sub(before.frames) as f64;
    if lost + got > 0.0 {
        lost / (lost + got)
    } else {
        0.0
    }
}

/// Builds status lines, turning cumulative totals into rates.
#[derive(Debug, Clone)]
pub struct StatusBuilder {
    last: Option<(Duration, Totals)>,
    /// Per vehicle (sysid, compid) and per link name, at the last line.
    vehicles_seen: HashMap<(u8, u8), Seen>,
    links_seen: HashMap<String, Seen>,
    /// Air time of one pilot (s).
    symbol_s: f64,
}

impl Default for StatusBuilder {
    fn default() -> Self {
        Self::new(&uavbeam_core::airtime::Airtime::default())
    }
}

impl StatusBuilder {
    /// A builder that counts pilots at `airtime.symbol_us` each.
    pub fn new(airtime: &uavbeam_core::airtime::Airtime) -> Self {
        StatusBuilder {
            last: None,
            vehicles_seen: HashMap::new(),
            links_seen: HashMap::new(),
            symbol_s: airtime.symbol_us * 1e-6,
        }
    }

    /// `now`: monotonic time; `t_us`: wall clock for the line.
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        &mut self,
        now: Duration,
        t_us: u64,
        uptime: Duration,
        link: &LinkCounters,
        vehicles: &[VehicleStatus],
        totals: Totals,
        deadline_misses: u64,
        publish_errors: u64,
    ) -> StatusLine {
        let dt = match self.last {
            Some((t, _)) if now > t => (now - t).as_secs_f64(),
            _ => 0.0,
        };
        let rates = match self.last {
            Some((t, prev)) if now > t => {
                let dt = (now - t).as_secs_f64();
                let r = |a: u64, b: u64| a.saturating_sub(b) as f64 / dt;
                Rates {
                    datagrams_per_s: r(totals.datagrams, prev.datagrams),
                    frames_per_s: r(totals.frames, prev.frames),
                    position_per_s: r(totals.position, prev.position),
                    attitude_per_s: r(totals.attitude, prev.attitude),
                    rejected_per_s: r(totals.rejected, prev.rejected),
                    blocks_per_s: r(totals.blocks, prev.blocks),
                    pilots_per_s: r(totals.pilots, prev.pilots),
                    pilot_airtime: r(totals.pilots, prev.pilots) * self.symbol_s,
                }
            }
            _ => Rates::default(),
        };
        self.last = Some((now, totals));
        StatusLine {
            schema: SCHEMA_VERSION,
            t_us,
            uptime_s: uptime.as_secs_f64(),
            rates,
            rejections: RejectReason::ALL
                .iter()
                .map(|r| (r.as_str().to_string(), link.rejected_for(*r)))
                .collect(),
            deadline_misses,
            vehicles: self.vehicle_lines(vehicles, dt),
            publish_errors,
            vehicles_refused: 0,
            vehicles_waiting: 0,
            frontend: FrontendStatus::default(),
            links: Vec::new(),
            gcs_peers: link.gcs_peers,
            bus: None,
            array: None,
            air: None,
        }
    }

    /// Vehicle lines with their period loss and message rates (0 on the
    /// first line, and for a vehicle's first line).
    fn vehicle_lines(&mut self, vehicles: &[VehicleStatus], dt: f64) -> Vec<VehicleLine> {
        let mut seen = HashMap::with_capacity(vehicles.len());
        let lines = vehicles
            .iter()
            .map(|v| {
                let now = Seen { frames: v.frames_in, lost: v.seq_lost, position: v.position_accepted, attitude: v.attitude_accepted };
                let before = self.vehicles_seen.get(&(v.sysid, v.compid)).copied();
                seen.insert((v.sysid, v.compid), now);
                let rate = |a: u64, b: u64| if dt > 0.0 { a.saturating_sub(b) as f64 / dt } else { 0.0 };
                let (loss, position_per_s, attitude_per_s) = match before {
                    Some(b) => (loss(now, b), rate(now.position, b.position), rate(now.attitude, b.attitude)),
                    None => (0.0, 0.0, 0.0),
                };
                VehicleLine {
                    sysid: v.sysid,
                    compid: v.compid,
                    addr: v.addr.clone(),
                    link: v.link.to_string(),
                    silent_ms: v.silent_ms,
                    streams_confirmed: v.streams_confirmed,
                    frontend: None,
                    clock: v.clock.to_string(),
                    rejecting_ms: v.rejecting_ms,
                    rejecting_reason: v.rejecting_reason.map(str::to_string),
                    via: v.via.clone(),
                    seq_lost: v.seq_lost,
                    loss,
                    position_per_s,
                    attitude_per_s,
                    flight_time_s: Some(v.flight_time_s),
                    ..VehicleLine::default()
                }
            })
            .collect();
        // Only vehicles still listed are remembered (bounded by the table).
        self.vehicles_seen = seen;
        lines
    }

    /// The status line's `links`, with each link's loss over the period
    /// since the last call.
    pub fn links(&mut self, links: &[LinkLine]) -> Vec<LinkLine> {
        let mut seen = HashMap::with_capacity(links.len());
        let lines = links
            .iter()
            .map(|l| {
                let cur = Seen { frames: l.frames_in, lost: l.seq_lost, ..Seen::default() };
                let before = self.links_seen.get(&l.name).copied();
                seen.insert(l.name.clone(), cur);
                LinkLine { loss: before.map_or(0.0, |b| loss(cur, b)), ..l.clone() }
            })
            .collect();
        self.links_seen = seen;
        lines
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::publish::schema::Line;

    #[test]
    fn status_rates_and_rejections() {
        let mut b = StatusBuilder::default();
        let mut c = LinkCounters::new();
        let s0 = b.build(
            Duration::ZERO,
            1,
            Duration::ZERO,
            &c,
            &[],
            Totals::from_link(&c, 0, 0),
            0,
            0,
        );
        assert_eq!(s0.rates, Rates::default());
        c.frames = 500;
        c.reject(RejectReason::BadCrc);
        c.reject(RejectReason::BadCrc);
        let s1 = b.build(
            Duration::from_secs(2),
            2,
            Duration::from_secs(2),
            &c,
            &[],
            Totals::from_link(&c, 200, 200),
            3,
            0,
        );
        assert_eq!(s1.rates.frames_per_s, 250.0);
        assert_eq!(s1.rates.blocks_per_s, 100.0);
        // 200 pilots in 2 s at 125/14 µs each: 0.089 % of the air.
        assert_eq!(s1.rates.pilots_per_s, 100.0);
        assert!((s1.rates.pilot_airtime - 100.0 * 125e-6 / 14.0).abs() < 1e-15, "{}", s1.rates.pilot_airtime);
        assert_eq!(s1.rates.rejected_per_s, 1.0);
        assert_eq!(s1.rejections["bad_crc"], 2);
        assert_eq!(s1.rejections.len(), RejectReason::ALL.len());
        let text = serde_json::to_string(&Line::Status(s1.clone())).expect("json");
        assert!(text.starts_with(&format!("{{\"type\":\"status\",\"schema\":{SCHEMA_VERSION},")), "{text}");
        assert_eq!(Line::parse(&text).expect("parse"), Line::Status(s1));
    }
}
