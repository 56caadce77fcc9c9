//! `uavbeam-sim demo`: simulated vehicle(s), the front-end emulator and the `uavbeam gs` service in one process over loopback, a live view, and a summary per vehicle at the end — the first thing a new user runs.
//!
//! Everything talks over real UDP sockets exactly as separate processes
//! would: vehicles → GS (MAVLink telemetry), vehicles → emulator (SIM_STATE
//! truth), GS → emulator (pilots, in process), GS → subscribers (beam
//! commands, which the live view reads like any operator tool).
use crate::fleet::{spawn_vehicles, VehicleOptions};
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::Write;
use std::net::{Ipv4Addr, SocketAddr};
use std::time::{Duration, Instant};
use tokio::net::UdpSocket;
use uavbeam_core::geodesy::Geodetic;
use uavbeam_station::config::{Config, HostPort, Site};
use uavbeam_station::publish::{BeamCommand, Line};
use uavbeam_station::service::{self, FrontEndSpec, ServiceOptions, Sockets, VehicleSummary};

/// Options of the demo (the paper's poor-accuracy case by default).
#[derive(Debug, Clone)]
pub struct DemoOptions {
    pub seconds: f64,
    pub vehicles: u8,
    pub scheme: String,
    pub seed: u64,
    /// GPS σ per horizontal axis (m).
    pub gps_sigma: f64,
    /// On-board EGI position σ (m) and attitude σ (deg).
    pub egi_sigma: f64,
    pub att_sigma_deg: f64,
    pub snr_db: f64,
    /// Print the live view (stderr).
    pub live: bool,
    /// Also publish beam commands here (e.g. to `uavbeam monitor`).
    pub publish: Vec<std::net::SocketAddr>,
    /// What the vehicles fly (default: the loiter inside coverage).
    pub pattern: uavbeam_core::mission::PatternKind,
    /// The world's departures from the GS's model (SPEC §9): the vehicles
    /// apply the GPS/latency/manoeuvre ones, the emulator the RF ones.
    pub impairments: uavbeam_core::impairments::Impairments,
    /// RF chains of the array (1: analog).
    pub rf_chains: usize,
}

