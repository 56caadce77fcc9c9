//! Wire compatibility with pymavlink (the reference implementation most ground-station tooling uses).
//! Runs `tests/python/mavcompat.py` with the repository's `.venv/bin/python`; skipped,
//! with a note, when there is no venv (create one: `python3 -m venv .venv &&
//! .venv/bin/pip install -r tests/python-requirements.txt`; CI's `.ci/run` does).
mod support;

use mavlink::dialects::common::*;
use mavlink::{MavHeader, MavlinkVersion, SigningConfig, SigningData};
use serde_json::Value;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;
use uavbeam_station::link::codec::{self, Scanned};
use uavbeam_station::link::{LinkConfig, LinkEvent, LinkState, OutgoingKind, SigningKey, TelemetryData};
use uavbeam_station::link::tlog::TlogWriter;

fn python() -> Option<PathBuf> {
    support::prerequisites::venv_python()
}

fn run(py: &PathBuf, args: &[&str]) -> Value {
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/python/mavcompat.py");
    let out = Command::new(py)
        .arg(&script)
        .args(args)
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "mavcompat.py {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON from mavcompat.py")
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn unhex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex"))
        .collect()
}

fn vehicle_frame(version: MavlinkVersion, msg: &MavMessage) -> Vec<u8> {
    let h = MavHeader {
        system_id: 1,
        component_id: 1,
        sequence: 3,
    };
    let mut out = Vec::new();
    mavlink::write_versioned_msg(&mut out, version, h, msg).expect("encode");
    out
}

fn src() -> SocketAddr {
    "127.0.0.1:14555".parse().expect("addr")
}

fn contacted(cfg: LinkConfig) -> LinkState {
    let mut s = LinkState::new(cfg);
    let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        ..HEARTBEAT_DATA::default()
    });
    s.on_datagram(
        Duration::ZERO,
        src(),
        &vehicle_frame(MavlinkVersion::V2, &hb),
    );
    s
}

