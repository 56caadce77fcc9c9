//! `uavbeam-sim capacity`: how many vehicles one ground station keeps at T_p = 10 ms with zero deadline misses (vehicles per host: its CPU), and how many one array serves at a required per-vehicle throughput (vehicles per array: its air time).
//!
//! The two are different questions: a host may drive several arrays, and an
//! array's symbols are shared among its vehicles by the frame schedule
//! whatever the CPU ([`uavbeam_core::schedule`]). Per fleet size the row has
//! both the deadline misses and each vehicle's throughput (its data share ×
//! SE, from the GS's own summary); `vehicles_per_array` is the largest size
//! whose worst vehicle kept `--min-throughput`.
//!
//! For each fleet size N: the GS (default config, gpr-hybrid, in-process
//! front-end emulator) and N simulated vehicles run for `seconds` on this
//! machine over loopback; we count deadline misses (a block finishing after
//! its slot, or slots lost while behind) and blocks, and report per-block
//! compute time. Everything shares the same cores — the vehicles and the
//! emulator's pilot computation included — so this is a conservative figure
//! for the GS alone.
//!
//! With `--gs-process` the GS is its own process (`uavbeam gs`, found beside
//! this binary or given), as in service: this process runs only the
//! vehicles, stops the GS with SIGTERM after the run and reads the summary
//! it prints.
use crate::fleet::{spawn_vehicles, VehicleOptions};
use serde::Serialize;
use anyhow::Context;
use std::path::Path;
use std::time::Duration;
use tokio::net::UdpSocket;
use uavbeam_core::impairments::Impairments;
use uavbeam_station::config::{Config, HostPort, ImpairmentsSpec, Site};
use uavbeam_station::service::{self, FrontEndSpec, ServiceOptions, Sockets};

