//! `/metrics`'s samples: the latest snapshot turned into the families of `families.rs`, encoded as OpenMetrics text by prometheus-client (a collector read on every scrape, so one scrape is one status tick).
use super::families::{family, Kind, FAMILIES};
use super::health::{judge, HealthRules, Verdict};
use super::snapshot::{Shared, Snapshot, VehicleFigures};
use crate::publish::StatusLine;
use prometheus_client::collector::Collector;
use prometheus_client::encoding::{DescriptorEncoder, NoLabelSet};
use prometheus_client::metrics::MetricType;
use std::collections::BTreeMap;
use std::time::Instant;
use uavbeam_core::tracker::Estimate;
use uavbeam_core::vehicle::VehicleKey;

type Labels = Vec<(&'static str, String)>;

/// A sample's value: a counter's count or a gauge's level.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    Count(u64),
    Level(f64),
}

/// Samples by family name.
#[derive(Debug, Default)]
pub struct Samples(pub BTreeMap<&'static str, Vec<(Labels, Value)>>);

impl Samples {
    fn count(&mut self, name: &'static str, labels: Labels, n: u64) {
        self.0.entry(name).or_default().push((labels, Value::Count(n)));
    }

    /// A gauge; a NaN or absent level is no sample.
    fn level(&mut self, name: &'static str, labels: Labels, x: Option<f64>) {
        if let Some(x) = x.filter(|x| !x.is_nan()) {
            self.0.entry(name).or_default().push((labels, Value::Level(x)));
        }
    }

    /// A state set: 1 for `current`, 0 for the other `states`.
    fn states(&mut self, name: &'static str, labels: &[(&'static str, String)], states: &[&str], current: &str) {
        for s in states {
            let mut l = labels.to_vec();
            l.push(("state", s.to_string()));
            self.level(name, l, Some(f64::from(u8::from(*s == current))));
        }
    }
}

fn flag(b: bool) -> Option<f64> {
    Some(f64::from(u8::from(b)))
}

/// Every sample of `snap` (none but health and uptime before the first tick).
pub fn samples(snap: Option<&Snapshot>, verdict: &Verdict, now: Instant) -> Samples {
    let mut s = Samples::default();
    s.level("uavbeam_healthy", vec![], flag(verdict.healthy()));
    s.level("uavbeam_uptime_seconds", vec![], Some(verdict.uptime_s));
    let Some(snap) = snap else { return s };
    s.level("uavbeam_last_heard_seconds", vec![], snap.last_heard.map(|t| now.saturating_duration_since(t).as_secs_f64()));
    station(&mut s, snap);
    links(&mut s, &snap.status);
    for v in &snap.status.vehicles {
        vehicle_link(&mut s, v);
    }
    for (key, f) in &snap.vehicles {
        vehicle_blocks(&mut s, *key, f);
    }
    bus(&mut s, &snap.status);
    s
}

