//! `uavbeam-sim soak`: the ground station as its own process (`uavbeam gs`) against a fleet for minutes or hours, sampled every few seconds.
//!
//! Every `sample_every` (10 s) we record, from outside the GS as an operator
//! would: its resident memory (`VmRSS` of /proc/PID/status), its open file
//! descriptors (/proc/PID/fd), the size of its tlog (every file of the soak
//! directory ending in `.tlog`, rotated ones included), and from the lines it
//! publishes to us: cumulative deadline misses (status lines), blocks, pilots
//! per block and the achieved gain (beam lines) over the period. At the end
//! the GS is stopped with SIGTERM and the frames the vehicles sent are
//! compared with the frames in the tlog files. The report is JSON
//! (`soak.json`) with an SVG plot of memory and misses over time (`soak.svg`),
//! both in the soak directory.
use crate::fleet::{spawn_vehicles, VehicleOptions, VehicleReport};
use anyhow::Context;
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::net::UdpSocket;
use uavbeam_core::mission::PatternKind;
use uavbeam_station::config::{Config, HostPort};
use uavbeam_station::publish::Line;

/// What to soak.
#[derive(Debug, Clone)]
pub struct SoakOptions {
    pub vehicles: u8,
    pub duration: Duration,
    pub sample_every: Duration,
    /// The `uavbeam` binary.
    pub gs_bin: PathBuf,
    /// Where the GS config, its tlog(s), soak.json and soak.svg go (kept).
    pub dir: PathBuf,
    pub scheme: String,
    pub pattern: PatternKind,
    pub seed: u64,
    /// Passed to the GS as `--tlog-rotate` (e.g. "100MB", "1h").
    pub tlog_rotate: Option<String>,
    /// Print a line per sample on stderr.
    pub progress: bool,
    /// The world's departures (SPEC §9): the vehicles' and, through the
    /// GS config's `[frontend] impairments`, its emulator's.
    pub impairments: uavbeam_station::config::ImpairmentsSpec,
}

impl SoakOptions {
    pub fn new(gs_bin: PathBuf, dir: PathBuf, vehicles: u8, duration: Duration) -> Self {
        SoakOptions {
            vehicles,
            duration,
            sample_every: Duration::from_secs(10),
            gs_bin,
            dir,
            scheme: "flank-track".into(),
            pattern: PatternKind::default(),
            seed: 1,
            tlog_rotate: None,
            progress: true,
            impairments: Default::default(),
        }
    }
}

/// One sample.
#[derive(Debug, Clone, Serialize)]
pub struct Sample {
    /// Since the vehicles started \[s\].
    pub t_s: f64,
    /// The GS's uptime from its newest status line \[s\].
    pub gs_uptime_s: f64,
    pub rss_kib: u64,
    pub fds: u64,
    pub tlog_bytes: u64,
    pub tlog_files: usize,
    /// Cumulative, from the newest status line.
    pub deadline_misses: u64,
    /// Beam lines received, cumulative (one per block and vehicle).
    pub blocks: u64,
    /// Over the period since the previous sample.
    pub pilots_per_block: f64,
    pub gain_mean: f64,
    pub gain_min: f64,
    /// Longest per-vehicle flight time in the newest status line \[s\].
    pub flight_time_s_max: f64,
}

/// The whole soak.
#[derive(Debug, Clone, Serialize)]
pub struct SoakReport {
    pub vehicles: u8,
    pub minutes: f64,
    pub scheme: String,
    pub pattern: String,
    pub samples: Vec<Sample>,
    /// Telemetry frames the vehicles sent (heartbeat, position, attitude,
    /// command acks) and frames in the GS's tlog file(s).
    pub frames_sent: u64,
    pub frames_in_tlog: u64,
    pub frames_lost: i64,
    pub tlog_files: Vec<String>,
    /// Resident memory at the first sample after one minute, the largest
    /// after it, and the growth (max − base) / base.
    pub rss_base_kib: u64,
    pub rss_max_kib: u64,
    pub rss_growth: f64,
    pub fds_first: u64,
    pub fds_max: u64,
    /// From the GS's own summary at SIGTERM.
    pub blocks: u64,
    pub deadline_misses: u64,
    pub miss_fraction: f64,
    /// Over every beam line received.
    pub gain_mean: f64,
    pub pilots_per_block: f64,
    pub dir: String,
    /// Set when the GS stopped before the end (signalled by someone else,
    /// crashed): the samples up to then, frames sent after it count as lost.
    pub gs_exit: Option<String>,
}

