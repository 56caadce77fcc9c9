//! End-to-end wire compatibility with pymavlink: the ground station runs in process on ephemeral loopback ports; `examples/pymavlink_vehicle.py` (a vehicle written with pymavlink) streams telemetry to it and its true state to the in-process front-end emulator.
//! We check that the GS requested the streams (the vehicle ACKed), published beam
//! commands that keep the beam on the vehicle, and wrote a .tlog that pymavlink reads
//! back frame for frame.
mod support;
use std::process::Command;
use std::time::Duration;
use tokio::net::UdpSocket;
use uavbeam_station::publish::Line;
use uavbeam_station::service::{self, FrontEndSpec, ServiceOptions, Sockets};

fn options(publish: std::net::SocketAddr, tlog: std::path::PathBuf) -> ServiceOptions {
    let cfg = uavbeam_station::config::Config::from_sources(None).expect("default config");
    let mut o = ServiceOptions::from_config(&cfg).expect("options");
    o.frontend = FrontEndSpec::sim(10.0, 7);
    o.publish_targets = vec![publish];
    o.tlog = Some(tlog);
    o
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pymavlink_vehicle_is_tracked_and_tlog_reads_back() {
    let Some(py) = support::prerequisites::venv_python() else { return };
    let dir = std::env::temp_dir().join(format!("uavbeam-gs-py-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let tlog = dir.join("gs.tlog");
    let _ = std::fs::remove_file(&tlog);

    let mavlink = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let truth = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let sub = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let (gcs, truth_addr) = (mavlink.local_addr().unwrap(), truth.local_addr().unwrap());
    let opts = options(sub.local_addr().unwrap(), tlog.clone());
    let site = format!("{},{},{}", opts.site.lat_deg, opts.site.lon_deg, opts.site.alt_m);
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let gs = tokio::spawn(service::run(opts, Sockets { mavlink, truth: Some(truth), metrics: None }, async {
        let _ = stop_rx.await;
    }));

    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/pymavlink_vehicle.py");
    let vehicle = tokio::task::spawn_blocking(move || {
        Command::new(py)
            .args([script, "--gcs", &format!("udpout:{gcs}"), "--truth", &format!("udpout:{truth_addr}"), &format!("--site={site}")])
            .args(["--duration", "6", "--gps-sigma", "5", "--sysid", "42", "--seed", "3"])
            .output()
            .expect("run the pymavlink vehicle")
    });

    // Collect beam commands while the vehicle flies.
    let mut gains = Vec::new();
    let mut buf = vec![0u8; 65536];
    let deadline = tokio::time::Instant::now() + Duration::from_secs(7);
    while let Ok(Ok(n)) = tokio::time::timeout_at(deadline, sub.recv(&mut buf)).await {
        for line in std::str::from_utf8(&buf[..n]).unwrap().lines() {
            if let Ok(Line::Beam(b)) = Line::parse(line) {
                assert_eq!(b.sysid, 42);
                assert_eq!(b.phase_codes.len(), 64);
                if let Some(g) = b.gain_achieved {
                    gains.push(g);
                }
            }
        }
    }
    let out = vehicle.await.unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "vehicle failed: {stderr}");
    let _ = stop_tx.send(());
    let summary = gs.await.unwrap().expect("service ran");

    // The GS asked for both streams and the vehicle acknowledged them.
    assert!(stderr.contains("acknowledged 2 stream requests") || stderr.contains("acknowledged 3") || stderr.contains("acknowledged 4"), "{stderr}");
    // Tracked: ≥ 4 s of blocks at 100 Hz, achieved gain high throughout.
    assert!(gains.len() > 400, "only {} beam commands with achieved gain", gains.len());
    let mean = gains.iter().sum::<f64>() / gains.len() as f64;
    assert!(mean > 0.99, "mean achieved gain {mean}");
    // Real-time slack on a shared 2-core machine (the vehicle is a Python
    // busy loop here): misses must stay rare; capacity is measured by the bench.
    let blocks: u64 = summary.vehicles.iter().map(|v| v.block.blocks).sum();
    eprintln!("blocks {blocks}, deadline misses {}", summary.deadline_misses);
    assert!(summary.deadline_misses * 100 <= blocks, "{} misses in {blocks} blocks", summary.deadline_misses);

    // pymavlink reads our tlog back: as many frames as we recorded.
    let py = support::prerequisites::venv_python().unwrap();
    let count = Command::new(py)
        .args(["-c", "import sys; from pymavlink import mavutil\nm = mavutil.mavlink_connection(sys.argv[1], dialect='common')\nn = 0\nwhile m.recv_match(blocking=False) is not None: n += 1\nprint(n)"])
        .arg(&tlog)
        .output()
        .unwrap();
    let n: u64 = String::from_utf8_lossy(&count.stdout).trim().parse().expect("pymavlink count");
    assert_eq!(n, summary.tlog_frames, "pymavlink read {n} frames, GS recorded {}", summary.tlog_frames);
    assert!(n > 300);
}
