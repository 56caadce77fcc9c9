//! No data lost: the real `uavbeam gs` binary records every frame it received before SIGTERM to its .tlog (count sent vs recorded), prints its JSON summary on stderr, and never logs its signing key (run at RUST_LOG=trace with a key configured).
mod support;

use mavlink::dialects::common::*;
use support::faults::*;
use std::io::{BufRead, BufReader, Read};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use uavbeam_station::link::tlog::TlogReader;

/// System-wide UDP receive-buffer drops (kernel), from /proc/net/snmp.
fn udp_rcvbuf_errors() -> u64 {
    let t = std::fs::read_to_string("/proc/net/snmp").unwrap_or_default();
    let rows: Vec<Vec<&str>> = t.lines().filter(|l| l.starts_with("Udp:")).map(|l| l.split_whitespace().collect()).collect();
    if rows.len() < 2 {
        return 0;
    }
    rows[0].iter().position(|h| *h == "RcvbufErrors").and_then(|i| rows[1].get(i)?.parse().ok()).unwrap_or(0)
}

fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// The last top-level JSON object in `text` (the summary is pretty-printed).
fn last_json(text: &str) -> Option<serde_json::Value> {
    let start = text.rfind("\n{").map(|i| i + 1).or_else(|| text.starts_with('{').then_some(0))?;
    serde_json::from_str(&text[start..]).ok()
}

#[test]
fn every_frame_received_before_sigterm_is_in_the_tlog() {
    let dir = std::env::temp_dir().join(format!("uavbeam-rel-sigterm-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let tlog = dir.join("gs.tlog");
    let _ = std::fs::remove_file(&tlog);
    let key: [u8; 32] = std::array::from_fn(|i| 0xC0 ^ (i as u8 * 7));
    let key_hex: String = key.iter().map(|b| format!("{b:02x}")).collect();
    let key_file = dir.join("key");
    std::fs::write(&key_file, &key_hex).unwrap();
    let cfg = dir.join("gs.toml");
    std::fs::write(&cfg, format!("[mavlink]\nsigning_key_file = {:?}\nrequire_signed = false\n", key_file.display().to_string())).unwrap();
    let (mav_port, truth_port) = (free_port(), free_port());
    let mut child = Command::new(env!("CARGO_BIN_EXE_uavbeam"))
        .args(["gs", "--config"])
        .arg(&cfg)
        .args(["--mavlink", &format!("udpin:127.0.0.1:{mav_port}"), "--truth", &format!("udpin:127.0.0.1:{truth_port}"), "--tlog"])
        .arg(&tlog)
        .env("RUST_LOG", "trace")
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .expect("start uavbeam gs");
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut log = String::new();
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let mut line = String::new();
        if stderr.read_line(&mut line).unwrap_or(0) == 0 || Instant::now() > deadline {
            panic!("gs did not start: {log}");
        }
        log.push_str(&line);
        if line.contains("ground station running") {
            break;
        }
    }
    // Keep draining stderr so the child never blocks on a full pipe.
    let drain = std::thread::spawn(move || {
        let mut rest = String::new();
        let _ = stderr.read_to_string(&mut rest);
        rest
    });

    // A vehicle's telemetry as fast as one socket sends it, then SIGTERM
    // immediately after the last datagram left.
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let to = format!("127.0.0.1:{mav_port}");
    let n = 6000u32;
    let drops_before = udp_rcvbuf_errors();
    let t0 = Instant::now();
    let mut sent = 0u64;
    for i in 0..n {
        let m = if i % 3 == 0 {
            MavMessage::HEARTBEAT(HEARTBEAT_DATA { autopilot: MavAutopilot::MAV_AUTOPILOT_PX4, ..Default::default() })
        } else {
            MavMessage::ATTITUDE(ATTITUDE_DATA { time_boot_ms: 1000 + i, roll: 0.01, ..Default::default() })
        };
        // Mixed MAVLink 1 and 2; every frame is CRC-valid, so every one must be recorded.
        let b = if i % 5 == 0 { frame_v1(7, 1, i as u8, &m) } else { frame(7, 1, i as u8, &m) };
        sock.send_to(&b, &to).unwrap();
        sent += 1;
        // ~20 000 frames/s: a backlog builds behind the GS's trace logging,
        // but stays within its socket buffer.
        if i % 100 == 99 {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    let send_s = t0.elapsed().as_secs_f64();
    let pid = child.id().to_string();
    assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    let status = child.wait().unwrap();
    log.push_str(&drain.join().unwrap());
    assert!(status.success(), "gs exit {status:?}: {}", &log[log.len().saturating_sub(2000)..]);

    let kernel_drops = udp_rcvbuf_errors() - drops_before;
    let summary = last_json(&log).expect("JSON summary on stderr");
    let recorded = TlogReader::open(&tlog).expect("tlog").filter_map(Result::ok).filter(|r| r.header.system_id == 7).count() as u64;
    let tlog_frames = summary["tlog_frames"].as_u64().unwrap();
    row(
        "rel_sigterm: SIGTERM of the real binary",
        "6 000 CRC-valid frames (v1 + v2) at ~20 000/s, SIGTERM right after the last",
        &format!("{sent} sent in {send_s:.2} s; kernel UDP drops {kernel_drops}"),
        &format!("exit 0, JSON summary on stderr (frames_in {}, tlog_frames {tlog_frames}, tlog_errors {})", summary["frames_in"], summary["tlog_errors"]),
        &format!("{recorded}/{sent} frames in the .tlog; signing key in the trace log: {}", log.contains(&key_hex)),
    );
    // Everything the GS received is recorded; everything sent was received,
    // unless the kernel dropped it before (a full socket buffer on a loaded
    // machine: counted system-wide in /proc/net/snmp, outside the GS).
    assert_eq!(recorded, summary["frames_in"].as_u64().unwrap(), "received but not recorded");
    assert_eq!(tlog_frames, recorded);
    assert!(recorded + kernel_drops >= sent, "frames lost on SIGTERM: {recorded} + {kernel_drops} kernel drops < {sent}");
    assert_eq!(summary["tlog_errors"].as_u64(), Some(0));
    assert!(log.contains("SIGTERM"), "the stop was the signal");
    assert!(!log.contains(&key_hex), "signing key logged");
    let raw_key_lossy = String::from_utf8_lossy(&key).to_string();
    assert!(!log.contains(&raw_key_lossy));
}