#[derive(Debug, Clone, Serialize)]
pub struct CapacityRow {
    pub vehicles: u8,
    pub seconds: f64,
    pub blocks: u64,
    /// Blocks expected: N × seconds / T_p (less the start-up).
    pub blocks_expected: u64,
    pub deadline_misses: u64,
    pub compute_us_median: f64,
    pub compute_us_p99: f64,
    pub gain_mean: f64,
    pub gain_min_vehicle: f64,
    /// Mean data share of a vehicle, the array's sum throughput and the
    /// worst vehicle's mean throughput (bit/s/Hz).
    pub share_mean: f64,
    pub throughput_sum: f64,
    pub throughput_min_vehicle: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct CapacityReport {
    pub scheme: String,
    pub workers: usize,
    pub rf_chains: usize,
    pub rows: Vec<CapacityRow>,
    /// Vehicles per host: the largest N with zero deadline misses (CPU).
    pub vehicles_per_host: u8,
    /// Vehicles per array: the largest N whose worst vehicle's throughput
    /// kept `min_throughput` (air time); `None` without a requirement.
    pub min_throughput: Option<f64>,
    pub vehicles_per_array: Option<u8>,
}

/// What `uavbeam-sim capacity` runs.
#[derive(Debug, Clone)]
pub struct CapacitySettings {
    pub sizes: Vec<u8>,
    pub seconds: f64,
    pub scheme: String,
    pub workers: Option<usize>,
    /// Run the GS as this binary (`uavbeam gs`), else in-process.
    pub gs_process: Option<std::path::PathBuf>,
    /// The world's departures (SPEC §9) — the vehicles' and the emulator's.
    pub impairments: ImpairmentsSpec,
    pub rf_chains: usize,
    pub min_throughput: Option<f64>,
}

pub async fn run(set: &CapacitySettings) -> anyhow::Result<CapacityReport> {
    let cfg = Config::from_sources(None)?;
    let mut rows = Vec::new();
    let mut used_workers = 0;
    let (seconds, scheme, imp) = (set.seconds, set.scheme.as_str(), &set.impairments);
    for &n in &set.sizes {
        if let Some(bin) = &set.gs_process {
            // The GS's own default: one tracker worker per core.
            used_workers = std::thread::available_parallelism().map_or(1, |n| n.get());
            let row = run_process(bin, n, set, &cfg).await?;
            print_row(&row);
            rows.push(row);
            continue;
        }
        let mut opts = ServiceOptions::from_config(&cfg)?;
        opts.scheme = scheme.to_string();
        opts.frame.rf_chains = set.rf_chains;
        opts.frontend = FrontEndSpec { impairments: imp.value.clone(), ..FrontEndSpec::sim(10.0, 1) };
        if let Some(w) = set.workers {
            opts.workers = w;
        }
        used_workers = opts.workers;
        opts.link.max_vehicles = opts.link.max_vehicles.max(n as usize + 4);
        // Raw capacity: admission control would refuse the vehicles that overrun.
        opts.admission.utilisation = f64::INFINITY;
        let tp = opts.pilot_period.as_secs_f64();
        let mavlink = UdpSocket::bind("127.0.0.1:0").await?;
        let truth = UdpSocket::bind("127.0.0.1:0").await?;
        let (gs_addr, truth_addr) = (mavlink.local_addr()?, truth.local_addr()?);
        let site = Site { lat_deg: opts.site.lat_deg, lon_deg: opts.site.lon_deg, alt_m: opts.site.alt_m };
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let gs = tokio::spawn(service::run(opts, Sockets { mavlink, truth: Some(truth), metrics: None }, async {
            let _ = stop_rx.await;
        }));
        fly(gs_addr, truth_addr, site, n, seconds, &imp.value).await?;
        let _ = stop_tx.send(());
        let s = gs.await??;
        // The same reading of the summary as the --gs-process path's.
        let row = row_of(n, seconds, tp, &serde_json::to_value(&s)?);
        print_row(&row);
        rows.push(row);
    }
    let vehicles_per_host = rows.iter().filter(|r| r.deadline_misses == 0).map(|r| r.vehicles).max().unwrap_or(0);
    let vehicles_per_array = set.min_throughput.map(|m| rows.iter().filter(|r| r.throughput_min_vehicle >= m).map(|r| r.vehicles).max().unwrap_or(0));
    Ok(CapacityReport { scheme: scheme.to_string(), workers: used_workers, rf_chains: set.rf_chains, rows, vehicles_per_host, min_throughput: set.min_throughput, vehicles_per_array })
}

/// Fly `n` simulated vehicles at the GS for `seconds` (seeded by the fleet
/// size), with their truth to the front end, then stop them.
async fn fly(gs: std::net::SocketAddr, truth: std::net::SocketAddr, site: Site, n: u8, seconds: f64, imp: &Impairments) -> anyhow::Result<()> {
    let hp = |a: std::net::SocketAddr| HostPort::parse(&a.to_string()).map_err(anyhow::Error::msg);
    let mut v = VehicleOptions::new(hp(gs)?, site);
    v.truth = Some(hp(truth)?);
    v.vehicles = n;
    v.seed = n as u64;
    v.params.impairments = imp.clone();
    v.bind_ip = Some("127.0.0.1".parse()?);
    let fleet = spawn_vehicles(v).await?;
    tokio::time::sleep(Duration::from_secs_f64(seconds)).await;
    fleet.stop().await.map(|_| ())
}

fn print_row(row: &CapacityRow) {
    eprintln!(
        "{:>3} vehicles  {:>4.0} s  blocks {:>8} (≈{:>8} expected)  misses {:>5}  compute median {:>6.0} µs  p99 {:>6.0} µs  gain {:.4} (worst vehicle {:.4})  share {:.4}  throughput sum {:.3}, worst vehicle {:.3} bit/s/Hz",
        row.vehicles, row.seconds, row.blocks, row.blocks_expected, row.deadline_misses, row.compute_us_median, row.compute_us_p99, row.gain_mean, row.gain_min_vehicle,
        row.share_mean, row.throughput_sum, row.throughput_min_vehicle
    );
}

/// Ask our own child process `pid` (a `uavbeam gs`) to stop, as an operator's SIGTERM.
pub(crate) fn sigterm(pid: u32) {
    // SAFETY: signalling our own child by its pid.
    unsafe {
        libc::kill(pid as libc::pid_t, libc::SIGTERM);
    }
}

/// The summary a stopped `uavbeam gs` printed: the pretty-printed JSON
/// object that ends its stderr.
pub(crate) fn gs_summary(stderr: &str) -> anyhow::Result<serde_json::Value> {
    // The summary is the GS's last line that is a JSON object with `vehicles`.
    stderr
        .lines()
        .rev()
        .filter(|l| l.starts_with('{'))
        .find_map(|l| serde_json::from_str::<serde_json::Value>(l).ok().filter(|v| v.get("vehicles").is_some()))
        .context("no summary on the GS's stderr")
}

/// A free loopback UDP port (bound and released: the GS binds it next).
pub(crate) fn free_port() -> anyhow::Result<u16> {
    Ok(std::net::UdpSocket::bind("127.0.0.1:0")?.local_addr()?.port())
}

/// One fleet size against `uavbeam gs` as its own process.
async fn run_process(bin: &Path, n: u8, set: &CapacitySettings, cfg: &Config) -> anyhow::Result<CapacityRow> {
    let (seconds, scheme, imp) = (set.seconds, set.scheme.as_str(), &set.impairments);
    let (mav, truth) = (free_port()?, free_port()?);
    let dir = std::env::temp_dir().join(format!("uavbeam-capacity-{}-{n}", std::process::id()));
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let config = dir.join("gs.toml");
    let toml = format!(
        "[tracker]\nscheme = \"{scheme}\"\n[array]\nrf_chains = {}\n[mavlink]\nlisten = \"udpin:127.0.0.1:{mav}\"\nmax_vehicles = {}\n\
         [frontend]\nkind = \"sim\"\ntruth = \"udpin:127.0.0.1:{truth}\"\nsnr_db = 10.0\nseed = 1\nimpairments = {:?}\n",
        set.rf_chains,
        (n as usize + 4).max(cfg.mavlink.link.max_vehicles),
        imp.spec
    );
    std::fs::write(&config, toml).with_context(|| format!("writing {}", config.display()))?;
    let mut child = tokio::process::Command::new(bin)
        .arg("gs")
        .arg("--config")
        .arg(&config)
        // The GS logs warnings only, unless UAVBEAM_GS_LOG says otherwise
        // (e.g. uavbeam_station::service::worker=debug: every miss).
        .env("RUST_LOG", std::env::var("UAVBEAM_GS_LOG").unwrap_or_else(|_| "warn".into()))
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .with_context(|| format!("starting {}", bin.display()))?;
    let mut stderr = child.stderr.take().context("GS stderr")?;
    // Drain stderr while it runs (a full pipe would stall the GS).
    let reader = tokio::spawn(async move {
        use tokio::io::AsyncReadExt;
        let mut s = String::new();
        let _ = stderr.read_to_string(&mut s).await;
        s
    });
    // Let it bind before the vehicles talk to it.
    tokio::time::sleep(Duration::from_millis(500)).await;
    let local = |port: u16| std::net::SocketAddr::from(([127, 0, 0, 1], port));
    fly(local(mav), local(truth), cfg.site, n, seconds, &imp.value).await?;
    sigterm(child.id().context("GS exited early")?);
    let status = tokio::time::timeout(Duration::from_secs(30), child.wait()).await.context("GS did not stop within 30 s of SIGTERM")??;
    let err = reader.await?;
    let _ = std::fs::remove_dir_all(&dir);
    // The GS's own log lines (with UAVBEAM_GS_LOG), before its summary.
    for l in err.lines().filter(|l| !l.is_empty() && !l.starts_with(['{', '}', ' ', '"', ']', '['])).take(200) {
        eprintln!("gs: {l}");
    }
    anyhow::ensure!(status.success(), "GS exited with {status}: {}", err.lines().last().unwrap_or(""));
    Ok(row_of(n, seconds, cfg.tracker.pilot_period.as_secs_f64(), &gs_summary(&err)?))
}

/// A fleet size's row from the GS's summary (as JSON: the in-process
/// summary serialised, or the one `uavbeam gs` printed).
fn row_of(n: u8, seconds: f64, tp: f64, s: &serde_json::Value) -> CapacityRow {
    let vehicles = s["vehicles"].as_array().cloned().unwrap_or_default();
    let num = |v: &serde_json::Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    let mean = |k: &str| vehicles.iter().map(|v| num(v, k)).sum::<f64>() / vehicles.len().max(1) as f64;
    // `missing`: what a vehicle without the figure counts as (NaN: left out
    // of the minimum; 0: it got nothing).
    let least = |k: &str, missing: f64| vehicles.iter().map(|v| v[k].as_f64().unwrap_or(missing)).fold(f64::INFINITY, f64::min);
    CapacityRow {
        vehicles: n,
        seconds,
        blocks: vehicles.iter().map(|v| v["blocks"].as_u64().unwrap_or(0)).sum(),
        blocks_expected: (n as f64 * seconds / tp) as u64,
        deadline_misses: s["deadline_misses"].as_u64().unwrap_or(u64::MAX),
        compute_us_median: median_of(vehicles.iter().map(|v| num(v, "compute_us_median"))),
        compute_us_p99: vehicles.iter().map(|v| num(v, "compute_us_p99")).fold(0.0, f64::max),
        gain_mean: mean("gain_mean"),
        gain_min_vehicle: least("gain_mean", f64::NAN),
        share_mean: vehicles.iter().map(|v| v["share"].as_f64().unwrap_or(0.0)).sum::<f64>() / vehicles.len().max(1) as f64,
        throughput_sum: vehicles.iter().map(|v| v["throughput"].as_f64().unwrap_or(0.0)).sum(),
        throughput_min_vehicle: least("throughput", 0.0),
    }
}

/// The median of the finite values (the core's one percentile definition).
fn median_of(it: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = it.filter(|x| x.is_finite()).collect();
    uavbeam_core::stats::percentile(&v, 50.0).unwrap_or(f64::NAN)
}
