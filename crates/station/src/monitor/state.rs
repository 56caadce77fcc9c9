//! The monitor's state: parsed lines in (with their receive time), a view model out.
//! Pure: time is passed in (seconds on any monotonic clock).
use crate::publish::{BeamCommand, Line, LinkLine, Rates, StatusLine, VehicleLine};
use std::collections::{BTreeMap, VecDeque};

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
}

impl Default for MonitorConfig {
    fn default() -> Self {
        MonitorConfig { stale_after: 2.0, status_stale_after: 3.0, window: 10.0, rate_window: 1.0, forget_after: 300.0 }
    }
}

#[derive(Debug, Clone, Default)]
struct VehicleState {
    last: Option<(f64, BeamCommand, Option<f64>)>,
    /// (receive time, gain shown: achieved if reported, else predicted).
    gains: VecDeque<(f64, f64)>,
    /// Receive times of beam commands within the rate window.
    commands: VecDeque<f64>,
    link: Option<(f64, VehicleLine)>,
    /// Times the vehicle's block index went backwards (a GS restart).
    track_restarts: u64,
}

impl VehicleState {
    fn last_heard(&self) -> f64 {
        let a = self.last.as_ref().map_or(f64::NEG_INFINITY, |l| l.0);
        let b = self.link.as_ref().map_or(f64::NEG_INFINITY, |l| l.0);
        a.max(b)
    }
}

/// Everything the monitor has seen.
#[derive(Debug, Clone, Default)]
pub struct MonitorState {
    pub cfg: MonitorConfig,
    vehicles: BTreeMap<(u8, u8), VehicleState>,
    status: Option<(f64, StatusLine)>,
    /// GS restarts seen (status uptime went backwards).
    pub restarts: u64,
    pub lines: u64,
    pub bad_lines: u64,
}

/// One vehicle's row.
#[derive(Debug, Clone, PartialEq)]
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
    /// Gain history for the plot: (seconds before now, ≤ 0; gain).
    pub gain_history: Vec<(f64, f64)>,
    pub track_restarts: u64,
}

/// The latest beam command of a live vehicle, and short-term rates.
#[derive(Debug, Clone, PartialEq)]
pub struct BeamView {
    pub scheme: String,
    pub k: u64,
    pub u: f64,
    pub v: f64,
    /// Steered direction in the array frame, and the estimated position's
    /// compass bearing and elevation (degrees; see `BeamCommand`).
    pub az_array_deg: f64,
    pub el_array_deg: f64,
    pub bearing_deg: f64,
    pub elevation_deg: f64,
    pub gain_pred: Option<f64>,
    /// What the direction rests on (`measured`, `prediction`, `carried`, `fit-failed`,
    /// `at-edge`), if the GS says.
    pub estimate: Option<String>,
    pub gain_achieved: Option<f64>,
    pub se_pred: Option<f64>,
    pub se_achieved: Option<f64>,
    pub pilots: u32,
    /// Measurement rounds, pilot air-time overhead and effective SE
    /// (achieved if known, else predicted), if the GS publishes them.
    pub rounds: Option<u32>,
    pub overhead: Option<f64>,
    pub se_eff: Option<f64>,
    pub iterations: u32,
    pub gps_age_ms: Option<f64>,
    /// Compute time per block, if the GS publishes it (optional field
    /// `compute_us`, not in schema 1's required set).
    pub compute_us: Option<f64>,
    /// The estimated position: ENU metres from the site, its distance from
    /// the site (slant range, m), and WGS84 (altitude m above mean sea level).
    pub enu_m: [f64; 3],
    pub range_m: f64,
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
    /// Beam commands received per second over the rate window (one per
    /// pilot block the GS ran for this vehicle).
    pub beam_commands_per_s: f64,
    /// Mean shown gain over the rate window.
    pub gain_mean_1s: Option<f64>,
}

/// The GS header.
#[derive(Debug, Clone, PartialEq)]
pub struct GsView {
    /// `None` = "no data" (no status line for `status_stale_after`).
    pub status: Option<GsStatus>,
    /// Seconds since the last status line (None: never).
    pub status_age_s: Option<f64>,
    pub restarts: u64,
    pub lines: u64,
    pub bad_lines: u64,
}

#[derive(Debug, Clone, PartialEq)]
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
#[derive(Debug, Clone, PartialEq)]
pub struct MonitorView {
    pub now: f64,
    pub gs: GsView,
    pub vehicles: Vec<VehicleView>,
}

impl MonitorState {
    pub fn new(cfg: MonitorConfig) -> Self {
        MonitorState { cfg, ..Default::default() }
    }