#[derive(Debug, Default)]
struct Window {
    beams: u64,
    beams_total: u64,
    pilots: u64,
    gain_sum: f64,
    gain_n: u64,
    gain_min: f64,
    gain_sum_total: f64,
    gain_n_total: u64,
    pilots_total: u64,
    misses: u64,
    uptime_s: f64,
    flight_time_max: f64,
}

fn vm_rss_kib(pid: u32) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmRSS:")).and_then(|l| l.split_whitespace().nth(1)?.parse().ok()))
        .unwrap_or(0)
}

fn open_fds(pid: u32) -> u64 {
    std::fs::read_dir(format!("/proc/{pid}/fd")).map_or(0, |d| d.count() as u64)
}

/// The tlog files of `dir`, oldest first (rotated `gs.N.tlog` by N, then `gs.tlog`).
pub fn tlog_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.extension().is_some_and(|x| x == "tlog")).collect())
        .unwrap_or_default();
    let key = |p: &PathBuf| -> (u8, u64, String) {
        let stem = p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        match stem.rsplit_once('.').and_then(|(_, n)| n.parse::<u64>().ok()) {
            Some(n) => (0, n, stem),
            None => (1, 0, stem),
        }
    };
    v.sort_by_key(key);
    v
}

/// Records in a tlog file (every record, whatever its message).
pub fn tlog_frames(path: &Path) -> anyhow::Result<u64> {
    let mut r = uavbeam_station::link::tlog::TlogReader::open(path)?;
    for _ in r.by_ref() {}
    let s = r.stats();
    Ok(s.messages + s.unknown_frames + s.parse_errors)
}

fn frames_sent(reports: &[VehicleReport]) -> u64 {
    reports.iter().map(|r| r.stats.heartbeats + r.stats.positions + r.stats.attitudes + r.stats.command_acks).sum::<u64>()
        - reports.iter().map(|r| r.send_errors).sum::<u64>()
}

/// A fresh soak directory (old tlogs removed) with the GS's config: its
/// MAVLink and truth ports, the tlog, and publishing to `pub_port`.
fn prepare(o: &SoakOptions, cfg: &Config, pub_port: u16) -> anyhow::Result<(PathBuf, u16, u16)> {
    std::fs::create_dir_all(&o.dir).with_context(|| format!("creating {}", o.dir.display()))?;
    for old in tlog_files(&o.dir) {
        std::fs::remove_file(&old).with_context(|| format!("removing the old {}", old.display()))?;
    }
    let (mav, truth) = (crate::capacity::free_port()?, crate::capacity::free_port()?);
    let tlog = o.dir.join("gs.tlog");
    let config = o.dir.join("gs.toml");
    let toml = format!(
        "[tracker]\nscheme = \"{}\"\n[mavlink]\nlisten = \"udpin:127.0.0.1:{mav}\"\nmax_vehicles = {}\ntlog = {:?}\n\
         [frontend]\nkind = \"sim\"\ntruth = \"udpin:127.0.0.1:{truth}\"\nsnr_db = 10.0\nseed = 1\nimpairments = {:?}\n\
         [publish]\ntargets = [\"udpout:127.0.0.1:{pub_port}\"]\nstatus_period_ms = 1000\n",
        o.scheme,
        (o.vehicles as usize + 4).max(cfg.mavlink.link.max_vehicles),
        tlog.display().to_string(),
        o.impairments.spec,
    );
    std::fs::write(&config, toml).with_context(|| format!("writing {}", config.display()))?;
    Ok((config, mav, truth))
}

