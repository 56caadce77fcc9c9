//! `uavbeam gs`: the ground-station service — MAVLink in, beam steering
//! commands out, every pilot period, for any number of vehicles.
//!
//! [`run`] takes its sockets and a shutdown future (the mini-redis shape), so
//! tests drive it on ephemeral loopback ports and the binary on SIGINT/SIGTERM.
//! Inside: the link task (owns the MAVLink socket, records the tlog) emits
//! typed events; the router maps vehicle clocks to the service clock,
//! converts telemetry to the site's ENU frame and hands it to the worker
//! owning the vehicle; workers run the tracker every T_p against the
//! vehicle's front end; their reports become beam commands and, once per
//! status period, a status line.
use crate::frontend::emulator::Emulator;
use crate::frontend::udp::UdpFrontEnd;
use crate::frontend::FrontEnd;
use crate::frames::az_el_deg;
use crate::geodesy::{ned_to_enu, Geodetic, LocalFrame};
use crate::link::task::{self as link_task, LinkTaskOptions};
use crate::link::{LinkConfig, LinkEvent, TelemetryData, VehicleKey};
use crate::metrics::ErrorStats;
use crate::publish::{BeamCommand, Publisher, StatusBuilder, Totals, SCHEMA_VERSION};
use crate::tlog::unix_time_us;
use crate::tracker::{PositionFix, TrackerParams};
use anyhow::Context;
use nalgebra::Vector3;
use serde::Serialize;
use std::collections::{BTreeMap, HashMap};
use std::future::Future;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};
use tokio::net::UdpSocket;

pub mod clock;
pub mod ingest_bench;
pub mod router;
pub mod sim_frontend;
pub mod worker;

pub use router::Router;

use clock::VehicleClock;
use worker::{FrontEndFactory, WorkerConfig, WorkerMsg, WorkerReport};

/// Which front end drives the array.
#[derive(Debug, Clone)]
pub enum FrontEndSpec {
    /// The emulator in process, fed by SIM_STATE on the `truth` socket.
    Sim { snr_db: f64, seed: u64 },
    /// A front-end process at `addr`.
    Udp { addr: SocketAddr, timeout: Duration },
}

/// Everything the service needs, validated (built from `config::Config`).
#[derive(Debug, Clone)]
pub struct ServiceOptions {
    pub site: Geodetic,
    pub tracker: TrackerParams,
    pub scheme: String,
    pub pilot_period: Duration,
    pub link: LinkConfig,
    pub tlog: Option<PathBuf>,
    pub frontend: FrontEndSpec,
    pub publish_targets: Vec<SocketAddr>,
    pub stdout: bool,
    pub status_period: Duration,
    /// Tracker worker threads (default: the machine's cores).
    pub workers: usize,
}

/// The sockets the service runs on (bound by the caller, so tests can use
/// port 0 and read the ports back).
pub struct Sockets {
    pub mavlink: UdpSocket,
    /// Truth channel for `FrontEndSpec::Sim`.
    pub truth: Option<UdpSocket>,
}

/// Per-vehicle results, for the operator summary at the end.
#[derive(Debug, Clone, Serialize)]
pub struct VehicleSummary {
    pub sysid: u8,
    pub compid: u8,
    pub scheme: String,
    pub blocks: u64,
    pub gain_mean: f64,
    pub gain_p5: f64,
    pub se_mean: f64,
    pub pilots_mean: f64,
    pub iterations_mean: f64,
    pub compute_us_median: f64,
    pub compute_us_p99: f64,
    pub deadline_misses: u64,
    pub blocks_skipped: u64,
    pub msgs_in: u64,
    pub msgs_rejected: u64,
}

/// What a run ends with.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub uptime_s: f64,
    /// Vehicles forgotten during the run (the latest `MAX_FINISHED_SUMMARIES`),
    /// then the vehicles still known at the end.
    pub vehicles: Vec<VehicleSummary>,
    /// Forgotten vehicles whose summary was dropped to bound memory.
    pub vehicles_summary_dropped: u64,
    pub deadline_misses: u64,
    pub frames_in: u64,
    pub frames_rejected: u64,
    pub tlog_frames: u64,
    /// Failed tlog writes/flushes (e.g. disk full): frames may be missing.
    pub tlog_errors: u64,
    pub lines_published: u64,
}

