//! The third-party-vehicle examples against the REAL `uavbeam` binary, as an operator pairs them (README, "Your own vehicle or simulator"): the GS runs as its own process (`uavbeam gs --frontend sim`, loopback ports), both example vehicles fly at once for ~6 s — `examples/pymavlink_vehicle.py` (sysid 42, circle) and `examples/mavsdk_vehicle.py` (sysid 43, figure-eight, MAVSDK 4 native binding: HEARTBEAT with MAV_AUTOPILOT_GENERIC and base_mode 0, SET_MESSAGE_INTERVAL acknowledged but rates unchanged) — and we read the published beam lines.
//! Then SIGTERM: the GS must exit 0 and print its JSON summary on stderr.
//!
//! Skips (saying so) without `.venv`; the MAVSDK vehicle alone is skipped when
//! the `mavsdk` package is missing. `.ci/run` installs both
//! (`tests/python-requirements.txt`).
mod support;
use std::collections::BTreeMap;
use std::io::Read;
use std::net::UdpSocket;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use uavbeam_station::publish::Line;

const FLIGHT_S: &str = "6";
const PYMAVLINK_SYSID: u8 = 42;
const MAVSDK_SYSID: u8 = 43;

/// A free loopback UDP port: bind an ephemeral socket and release it. The GS
/// binds it a moment later; a lost race is retried by [`start_gs`].
fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// The GS process, its stderr collected by a thread.
struct Gs {
    child: Child,
    stderr: Arc<Mutex<String>>,
    reader: Option<std::thread::JoinHandle<()>>,
    mavlink: u16,
    truth: u16,
}

impl Gs {
    fn stderr(&self) -> String {
        self.stderr.lock().unwrap().clone()
    }

    /// SIGTERM (via `kill`, no libc), then wait up to 10 s for the exit.
    fn terminate(mut self) -> (std::process::ExitStatus, String) {
        let pid = self.child.id().to_string();
        let st = Command::new("kill").args(["-TERM", &pid]).status().expect("run kill");
        assert!(st.success(), "kill -TERM {pid} failed");
        let deadline = Instant::now() + Duration::from_secs(10);
        let status = loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                break s;
            }
            if Instant::now() > deadline {
                let _ = self.child.kill();
                panic!("GS did not exit within 10 s of SIGTERM:\n{}", self.stderr());
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        if let Some(r) = self.reader.take() {
            let _ = r.join();
        }
        (status, self.stderr())
    }
}