/// Start `uavbeam gs --config <config>` (stderr to gs.log in the soak directory).
fn start_gs(o: &SoakOptions, config: &Path) -> anyhow::Result<tokio::process::Child> {
    let mut cmd = tokio::process::Command::new(&o.gs_bin);
    cmd.arg("gs").arg("--config").arg(config);
    if let Some(r) = &o.tlog_rotate {
        cmd.arg("--tlog-rotate").arg(r);
    }
    let log = std::fs::File::create(o.dir.join("gs.log"))?;
    cmd.env("RUST_LOG", std::env::var("UAVBEAM_GS_LOG").unwrap_or_else(|_| "warn".into()))
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(log)
        .kill_on_drop(true)
        .spawn()
        .with_context(|| format!("starting {}", o.gs_bin.display()))
}

/// Fold the lines the GS publishes into the window, until the socket fails.
fn read_lines(publish: UdpSocket, window: Arc<Mutex<Window>>) -> tokio::task::JoinHandle<()> {
    tokio::spawn(async move {
        let mut buf = vec![0u8; 70_000];
        while let Ok(n) = publish.recv(&mut buf).await {
            let Ok(text) = std::str::from_utf8(&buf[..n]) else { continue };
            for l in text.lines() {
                let Ok(line) = Line::parse(l) else { continue };
                let Ok(mut w) = window.lock() else { return };
                w.fold(line);
            }
        }
    })
}

impl Window {
    fn fold(&mut self, line: Line) {
        match line {
            Line::Beam(b) => {
                self.beams += 1;
                self.beams_total += 1;
                self.pilots += u64::from(b.pilots);
                self.pilots_total += u64::from(b.pilots);
                if let Some(g) = b.gain_achieved.or(b.gain_pred) {
                    self.gain_sum += g;
                    self.gain_n += 1;
                    self.gain_min = self.gain_min.min(g);
                    self.gain_sum_total += g;
                    self.gain_n_total += 1;
                }
            }
            Line::Status(s) => {
                self.misses = s.deadline_misses;
                self.uptime_s = s.uptime_s;
                self.flight_time_max = s.vehicles.iter().filter_map(|v| v.flight_time_s).fold(0.0, f64::max);
            }
            Line::Block(_) => {}
        }
    }

    /// The sample of the period now ending (the window starts the next).
    fn take_sample(&mut self, t_s: f64, pid: u32, dir: &Path) -> Sample {
        let files = tlog_files(dir);
        let tlog_bytes = files.iter().filter_map(|p| std::fs::metadata(p).ok()).map(|m| m.len()).sum();
        let s = Sample {
            t_s,
            gs_uptime_s: self.uptime_s,
            rss_kib: vm_rss_kib(pid),
            fds: open_fds(pid),
            tlog_bytes,
            tlog_files: files.len(),
            deadline_misses: self.misses,
            blocks: self.beams_total,
            pilots_per_block: if self.beams > 0 { self.pilots as f64 / self.beams as f64 } else { f64::NAN },
            gain_mean: if self.gain_n > 0 { self.gain_sum / self.gain_n as f64 } else { f64::NAN },
            gain_min: if self.gain_n > 0 { self.gain_min } else { f64::NAN },
            flight_time_s_max: self.flight_time_max,
        };
        (self.beams, self.pilots, self.gain_sum, self.gain_n, self.gain_min) = (0, 0, 0.0, 0, f64::INFINITY);
        s
    }
}

/// Sample every `o.sample_every` until `o.duration` has passed or the GS
/// exits; the samples, and how the GS ended if it did.
async fn sample(o: &SoakOptions, child: &mut tokio::process::Child, pid: u32, window: &Mutex<Window>) -> anyhow::Result<(Vec<Sample>, Option<String>)> {
    let t0 = Instant::now();
    let end = t0 + o.duration;
    let mut samples = Vec::new();
    let mut next = t0 + o.sample_every;
    loop {
        tokio::time::sleep_until(next.min(end).into()).await;
        if let Some(st) = child.try_wait()? {
            // Keep what was measured: the report says how it ended.
            let exit = format!("the GS exited after {:.0} s ({st}): see {}", t0.elapsed().as_secs_f64(), o.dir.join("gs.log").display());
            eprintln!("soak: {exit}");
            return Ok((samples, Some(exit)));
        }
        let s = window.lock().map_err(|_| anyhow::anyhow!("publish reader panicked"))?.take_sample(t0.elapsed().as_secs_f64(), pid, &o.dir);
        if o.progress {
            eprintln!(
                "soak {:>6.0}/{:.0} s  rss {:>6} KiB  fds {:>3}  tlog {:>6.1} MB in {}  misses {:>5}  blocks {:>9}  pilots/block {:>6.3}  gain {:.4} (min {:.4})",
                s.t_s, o.duration.as_secs_f64(), s.rss_kib, s.fds, s.tlog_bytes as f64 / 1e6, s.tlog_files, s.deadline_misses, s.blocks, s.pilots_per_block, s.gain_mean, s.gain_min
            );
        }
        samples.push(s);
        if Instant::now() >= end {
            return Ok((samples, None));
        }
        next += o.sample_every;
    }
}