struct VehicleStats {
    scheme: String,
    gain: ErrorStats,
    se: ErrorStats,
    pilots: ErrorStats,
    iterations: ErrorStats,
    compute_us: ErrorStats,
    blocks: u64,
    misses: u64,
    skipped: u64,
    msgs_in: u64,
    rejected: u64,
    /// Last telemetry or rejection for this vehicle (for reconciliation).
    touched: Instant,
}

/// Summaries of forgotten (evicted) vehicles kept for the final summary; older
/// ones are dropped (and counted) so memory stays bounded however many
/// vehicles come and go.
pub const MAX_FINISHED_SUMMARIES: usize = 256;

impl VehicleStats {
    fn summary(self, key: VehicleKey, default_scheme: &str) -> VehicleSummary {
        VehicleSummary {
            sysid: key.sysid,
            compid: key.compid,
            scheme: if self.scheme.is_empty() { default_scheme.to_string() } else { self.scheme },
            blocks: self.blocks,
            gain_mean: self.gain.mean(),
            gain_p5: self.gain.percentile(5.0).unwrap_or(f64::NAN),
            se_mean: self.se.mean(),
            pilots_mean: self.pilots.mean(),
            iterations_mean: self.iterations.mean(),
            compute_us_median: self.compute_us.percentile(50.0).unwrap_or(f64::NAN),
            compute_us_p99: self.compute_us.percentile(99.0).unwrap_or(f64::NAN),
            deadline_misses: self.misses,
            blocks_skipped: self.skipped,
            msgs_in: self.msgs_in,
            msgs_rejected: self.rejected,
        }
    }
}

/// Samples kept per vehicle for the summary's percentiles: a reservoir, so a
/// vehicle tracked for days costs the same memory as one tracked for a minute.
const SUMMARY_SAMPLES: usize = 8192;

impl Default for VehicleStats {
    /// Gains and compute times keep samples (for percentiles), capped.
    fn default() -> Self {
        VehicleStats {
            scheme: String::new(),
            gain: ErrorStats::bounded(SUMMARY_SAMPLES),
            se: ErrorStats::new(),
            pilots: ErrorStats::new(),
            iterations: ErrorStats::new(),
            compute_us: ErrorStats::bounded(SUMMARY_SAMPLES),
            blocks: 0,
            misses: 0,
            skipped: 0,
            msgs_in: 0,
            rejected: 0,
            touched: Instant::now(),
        }
    }
}