impl Default for DemoOptions {
    fn default() -> Self {
        DemoOptions {
            seconds: 20.0,
            vehicles: 1,
            scheme: "flank-track".into(),
            seed: 1,
            gps_sigma: 5.0,
            egi_sigma: 5.0,
            att_sigma_deg: 0.05,
            snr_db: 10.0,
            live: true,
            publish: Vec::new(),
            pattern: uavbeam_core::mission::PatternKind::default(),
            impairments: Default::default(),
            rf_chains: 1,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct DemoSummary {
    /// The service's own per-vehicle summaries (the `--json` object's rows).
    pub vehicles: Vec<VehicleSummary>,
    pub seconds: f64,
    pub gps_sigma_m: f64,
    pub snr_db: f64,
    /// The world the demo flew (its truth, for the calibration table).
    #[serde(skip)]
    pub impairments: uavbeam_core::impairments::Impairments,
}

impl DemoOptions {
    /// One site's service: `base` (the built-in config's) with the demo's
    /// scheme, a simulated front end seeded `fe_seed`, the tracker told the
    /// demo's SNR and GPS σ, nothing on stdout, beam commands to `view` and
    /// every `--publish` target.
    pub fn service(&self, base: &ServiceOptions, fe_seed: u64, view: SocketAddr) -> ServiceOptions {
        let mut opts = base.clone();
        opts.scheme = self.scheme.clone();
        opts.frontend = FrontEndSpec { impairments: self.impairments.clone(), ..FrontEndSpec::sim(self.snr_db, fe_seed) };
        opts.tracker.nominal_snr_db = self.snr_db;
        opts.tracker.gps_sigma_h = self.gps_sigma;
        opts.frame.rf_chains = self.rf_chains;
        opts.stdout = false;
        opts.publish_targets = vec![view];
        opts.publish_targets.extend(self.publish.iter().copied());
        opts
    }

    /// The demo's vehicles on loopback: telemetry to `gcs`, truth to
    /// `truth`, flying near `site` with the demo's count, seed, sensor
    /// errors and mission pattern.
    pub fn vehicles(&self, gcs: SocketAddr, truth: SocketAddr, site: Geodetic) -> anyhow::Result<VehicleOptions> {
        let mut v = VehicleOptions::new(host_port(gcs)?, Site { lat_deg: site.lat_deg, lon_deg: site.lon_deg, alt_m: site.alt_m });
        v.truth = Some(host_port(truth)?);
        v.vehicles = self.vehicles.max(1);
        v.seed = self.seed;
        v.bind_ip = Some(Ipv4Addr::LOCALHOST.into());
        v.params.gps.sigma_h_m = self.gps_sigma;
        v.params.egi.sigma_pos_h_m = self.egi_sigma;
        v.params.egi.sigma_att_deg = self.att_sigma_deg;
        v.params.mission.pattern = self.pattern;
        v.params.impairments = self.impairments.clone();
        Ok(v)
    }
}

/// A bound socket's address as the vehicles' option type.
pub fn host_port(a: SocketAddr) -> anyhow::Result<HostPort> {
    HostPort::parse(&a.to_string()).map_err(anyhow::Error::msg)
}

/// Read the beam commands published to `view` for `seconds`: `on_beam` for
/// each, `each_second` once a second (with the seconds since the start),
/// both on the caller's `state`.
pub async fn watch_beams<S>(view: &UdpSocket, seconds: f64, state: &mut S, on_beam: impl Fn(&mut S, BeamCommand), each_second: impl Fn(&mut S, f64)) {
    let t0 = Instant::now();
    let end = t0 + Duration::from_secs_f64(seconds);
    let mut buf = vec![0u8; 65536];
    let mut next_print = t0 + Duration::from_secs(1);
    while Instant::now() < end {
        let wait = next_print.min(end).saturating_duration_since(Instant::now());
        if let Ok(Ok(n)) = tokio::time::timeout(wait, view.recv(&mut buf)).await {
            for line in String::from_utf8_lossy(&buf[..n]).lines() {
                if let Ok(Line::Beam(b)) = Line::parse(line) {
                    on_beam(state, b);
                }
            }
        }
        if Instant::now() >= next_print {
            each_second(state, t0.elapsed().as_secs_f64());
            next_print += Duration::from_secs(1);
        }
    }
}

/// One vehicle's beam commands over the last second, for the live view.
#[derive(Debug, Default)]
struct Window {
    gain_sum: f64,
    gains: u64,
    pilots: u64,
    iterations: u64,
    last_k: u64,
}

/// The live view: one line per vehicle per second from the published stream.
async fn live_view(o: &DemoOptions, view: &UdpSocket) {
    let on_beam = |window: &mut BTreeMap<u8, Window>, b: BeamCommand| {
        let e = window.entry(b.sysid).or_default();
        if let Some(g) = b.gain_achieved {
            e.gain_sum += g;
            e.gains += 1;
        }
        e.pilots += b.pilots as u64;
        e.iterations += b.iterations as u64;
        e.last_k = b.k;
    };
    let each_second = |window: &mut BTreeMap<u8, Window>, t: f64| {
        if o.live {
            let mut err = std::io::stderr().lock();
            for (sysid, w) in window.iter() {
                let n1 = w.gains.max(1) as f64;
                let _ = writeln!(err, "  t={t:>5.1}s  vehicle {sysid:>3}  block {:>6}  gain {:.4}  pilots/block {:>6.1}  iterations {:>5.1}  ({} blocks/s)", w.last_k, w.gain_sum / n1, w.pilots as f64 / n1, w.iterations as f64 / n1, w.gains);
            }
            if window.is_empty() {
                let _ = writeln!(err, "  t={t:>5.1}s  waiting for telemetry…");
            }
        }
        window.clear();
    };
    watch_beams(view, o.seconds, &mut BTreeMap::new(), on_beam, each_second).await;
}

/// Run the demo and return its summary.
pub async fn run_demo(o: DemoOptions) -> anyhow::Result<DemoSummary> {
    let cfg = Config::from_sources(None)?;
    let base = ServiceOptions::from_config(&cfg)?;
    if uavbeam_core::schemes::build(&o.scheme, &base.tracker.scheme).is_err() {
        anyhow::bail!("unknown scheme {:?} (expected one of: {})", o.scheme, uavbeam_core::schemes::names().collect::<Vec<_>>().join(", "));
    }
    let mavlink = UdpSocket::bind("127.0.0.1:0").await?;
    let truth = UdpSocket::bind("127.0.0.1:0").await?;
    let view = UdpSocket::bind("127.0.0.1:0").await?;
    let (gs_addr, truth_addr) = (mavlink.local_addr()?, truth.local_addr()?);
    let opts = o.service(&base, o.seed, view.local_addr()?);
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let gs = tokio::spawn(service::run(opts, Sockets { mavlink, truth: Some(truth), metrics: None }, async {
        let _ = stop_rx.await;
    }));
    let fleet = spawn_vehicles(o.vehicles(gs_addr, truth_addr, base.site)?).await?;
    if o.live {
        eprintln!("demo: {} vehicle(s), scheme {}, σ_G = {} m, SNR {} dB, {} s (GS on {gs_addr}, truth on {truth_addr})", o.vehicles.max(1), o.scheme, o.gps_sigma, o.snr_db, o.seconds);
    }
    live_view(&o, &view).await;
    fleet.stop().await?;
    let _ = stop_tx.send(());
    let summary = gs.await??;
    Ok(DemoSummary { vehicles: summary.vehicles, seconds: o.seconds, gps_sigma_m: o.gps_sigma, snr_db: o.snr_db, impairments: o.impairments.clone() })
}

/// The summary table's columns (their meanings: `uavbeam_core::legend`, as replay's).
pub const COLUMNS: [&str; 14] = ["sysid", "scheme", "gain_mean", "gain_p5", "se_mean", "se_eff", "share", "throughput", "pilots/block", "rounds/block", "overhead", "misses", "msgs_in", "rejected"];

/// The summary as a table, its legend last.
pub fn summary_table(s: &DemoSummary) -> String {
    let c = COLUMNS;
    let mut out = format!(
        "{:>5}  {:<18} {:>9} {:>9} {:>8} {:>8} {:>7} {:>10} {:>12} {:>12} {:>10} {:>7} {:>8} {:>8}\n",
        c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11], c[12], c[13]
    );
    for v in &s.vehicles {
        out += &format!(
            "{:>5}  {:<18} {:>9.4} {:>9.4} {:>8.3} {:>8.3} {:>7.3} {:>10.3} {:>12.1} {:>12.2} {:>9.1}% {:>7} {:>8} {:>8}\n",
            v.sysid,
            v.scheme,
            v.block.gain_mean,
            v.block.gain_p5,
            v.block.se_mean,
            v.block.se_eff_mean,
            v.share.unwrap_or(f64::NAN),
            v.throughput.unwrap_or(f64::NAN),
            v.block.pilots_mean,
            v.block.rounds_mean,
            100.0 * v.block.overhead_mean,
            v.deadline_misses,
            v.msgs_in,
            v.msgs_rejected
        );
    }
    // What the array gives all of them together (one frame schedule).
    let thr: Vec<f64> = s.vehicles.iter().filter_map(|v| v.throughput).collect();
    if !thr.is_empty() {
        out += &format!("array: {} vehicle(s) share it, sum throughput {:.3} bit/s/Hz, least {:.3}\n", thr.len(), thr.iter().sum::<f64>(), thr.iter().copied().fold(f64::INFINITY, f64::min));
    }
    // The calibration beside the world's truth, when the demo flew an
    // impaired world; the legend stays last.
    if !s.impairments.is_ideal() {
        out += &calibration_table(s);
    }
    out += &uavbeam_core::legend::legend(&COLUMNS);
    out.push('\n');
    out
}

/// The tracker's calibration per vehicle, estimate ± σ, beside what the
/// demo's world really had (the GS never sees the latter): the GPS offset
/// with the site-survey error (only their sum is observable), the part of
/// the latency the clock alignment cannot see (its minimum, L − J), the
/// mount error (yaw, tilt, roll in the array's own axes).
pub fn calibration_table(s: &DemoSummary) -> String {
    let i = &s.impairments;
    let mut out = String::new();
    let f3 = |v: [f64; 3], d: usize| format!("({:.d$}, {:.d$}, {:.d$})", v[0], v[1], v[2]);
    for v in &s.vehicles {
        let Some(c) = v.calibration.as_ref().filter(|c| c.fits > 0) else { continue };
        if out.is_empty() {
            out += "calibration (estimate ± σ [the world's truth])\n";
        }
        let off = [0, 1, 2].map(|k| i.gps_offset_enu_m[k] + i.site_error_enu_m[k]);
        out += &format!(
            "{:>5}  offset_enu_m {} ± {} [{}]  latency_ms {:.0} ± {:.0} [{:.0}]  mount_deg {} ± {} [{}]  noise_floor_db {} [{:+.1}]  nis {:.2}  {}  fits {}\n",
            v.sysid,
            f3(c.offset_enu_m, 2),
            f3(c.offset_sigma_m, 2),
            f3(off, 2),
            c.latency_ms,
            c.latency_sigma_ms,
            i.telemetry_latency_ms - i.telemetry_jitter_ms,
            f3(c.mount_deg, 2),
            f3(c.mount_sigma_deg, 2),
            f3(i.mount_error_deg, 2),
            c.noise_floor_db.map_or("–".to_string(), |x| format!("{x:+.1} ± {:.1}", c.noise_floor_sigma_db.unwrap_or(f64::NAN))),
            i.noise_floor_error_db,
            c.nis,
            if c.model_mismatch { "model-mismatch" } else { "model-ok" },
            c.fits
        );
    }
    out
}