/// Stop the GS (SIGTERM unless it already exited) and read its summary: blocks and deadline misses.
async fn stop_gs(o: &SoakOptions, mut child: tokio::process::Child, pid: u32, exited: bool) -> anyhow::Result<(u64, u64)> {
    if !exited {
        crate::capacity::sigterm(pid);
    }
    let status = tokio::time::timeout(Duration::from_secs(30), child.wait()).await.context("GS did not stop within 30 s of SIGTERM")??;
    let err = std::fs::read_to_string(o.dir.join("gs.log")).unwrap_or_default();
    anyhow::ensure!(status.success(), "GS exited with {status}: {}", err.lines().last().unwrap_or(""));
    let summary = crate::capacity::gs_summary(&err)?;
    let blocks: u64 = summary["vehicles"].as_array().map_or(0, |v| v.iter().map(|v| v["blocks"].as_u64().unwrap_or(0)).sum());
    Ok((blocks, summary["deadline_misses"].as_u64().unwrap_or(u64::MAX)))
}

pub async fn run(o: &SoakOptions) -> anyhow::Result<SoakReport> {
    let cfg = Config::from_sources(None)?;
    let publish = UdpSocket::bind("127.0.0.1:0").await?;
    let (config, mav, truth) = prepare(o, &cfg, publish.local_addr()?.port())?;
    let mut child = start_gs(o, &config)?;
    let pid = child.id().context("GS exited at once")?;
    let window = Arc::new(Mutex::new(Window { gain_min: f64::INFINITY, ..Window::default() }));
    let reader = read_lines(publish, window.clone());

    // Let it bind before the vehicles talk to it.
    tokio::time::sleep(Duration::from_millis(1000)).await;
    anyhow::ensure!(child.try_wait()?.is_none(), "the GS exited at start: see {}", o.dir.join("gs.log").display());
    let hp = |port: u16| HostPort::parse(&format!("127.0.0.1:{port}")).map_err(anyhow::Error::msg);
    let mut v = VehicleOptions::new(hp(mav)?, cfg.site);
    v.truth = Some(hp(truth)?);
    v.vehicles = o.vehicles;
    v.seed = o.seed;
    v.params.mission.pattern = o.pattern;
    v.params.impairments = o.impairments.value.clone();
    v.bind_ip = Some("127.0.0.1".parse()?);
    let fleet = spawn_vehicles(v).await?;
    let (samples, gs_exit) = sample(o, &mut child, pid, &window).await?;
    let reports = fleet.stop().await?;
    // The last telemetry still in flight reaches the GS before it stops.
    tokio::time::sleep(Duration::from_millis(500)).await;
    let (blocks, deadline_misses) = stop_gs(o, child, pid, gs_exit.is_some()).await?;
    reader.abort();
    let w = window.lock().map_err(|_| anyhow::anyhow!("publish reader panicked"))?;
    let report = report(o, samples, &reports, &w, (blocks, deadline_misses), gs_exit)?;
    drop(w);
    std::fs::write(o.dir.join("soak.json"), serde_json::to_string_pretty(&report)?)?;
    plot(&report, &o.dir.join("soak.svg"))?;
    Ok(report)
}

