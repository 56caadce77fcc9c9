//! `uavbeam bench ingest`: sustained MAVLink ingest rate of the running service with no loss, on loopback.
//!
//! A sender thread paces valid GLOBAL_POSITION_INT / ATTITUDE frames (one per
//! datagram, the way radios and routers deliver them) from many vehicles to
//! the service's MAVLink port; the service parses, validates, records them to
//! a tlog and tracks every vehicle (gps-only, so the CPU goes to ingest). A
//! rate passes when every sent frame is counted by the link. The reference —
//! pymavlink parsing the same frames — is measured in the same run when the
//! project's venv exists.
use uavbeam_station::service::{FrontEndSpec, ServiceOptions, Sockets};
use uavbeam_station::link::codec::encode_v2;
use mavlink::dialects::common::{ATTITUDE_DATA, GLOBAL_POSITION_INT_DATA, MavMessage};
use mavlink::MavHeader;
use serde::Serialize;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

#[derive(Debug, Clone, Serialize)]
pub struct IngestRow {
    pub frames_per_datagram: usize,
    pub offered_per_s: f64,
    pub sent: u64,
    pub ingested: u64,
    pub accepted: u64,
    pub lost: u64,
    pub achieved_per_s: f64,
    pub tlog_frames: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct IngestReport {
    pub rows: Vec<IngestRow>,
    /// Highest offered rate with zero loss.
    pub max_lossless_per_s: f64,
    /// pymavlink's parse rate on the same frames (msgs/s), if measured.
    pub pymavlink_parse_per_s: Option<f64>,
    pub vehicles: u32,
    pub seconds_per_rate: f64,
}

/// Valid telemetry frames: `n` per vehicle per message type, time_boot_ms
/// strictly increasing per vehicle so nothing is a duplicate.
pub fn telemetry_frames(vehicles: u32, per_vehicle: u32, site: (f64, f64, f64)) -> Vec<Vec<u8>> {
    let mut out = Vec::with_capacity((vehicles * per_vehicle * 2) as usize);
    for i in 0..per_vehicle {
        for v in 0..vehicles {
            let header = MavHeader { system_id: (v % 250 + 1) as _, component_id: (v / 250 + 1) as u8, sequence: (i % 256) as u8 };
            let boot = 1000 + i;
            let pos = MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                time_boot_ms: boot,
                lat: ((site.0 + 0.0005) * 1e7) as i32,
                lon: ((site.1 + 0.0005) * 1e7) as i32,
                alt: ((site.2 + 175.0) * 1000.0) as i32,
                relative_alt: 175_000,
                vx: 1000,
                vy: 500,
                vz: 0,
                hdg: 2700,
            });
            let att = MavMessage::ATTITUDE(ATTITUDE_DATA { time_boot_ms: boot, roll: 0.1, pitch: 0.0, yaw: 0.5, rollspeed: 0.0, pitchspeed: 0.0, yawspeed: 0.0 });
            for m in [pos, att] {
                if let Ok(f) = encode_v2(header, &m, None) {
                    out.push(f);
                }
            }
        }
    }
    out
}

