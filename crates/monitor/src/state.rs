//! The monitor's state: parsed lines in (with their receive time), a view model and alerts out.
//! Pure: time is passed in (seconds on any monotonic clock).
use serde::Serialize;
use std::collections::{BTreeMap, VecDeque};
use uavbeam_station::publish::{ArrayLine, BeamCommand, BlockDetail, Line, LinkLine, Rates, StatusLine, VehicleLine};

/// Tunables.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MonitorConfig {
    /// A vehicle with no beam line for this long shows "no data" (s).
    pub stale_after: f64,
    /// The GS status is stale after this long without a status line (s):
    /// one status period (1 s) more than `stale_after`.
    pub status_stale_after: f64,
    /// Seconds of gain history kept for the plot.
    pub window: f64,
    /// Window over which rates and short-term means are computed (s).
    pub rate_window: f64,
    /// Rows of vehicles silent for this long are removed (s).
    pub forget_after: f64,
    /// Per-vehicle history for the dashboard's plots: one sample per
    /// `history_period` (s) kept for `history_window` (s).
    pub history_period: f64,
    pub history_window: f64,
    /// Alert thresholds: GPS fix older than this (ms); a beam flag on at
    /// least this share of the blocks over the rate window.
    pub gps_stale_ms: f64,
    pub flag_share: f64,
    /// A raised alert clears only after its condition has been off this long
    /// (s), so a flickering condition is one alert, not many.
    pub alert_hold: f64,
}

impl Default for MonitorConfig {
    fn default() -> Self {
        MonitorConfig {
            stale_after: 2.0,
            status_stale_after: 3.0,
            window: 10.0,
            rate_window: 1.0,
            forget_after: 300.0,
            history_period: 0.1,
            history_window: 60.0,
            gps_stale_ms: 1000.0,
            flag_share: 0.5,
            alert_hold: 2.0,
        }
    }
}

#[derive(Debug, Clone, Default)]
struct VehicleState {
    last: Option<(f64, BeamCommand)>,
    /// (receive time, gain shown: achieved if reported, else predicted).
    gains: VecDeque<(f64, f64)>,
    /// Receive times of beam commands within the rate window.
    commands: VecDeque<f64>,
    link: Option<(f64, VehicleLine)>,
    /// Times the vehicle's block index went backwards (a GS restart).
    track_restarts: u64,
    /// Estimate flags other than "measured" within the rate window.
    flags: VecDeque<(f64, String)>,
    /// Plot samples (newest last).
    history: VecDeque<Sample>,
    /// The site that serves it, when the source says (a fleet bus).
    site: Option<String>,
    /// Its previous site and when it changed (a handover).
    handover: Option<(f64, String, String)>,
    /// Its latest block detail line.
    block: Option<(f64, BlockDetail)>,
}

impl VehicleState {
    fn last_heard(&self) -> f64 {
        let a = self.last.as_ref().map_or(f64::NEG_INFINITY, |l| l.0);
        let b = self.link.as_ref().map_or(f64::NEG_INFINITY, |l| l.0);
        a.max(b)
    }
}

/// One plot sample of a vehicle: its latest beam command at time `t`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    /// Receive time (monitor clock, s).
    pub t: f64,
    pub k: u64,
    pub gain_achieved: Option<f64>,
    pub gain_pred: Option<f64>,
    pub se: Option<f64>,
    pub se_eff: Option<f64>,
    pub pilots: u32,
    pub gps_age_ms: Option<f64>,
    pub enu_m: [f64; 3],
}

impl Sample {
    /// The sample of beam command `b` received at `t`.
    fn of(t: f64, b: &BeamCommand) -> Self {
        Sample {
            t,
            k: b.k,
            gain_achieved: b.gain_achieved,
            gain_pred: b.gain_pred,
            se: b.se_achieved.or(b.se_pred),
            se_eff: b.se_eff_achieved.or(b.se_eff_pred),
            pilots: b.pilots,
            gps_age_ms: b.gps_age_ms,
            enu_m: b.enu_m,
        }
    }
}