/// Run the ground station until `shutdown` completes.
pub async fn run(opts: ServiceOptions, sockets: Sockets, shutdown: impl Future<Output = ()>) -> anyhow::Result<Summary> {
    let epoch = Instant::now();
    let epoch_unix_us = unix_time_us();
    let site = LocalFrame::new(opts.site).map_err(|e| anyhow::anyhow!("site: {e}"))?;

    // Front ends, one per vehicle, made on first contact.
    let mut truth_task = None;
    let factory: FrontEndFactory = match opts.frontend.clone() {
        FrontEndSpec::Sim { snr_db, seed } => {
            let p = &opts.tracker;
            let emu = Emulator::new(opts.site, p.mount, p.upa, p.nu, snr_db, seed).map_err(|e| anyhow::anyhow!(e))?;
            let emu = Arc::new(std::sync::RwLock::new(emu));
            let truth = sockets.truth.context("the sim front end needs a truth socket")?;
            tracing::info!(addr = ?truth.local_addr().ok(), "in-process front-end emulator: truth channel listening");
            truth_task = Some(tokio::spawn(sim_frontend::truth_listener(truth, emu.clone(), epoch)));
            Arc::new(move |key: VehicleKey| {
                Ok(Box::new(sim_frontend::EmulatorFrontEnd::new(emu.clone(), key.sysid, epoch, seed)) as Box<dyn FrontEnd + Send>)
            })
        }
        FrontEndSpec::Udp { addr, timeout } => Arc::new(move |key: VehicleKey| {
            let fe = UdpFrontEnd::connect(addr, key, timeout, epoch, epoch_unix_us).with_context(|| format!("front end {addr}"))?;
            Ok(Box::new(fe) as Box<dyn FrontEnd + Send>)
        }),
    };

    let link_opts = LinkTaskOptions { tlog: opts.tlog.clone(), ..LinkTaskOptions::default() };
    let (link, mut events) = link_task::spawn_on(sockets.mavlink, opts.link.clone(), link_opts)?;

    let (report_tx, mut reports) = tokio::sync::mpsc::unbounded_channel();
    let n_workers = opts.workers.max(1);
    let mut workers = Vec::with_capacity(n_workers);
    for i in 0..n_workers {
        let (tx, rx) = std::sync::mpsc::channel();
        let cfg = WorkerConfig {
            tracker: opts.tracker.clone(),
            scheme: opts.scheme.clone(),
            pilot_period: opts.pilot_period,
            epoch,
            factory: factory.clone(),
        };
        let out = report_tx.clone();
        let join = std::thread::Builder::new()
            .name(format!("tracker-{i}"))
            .spawn(move || worker::run(cfg, rx, out))
            .context("cannot start a tracker worker thread")?;
        workers.push((tx, join));
    }
    drop(report_tx);

    let mut publisher = Publisher::new();
    for t in &opts.publish_targets {
        publisher.add(Box::new(crate::publish::UdpSink::new(*t).with_context(|| format!("publish target {t}"))?));
    }
    if opts.stdout {
        publisher.add(Box::new(crate::publish::StdoutSink));
    }

    let mut clocks: HashMap<VehicleKey, VehicleClock> = HashMap::new();
    let mut finished: std::collections::VecDeque<VehicleSummary> = std::collections::VecDeque::new();
    let mut summaries_dropped = 0u64;
    let mut stats: BTreeMap<VehicleKey, VehicleStats> = BTreeMap::new();
    let mut status = StatusBuilder::default();
    let mut status_timer = tokio::time::interval(opts.status_period);
    status_timer.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let (mut blocks_total, mut beams_total, mut misses_total) = (0u64, 0u64, 0u64);
    let mut router = Router::new(n_workers);

    tokio::pin!(shutdown);
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            ev = events.recv() => {
                let Some(ev) = ev else { tracing::error!("link task ended"); break };
                let rx = epoch.elapsed().as_secs_f64();
                let msg = match ev {
                    LinkEvent::Telemetry { vehicle, data, .. } => {
                        let st = stats.entry(vehicle).or_default();
                        st.msgs_in += 1;
                        st.touched = Instant::now();
                        let t = clocks.entry(vehicle).or_default().map(data.time_boot_ms(), rx);
                        match data {
                            TelemetryData::Position(p) => match position_fix(&site, &p, t) {
                                Some(fix) => Some(WorkerMsg::Fix(vehicle, fix)),
                                None => {
                                    stats.entry(vehicle).or_default().rejected += 1;
                                    None
                                }
                            },
                            TelemetryData::Attitude(a) => Some(WorkerMsg::Attitude(vehicle, t, [a.roll_rad, a.pitch_rad, a.yaw_rad])),
                        }
                    }
                    LinkEvent::VehicleNew { vehicle, addr } => {
                        tracing::info!(%vehicle, %addr, "new vehicle");
                        None
                    }
                    LinkEvent::VehicleRebooted { vehicle } => {
                        tracing::warn!(%vehicle, "vehicle rebooted: new time base, track kept");
                        clocks.entry(vehicle).or_default().reset();
                        Some(WorkerMsg::Rebooted(vehicle))
                    }
                    LinkEvent::LinkLost { vehicle, silent_for } => {
                        tracing::warn!(%vehicle, silent_ms = silent_for.as_millis() as u64, "telemetry link lost: track coasting, search widened");
                        Some(WorkerMsg::LinkLost(vehicle))
                    }
                    LinkEvent::LinkRestored { vehicle, silent_for } => {
                        tracing::info!(%vehicle, silent_ms = silent_for.as_millis() as u64, "telemetry link restored");
                        Some(WorkerMsg::LinkRestored(vehicle))
                    }
                    LinkEvent::VehicleEvicted { vehicle } => {
                        clocks.remove(&vehicle);
                        if let Some(st) = stats.remove(&vehicle) {
                            finish(&mut finished, &mut summaries_dropped, st.summary(vehicle, &opts.scheme));
                        }
                        Some(WorkerMsg::Evicted(vehicle))
                    }
                    LinkEvent::Rejected { vehicle: Some(v), .. } => {
                        let st = stats.entry(v).or_default();
                        st.rejected += 1;
                        st.touched = Instant::now();
                        None
                    }
                    _ => None,
                };
                if let Some(msg) = msg {
                    let key = match &msg {
                        WorkerMsg::Fix(k, _) | WorkerMsg::Attitude(k, _, _) | WorkerMsg::Rebooted(k)
                        | WorkerMsg::LinkLost(k) | WorkerMsg::LinkRestored(k) | WorkerMsg::Evicted(k) => *k,
                    };
                    // An eviction goes to the vehicle's worker, if it has one.
                    let w = match msg {
                        WorkerMsg::Evicted(_) => router.release(key),
                        _ => Some(router.route(key)),
                    };
                    if let Some(w) = w {
                        if workers[w].0.send(msg).is_err() {
                            anyhow::bail!("tracker worker {w} stopped");
                        }
                    }
                }
            }
            rep = reports.recv() => {
                let Some(rep) = rep else { break };
                match rep {
                    WorkerReport::Block { key, report, compute, missed } => {
                        blocks_total += 1;
                        beams_total += report.pilots as u64;
                        let s = stats.entry(key).or_default();
                        s.scheme = report.scheme.to_string();
                        s.blocks += 1;
                        if missed {
                            s.misses += 1;
                            misses_total += 1;
                        }
                        s.pilots.push(report.pilots as f64);
                        s.iterations.push(report.iterations as f64);
                        s.compute_us.push(compute.as_secs_f64() * 1e6);
                        if let Some(ack) = report.ack {
                            if let Some(g) = ack.gain_achieved { s.gain.push(g); }
                            if let Some(se) = ack.se_achieved { s.se.push(se); }
                        }
                        let cmd = beam_command(&site, key, &report, epoch_unix_us, Some(compute));
                        publisher.beam(cmd);
                    }
                    WorkerReport::Missed { key, slots } => {
                        stats.entry(key).or_default().misses += slots;
                        misses_total += slots;
                    }
                    WorkerReport::Skipped { key, reason } => {
                        tracing::debug!(%key, %reason, "block skipped");
                        stats.entry(key).or_default().skipped += 1;
                    }
                    WorkerReport::FrontEndUnavailable { key, reason } => {
                        tracing::error!(%key, %reason, "no front end for vehicle");
                    }
                }
            }
            _ = status_timer.tick() => {
                let snap = link.snapshot();
                // Vehicles the link forgot whose eviction event never arrived
                // (dropped from a full event channel): free their state too.
                let known: std::collections::HashSet<(u8, u8)> = snap.vehicles.iter().map(|v| (v.sysid, v.compid)).collect();
                let gone: Vec<VehicleKey> = stats
                    .iter()
                    .filter(|(k, st)| !known.contains(&(k.sysid, k.compid)) && st.touched.elapsed() > RECONCILE_AFTER)
                    .map(|(k, _)| *k)
                    .collect();
                for key in gone {
                    clocks.remove(&key);
                    if let Some(st) = stats.remove(&key) {
                        finish(&mut finished, &mut summaries_dropped, st.summary(key, &opts.scheme));
                    }
                    if let Some(w) = router.release(key) {
                        let _ = workers[w].0.send(WorkerMsg::Evicted(key));
                    }
                }
                let now = epoch.elapsed();
                let totals = Totals::from_link(&snap.counters, blocks_total, beams_total);
                let errors = publisher.errors();
                let line = status.build(now, unix_time_us(), now, &snap.counters, &snap.vehicles, totals, misses_total, errors);
                publisher.status(line);
            }
        }
    }

    // Orderly stop: workers first (no more reports), then the link (flushes the tlog).
    for (tx, join) in workers {
        drop(tx);
        let _ = join.join();
    }
    while let Ok(rep) = reports.try_recv() {
        if let WorkerReport::Block { key, report, compute, .. } = rep {
            publisher.beam(beam_command(&site, key, &report, epoch_unix_us, Some(compute)));
        }
    }
    if let Some(t) = truth_task {
        t.abort();
    }
    let snap = link.stop().await?;
    // Vehicles the link has already forgotten (their eviction events may
    // still have been in flight) are finished ones: they go through the same
    // bounded list, so the summary stays ≤ max_vehicles + MAX_FINISHED_SUMMARIES.
    let live: std::collections::HashSet<(u8, u8)> = snap.vehicles.iter().map(|v| (v.sysid, v.compid)).collect();
    let (current, gone): (Vec<_>, Vec<_>) = stats.into_iter().partition(|(k, _)| live.contains(&(k.sysid, k.compid)));
    for (k, st) in gone {
        finish(&mut finished, &mut summaries_dropped, st.summary(k, &opts.scheme));
    }
    let mut vehicles: Vec<VehicleSummary> = finished.into_iter().collect();
    vehicles.extend(current.into_iter().map(|(k, st)| st.summary(k, &opts.scheme)));
    Ok(Summary {
        uptime_s: epoch.elapsed().as_secs_f64(),
        vehicles,
        vehicles_summary_dropped: summaries_dropped,
        deadline_misses: misses_total,
        frames_in: snap.counters.frames,
        frames_rejected: snap.counters.rejected_total(),
        tlog_frames: snap.tlog_frames,
        tlog_errors: snap.tlog_errors,
        lines_published: publisher.lines(),
    })
}