    /// Ingest one received text line (one datagram may hold several).
    pub fn ingest_text(&mut self, now: f64, text: &str) {
        for line in text.lines().filter(|l| !l.trim().is_empty()) {
            match Line::parse(line) {
                Ok(parsed) => {
                    // Optional fields newer than schema 1's struct.
                    let compute = serde_json::from_str::<serde_json::Value>(line).ok().and_then(|v| v.get("compute_us").and_then(|c| c.as_f64()));
                    self.ingest_with(now, parsed, compute);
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
        self.ingest_with(now, line, None);
    }

    fn ingest_with(&mut self, now: f64, line: Line, compute_us: Option<f64>) {
        self.lines += 1;
        match line {
            Line::Beam(b) => {
                let v = self.vehicles.entry((b.sysid, b.compid)).or_default();
                if v.last.as_ref().is_some_and(|(_, l, _)| b.k < l.k) {
                    // Block index went back: a new GS (or tracker) run.
                    v.track_restarts += 1;
                    v.gains.clear();
                    v.commands.clear();
                }
                if let Some(g) = b.gain_achieved.or(b.gain_pred).filter(|g| g.is_finite()) {
                    v.gains.push_back((now, g));
                }
                v.commands.push_back(now);
                v.last = Some((now, b, compute_us));
            }
            Line::Status(s) => {
                if let Some((_, prev)) = &self.status {
                    if s.uptime_s + 0.5 < prev.uptime_s {
                        self.restarts += 1;
                    }
                }
                for vl in &s.vehicles {
                    self.vehicles.entry((vl.sysid, vl.compid)).or_default().link = Some((now, vl.clone()));
                }
                self.status = Some((now, s));
            }
        }
        self.prune(now);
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
        }
        self.vehicles.retain(|_, v| now - v.last_heard() <= forget);
    }

    /// The view at `now`.
    pub fn view(&mut self, now: f64) -> MonitorView {
        self.prune(now);
        let cfg = self.cfg;
        let status_age = self.status.as_ref().map(|(t, _)| now - t);
        let status = self.status.as_ref().filter(|(t, _)| now - t <= cfg.status_stale_after).map(|(_, s)| GsStatus {
            uptime_s: s.uptime_s,
            rates: s.rates,
            deadline_misses: s.deadline_misses,
            publish_errors: s.publish_errors,
            rejections: s.rejections.iter().filter(|(_, n)| **n > 0).map(|(k, n)| (k.clone(), *n)).collect(),
            links: s.links.clone(),
        });
        let live_status = status.is_some();
        let vehicles = self
            .vehicles
            .iter()
            .map(|(&(sysid, compid), v)| {
                let beam_age_s = v.last.as_ref().map(|(t, _, _)| now - t);
                let data = v.last.as_ref().filter(|(t, _, _)| now - t <= cfg.stale_after).map(|(_, b, compute)| {
                    let recent: Vec<f64> = v.gains.iter().filter(|(t, _)| *t >= now - cfg.rate_window).map(|(_, g)| *g).collect();
                    BeamView {
                        scheme: b.scheme.clone(),
                        k: b.k,
                        u: b.u,
                        v: b.v,
                        az_array_deg: b.az_array_deg,
                        el_array_deg: b.el_array_deg,
                        bearing_deg: b.bearing_deg,
                        elevation_deg: b.elevation_deg,
                        gain_pred: b.gain_pred,
                        estimate: b.estimate.clone(),
                        gain_achieved: b.gain_achieved,
                        se_pred: b.se_pred,
                        se_achieved: b.se_achieved,
                        pilots: b.pilots,
                        rounds: b.rounds,
                        overhead: b.overhead,
                        se_eff: b.se_eff_achieved.or(b.se_eff_pred),
                        iterations: b.iterations,
                        gps_age_ms: b.gps_age_ms,
                        compute_us: *compute,
                        enu_m: b.enu_m,
                        range_m: (b.enu_m[0].powi(2) + b.enu_m[1].powi(2) + b.enu_m[2].powi(2)).sqrt(),
                        lat_deg: b.lat_deg,
                        lon_deg: b.lon_deg,
                        alt_m: b.alt_m,
                        beam_commands_per_s: v.commands.iter().filter(|t| **t >= now - cfg.rate_window).count() as f64 / cfg.rate_window,
                        gain_mean_1s: (!recent.is_empty()).then(|| recent.iter().sum::<f64>() / recent.len() as f64),
                    }
                });
                // Link state only from a live status line.
                let link = v.link.as_ref().filter(|_| live_status).filter(|(t, _)| now - t <= cfg.status_stale_after);
                VehicleView {
                    sysid,
                    compid,
                    link: link.map(|(_, l)| l.link.clone()),
                    silent_ms: link.map(|(_, l)| l.silent_ms),
                    via: link.map(|(_, l)| l.via.clone()).filter(|s| !s.is_empty()),
                    seq_lost: link.map(|(_, l)| l.seq_lost),
                    loss: link.map(|(_, l)| l.loss),
                    position_per_s: link.map(|(_, l)| l.position_per_s),
                    attitude_per_s: link.map(|(_, l)| l.attitude_per_s),
                    beam_age_s,
                    data,
                    gain_history: v.gains.iter().map(|(t, g)| (t - now, *g)).collect(),
                    track_restarts: v.track_restarts,
                }
            })
            .collect();
        MonitorView {
            now,
            gs: GsView { status, status_age_s: status_age, restarts: self.restarts, lines: self.lines, bad_lines: self.bad_lines },
            vehicles,
        }
    }
}
