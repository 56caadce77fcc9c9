//! The `/healthz` rules: the ground station is unhealthy while its front end is failing, no vehicle has been heard for `[metrics] stale_after_s`, its bus lease is lost (the track bucket out of view, or leases it holds on vehicles it hears not renewed within `[bus] lease_ms`), or its status ticks have stopped.
use super::snapshot::Snapshot;
use serde::Serialize;
use std::time::{Duration, Instant};

/// What the rules are judged against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HealthRules {
    /// No vehicle heard for this long (or since the start, once this long
    /// up) is unhealthy.
    pub stale_after: Duration,
    /// The status period: a snapshot older than [`STALLED_PERIODS`] of them
    /// (at least [`STALLED_MIN`]) means the service loop has stopped.
    pub status_period: Duration,
    /// With a bus: the lease (`[bus] lease_ms`) a held lease must be renewed within.
    pub bus_lease: Option<Duration>,
}

/// Status periods without a tick before the loop counts as stalled.
pub const STALLED_PERIODS: u32 = 3;
/// The least time without a tick that counts as stalled.
pub const STALLED_MIN: Duration = Duration::from_secs(3);

/// The verdict, as `/healthz` answers it (JSON).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// "ok" or "unhealthy".
    pub status: &'static str,
    /// Why not ok, one line each (empty when ok).
    pub reasons: Vec<String>,
    pub uptime_s: f64,
    /// Vehicles in the link's table.
    pub vehicles: usize,
    /// Seconds since a vehicle was last heard (`None`: never).
    pub last_heard_s: Option<f64>,
    /// The front end's health over the last status period.
    pub frontend: String,
}

impl Verdict {
    pub fn healthy(&self) -> bool {
        self.reasons.is_empty()
    }
}

/// Judge `snap` (`None`: before the first status tick) at `now`, the service
/// having started at `started`.
pub fn judge(snap: Option<&Snapshot>, started: Instant, now: Instant, rules: &HealthRules) -> Verdict {
    let uptime = now.saturating_duration_since(started);
    let mut reasons = Vec::new();
    let Some(s) = snap else {
        reasons.push("starting: no status tick yet".to_string());
        return Verdict { status: "unhealthy", reasons, uptime_s: uptime.as_secs_f64(), vehicles: 0, last_heard_s: None, frontend: String::new() };
    };
    let stalled = (rules.status_period * STALLED_PERIODS).max(STALLED_MIN);
    let since_tick = now.saturating_duration_since(s.at);
    if since_tick > stalled {
        reasons.push(format!("the service loop has not updated its status for {:.1} s", since_tick.as_secs_f64()));
    }
    let f = &s.status.frontend;
    if f.state == "failing" {
        let c = &f.counts;
        reasons.push(format!(
            "front end failing: {} of {} requests failed over the last status period (timeouts {}, malformed {}, refused {}, io {})",
            c.errors(),
            c.errors() + c.ok,
            c.timeouts,
            c.malformed,
            c.refused,
            c.io
        ));
    }
    let heard = s.last_heard.map(|t| now.saturating_duration_since(t));
    match heard {
        Some(age) if age > rules.stale_after => reasons.push(format!("no vehicle heard for {:.1} s (stale after {} s)", age.as_secs_f64(), rules.stale_after.as_secs_f64())),
        None if uptime > rules.stale_after => reasons.push(format!("no vehicle heard since the start {:.1} s ago (stale after {} s)", uptime.as_secs_f64(), rules.stale_after.as_secs_f64())),
        _ => {}
    }
    if let Some(bus) = &s.status.bus {
        bus_rules(bus, &s.status.vehicles, rules.bus_lease, &mut reasons);
    }
    Verdict {
        status: if reasons.is_empty() { "ok" } else { "unhealthy" },
        reasons,
        uptime_s: uptime.as_secs_f64(),
        vehicles: s.status.vehicles.len(),
        last_heard_s: heard.map(|d| d.as_secs_f64()),
        frontend: f.state.clone(),
    }
}