/// Something an operator should look at, about one vehicle or the GS.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Alert {
    /// "link-lost", "no-beam", "gps-stale", "beam-lost", "beam-blocked",
    /// "outside-fov", "deadline-miss", "gs-no-data", "handover".
    pub kind: &'static str,
    /// "critical" | "warning" | "info".
    pub severity: &'static str,
    /// The vehicle, or `None` for the GS.
    pub sysid: Option<u8>,
    pub compid: Option<u8>,
    pub detail: String,
    /// Monitor time it was raised and cleared (s).
    pub raised: f64,
    pub cleared: Option<f64>,
}

/// An alert's identity: its kind and vehicle (`None`: the GS).
type AlertKey = (&'static str, Option<(u8, u8)>);

/// A condition on now: (kind, severity, vehicle, detail).
type Condition = (&'static str, &'static str, Option<(u8, u8)>, String);

/// Cleared alerts kept for the log.
const ALERT_LOG: usize = 200;

/// Everything the monitor has seen.
#[derive(Debug, Clone, Default)]
pub struct MonitorState {
    pub cfg: MonitorConfig,
    vehicles: BTreeMap<(u8, u8), VehicleState>,
    status: Option<(f64, StatusLine)>,
    /// With a bus: every site's latest status line, by site (the fleet view).
    site_status: BTreeMap<String, (f64, StatusLine)>,
    /// Raised alerts by (kind, vehicle), with when their condition was last on.
    active: BTreeMap<AlertKey, (Alert, f64)>,
    /// Cleared alerts, newest last.
    alert_log: VecDeque<Alert>,
    /// Deadline misses at the latest status line and when they last grew.
    misses_grew: Option<f64>,
    /// GS restarts seen (status uptime went backwards).
    pub restarts: u64,
    pub lines: u64,
    pub bad_lines: u64,
}

/// One vehicle's row.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VehicleView {
    pub sysid: u8,
    pub compid: u8,
    /// From the latest status line: "up" | "lost"; `None` if never listed.
    pub link: Option<String>,
    pub silent_ms: Option<u64>,
    /// Also from a live status line: the link the vehicle is heard on
    /// (`None` if the GS does not say), frames lost by its MAVLink sequence
    /// numbers (cumulative) and the fraction lost over the last status
    /// period, and its accepted position / attitude messages per second.
    pub via: Option<String>,
    pub seq_lost: Option<u64>,
    pub loss: Option<f64>,
    pub position_per_s: Option<f64>,
    pub attitude_per_s: Option<f64>,
    /// Seconds since the last beam line (None: never).
    pub beam_age_s: Option<f64>,
    /// The numbers, or `None` for "no data" (no beam line for `stale_after`).
    pub data: Option<BeamView>,
    /// Gain history for the plot: (seconds before now, ≤ 0; gain). Not in
    /// the dashboard's JSON (its plots use `history`).
    #[serde(skip)]
    pub gain_history: Vec<(f64, f64)>,
    pub track_restarts: u64,
    /// The serving site, when the source says (omitted otherwise).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub site: Option<String>,
    /// With a bus: the owner in the track record and how long ago it renewed (ms).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub owner: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lease_age_ms: Option<u64>,
    /// Estimated positions (ENU m), one a second over the last 20 s, oldest first.
    pub trail: Vec<[f64; 3]>,
    /// The predicted position of the latest block (ENU m), if published.
    pub pred_enu_m: Option<[f64; 3]>,
    /// Its latest block detail line, if the GS publishes them and one came
    /// within `stale_after`.
    pub block: Option<BlockDetail>,
    /// From a live status line: the tracker's calibration (estimates ± σ and
    /// the model check) and the GS's flags for it ("model-mismatch").
    pub calibration: Option<uavbeam_station::publish::CalibrationReport>,
    pub flags: Vec<String>,
}

/// The latest beam command of a live vehicle as published (its fields
/// flattened into the view's JSON), and what the monitor derives from it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BeamView {
    #[serde(flatten)]
    pub command: BeamCommand,
    /// Effective SE: achieved if known, else predicted (bit/s/Hz).
    pub se_eff: Option<f64>,
    /// The estimated position's distance from the site (slant range, m).
    pub range_m: f64,
    /// Beam commands received per second over the rate window (one per
    /// pilot block the GS ran for this vehicle).
    pub beam_commands_per_s: f64,
    /// Mean shown gain over the rate window.
    pub gain_mean_1s: Option<f64>,
}