/// The station's totals, rates and front end.
fn station(s: &mut Samples, snap: &Snapshot) {
    let st = &snap.status;
    s.level("uavbeam_vehicles", vec![], Some(st.vehicles.len() as f64));
    s.count("uavbeam_blocks", vec![], snap.totals.blocks);
    s.count("uavbeam_pilots", vec![], snap.totals.pilots);
    s.count("uavbeam_deadline_misses", vec![], st.deadline_misses);
    s.count("uavbeam_vehicles_refused", vec![], st.vehicles_refused);
    s.level("uavbeam_vehicles_waiting", vec![], Some(st.vehicles_waiting as f64));
    if let Some(a) = &st.air {
        for (u, x) in [("pilots", a.pilots), ("data", a.data), ("idle", a.idle)] {
            s.level("uavbeam_air_fraction", vec![("use", u.to_string())], Some(x));
        }
        s.level("uavbeam_air_rf_chains", vec![], Some(a.rf_chains as f64));
        s.level("uavbeam_air_vehicles_refused", vec![], Some(a.vehicles_refused as f64));
    }
    for (reason, n) in &st.rejections {
        s.count("uavbeam_mavlink_rejected", vec![("reason", reason.clone())], *n);
    }
    s.count("uavbeam_publish_errors", vec![], st.publish_errors);
    let r = &st.rates;
    let rates = [
        ("datagrams", r.datagrams_per_s),
        ("frames", r.frames_per_s),
        ("position", r.position_per_s),
        ("attitude", r.attitude_per_s),
        ("rejected", r.rejected_per_s),
        ("blocks", r.blocks_per_s),
        ("pilots", r.pilots_per_s),
    ];
    for (q, x) in rates {
        s.level("uavbeam_rate_per_second", vec![("quantity", q.to_string())], Some(x));
    }
    s.level("uavbeam_pilot_airtime_ratio", vec![], Some(r.pilot_airtime));
    let c = &snap.frontend;
    let outcomes = [("ok", c.ok), ("timeout", c.timeouts), ("malformed", c.malformed), ("refused", c.refused), ("io", c.io), ("out_of_time", c.out_of_time)];
    for (o, n) in outcomes {
        s.count("uavbeam_frontend_requests", vec![("outcome", o.to_string())], n);
    }
    s.states("uavbeam_frontend_state", &[], &["ok", "degraded", "failing"], &st.frontend.state);
}

/// Each MAVLink link of the status line.
fn links(s: &mut Samples, st: &StatusLine) {
    for l in &st.links {
        let at = || vec![("link", l.name.clone())];
        s.level("uavbeam_link_info", vec![("link", l.name.clone()), ("kind", l.kind.clone()), ("role", l.role.clone())], Some(1.0));
        s.states("uavbeam_link_state", &at(), &["up", "connecting", "down", "listening"], &l.state);
        s.level("uavbeam_link_peers", at(), Some(l.peers as f64));
        s.count("uavbeam_link_frames_received", at(), l.frames_in);
        s.count("uavbeam_link_frames_sent", at(), l.frames_out);
        s.count("uavbeam_link_received_bytes", at(), l.bytes_in);
        s.count("uavbeam_link_errors", at(), l.errors);
        s.count("uavbeam_link_frames_lost", at(), l.seq_lost);
        s.level("uavbeam_link_loss_ratio", at(), Some(l.loss));
    }
}

fn label(key: VehicleKey) -> Labels {
    vec![("vehicle", key.to_string())]
}

/// A vehicle's link figures, as its status-line entry has them.
fn vehicle_link(s: &mut Samples, v: &crate::publish::VehicleLine) {
    let at = || label(VehicleKey { sysid: v.sysid, compid: v.compid });
    s.level("uavbeam_vehicle_link_up", at(), flag(v.link == "up"));
    s.level("uavbeam_vehicle_silent_seconds", at(), Some(v.silent_ms as f64 / 1e3));
    s.count("uavbeam_vehicle_frames_lost", at(), v.seq_lost);
    s.level("uavbeam_vehicle_loss_ratio", at(), Some(v.loss));
    s.level("uavbeam_vehicle_share", at(), v.share);
    s.level("uavbeam_vehicle_throughput", at(), v.throughput);
    for (m, x) in [("position", v.position_per_s), ("attitude", v.attitude_per_s)] {
        let mut l = at();
        l.push(("message", m.to_string()));
        s.level("uavbeam_vehicle_telemetry_per_second", l, Some(x));
    }
    if let Some(serving) = v.serving {
        s.level("uavbeam_vehicle_serving", at(), flag(serving));
    }
    if let (Some(owner), Some(age)) = (&v.owner, v.lease_age_ms) {
        let mut l = at();
        l.push(("owner", owner.clone()));
        s.level("uavbeam_vehicle_lease_age_seconds", l, Some(age as f64 / 1e3));
    }
}