/// The report from the samples, the vehicles' reports, the whole run's
/// window, the GS's (blocks, deadline misses) and the tlog files.
fn report(o: &SoakOptions, samples: Vec<Sample>, reports: &[VehicleReport], w: &Window, (blocks, deadline_misses): (u64, u64), gs_exit: Option<String>) -> anyhow::Result<SoakReport> {
    let files = tlog_files(&o.dir);
    let mut frames_in_tlog = 0;
    for f in &files {
        frames_in_tlog += tlog_frames(f).with_context(|| format!("reading {}", f.display()))?;
    }
    let sent = frames_sent(reports);
    let base = samples.iter().find(|s| s.t_s >= 60.0).or(samples.last());
    let rss_base_kib = base.map_or(0, |s| s.rss_kib);
    let rss_max_kib = samples.iter().filter(|s| s.t_s >= 60.0).map(|s| s.rss_kib).max().unwrap_or(rss_base_kib);
    Ok(SoakReport {
        vehicles: o.vehicles,
        minutes: samples.last().map_or(0.0, |s| s.t_s / 60.0),
        scheme: o.scheme.clone(),
        pattern: o.pattern.name().to_string(),
        frames_sent: sent,
        frames_in_tlog,
        frames_lost: sent as i64 - frames_in_tlog as i64,
        tlog_files: files.iter().map(|p| p.display().to_string()).collect(),
        rss_base_kib,
        rss_max_kib,
        rss_growth: if rss_base_kib > 0 { (rss_max_kib as f64 - rss_base_kib as f64) / rss_base_kib as f64 } else { f64::NAN },
        fds_first: samples.first().map_or(0, |s| s.fds),
        fds_max: samples.iter().map(|s| s.fds).max().unwrap_or(0),
        blocks,
        deadline_misses,
        miss_fraction: deadline_misses as f64 / blocks.max(1) as f64,
        gain_mean: if w.gain_n_total > 0 { w.gain_sum_total / w.gain_n_total as f64 } else { f64::NAN },
        pilots_per_block: w.pilots_total as f64 / w.beams_total.max(1) as f64,
        dir: o.dir.display().to_string(),
        samples,
        gs_exit,
    })
}

/// Memory (MiB) and cumulative deadline misses over time, one panel each.
pub fn plot(r: &SoakReport, path: &Path) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let root = SVGBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| anyhow::anyhow!("plot: {e}"))?;
    let (top, bottom) = root.split_vertically(300);
    let mins: Vec<f64> = r.samples.iter().map(|s| s.t_s / 60.0).collect();
    let x_max = mins.last().copied().unwrap_or(1.0).max(1e-3);
    let e = |e: DrawingAreaErrorKind<_>| anyhow::anyhow!("plot: {e}");
    let rss: Vec<(f64, f64)> = r.samples.iter().zip(&mins).map(|(s, &m)| (m, s.rss_kib as f64 / 1024.0)).collect();
    let rss_max = rss.iter().map(|p| p.1).fold(1.0, f64::max) * 1.2;
    let mut c = ChartBuilder::on(&top)
        .caption(format!("uavbeam gs soak: {} vehicles, {:.0} min — resident memory", r.vehicles, r.minutes), ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x_max, 0.0..rss_max)
        .map_err(e)?;
    c.configure_mesh().x_desc("minutes").y_desc("VmRSS (MiB)").draw().map_err(e)?;
    c.draw_series(LineSeries::new(rss, &BLUE)).map_err(e)?;
    let misses: Vec<(f64, f64)> = r.samples.iter().zip(&mins).map(|(s, &m)| (m, s.deadline_misses as f64)).collect();
    let m_max = misses.iter().map(|p| p.1).fold(1.0, f64::max) * 1.2;
    let mut c = ChartBuilder::on(&bottom)
        .caption("deadline misses (cumulative)", ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(30)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..x_max, 0.0..m_max)
        .map_err(e)?;
    c.configure_mesh().x_desc("minutes").y_desc("misses").draw().map_err(e)?;
    c.draw_series(LineSeries::new(misses, &RED)).map_err(e)?;
    root.present().map_err(|e| anyhow::anyhow!("plot {}: {e}", path.display()))?;
    Ok(())
}
