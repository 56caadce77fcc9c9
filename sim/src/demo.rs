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
use std::time::{Duration, Instant};
use tokio::net::UdpSocket;
use uavbeam_station::config::{Config, HostPort, Site};
use uavbeam_station::publish::Line;
use uavbeam_station::service::{self, FrontEndSpec, ServiceOptions, Sockets};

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
        }
    }
}

/// One vehicle's results (the `--json` object's rows).
#[derive(Debug, Clone, Serialize)]
pub struct DemoVehicle {
    pub sysid: u8,
    pub scheme: String,
    pub gain_mean: f64,
    pub gain_p5: f64,
    pub se_mean: f64,
    /// (1 − pilot overhead)·SE, mean over blocks.
    pub se_eff_mean: f64,
    pub pilots_mean: f64,
    pub rounds_mean: f64,
    pub overhead_mean: f64,
    pub iterations_mean: f64,
    pub deadline_misses: u64,
    pub msgs_in: u64,
    pub msgs_rejected: u64,
    pub blocks: u64,
    pub compute_us_median: f64,
    pub compute_us_p99: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct DemoSummary {
    pub vehicles: Vec<DemoVehicle>,
    pub seconds: f64,
    pub gps_sigma_m: f64,
    pub snr_db: f64,
}

/// Run the demo and return its summary.
pub async fn run_demo(o: DemoOptions) -> anyhow::Result<DemoSummary> {
    let cfg = Config::from_sources(None)?;
    let mut opts = ServiceOptions::from_config(&cfg)?;
    if uavbeam_core::schemes::build(&o.scheme, &opts.tracker.scheme).is_err() {
        anyhow::bail!("unknown scheme {:?} (expected one of: {})", o.scheme, uavbeam_core::schemes::names().collect::<Vec<_>>().join(", "));
    }
    opts.scheme = o.scheme.clone();
    opts.frontend = FrontEndSpec::Sim { snr_db: o.snr_db, seed: o.seed };
    opts.tracker.nominal_snr_db = o.snr_db;
    opts.tracker.gps_sigma_h = o.gps_sigma;
    opts.stdout = false;
    let mavlink = UdpSocket::bind("127.0.0.1:0").await?;
    let truth = UdpSocket::bind("127.0.0.1:0").await?;
    let view = UdpSocket::bind("127.0.0.1:0").await?;
    let (gs_addr, truth_addr) = (mavlink.local_addr()?, truth.local_addr()?);
    opts.publish_targets = vec![view.local_addr()?];
    opts.publish_targets.extend(o.publish.iter().copied());
    let site = Site { lat_deg: opts.site.lat_deg, lon_deg: opts.site.lon_deg, alt_m: opts.site.alt_m };

    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let gs = tokio::spawn(service::run(opts, Sockets { mavlink, truth: Some(truth) }, async {
        let _ = stop_rx.await;
    }));

    let hp = |a: std::net::SocketAddr| HostPort::parse(&a.to_string());
    let mut v = VehicleOptions::new(hp(gs_addr).map_err(anyhow::Error::msg)?, site);
    v.truth = Some(hp(truth_addr).map_err(anyhow::Error::msg)?);
    v.vehicles = o.vehicles.max(1);
    v.seed = o.seed;
    v.bind_ip = Some("127.0.0.1".parse()?);
    v.params.gps.sigma_h_m = o.gps_sigma;
    v.params.egi.sigma_pos_h_m = o.egi_sigma;
    v.params.egi.sigma_att_deg = o.att_sigma_deg;
    v.params.mission.pattern = o.pattern;
    let fleet = spawn_vehicles(v).await?;

    // Live view: one line per vehicle per second from the published stream.
    let t0 = Instant::now();
    let end = t0 + Duration::from_secs_f64(o.seconds);
    let mut buf = vec![0u8; 65536];
    let mut window: BTreeMap<u8, (f64, u64, u64, u64, f64)> = BTreeMap::new(); // gain sum, n, pilots, iterations, last k
    let mut next_print = t0 + Duration::from_secs(1);
    if o.live {
        eprintln!("demo: {} vehicle(s), scheme {}, σ_G = {} m, SNR {} dB, {} s (GS on {gs_addr}, truth on {truth_addr})", o.vehicles.max(1), o.scheme, o.gps_sigma, o.snr_db, o.seconds);
    }
    loop {
        let now = Instant::now();
        if now >= end {
            break;
        }
        let wait = next_print.min(end).saturating_duration_since(now);
        if let Ok(Ok(n)) = tokio::time::timeout(wait, view.recv(&mut buf)).await {
            for line in String::from_utf8_lossy(&buf[..n]).lines() {
                if let Ok(Line::Beam(b)) = Line::parse(line) {
                    let e = window.entry(b.sysid).or_default();
                    if let Some(g) = b.gain_achieved {
                        e.0 += g;
                        e.1 += 1;
                    }
                    e.2 += b.pilots as u64;
                    e.3 += b.iterations as u64;
                    e.4 = b.k as f64;
                }
            }
        }
        if Instant::now() >= next_print {
            if o.live {
                let mut err = std::io::stderr().lock();
                for (sysid, (g, n, p, it, k)) in &window {
                    let n1 = (*n).max(1) as f64;
                    let _ = writeln!(err, "  t={:>5.1}s  vehicle {sysid:>3}  block {:>6}  gain {:.4}  pilots/block {:>6.1}  iterations {:>5.1}  ({} blocks/s)", t0.elapsed().as_secs_f64(), *k as u64, g / n1, *p as f64 / n1, *it as f64 / n1, n);
                }
                if window.is_empty() {
                    let _ = writeln!(err, "  t={:>5.1}s  waiting for telemetry…", t0.elapsed().as_secs_f64());
                }
            }
            window.clear();
            next_print += Duration::from_secs(1);
        }
    }
    fleet.stop().await?;
    let _ = stop_tx.send(());
    let summary = gs.await??;
    let vehicles = summary
        .vehicles
        .into_iter()
        .map(|s| DemoVehicle {
            sysid: s.sysid,
            scheme: s.scheme,
            gain_mean: s.gain_mean,
            gain_p5: s.gain_p5,
            se_mean: s.se_mean,
            se_eff_mean: s.se_eff_mean,
            pilots_mean: s.pilots_mean,
            rounds_mean: s.rounds_mean,
            overhead_mean: s.overhead_mean,
            iterations_mean: s.iterations_mean,
            deadline_misses: s.deadline_misses,
            msgs_in: s.msgs_in,
            msgs_rejected: s.msgs_rejected,
            blocks: s.blocks,
            compute_us_median: s.compute_us_median,
            compute_us_p99: s.compute_us_p99,
        })
        .collect();
    Ok(DemoSummary { vehicles, seconds: o.seconds, gps_sigma_m: o.gps_sigma, snr_db: o.snr_db })
}

/// The summary table's columns (their meanings: `uavbeam_core::legend`, as replay's).
pub const COLUMNS: [&str; 12] = ["sysid", "scheme", "gain_mean", "gain_p5", "se_mean", "se_eff", "pilots/block", "rounds/block", "overhead", "misses", "msgs_in", "rejected"];

/// The summary as a table, its legend last.
pub fn summary_table(s: &DemoSummary) -> String {
    let c = COLUMNS;
    let mut out = format!(
        "{:>5}  {:<18} {:>9} {:>9} {:>8} {:>8} {:>12} {:>12} {:>10} {:>7} {:>8} {:>8}\n",
        c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11]
    );
    for v in &s.vehicles {
        out += &format!(
            "{:>5}  {:<18} {:>9.4} {:>9.4} {:>8.3} {:>8.3} {:>12.1} {:>12.2} {:>9.1}% {:>7} {:>8} {:>8}\n",
            v.sysid,
            v.scheme,
            v.gain_mean,
            v.gain_p5,
            v.se_mean,
            v.se_eff_mean,
            v.pilots_mean,
            v.rounds_mean,
            100.0 * v.overhead_mean,
            v.deadline_misses,
            v.msgs_in,
            v.msgs_rejected
        );
    }
    out += &uavbeam_core::legend::legend(&COLUMNS);
    out.push('\n');
    out
}