#[test]
fn pymavlink_reads_a_tlog_we_recorded() {
    let Some(py) = python() else { return };
    let dir = std::env::temp_dir().join(format!("uavbeam-pymav-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let path = dir.join("ours.tlog");
    let _ = std::fs::remove_file(&path);

    let mut s = LinkState::new(LinkConfig::default());
    let mut w = TlogWriter::create(&path).expect("create");
    let t0 = 1_436_056_003_484_195u64;
    let msgs = [
        (
            MavlinkVersion::V1,
            MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
                ..HEARTBEAT_DATA::default()
            }),
        ),
        (
            MavlinkVersion::V2,
            MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                time_boot_ms: 500,
                lat: -353_632_610,
                lon: 1_491_652_300,
                alt: 584_000,
                hdg: u16::MAX,
                ..GLOBAL_POSITION_INT_DATA::default()
            }),
        ),
        (
            MavlinkVersion::V1,
            MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms: 510,
                roll: 0.25,
                ..ATTITUDE_DATA::default()
            }),
        ),
        (
            MavlinkVersion::V2,
            MavMessage::ATTITUDE(ATTITUDE_DATA {
                time_boot_ms: 530,
                yaw: -1.5,
                ..ATTITUDE_DATA::default()
            }),
        ),
    ];
    for (i, (v, m)) in msgs.iter().enumerate() {
        let t = t0 + 20_000 * i as u64;
        s.on_datagram_record(
            Duration::from_millis(20 * i as u64),
            src(),
            &vehicle_frame(*v, m),
            |f| {
                w.write_frame(t, f).expect("write");
            },
        );
    }
    w.finish().expect("flush");

    let res = run(&py, &["read-tlog", path.to_str().expect("utf8 path")]);
    let got = res["messages"].as_array().expect("messages");
    assert_eq!(res["bad"], 0);
    let types: Vec<&str> = got
        .iter()
        .map(|m| m["type"].as_str().expect("type"))
        .collect();
    assert_eq!(
        types,
        ["HEARTBEAT", "GLOBAL_POSITION_INT", "ATTITUDE", "ATTITUDE"]
    );
    let v2: Vec<bool> = got
        .iter()
        .map(|m| m["mavlink2"].as_bool().expect("bool"))
        .collect();
    assert_eq!(v2, [false, true, false, true]);
    for (i, m) in got.iter().enumerate() {
        let t = m["t_us"].as_i64().expect("t_us");
        let want = (t0 + 20_000 * i as u64) as i64;
        assert!((t - want).abs() <= 2, "timestamp {t} vs {want}");
        assert_eq!(
            (m["sysid"].as_i64(), m["compid"].as_i64()),
            (Some(1), Some(1))
        );
    }
    assert_eq!(got[1]["lat"], -353_632_610);
    assert_eq!(got[1]["hdg"], 65_535);
    assert!((got[2]["roll"].as_f64().expect("roll") - 0.25).abs() < 1e-7);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn pymavlink_parses_our_heartbeat_and_command_long() {
    let Some(py) = python() else { return };
    let mut s = contacted(LinkConfig::default());
    let out = s.poll(Duration::from_millis(10));
    assert_eq!(out.len(), 2);
    assert_eq!(out[0].kind, OutgoingKind::Heartbeat);
    let res = run(&py, &["parse", &hex(&out[0].bytes), &hex(&out[1].bytes)]);
    let m = res["messages"].as_array().expect("messages");
    assert_eq!(m.len(), 2, "{res}");
    assert_eq!(m[0]["type"], "HEARTBEAT");
    assert_eq!(m[0]["mavlink2"], true);
    assert_eq!(
        (m[0]["sysid"].as_i64(), m[0]["compid"].as_i64()),
        (Some(250), Some(190))
    );
    assert_eq!(m[0]["mav_type"], 5, "MAV_TYPE_ANTENNA_TRACKER");
    assert_eq!(m[0]["autopilot"], 8, "MAV_AUTOPILOT_INVALID");
    assert_eq!(m[0]["system_status"], 4, "MAV_STATE_ACTIVE");
    assert_eq!(m[1]["type"], "COMMAND_LONG");
    assert_eq!(m[1]["command"], 511);
    assert_eq!(m[1]["param1"], 33.0);
    assert_eq!(m[1]["param2"], 50_000.0);
    assert_eq!(
        (
            m[1]["target_system"].as_i64(),
            m[1]["target_component"].as_i64()
        ),
        (Some(1), Some(1))
    );
    assert_eq!(m[1]["confirmation"], 0);
}

#[test]
fn pymavlink_verifies_our_signatures() {
    let Some(py) = python() else { return };
    let key = [0x5Au8; 32];
    let cfg = LinkConfig {
        signing_key: Some(SigningKey::from_bytes(key)),
        ..LinkConfig::default()
    };
    // The vehicle signs too (signing configured, unsigned still allowed).
    let mut s = LinkState::new(cfg);
    let sd = SigningData::from_config(SigningConfig::new(key, 2, true, true));
    let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
        ..HEARTBEAT_DATA::default()
    });
    let mut f = Vec::new();
    mavlink::write_v2_msg_signed(
        &mut f,
        MavHeader {
            system_id: 1,
            component_id: 1,
            sequence: 0,
        },
        &hb,
        Some(&sd),
    )
    .expect("sign");
    assert!(matches!(
        s.on_datagram(Duration::ZERO, src(), &f)[..],
        [LinkEvent::VehicleNew { .. }]
    ));
    let out = s.poll(Duration::from_millis(10));
    let hexes: Vec<String> = out.iter().map(|o| hex(&o.bytes)).collect();
    let key_hex = hex(&key);
    let mut args = vec!["parse", "--key", key_hex.as_str()];
    args.extend(hexes.iter().map(String::as_str));
    let res = run(&py, &args);
    assert_eq!(
        (res["goodsig"].as_i64(), res["badsig"].as_i64()),
        (Some(2), Some(0)),
        "{res}"
    );
    let types: Vec<&str> = res["messages"]
        .as_array()
        .expect("msgs")
        .iter()
        .map(|m| m["type"].as_str().expect("t"))
        .collect();
    assert_eq!(types, ["HEARTBEAT", "COMMAND_LONG"]);
    // With the wrong key pymavlink refuses them.
    let wrong = hex(&[0x11u8; 32]);
    let mut args = vec!["parse", "--key", wrong.as_str()];
    args.extend(hexes.iter().map(String::as_str));
    let res = run(&py, &args);
    assert_eq!(res["goodsig"], 0, "{res}");
}