/// A vehicle missing from the link's table and silent for this long is
/// treated as evicted even if its eviction event was lost.
const RECONCILE_AFTER: Duration = Duration::from_secs(2);

fn finish(finished: &mut std::collections::VecDeque<VehicleSummary>, dropped: &mut u64, s: VehicleSummary) {
    if finished.len() >= MAX_FINISHED_SUMMARIES {
        finished.pop_front();
        *dropped += 1;
    }
    finished.push_back(s);
}

/// GLOBAL_POSITION_INT (validated, SI) → a fix in the site's ENU frame.
pub fn position_fix(site: &LocalFrame, p: &crate::link::Position, t: f64) -> Option<PositionFix> {
    let g = Geodetic::new(p.lat_deg, p.lon_deg, p.alt_msl_m).ok()?;
    let pos_enu = site.try_to_enu(&g).ok()?;
    // NED in the vehicle's local level frame → ENU there → the site's ENU.
    let v_local = ned_to_enu(&Vector3::new(p.vel_ned_mps[0], p.vel_ned_mps[1], p.vel_ned_mps[2]));
    let vel_enu = site.local_to_site_rotation(&pos_enu) * v_local;
    Some(PositionFix { t, pos_enu, vel_enu })
}

/// A block report as the published beam command.
pub fn beam_command(site: &LocalFrame, key: VehicleKey, r: &crate::tracker::BlockReport, epoch_unix_us: u64, compute: Option<Duration>) -> BeamCommand {
    let pos = Vector3::new(r.pos_enu[0], r.pos_enu[1], r.pos_enu[2]);
    let geo = site.to_geodetic(&pos);
    let (az_deg, el_deg) = az_el_deg(&pos).unwrap_or((f64::NAN, f64::NAN));
    BeamCommand {
        schema: SCHEMA_VERSION,
        t_us: epoch_unix_us + (r.t * 1e6).max(0.0) as u64,
        sysid: key.sysid,
        compid: key.compid,
        k: r.k,
        scheme: r.scheme.to_string(),
        u: r.uv[0],
        v: r.uv[1],
        az_deg,
        el_deg,
        phase_codes: r.phase_codes.iter().map(|&c| c as u16).collect(),
        pilots: r.pilots as u32,
        iterations: r.iterations as u32,
        gain_pred: Some(r.gain_pred),
        se_pred: Some(r.se_pred),
        gps_age_ms: r.gps_age.map(|a| a * 1e3),
        enu_m: r.pos_enu,
        lat_deg: geo.lat_deg,
        lon_deg: geo.lon_deg,
        alt_m: geo.alt_m,
        gain_achieved: r.ack.and_then(|a| a.gain_achieved),
        se_achieved: r.ack.and_then(|a| a.se_achieved),
        compute_us: compute.map(|c| c.as_secs_f64() * 1e6),
    }
}