/// A vehicle's block figures, as the station's statistics have them.
fn vehicle_blocks(s: &mut Samples, key: VehicleKey, f: &VehicleFigures) {
    let at = || label(key);
    let kinds = |s: &mut Samples, name: &'static str, achieved: Option<f64>, predicted: Option<f64>| {
        for (kind, x) in [("achieved", achieved), ("predicted", predicted)] {
            let mut l = at();
            l.push(("kind", kind.to_string()));
            s.level(name, l, x);
        }
    };
    kinds(s, "uavbeam_vehicle_gain", f.gain, f.gain_pred);
    kinds(s, "uavbeam_vehicle_se", f.se, f.se_pred);
    kinds(s, "uavbeam_vehicle_se_effective", f.se_eff, f.se_eff_pred);
    s.level("uavbeam_vehicle_pilots_per_block", at(), f.pilots_per_block);
    s.level("uavbeam_vehicle_gps_age_seconds", at(), f.gps_age_s);
    if let Some(beam) = f.beam {
        let states: Vec<&str> = Estimate::ALL.iter().map(|e| e.as_str()).collect();
        s.states("uavbeam_vehicle_beam_state", &at(), &states, beam);
    }
    for e in Estimate::ALL {
        let mut l = at();
        l.push(("estimate", e.as_str().to_string()));
        s.count("uavbeam_vehicle_blocks", l, f.blocks_by_estimate.get(e.as_str()).copied().unwrap_or(0));
    }
    s.count("uavbeam_vehicle_pilots", at(), f.pilots);
    s.count("uavbeam_vehicle_deadline_misses", at(), f.deadline_misses);
    s.count("uavbeam_vehicle_blocks_skipped", at(), f.blocks_skipped);
    s.count("uavbeam_vehicle_frontend_errors", at(), f.frontend_errors);
}

/// The bus part of the status line, if the site is on a bus.
fn bus(s: &mut Samples, st: &StatusLine) {
    let Some(b) = &st.bus else { return };
    s.level("uavbeam_bus_connected", vec![("site", b.site.clone())], flag(b.connected));
    s.level("uavbeam_bus_vehicles", vec![("role", "serving".into())], Some(b.serving as f64));
    s.level("uavbeam_bus_vehicles", vec![("role", "standby".into())], Some(b.standby as f64));
    let c = &b.counters;
    let events = [
        ("created", c.created),
        ("renewals", c.renewals),
        ("handovers_in", c.handovers_in),
        ("handovers_out", c.handovers_out),
        ("takeovers", c.takeovers),
        ("cas_conflicts", c.cas_conflicts),
        ("write_errors", c.write_errors),
    ];
    for (e, n) in events {
        s.count("uavbeam_bus_events", vec![("event", e.to_string())], n);
    }
}

/// The collector prometheus-client's registry calls on every scrape.
#[derive(Debug)]
pub struct GsCollector {
    shared: Shared,
    rules: HealthRules,
}

impl GsCollector {
    pub fn new(shared: Shared, rules: HealthRules) -> Self {
        GsCollector { shared, rules }
    }
}