#[test]
fn we_parse_pymavlink_frames_v1_and_v2() {
    let Some(py) = python() else { return };
    let res = run(&py, &["build"]);
    let frames = res["frames"].as_array().expect("frames");
    assert_eq!(frames.len(), 8);
    let mut s = LinkState::new(LinkConfig::default());
    let mut all = Vec::new();
    for (i, f) in frames.iter().enumerate() {
        let bytes = unhex(f["hex"].as_str().expect("hex"));
        let version = f["version"].as_i64().expect("version");
        let want = &f["fields"];
        // Framing and decoding.
        let items: Vec<_> = codec::scan(&bytes).collect();
        let [Scanned::Frame(raw)] = items.as_slice() else {
            panic!("frame {i}: {items:?}");
        };
        assert_eq!(
            raw.version,
            if version == 1 {
                MavlinkVersion::V1
            } else {
                MavlinkVersion::V2
            }
        );
        assert_eq!((raw.sysid, raw.compid), (7, 1));
        let msg = raw.parse().expect("decode");
        match (&msg, want["type"].as_str().expect("type")) {
            (MavMessage::HEARTBEAT(h), "HEARTBEAT") => {
                assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA);
                assert_eq!(h.mavtype, MavType::MAV_TYPE_QUADROTOR);
            }
            (MavMessage::GLOBAL_POSITION_INT(g), "GLOBAL_POSITION_INT") => {
                assert_eq!(i64::from(g.lat), want["lat"].as_i64().expect("lat"));
                assert_eq!(i64::from(g.vy), want["vy"].as_i64().expect("vy"));
                assert_eq!(
                    i64::from(g.time_boot_ms),
                    want["time_boot_ms"].as_i64().expect("t")
                );
            }
            (MavMessage::ATTITUDE(a), "ATTITUDE") => {
                assert!((f64::from(a.yaw) - want["yaw"].as_f64().expect("yaw")).abs() < 1e-6);
            }
            (MavMessage::COMMAND_ACK(a), "COMMAND_ACK") => {
                assert_eq!(a.command, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL);
                assert_eq!(a.result, MavResult::MAV_RESULT_ACCEPTED);
            }
            (m, t) => panic!("frame {i}: decoded {m:?}, pymavlink built {t}"),
        }
        all.extend(bytes);
    }
    // All eight frames in one datagram through the link: a new vehicle, two
    // positions and two attitudes (SI), no rejections.
    let ev = s.on_datagram(Duration::from_millis(5), src(), &all);
    assert!(matches!(ev[0], LinkEvent::VehicleNew { .. }), "{ev:?}");
    assert!(
        !ev.iter().any(|e| matches!(e, LinkEvent::Rejected { .. })),
        "{ev:?}"
    );
    let tel: Vec<_> = ev
        .iter()
        .filter_map(|e| match e {
            LinkEvent::Telemetry { data, .. } => Some(*data),
            _ => None,
        })
        .collect();
    assert_eq!(tel.len(), 4);
    match tel[0] {
        TelemetryData::Position(p) => {
            assert!((p.lat_deg + 35.363261).abs() < 1e-9);
            assert_eq!(p.vel_ned_mps, [1.5, -0.2, 0.05]);
            assert!((p.heading_rad.expect("hdg") - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(s.counters().frames_v1, 4);
    assert_eq!(s.counters().frames_v2, 4);
}