impl Drop for Gs {
    fn drop(&mut self) {
        // Only on a failing test path: never leave the GS running.
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

/// Start `uavbeam gs` on fresh loopback ports, publishing to `publish`; wait
/// until its MAVLink socket listens. Retries on a lost port race.
fn start_gs(publish: u16) -> Gs {
    let bin = env!("CARGO_BIN_EXE_uavbeam");
    for attempt in 1..=3 {
        let (mavlink, truth) = (free_port(), free_port());
        let mut child = Command::new(bin)
            .args(["gs", "--mavlink", &format!("udpin:127.0.0.1:{mavlink}"), "--frontend", "sim"])
            .args(["--truth", &format!("udpin:127.0.0.1:{truth}"), "--publish", &format!("udpout:127.0.0.1:{publish}")])
            .env("NO_COLOR", "1")
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn uavbeam gs");
        let mut pipe = child.stderr.take().unwrap();
        let stderr = Arc::new(Mutex::new(String::new()));
        let sink = stderr.clone();
        let reader = std::thread::spawn(move || {
            let mut buf = [0u8; 4096];
            while let Ok(n) = pipe.read(&mut buf) {
                if n == 0 {
                    break;
                }
                sink.lock().unwrap().push_str(&String::from_utf8_lossy(&buf[..n]));
            }
        });
        let gs = Gs { child, stderr, reader: Some(reader), mavlink, truth };
        let deadline = Instant::now() + Duration::from_secs(10);
        let mut gs = gs;
        loop {
            if gs.stderr().contains("MAVLink link listening") {
                return gs;
            }
            if let Some(status) = gs.child.try_wait().unwrap() {
                let err = gs.stderr();
                eprintln!("GS attempt {attempt} exited ({status}) before listening:\n{err}");
                assert!(err.contains("cannot bind"), "GS failed to start:\n{err}");
                break; // port taken meanwhile: new ports
            }
            assert!(Instant::now() < deadline, "GS not listening after 10 s:\n{}", gs.stderr());
            std::thread::sleep(Duration::from_millis(20));
        }
    }
    panic!("could not start the GS on free ports in 3 attempts");
}


fn spawn_vehicle(py: &Path, script: &str, gs: &Gs, sysid: u8, pattern: &str, seed: &str) -> Child {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("examples").join(script);
    Command::new(py)
        .arg(script)
        .args(["--gcs", &format!("udpout:127.0.0.1:{}", gs.mavlink), "--truth", &format!("udpout:127.0.0.1:{}", gs.truth)])
        .args(["--site=-35.363261,149.165230,609", "--duration", FLIGHT_S, "--gps-sigma", "5"])
        .args(["--sysid", &sysid.to_string(), "--pattern", pattern, "--seed", seed])
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn example vehicle")
}

#[derive(Default)]
struct Seen {
    beams: usize,
    gains: Vec<f64>,
    streams_confirmed: u32,
}

#[test]
fn example_vehicles_are_tracked_by_the_real_binary() {
    let Some(py) = support::prerequisites::venv_python() else { return };
    let Some(()) = support::prerequisites::python_module(&py, "pymavlink") else { return };
    // Without MAVSDK only its vehicle is skipped (and under UAVBEAM_REQUIRE_ALL=1 the test fails).
    let with_mavsdk = support::prerequisites::python_module(&py, "mavsdk").is_some();
    let started = Instant::now();

    // Subscriber for the beam/status lines: we keep this socket bound.
    let sub = UdpSocket::bind("127.0.0.1:0").unwrap();
    sub.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    let gs = start_gs(sub.local_addr().unwrap().port());

    // The pymavlink vehicle flies the circle: its first fix has a yaw a hair
    // below 0, whose heading the example once rounded to 36000 cdeg (invalid,
    // rejected by the GS); 0 rejections below says it no longer does.
    let mut vehicles = vec![(PYMAVLINK_SYSID, spawn_vehicle(&py, "pymavlink_vehicle.py", &gs, PYMAVLINK_SYSID, "circle", "3"))];
    if with_mavsdk {
        vehicles.push((MAVSDK_SYSID, spawn_vehicle(&py, "mavsdk_vehicle.py", &gs, MAVSDK_SYSID, "eight", "4")));
    }

    // Read lines while they fly (and a moment after: lines already in flight).
    let mut seen: BTreeMap<u8, Seen> = BTreeMap::new();
    let mut buf = vec![0u8; 65536];
    let deadline = Instant::now() + Duration::from_secs(15);
    let mut all_done_at: Option<Instant> = None;
    loop {
        if let Ok(n) = sub.recv(&mut buf) {
            for line in String::from_utf8_lossy(&buf[..n]).lines() {
                match Line::parse(line) {
                    Ok(Line::Beam(b)) => {
                        assert_eq!(b.phase_codes.len(), 64);
                        let s = seen.entry(b.sysid).or_default();
                        s.beams += 1;
                        if let Some(g) = b.gain_achieved {
                            s.gains.push(g);
                        }
                    }
                    Ok(Line::Status(st)) => {
                        for v in st.vehicles {
                            let s = seen.entry(v.sysid).or_default();
                            s.streams_confirmed = s.streams_confirmed.max(v.streams_confirmed);
                        }
                    }
                    Ok(Line::Block(_)) => {}
                    Err(e) => panic!("unparsable published line ({e}): {line}"),
                }
            }
        }
        let done = vehicles.iter_mut().all(|(_, c)| c.try_wait().unwrap().is_some());
        match (done, all_done_at) {
            (true, None) => all_done_at = Some(Instant::now()),
            (true, Some(t)) if t.elapsed() > Duration::from_millis(300) => break,
            _ => {}
        }
        assert!(Instant::now() < deadline, "vehicles still flying after 15 s");
    }

    for (sysid, child) in vehicles {
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "vehicle {sysid} failed ({}):\n{err}", out.status);
        // Both vehicles answer the GS's two stream requests (MAVSDK: ACK only);
        // a retransmission (ACK late on a loaded machine) is answered too.
        let acked: u32 = err
            .split("acknowledged ")
            .nth(1)
            .and_then(|r| r.split_whitespace().next())
            .and_then(|n| n.parse().ok())
            .unwrap_or_else(|| panic!("vehicle {sysid}: no summary line:\n{err}"));
        assert!(acked >= 2, "vehicle {sysid} acknowledged {acked} stream requests:\n{err}");
        eprintln!("{}", err.trim());
    }

    let truth_port = gs.truth;
    let (status, stderr) = gs.terminate();
    assert!(status.success(), "GS exited with {status} after SIGTERM:\n{stderr}");
    assert!(stderr.contains("SIGTERM: shutting down"), "{stderr}");
    // Canonical connection strings: no deprecation warning; the start-up
    // says which front end and where its truth is expected.
    assert!(!stderr.contains("deprecated"), "{stderr}");
    assert!(stderr.contains("simulated one in process") && stderr.contains(&format!("expected on udpin:127.0.0.1:{truth_port}")), "{stderr}");
    // The summary: the GS's last stderr line, one JSON object.
    let json = stderr.lines().rev().find(|l| l.starts_with('{')).unwrap_or_else(|| panic!("no JSON summary on stderr:\n{stderr}"));
    let summary: serde_json::Value = serde_json::from_str(json.trim()).unwrap_or_else(|e| panic!("summary ({e}):\n{json}"));
    let in_summary: BTreeMap<u64, &serde_json::Value> =
        summary["vehicles"].as_array().expect("summary.vehicles").iter().map(|v| (v["sysid"].as_u64().unwrap(), v)).collect();

    let expected: Vec<u8> = if with_mavsdk { vec![PYMAVLINK_SYSID, MAVSDK_SYSID] } else { vec![PYMAVLINK_SYSID] };
    for sysid in expected {
        let s = seen.get(&sysid).unwrap_or_else(|| panic!("no beam command for sysid {sysid}"));
        let mean = s.gains.iter().sum::<f64>() / s.gains.len().max(1) as f64;
        let v = in_summary.get(&u64::from(sysid)).unwrap_or_else(|| panic!("sysid {sysid} not in the summary: {summary}"));
        eprintln!(
            "sysid {sysid}: {} beam commands, {} with achieved gain (mean {mean:.4}), streams confirmed {}; summary blocks {} gain_mean {} msgs_in {} rejected {}",
            s.beams, s.gains.len(), s.streams_confirmed, v["blocks"], v["gain_mean"], v["msgs_in"], v["msgs_rejected"]
        );
        assert!(s.gains.len() >= 300, "sysid {sysid}: only {} beam commands with achieved gain", s.gains.len());
        assert!(mean >= 0.97, "sysid {sysid}: mean achieved gain {mean}");
        assert_eq!(s.streams_confirmed, 2, "sysid {sysid}: the GS should count both stream requests ACKed");
        assert!(v["blocks"].as_u64().unwrap() >= 300, "{v}");
        // Telemetry used, not dropped (MAVSDK's timestamps and heartbeat are accepted).
        let (msgs, rejected) = (v["msgs_in"].as_u64().unwrap(), v["msgs_rejected"].as_u64().unwrap());
        assert!(msgs >= 200, "sysid {sysid}: only {msgs} messages");
        assert_eq!(rejected, 0, "sysid {sysid}: {rejected} of {msgs} messages rejected");
    }
    assert!(summary["lines_published"].as_u64().unwrap() > 0);
    eprintln!("examples_real: {:.1} s", started.elapsed().as_secs_f64());
}