impl Collector for GsCollector {
    fn encode(&self, mut encoder: DescriptorEncoder) -> Result<(), std::fmt::Error> {
        let now = Instant::now();
        let samples = {
            let snap = self.shared.lock();
            let verdict = judge(snap.as_ref(), self.shared.started, now, &self.rules);
            samples(snap.as_ref(), &verdict, now)
        };
        debug_assert!(samples.0.keys().all(|n| family(n).is_some()), "a sample of an undeclared family");
        for f in FAMILIES {
            let kind = match f.kind {
                Kind::Counter => MetricType::Counter,
                Kind::Gauge => MetricType::Gauge,
            };
            let mut metric = encoder.encode_descriptor(f.name, f.help, None, kind)?;
            for (labels, value) in samples.0.get(f.name).map(Vec::as_slice).unwrap_or_default() {
                let mut sample = metric.encode_family(labels)?;
                match value {
                    Value::Count(n) => sample.encode_counter::<NoLabelSet, _, f64>(n, None)?,
                    Value::Level(x) => sample.encode_gauge(x)?,
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::publish::{BusLine, LinkLine, VehicleLine};
    use std::time::Duration;

    /// A snapshot with a vehicle, a link and a bus: every family that has samples.
    fn full() -> Snapshot {
        let mut status = StatusLine::default();
        status.frontend.state = "degraded".into();
        status.vehicles = vec![VehicleLine { sysid: 3, compid: 1, link: "up".into(), owner: Some("north".into()), serving: Some(true), lease_age_ms: Some(40), share: Some(0.5), throughput: Some(6.0), ..VehicleLine::default() }];
        status.air = Some(crate::publish::AirLine { rf_chains: 1, symbols: 1120, pilots: 0.01, data: 0.99, ..Default::default() });
        status.links = vec![LinkLine { name: "udpin:127.0.0.1:14550".into(), kind: "udpin".into(), role: "vehicles".into(), state: "listening".into(), ..LinkLine::default() }];
        status.rejections.insert("bad_crc".into(), 2);
        status.bus = Some(BusLine { site: "north".into(), connected: true, ..BusLine::default() });
        let fig = VehicleFigures { gain: Some(0.99), gain_pred: Some(0.98), se: Some(12.0), se_pred: Some(12.0), se_eff: Some(11.0), se_eff_pred: Some(11.0), pilots_per_block: Some(0.5), gps_age_s: Some(0.02), beam: Some("measured"), ..VehicleFigures::default() };
        let vehicles = [(VehicleKey { sysid: 3, compid: 1 }, fig)].into();
        Snapshot { at: Instant::now(), status, vehicles, totals: Default::default(), frontend: Default::default(), last_heard: Some(Instant::now()) }
    }

    #[test]
    fn every_family_is_declared_and_every_declared_one_has_a_sample_in_a_full_snapshot() {
        let snap = full();
        let rules = HealthRules { stale_after: Duration::from_secs(5), status_period: Duration::from_secs(1), bus_lease: None };
        let v = judge(Some(&snap), snap.at, Instant::now(), &rules);
        let s = samples(Some(&snap), &v, Instant::now());
        for name in s.0.keys() {
            assert!(family(name).is_some(), "{name} not in FAMILIES");
        }
        for f in FAMILIES {
            assert!(s.0.contains_key(f.name), "{} has no sample", f.name);
            for (labels, _) in &s.0[f.name] {
                let names: Vec<&str> = labels.iter().map(|(k, _)| *k).collect();
                assert_eq!(names, f.labels, "{}", f.name);
            }
        }
    }

    #[test]
    fn the_text_names_every_family_and_a_vehicle_series() {
        let shared = Shared::new(Instant::now());
        let snap = full();
        shared.update(&snap.status, snap.totals, snap.vehicles.clone());
        let mut registry = prometheus_client::registry::Registry::default();
        registry.register_collector(Box::new(GsCollector::new(shared, HealthRules { stale_after: Duration::from_secs(5), status_period: Duration::from_secs(1), bus_lease: None })));
        let mut text = String::new();
        prometheus_client::encoding::text::encode(&mut text, &registry).expect("encodes");
        for f in FAMILIES {
            let ty = if f.kind == Kind::Counter { "counter" } else { "gauge" };
            assert!(text.contains(&format!("# TYPE {} {ty}\n", f.name)), "{}:\n{text}", f.name);
        }
        assert!(text.contains("uavbeam_vehicle_gain{vehicle=\"3/1\",kind=\"achieved\"} 0.99\n"), "{text}");
        assert!(text.contains("uavbeam_blocks_total 0\n") && text.contains("uavbeam_healthy 1.0\n"), "{text}");
        assert!(text.ends_with("# EOF\n"), "{text}");
    }
}