/// The GS header.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GsView {
    /// `None` = "no data" (no status line for `status_stale_after`).
    pub status: Option<GsStatus>,
    /// Seconds since the last status line (None: never).
    pub status_age_s: Option<f64>,
    pub restarts: u64,
    pub lines: u64,
    pub bad_lines: u64,
    /// The array's geometry from the latest status line that had it.
    pub array: Option<ArrayLine>,
    /// The array's air time in its last frame (pilots / data / idle).
    pub air: Option<uavbeam_station::publish::AirLine>,
    /// With a bus: every site heard, its status age and bus counters.
    pub sites: Vec<SiteView>,
}

/// One site of the fleet (from its status line's `bus`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SiteView {
    pub site: String,
    /// Seconds since its last status line; `live` if within the stale time.
    pub status_age_s: f64,
    pub live: bool,
    pub uptime_s: f64,
    pub connected: bool,
    pub serving: u64,
    pub standby: u64,
    pub handovers_in: u64,
    pub handovers_out: u64,
    pub takeovers: u64,
    pub deadline_misses: u64,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GsStatus {
    pub uptime_s: f64,
    pub rates: Rates,
    pub deadline_misses: u64,
    pub publish_errors: u64,
    /// Rejections by reason (cumulative), non-zero ones only.
    pub rejections: Vec<(String, u64)>,
    /// The MAVLink links, as the GS reports them (empty from older GSs).
    pub links: Vec<LinkLine>,
}

/// What a renderer draws.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MonitorView {
    pub now: f64,
    pub gs: GsView,
    pub vehicles: Vec<VehicleView>,
    /// Raised alerts (oldest first), then the latest cleared ones (newest first).
    pub alerts: Vec<Alert>,
    pub alerts_cleared: Vec<Alert>,
}

impl MonitorState {
    pub fn new(cfg: MonitorConfig) -> Self {
        MonitorState { cfg, ..Default::default() }
    }

    /// Ingest one received text line (one datagram may hold several).
    pub fn ingest_text(&mut self, now: f64, text: &str) {
        self.ingest_text_from(now, text, None);
    }

    /// Ingest received text from `site` (a fleet source's; else a line's
    /// own `"site"` field, if any).
    pub fn ingest_text_from(&mut self, now: f64, text: &str, from: Option<&str>) {
        for line in text.lines().filter(|l| !l.trim().is_empty()) {
            match Line::parse(line) {
                Ok(parsed) => {
                    let site = from.map(str::to_string).or_else(|| own_site(&parsed, line));
                    self.ingest_full(now, parsed, site);
                }
                Err(_) => {
                    self.lines += 1;
                    self.bad_lines += 1;
                }
            }
        }
    }

    /// Ingest one parsed line received at `now`.
    pub fn ingest(&mut self, now: f64, line: Line) {
        self.ingest_full(now, line, None);
    }

    /// Ingest one parsed line received at `now` from the site that
    /// published it (a fleet source says; a change of a vehicle's site is a
    /// handover).
    pub fn ingest_full(&mut self, now: f64, line: Line, site: Option<String>) {
        self.lines += 1;
        match line {
            Line::Beam(b) => self.ingest_beam(now, b, site),
            Line::Block(d) => {
                let key = (d.sysid, d.compid);
                self.vehicles.entry(key).or_default().block = Some((now, d));
            }
            Line::Status(s) => self.ingest_status(now, s, site),
        }
        self.prune(now);
    }