impl ServiceOptions {
    /// Build the service's options from the validated configuration
    /// (resolving addresses and reading the signing key, if any).
    pub fn from_config(cfg: &crate::config::Config) -> anyhow::Result<Self> {
        use crate::array::Upa;
        use crate::config::FrontendKind;
        use crate::frames::ArrayMount;
        use crate::gpr::Bounds;
        use crate::schemes::SchemeParams;
        let site = Geodetic::new(cfg.site.lat_deg, cfg.site.lon_deg, cfg.site.alt_m).map_err(|e| anyhow::anyhow!("site: {e}"))?;
        let g = &cfg.gpr;
        let sq = |b: crate::config::Bounds| (b.lo * b.lo, b.hi * b.hi);
        let scheme = SchemeParams {
            bits: cfg.array.phase_bits,
            eta: cfg.tracker.eta,
            epsilon: cfg.tracker.epsilon,
            max_iterations: cfg.tracker.max_iterations as usize,
            gp_bounds: Bounds {
                signal_var: sq(g.sigma_s),
                length: [(g.length_u.lo, g.length_u.hi), (g.length_v.lo, g.length_v.hi)],
                noise_var: sq(g.sigma_n),
            },
            gp_target: g.target,
            ..SchemeParams::default()
        };
        let tracker = TrackerParams {
            upa: Upa::new(cfg.array.nx, cfg.array.ny),
            nu: cfg.uav.nu,
            mount: ArrayMount { yaw_deg: cfg.array.yaw_deg, tilt_deg: cfg.array.tilt_deg },
            scheme,
            predictor: cfg.tracker.predictor,
            nominal_snr_db: cfg.frontend.snr_db,
            ..TrackerParams::default()
        };
        let frontend = match &cfg.frontend.kind {
            FrontendKind::Sim => FrontEndSpec::Sim { snr_db: cfg.frontend.snr_db, seed: cfg.frontend.seed },
            FrontendKind::Udp(hp) => FrontEndSpec::Udp {
                addr: hp.resolve().with_context(|| format!("frontend address {hp:?}"))?,
                timeout: cfg.frontend.timeout,
            },
        };
        let publish_targets = cfg
            .publish
            .targets
            .iter()
            .map(|hp| hp.resolve().with_context(|| format!("publish target {hp:?}")))
            .collect::<anyhow::Result<_>>()?;
        Ok(ServiceOptions {
            site,
            tracker,
            scheme: cfg.tracker.scheme.as_str().to_string(),
            pilot_period: cfg.tracker.pilot_period,
            link: cfg.mavlink.link_config().context("mavlink signing key")?,
            tlog: cfg.mavlink.tlog.clone(),
            frontend,
            publish_targets,
            stdout: cfg.publish.stdout,
            status_period: cfg.publish.status_period,
            workers: std::thread::available_parallelism().map_or(2, |n| n.get()),
        })
    }
}

/// Bind the sockets the configuration names.
pub async fn bind_sockets(cfg: &crate::config::Config) -> anyhow::Result<Sockets> {
    let listen = cfg.mavlink.listen.resolve().context("mavlink.listen")?;
    let mavlink = UdpSocket::bind(listen).await.with_context(|| format!("cannot bind MAVLink socket {listen}"))?;
    let truth = match cfg.frontend.kind {
        crate::config::FrontendKind::Sim => {
            let a = cfg.frontend.truth.resolve().context("frontend.truth")?;
            Some(UdpSocket::bind(a).await.with_context(|| format!("cannot bind truth socket {a}"))?)
        }
        _ => None,
    };
    Ok(Sockets { mavlink, truth })
}

/// Resolves on SIGINT or SIGTERM.
pub async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => tracing::info!("SIGINT: shutting down"),
        _ = term => tracing::info!("SIGTERM: shutting down"),
    }
}