/// The bus lease is lost: the track bucket is out of view, or a lease this
/// site holds on a vehicle it still hears has gone unrenewed past `lease`
/// (its writes fail while the bucket still looks open).
fn bus_rules(bus: &crate::publish::BusLine, vehicles: &[crate::publish::VehicleLine], lease: Option<Duration>, reasons: &mut Vec<String>) {
    if !bus.connected {
        reasons.push(format!("bus: site {} has lost the track bucket (leases are not renewed)", bus.site));
        return;
    }
    let Some(lease) = lease else { return };
    let lapsed: Vec<String> = vehicles
        .iter()
        .filter(|v| v.link == "up" && v.owner.as_deref() == Some(bus.site.as_str()))
        .filter(|v| v.lease_age_ms.is_some_and(|ms| u128::from(ms) > lease.as_millis()))
        .map(|v| format!("{}/{}", v.sysid, v.compid))
        .collect();
    if !lapsed.is_empty() {
        reasons.push(format!("bus: site {} has not renewed its lease on {} for over {} ms (lease lost)", bus.site, lapsed.join(", "), lease.as_millis()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::publish::{BusLine, StatusLine, VehicleLine};

    fn snap(at: Instant, status: StatusLine, last_heard: Option<Instant>) -> Snapshot {
        Snapshot { at, status, vehicles: Default::default(), totals: Default::default(), frontend: Default::default(), last_heard }
    }

    const RULES: HealthRules = HealthRules { stale_after: Duration::from_secs(5), status_period: Duration::from_secs(1), bus_lease: Some(Duration::from_millis(500)) };

    #[test]
    fn each_rule_fails_alone_and_says_why() {
        let t0 = Instant::now();
        let now = t0 + Duration::from_secs(20);
        let mut st = StatusLine { vehicles: vec![VehicleLine::default()], ..StatusLine::default() };
        st.frontend.state = "ok".into();
        let ok = judge(Some(&snap(now, st.clone(), Some(now))), t0, now, &RULES);
        assert!(ok.healthy(), "{ok:?}");
        assert_eq!((ok.status, ok.vehicles), ("ok", 1));

        let mut failing = st.clone();
        failing.frontend.state = "failing".into();
        failing.frontend.counts.timeouts = 7;
        let v = judge(Some(&snap(now, failing, Some(now))), t0, now, &RULES);
        assert!(!v.healthy() && v.reasons[0].contains("front end failing: 7 of 7"), "{v:?}");

        let v = judge(Some(&snap(now, st.clone(), Some(now - Duration::from_secs(6)))), t0, now, &RULES);
        assert!(v.reasons.len() == 1 && v.reasons[0].contains("no vehicle heard for 6.0 s"), "{v:?}");
        let v = judge(Some(&snap(now, st.clone(), None)), t0, now, &RULES);
        assert!(v.reasons[0].contains("since the start"), "{v:?}");
        // A station up for less than stale_after with nobody heard yet is fine.
        assert!(judge(Some(&snap(t0, st.clone(), None)), t0, t0 + Duration::from_secs(1), &RULES).healthy());

        let mut bus = st.clone();
        bus.bus = Some(BusLine { site: "north".into(), connected: false, ..BusLine::default() });
        let v = judge(Some(&snap(now, bus.clone(), Some(now))), t0, now, &RULES);
        assert!(v.reasons.len() == 1 && v.reasons[0].contains("bus: site north has lost"), "{v:?}");
        // Connected, but a held lease on a vehicle still heard is 600 ms old;
        // another site's lease, or a silent vehicle's, is not ours to renew.
        if let Some(b) = bus.bus.as_mut() {
            b.connected = true;
        }
        let held = |owner: &str, link: &str| VehicleLine { sysid: 4, compid: 1, link: link.into(), owner: Some(owner.into()), lease_age_ms: Some(600), ..VehicleLine::default() };
        bus.vehicles = vec![held("north", "up")];
        let v = judge(Some(&snap(now, bus.clone(), Some(now))), t0, now, &RULES);
        assert!(v.reasons.len() == 1 && v.reasons[0].contains("lease on 4/1"), "{v:?}");
        for other in [held("south", "up"), held("north", "lost")] {
            bus.vehicles = vec![other];
            assert!(judge(Some(&snap(now, bus.clone(), Some(now))), t0, now, &RULES).healthy());
        }

        let v = judge(Some(&snap(now - Duration::from_secs(4), st, Some(now))), t0, now, &RULES);
        assert!(v.reasons.len() == 1 && v.reasons[0].contains("not updated"), "{v:?}");
        assert!(!judge(None, t0, t0, &RULES).healthy());
    }
}