    fn ingest_beam(&mut self, now: f64, b: BeamCommand, site: Option<String>) {
        let period = self.cfg.history_period;
        let v = self.vehicles.entry((b.sysid, b.compid)).or_default();
        // (Sites number their blocks apart: a handover is not a restart.)
        if v.last.as_ref().is_some_and(|(_, l)| b.k < l.k && l.site == b.site) {
            // Block index went back: a new GS (or tracker) run.
            v.track_restarts += 1;
            v.gains.clear();
            v.commands.clear();
            v.flags.clear();
        }
        if let Some(g) = b.gain_achieved.or(b.gain_pred).filter(|g| g.is_finite()) {
            v.gains.push_back((now, g));
        }
        v.commands.push_back(now);
        if let Some(e) = b.estimate.as_deref().filter(|e| *e != "measured") {
            v.flags.push_back((now, e.to_string()));
        }
        if v.history.back().is_none_or(|h| now - h.t >= period) {
            v.history.push_back(Sample::of(now, &b));
        }
        if let Some(site) = site {
            match v.site.take() {
                Some(old) if old != site => v.handover = Some((now, old, site.clone())),
                _ => {}
            }
            v.site = Some(site);
        }
        v.last = Some((now, b));
    }

    fn ingest_status(&mut self, now: f64, s: StatusLine, site: Option<String>) {
        // Each site's uptime is its own: a restart is one going back.
        let site_key = s.bus.as_ref().map(|b| b.site.clone()).or(site);
        let prev = match &site_key {
            Some(k) => self.site_status.get(k).map(|(_, p)| p),
            None => self.status.as_ref().map(|(_, p)| p),
        };
        if let Some(prev) = prev {
            if s.uptime_s + 0.5 < prev.uptime_s {
                self.restarts += 1;
            } else if s.deadline_misses > prev.deadline_misses {
                self.misses_grew = Some(now);
            }
        }
        for vl in &s.vehicles {
            self.vehicles.entry((vl.sysid, vl.compid)).or_default().link = Some((now, vl.clone()));
        }
        if let Some(k) = site_key {
            if self.site_status.len() < 256 || self.site_status.contains_key(&k) {
                self.site_status.insert(k, (now, s.clone()));
            }
        }
        self.status = Some((now, s));
    }

    fn prune(&mut self, now: f64) {
        let (w, rw, forget) = (self.cfg.window, self.cfg.rate_window, self.cfg.forget_after);
        for v in self.vehicles.values_mut() {
            while v.gains.front().is_some_and(|(t, _)| *t < now - w) {
                v.gains.pop_front();
            }
            while v.commands.front().is_some_and(|t| *t < now - rw) {
                v.commands.pop_front();
            }
            while v.flags.front().is_some_and(|(t, _)| *t < now - rw) {
                v.flags.pop_front();
            }
            while v.history.front().is_some_and(|h| h.t < now - self.cfg.history_window) {
                v.history.pop_front();
            }
        }
        self.vehicles.retain(|_, v| now - v.last_heard() <= forget);
    }

    /// The view at `now`.
    pub fn view(&mut self, now: f64) -> MonitorView {
        self.prune(now);
        let status = self.gs_status(now);
        let live_status = status.is_some();
        let vehicles = self.vehicles.iter().map(|(&key, v)| self.vehicle_view(key, v, now, live_status)).collect::<Vec<_>>();
        let gs = GsView {
            status,
            status_age_s: self.status.as_ref().map(|(t, _)| now - t),
            restarts: self.restarts,
            lines: self.lines,
            bad_lines: self.bad_lines,
            array: self.status.as_ref().and_then(|(_, s)| s.array),
            air: self.status.as_ref().and_then(|(_, s)| s.air),
            sites: self.site_views(now),
        };
        self.update_alerts(now, &gs, &vehicles);
        let mut alerts: Vec<Alert> = self.active.values().map(|(a, _)| a.clone()).collect();
        alerts.sort_by(|a, b| a.raised.total_cmp(&b.raised));
        MonitorView {
            now,
            gs,
            vehicles,
            alerts,
            alerts_cleared: self.alert_log.iter().rev().take(50).cloned().collect(),
        }
    }

    /// The GS header's numbers, if the latest status line is live.
    fn gs_status(&self, now: f64) -> Option<GsStatus> {
        self.status.as_ref().filter(|(t, _)| now - t <= self.cfg.status_stale_after).map(|(_, s)| GsStatus {
            uptime_s: s.uptime_s,
            rates: s.rates,
            deadline_misses: s.deadline_misses,
            publish_errors: s.publish_errors,
            rejections: s.rejections.iter().filter(|(_, n)| **n > 0).map(|(k, n)| (k.clone(), *n)).collect(),
            links: s.links.clone(),
        })
    }