/// Run the service at each offered rate for `seconds` and count loss.
pub fn run(base: &ServiceOptions, rates: &[f64], seconds: f64, vehicles: u32, frames_per_datagram: usize) -> anyhow::Result<IngestReport> {
    let fpd = frames_per_datagram.max(1);
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build()?;
    let mut rows = Vec::new();
    for &rate in rates {
        let n_total = (rate * seconds) as u64;
        let per_vehicle = (n_total / (2 * vehicles as u64)).max(1) as u32;
        let frames: Vec<Vec<u8>> = telemetry_frames(vehicles, per_vehicle, (base.site.lat_deg, base.site.lon_deg, base.site.alt_m))
            .chunks(fpd)
            .map(|c| c.concat())
            .collect();
        let mut opts = base.clone();
        opts.scheme = "gps-only".into();
        opts.frontend = FrontEndSpec::sim(10.0, 1);
        opts.workers = 1;
        opts.publish_targets.clear();
        opts.stdout = false;
        opts.link.max_vehicles = opts.link.max_vehicles.max(vehicles as usize + 8);
        // Ingest only: every vehicle's telemetry reaches its worker.
        opts.admission.utilisation = f64::INFINITY;
        let tlog = std::env::temp_dir().join(format!("uavbeam-ingest-{}-{rate}.tlog", std::process::id()));
        let _ = std::fs::remove_file(&tlog);
        opts.tlog = Some(tlog.clone());
        let row = rt.block_on(async {
            let mavlink = bind_big("127.0.0.1:0".parse().expect("literal"))?;
            let truth = tokio::net::UdpSocket::bind("127.0.0.1:0").await?;
            let addr = mavlink.local_addr()?;
            let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
            let svc = tokio::spawn(uavbeam_station::service::run(opts, Sockets { mavlink, truth: Some(truth), metrics: None }, async {
                let _ = stop_rx.await;
            }));
            tokio::time::sleep(Duration::from_millis(100)).await;
            let sender = std::thread::spawn(move || pace(addr, &frames, rate / fpd as f64, fpd));
            let (sent, elapsed) = sender.join().map_err(|_| anyhow::anyhow!("sender panicked"))??;
            // Let the service drain its socket buffer before stopping.
            tokio::time::sleep(Duration::from_millis(300)).await;
            let _ = stop_tx.send(());
            let summary = svc.await??;
            let ingested = summary.frames_in;
            Ok::<_, anyhow::Error>(IngestRow {
                frames_per_datagram: fpd,
                offered_per_s: rate,
                sent,
                ingested,
                accepted: ingested.saturating_sub(summary.frames_rejected),
                lost: sent.saturating_sub(ingested),
                achieved_per_s: sent as f64 / elapsed,
                tlog_frames: summary.tlog_frames,
            })
        })?;
        let _ = std::fs::remove_file(&tlog);
        eprintln!(
            "{} frame(s)/datagram  offered {:>9.0}/s  sent {:>8}  ingested {:>8}  lost {:>6}  achieved {:>9.0}/s  tlog {:>8}",
            row.frames_per_datagram, row.offered_per_s, row.sent, row.ingested, row.lost, row.achieved_per_s, row.tlog_frames
        );
        rows.push(row);
    }
    let max_lossless_per_s = rows.iter().filter(|r| r.lost == 0).map(|r| r.achieved_per_s).fold(0.0, f64::max);
    let pymavlink_parse_per_s = pymavlink_rate(&telemetry_frames(vehicles, 2000, (base.site.lat_deg, base.site.lon_deg, base.site.alt_m)));
    Ok(IngestReport { rows, max_lossless_per_s, pymavlink_parse_per_s, vehicles, seconds_per_rate: seconds })
}

/// A MAVLink socket with a large receive buffer: bursts from many vehicles
/// must not overflow the kernel queue between two reads.
fn bind_big(addr: SocketAddr) -> anyhow::Result<tokio::net::UdpSocket> {
    let s = socket2::Socket::new(socket2::Domain::IPV4, socket2::Type::DGRAM, Some(socket2::Protocol::UDP))?;
    let _ = s.set_recv_buffer_size(8 << 20);
    s.bind(&addr.into())?;
    s.set_nonblocking(true)?;
    Ok(tokio::net::UdpSocket::from_std(s.into())?)
}

/// Send `datagrams` (`fpd` frames each) at `rate` datagrams per second;
/// returns the number of frames sent and the seconds it took.
fn pace(to: SocketAddr, datagrams: &[Vec<u8>], rate: f64, fpd: usize) -> anyhow::Result<(u64, f64)> {
    let sock = UdpSocket::bind("127.0.0.1:0")?;
    sock.connect(to)?;
    let t0 = Instant::now();
    let mut sent = 0u64;
    for f in datagrams {
        // Stay on schedule: wait while ahead of it.
        let due = Duration::from_secs_f64(sent as f64 / rate);
        loop {
            let ahead = due.saturating_sub(t0.elapsed());
            if ahead.is_zero() {
                break;
            }
            if ahead > Duration::from_micros(200) {
                std::thread::sleep(Duration::from_micros(100));
            } else {
                std::hint::spin_loop();
            }
        }
        if sock.send(f).is_ok() {
            sent += 1;
        }
    }
    Ok((sent * fpd as u64, t0.elapsed().as_secs_f64()))
}

/// pymavlink's parse rate on the same frames (the venv's interpreter).
fn pymavlink_rate(frames: &[Vec<u8>]) -> Option<f64> {
    let py = venv_python()?;
    let blob: Vec<u8> = frames.concat();
    let path = std::env::temp_dir().join(format!("uavbeam-ingest-{}.bin", std::process::id()));
    std::fs::write(&path, &blob).ok()?;
    let script = "import sys, time\nfrom pymavlink.dialects.v20 import common as m\nd = open(sys.argv[1], 'rb').read()\nmav = m.MAVLink(None)\nt = time.perf_counter()\nn = len(mav.parse_buffer(d) or [])\nprint(n / (time.perf_counter() - t))";
    let out = std::process::Command::new(py).args(["-c", script]).arg(&path).output().ok()?;
    let _ = std::fs::remove_file(&path);
    String::from_utf8_lossy(&out.stdout).trim().parse().ok()
}

/// The project's venv interpreter: `$UAVBEAM_PYTHON`, else `.venv/bin/python`
/// in the working directory or in the repository this binary was built from.
fn venv_python() -> Option<std::path::PathBuf> {
    if let Some(p) = std::env::var_os("UAVBEAM_PYTHON") {
        return Some(p.into());
    }
    let repo = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    [std::path::PathBuf::from(".venv/bin/python"), repo.join(".venv/bin/python")].into_iter().find(|p| p.is_file())
}
