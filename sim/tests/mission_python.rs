//! examples/pymavlink_vehicle.py --pattern loiter|survey flies the Rust mission: its SIM_STATE truth, converted back to the site's ENU frame, lies on the trajectory `uavbeam_core::mission::Flight` computes for the same seed and sysid (within 1.5 m; the table is 100 Hz, the Python interpolates).
use std::net::UdpSocket;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use mavlink::dialects::common::MavMessage;
use uavbeam_core::geodesy::{Geodetic, LocalFrame};
use uavbeam_core::mission::{Flight, MissionParams, PatternKind};
use uavbeam_core::motion::MotionParams;
use uavbeam_sim::vehicle::{flight_rng, vehicle_seed};
use uavbeam_station::link::codec::{self, Scanned};

/// The repository's venv (made by .ci/run), else SKIP (a failure under UAVBEAM_REQUIRE_ALL=1).
fn venv_python() -> Option<PathBuf> {
    let py = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../.venv/bin/python");
    if py.is_file() {
        return Some(py);
    }
    let what = "no .venv/bin/python; create it with `python3 -m venv .venv && .venv/bin/pip install -r tests/python-requirements.txt` (.ci/run does)";
    assert!(std::env::var("UAVBEAM_REQUIRE_ALL").map_or(true, |v| v != "1"), "UAVBEAM_REQUIRE_ALL=1 but a test prerequisite is missing: {what}");
    eprintln!("SKIP: {what}");
    None
}

fn fly(py: &PathBuf, pattern: PatternKind, seed: u64, sysid: u8) {
    let gcs = UdpSocket::bind("127.0.0.1:0").unwrap();
    let truth = UdpSocket::bind("127.0.0.1:0").unwrap();
    truth.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    let site = (-35.363261, 149.165230, 609.0);
    let mut child = std::process::Command::new(py)
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/../examples/pymavlink_vehicle.py"))
        .args(["--gcs", &format!("udpout:{}", gcs.local_addr().unwrap()), "--truth", &format!("udpout:{}", truth.local_addr().unwrap())])
        .args([&format!("--site={},{},{}", site.0, site.1, site.2), "--duration", "4", "--gps-sigma", "0"])
        .args(["--pattern", pattern.name(), "--seed", &seed.to_string(), "--sysid", &sysid.to_string()])
        .args(["--sim-bin", env!("CARGO_BIN_EXE_uavbeam-sim")])
        .spawn()
        .expect("python");
    let frame = LocalFrame::new(Geodetic::new(site.0, site.1, site.2).unwrap()).unwrap();
    let mut got = Vec::new();
    let mut buf = [0u8; 2048];
    let end = Instant::now() + Duration::from_secs(20);
    while Instant::now() < end {
        match truth.recv(&mut buf) {
            Ok(n) => {
                for item in codec::scan(&buf[..n]) {
                    if let Scanned::Frame(f) = item {
                        if let Ok(MavMessage::SIM_STATE(s)) = f.parse() {
                            let g = Geodetic::new(s.lat_int as f64 * 1e-7, s.lon_int as f64 * 1e-7, s.alt as f64).unwrap();
                            got.push(frame.to_enu(&g));
                        }
                    }
                }
            }
            Err(_) if child.try_wait().unwrap().is_some() => break,
            Err(_) => {}
        }
    }
    let status = child.wait().unwrap();
    assert!(status.success(), "{pattern:?}: python exited with {status}");
    // The Rust flight of the same vehicle, at 1 kHz over the run and a margin.
    let mut rng = flight_rng(vehicle_seed(seed, sysid));
    let mut f = Flight::new(MotionParams::default(), &MissionParams::with_pattern(pattern), &mut rng).unwrap();
    let mut rust = Vec::new();
    for i in 0..6000 {
        let t = i as f64 * 1e-3;
        f.advance_to(t, &mut rng);
        rust.push(f.sample_at(t).unwrap().pos_enu);
    }
    assert!(got.len() > 200, "{pattern:?}: only {} SIM_STATE", got.len());
    let mut worst = 0.0f64;
    for p in &got {
        let d = rust.iter().map(|r| (r.xy() - p.xy()).norm()).fold(f64::INFINITY, f64::min);
        worst = worst.max(d);
        // Altitude: f32 `alt` in SIM_STATE (≈ 0.1 mm at 800 m).
        assert!((p.z - 175.0).abs() < 0.5, "{pattern:?}: up {}", p.z);
    }
    let spread = (got[got.len() - 1] - got[0]).xy().norm();
    eprintln!("{pattern:?}: {} SIM_STATE, farthest {worst:.3} m from the Rust trajectory, moved {spread:.0} m", got.len());
    assert!(worst < 1.5, "{pattern:?}: a SIM_STATE {worst:.2} m off the Rust trajectory");
    assert!(spread > 50.0, "{pattern:?}: moved only {spread:.0} m");
}

#[test]
fn pymavlink_example_flies_the_rust_missions() {
    let Some(py) = venv_python() else { return };
    fly(&py, PatternKind::Loiter, 3, 42);
    fly(&py, PatternKind::Survey, 4, 7);
}