    /// One vehicle's row; its link state only from a live status line.
    fn vehicle_view(&self, (sysid, compid): (u8, u8), v: &VehicleState, now: f64, live_status: bool) -> VehicleView {
        let cfg = &self.cfg;
        let link = v.link.as_ref().filter(|_| live_status).filter(|(t, _)| now - t <= cfg.status_stale_after).map(|(_, l)| l);
        VehicleView {
            sysid,
            compid,
            link: link.map(|l| l.link.clone()),
            silent_ms: link.map(|l| l.silent_ms),
            via: link.map(|l| l.via.clone()).filter(|s| !s.is_empty()),
            seq_lost: link.map(|l| l.seq_lost),
            loss: link.map(|l| l.loss),
            position_per_s: link.map(|l| l.position_per_s),
            attitude_per_s: link.map(|l| l.attitude_per_s),
            beam_age_s: v.last.as_ref().map(|(t, _)| now - t),
            data: v.last.as_ref().filter(|(t, _)| now - t <= cfg.stale_after).map(|(_, b)| beam_view(cfg, v, b, now)),
            gain_history: v.gains.iter().map(|(t, g)| (t - now, *g)).collect(),
            track_restarts: v.track_restarts,
            site: v.site.clone(),
            owner: link.and_then(|l| l.owner.clone()),
            lease_age_ms: link.and_then(|l| l.lease_age_ms),
            trail: trail(&v.history, now),
            pred_enu_m: v.last.as_ref().and_then(|(_, b)| b.pred_enu_m),
            block: v.block.as_ref().filter(|(t, _)| now - t <= cfg.stale_after).map(|(_, d)| d.clone()),
            calibration: link.and_then(|l| l.calibration.clone()),
            flags: link.map(|l| l.flags.clone()).unwrap_or_default(),
        }
    }

    /// Every site heard with a bus part in its status line.
    fn site_views(&self, now: f64) -> Vec<SiteView> {
        self.site_status
            .iter()
            .filter_map(|(name, (t, s))| {
                let b = s.bus.as_ref()?;
                Some(SiteView {
                    site: name.clone(),
                    status_age_s: now - t,
                    live: now - t <= self.cfg.status_stale_after,
                    uptime_s: s.uptime_s,
                    connected: b.connected,
                    serving: b.serving,
                    standby: b.standby,
                    handovers_in: b.counters.handovers_in,
                    handovers_out: b.counters.handovers_out,
                    takeovers: b.counters.takeovers,
                    deadline_misses: s.deadline_misses,
                })
            })
            .collect()
    }

    /// A vehicle's plot samples (oldest first), `None` if unknown.
    pub fn history(&self, sysid: u8, compid: u8) -> Option<Vec<Sample>> {
        self.vehicles.get(&(sysid, compid)).map(|v| v.history.iter().copied().collect())
    }

    /// Raise what is on, clear what has been off for `alert_hold`.
    fn update_alerts(&mut self, now: f64, gs: &GsView, vehicles: &[VehicleView]) {
        let cfg = self.cfg;
        let mut on: Vec<Condition> = Vec::new();
        if gs.status.is_none() && gs.status_age_s.is_some() {
            on.push(("gs-no-data", "critical", None, format!("no status line for {:.0} s", gs.status_age_s.unwrap_or(0.0))));
        }
        if let (Some(t), Some(st)) = (self.misses_grew, &gs.status) {
            if now - t <= 5.0 {
                on.push(("deadline-miss", "warning", None, format!("{} pilot blocks missed their deadline (total)", st.deadline_misses)));
            }
        }
        for v in vehicles {
            let key = Some((v.sysid, v.compid));
            let state = &self.vehicles[&(v.sysid, v.compid)];
            if v.link.as_deref() == Some("lost") {
                on.push(("link-lost", "critical", key, format!("no telemetry for {:.1} s", v.silent_ms.unwrap_or(0) as f64 / 1e3)));
            }
            match &v.data {
                None => {
                    if let Some(age) = v.beam_age_s {
                        on.push(("no-beam", "critical", key, format!("no beam command for {age:.1} s")));
                    }
                }
                Some(d) => {
                    if let Some(age) = d.command.gps_age_ms.filter(|a| *a > cfg.gps_stale_ms) {
                        on.push(("gps-stale", "warning", key, format!("newest GPS fix {:.1} s old", age / 1e3)));
                    }
                    let blocks = state.commands.len().max(1) as f64;
                    let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
                    for (_, f) in &state.flags {
                        *counts.entry(f.as_str()).or_default() += 1;
                    }
                    for (flag, n) in counts {
                        let share = n as f64 / blocks;
                        if share < cfg.flag_share {
                            continue;
                        }
                        let kind = match flag {
                            "blockage" => "beam-blocked",
                            "outside-fov" => "outside-fov",
                            "out-of-time" => "deadline-miss",
                            "fit-failed" | "at-edge" | "inconsistent" | "low-snr" => "beam-lost",
                            _ => continue,
                        };
                        on.push((kind, if kind == "outside-fov" { "warning" } else { "critical" }, key, format!("{flag} on {:.0}% of blocks", share * 100.0)));
                    }
                }
            }
            if let Some((t, from, to)) = &state.handover {
                if now - t <= 10.0 {
                    on.push(("handover", "info", key, format!("{from} → {to}")));
                }
            }
        }
        for (kind, severity, key, detail) in on {
            let entry = self.active.entry((kind, key)).or_insert_with(|| {
                (Alert { kind, severity, sysid: key.map(|k| k.0), compid: key.map(|k| k.1), detail: String::new(), raised: now, cleared: None }, now)
            });
            entry.0.detail = detail;
            entry.1 = now;
        }
        let hold = cfg.alert_hold;
        let cleared: Vec<_> = self.active.iter().filter(|(_, (_, last_on))| now - last_on > hold).map(|(k, _)| *k).collect();
        for k in cleared {
            if let Some((mut a, _)) = self.active.remove(&k) {
                a.cleared = Some(now);
                self.alert_log.push_back(a);
                if self.alert_log.len() > ALERT_LOG {
                    self.alert_log.pop_front();
                }
            }
        }
    }
}

/// One estimated position a second over the last 20 s, oldest first.
fn trail(history: &VecDeque<Sample>, now: f64) -> Vec<[f64; 3]> {
    let mut out: Vec<[f64; 3]> = Vec::new();
    let mut last_t = f64::NEG_INFINITY;
    for h in history.iter().filter(|h| h.t >= now - 20.0) {
        if h.t - last_t >= 1.0 {
            out.push(h.enu_m);
            last_t = h.t;
        }
    }
    if let Some(h) = history.back().filter(|h| h.t >= now - 20.0 && h.t > last_t) {
        out.push(h.enu_m);
    }
    out
}

/// A live vehicle's latest beam command `b` and its short-term rates.
fn beam_view(cfg: &MonitorConfig, v: &VehicleState, b: &BeamCommand, now: f64) -> BeamView {
    let recent: Vec<f64> = v.gains.iter().filter(|(t, _)| *t >= now - cfg.rate_window).map(|(_, g)| *g).collect();
    BeamView {
        command: b.clone(),
        se_eff: b.se_eff_achieved.or(b.se_eff_pred),
        range_m: (b.enu_m[0].powi(2) + b.enu_m[1].powi(2) + b.enu_m[2].powi(2)).sqrt(),
        beam_commands_per_s: v.commands.iter().filter(|t| **t >= now - cfg.rate_window).count() as f64 / cfg.rate_window,
        gain_mean_1s: (!recent.is_empty()).then(|| recent.iter().sum::<f64>() / recent.len() as f64),
    }
}

/// The serving site a line names itself when no source says: a beam
/// command's `site`, or a status line's `"site"` field (a block line's is never used).
fn own_site(parsed: &Line, text: &str) -> Option<String> {
    match parsed {
        Line::Beam(b) => b.site.clone(),
        Line::Status(_) => serde_json::from_str::<serde_json::Value>(text).ok()?.get("site")?.as_str().map(str::to_string),
        Line::Block(_) => None,
    }
}
