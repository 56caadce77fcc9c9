//! The simulated vehicle's bytes parse in pymavlink (the reference implementation): SIM_STATE with its degE7 extension fields, the UA_HAT NAMED_VALUE_FLOAT, GLOBAL_POSITION_INT, ATTITUDE, HEARTBEAT, COMMAND_ACK.
//! Runs `tests/python/mavcompat.py parse` with the repository's `.venv/bin/python`;
//! skipped, with a note, when there is no venv (create one: `python3 -m venv .venv &&
//! .venv/bin/pip install -r tests/python-requirements.txt`; CI's `.ci/run` does).
mod support;

use mavlink::dialects::common::*;
use mavlink::MavHeader;
use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;
use std::time::Duration;
use uavbeam_core::geodesy::Geodetic;
use uavbeam_station::link::codec::{self, Scanned};
use uavbeam_sim::{Faults, OutKind, Outgoing, SimVehicle, VehicleParams};

fn python() -> Option<PathBuf> {
    support::prerequisites::venv_python()
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn ours(bytes: &[u8]) -> Vec<MavMessage> {
    codec::scan(bytes)
        .map(|i| match i {
            Scanned::Frame(f) => f.parse().expect("decodes"),
            other => panic!("{other:?}"),
        })
        .collect()
}

fn close(a: &Value, b: f64) -> bool {
    a.as_f64()
        .is_some_and(|a| (a - b).abs() <= 1e-6 * b.abs().max(1.0))
}

#[test]
fn pymavlink_parses_the_simulated_vehicle() {
    let Some(py) = python() else { return };
    let site = Geodetic::new(-35.363261, 149.165230, 609.0).expect("site");
    let mut v =
        SimVehicle::new(site, 42, VehicleParams::default(), Faults::default(), 7).expect("vehicle");
    let out: Vec<Outgoing> = v.poll(Duration::from_millis(1_000));
    let pick = |k: OutKind| {
        out.iter()
            .rev()
            .find(|o| o.kind == k)
            .expect("kind present")
            .bytes
            .clone()
    };
    let truth = pick(OutKind::Truth);
    let gpi = pick(OutKind::Position);
    let att = pick(OutKind::Attitude);
    let hb = pick(OutKind::Heartbeat);
    let cmd = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: 33.0,
        param2: 100_000.0,
        command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        target_system: 42,
        target_component: 1,
        ..COMMAND_LONG_DATA::default()
    });
    let cmd = codec::encode_v2(
        MavHeader {
            system_id: 250,
            component_id: 190,
            sequence: 0,
        },
        &cmd,
        None,
    )
    .expect("encode");
    let ack = v
        .on_datagram(Duration::from_millis(1_000), &cmd)
        .pop()
        .expect("ack")
        .bytes;

    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/python/mavcompat.py");
    let args = [&truth, &gpi, &att, &hb, &ack].map(|b| hex(b));
    let res = Command::new(&py)
        .arg(&script)
        .arg("parse")
        .args(&args)
        .output()
        .expect("run python");
    assert!(
        res.status.success(),
        "mavcompat.py failed: {}",
        String::from_utf8_lossy(&res.stderr)
    );
    let res: Value = serde_json::from_slice(&res.stdout).expect("JSON");
    let m = res["messages"].as_array().expect("messages");
    let types: Vec<&str> = m
        .iter()
        .map(|x| x["type"].as_str().expect("type"))
        .collect();
    assert_eq!(
        types,
        [
            "SIM_STATE",
            "NAMED_VALUE_FLOAT",
            "GLOBAL_POSITION_INT",
            "ATTITUDE",
            "HEARTBEAT",
            "COMMAND_ACK"
        ],
        "{res}"
    );
    for x in m {
        assert_eq!(x["mavlink2"], true);
        assert_eq!(
            (x["sysid"].as_i64(), x["compid"].as_i64()),
            (Some(42), Some(1))
        );
    }

    // Field by field against what the mavlink crate decodes from the same bytes.
    let t = ours(&truth);
    let (MavMessage::SIM_STATE(s), MavMessage::NAMED_VALUE_FLOAT(nv)) = (&t[0], &t[1]) else {
        panic!("{t:?}")
    };
    assert_eq!(
        m[0]["lat_int"].as_i64(),
        Some(i64::from(s.lat_int)),
        "degE7 extension field survives"
    );
    assert_eq!(m[0]["lon_int"].as_i64(), Some(i64::from(s.lon_int)));
    assert!(s.lat_int != 0 && s.lon_int != 0);
    for (k, want) in [
        ("lat", s.lat),
        ("lon", s.lon),
        ("alt", s.alt),
        ("roll", s.roll),
        ("yaw", s.yaw),
        ("q1", s.q1),
        ("q4", s.q4),
        ("vn", s.vn),
        ("ve", s.ve),
        ("vd", s.vd),
    ] {
        assert!(
            close(&m[0][k], f64::from(want)),
            "SIM_STATE.{k}: {} vs {want}",
            m[0][k]
        );
    }
    assert_eq!(m[1]["name"], "UA_HAT");
    assert!(close(&m[1]["value"], f64::from(nv.value)));
    let MavMessage::GLOBAL_POSITION_INT(g) = &ours(&gpi)[0] else {
        panic!("GPI")
    };
    for (k, want) in [
        ("time_boot_ms", i64::from(g.time_boot_ms)),
        ("lat", i64::from(g.lat)),
        ("lon", i64::from(g.lon)),
        ("alt", i64::from(g.alt)),
        ("relative_alt", i64::from(g.relative_alt)),
        ("vx", i64::from(g.vx)),
        ("vy", i64::from(g.vy)),
        ("vz", i64::from(g.vz)),
        ("hdg", i64::from(g.hdg)),
    ] {
        assert_eq!(m[2][k].as_i64(), Some(want), "GLOBAL_POSITION_INT.{k}");
    }
    assert_eq!(g.time_boot_ms, 1_000);
    let MavMessage::ATTITUDE(a) = &ours(&att)[0] else {
        panic!("ATTITUDE")
    };
    assert_eq!(m[3]["time_boot_ms"].as_i64(), Some(1_000));
    assert!(
        close(&m[3]["roll"], f64::from(a.roll))
            && close(&m[3]["yaw"], f64::from(a.yaw))
            && close(&m[3]["yawspeed"], f64::from(a.yawspeed))
    );
    assert_eq!(m[4]["mav_type"], 1, "MAV_TYPE_FIXED_WING");
    assert_eq!(m[4]["autopilot"], 3, "MAV_AUTOPILOT_ARDUPILOTMEGA");
    assert_eq!(m[5]["command"], 511);
    assert_eq!(m[5]["result"], 0, "MAV_RESULT_ACCEPTED");
    assert_eq!(
        (
            m[5]["target_system"].as_i64(),
            m[5]["target_component"].as_i64()
        ),
        (Some(250), Some(190))
    );
}

#[test]
fn a_pymavlink_truth_script_drives_the_frontend_emulator() {
    use uavbeam_station::config::Config;
    use uavbeam_station::frontend::protocol::{self, Direction, Body, Packet, Phase, SteerRequest};
    use uavbeam_core::geodesy::LocalFrame;
    use uavbeam_core::vehicle::VehicleKey;
    use uavbeam_sim::{FrontendParams, FrontendServer};

    let Some(py) = python() else { return };
    // As in docs/truth-channel.md: SIM_STATE + UA_HAT packed by pymavlink.
    let script = r#"
import os
os.environ["MAVLINK20"] = "1"
from pymavlink.dialects.v20 import common as m2
mav = m2.MAVLink(None, srcSystem=9, srcComponent=1)
msg = m2.MAVLink_sim_state_message(
    q1=1, q2=0, q3=0, q4=0, roll=0, pitch=0, yaw=0.3,
    xacc=0, yacc=0, zacc=-9.81, xgyro=0, ygyro=0, zgyro=0,
    lat=-35.3627610, lon=149.1656300, alt=784.0, std_dev_horz=0, std_dev_vert=0,
    vn=0.0, ve=0.0, vd=0.0, lat_int=-353627610, lon_int=1491656300)
ua = m2.MAVLink_named_value_float_message(time_boot_ms=0, name=b"UA_HAT", value=-0.41)
print((msg.pack(mav) + ua.pack(mav)).hex())
"#;
    let out = Command::new(&py)
        .arg("-c")
        .arg(script)
        .output()
        .expect("run python");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let h = String::from_utf8(out.stdout).expect("utf8");
    let h = h.trim();
    let bytes: Vec<u8> = (0..h.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&h[i..i + 2], 16).expect("hex"))
        .collect();

    let cfg = Config::default();
    let mut fe = FrontendServer::new(FrontendParams {
        snr_db: 20.0,
        ..FrontendParams::from_config(&cfg)
    })
    .expect("server");
    fe.on_truth(0.0, &bytes);
    assert_eq!(
        (
            fe.stats().sim_states,
            fe.stats().ua_hats,
            fe.stats().sim_states_rejected
        ),
        (1, 1, 0)
    );
    // Where that is, computed here from the degE7 fields.
    let s = cfg.site;
    let frame = LocalFrame::new(Geodetic::new(s.lat_deg, s.lon_deg, s.alt_m).expect("site"))
        .expect("frame");
    let p = frame.to_enu(&Geodetic::new(-35.3627610, 149.1656300, 784.0).expect("uav"));
    let (u, v) = (p.x / p.norm(), p.y / p.norm());
    let mut steer = |u: f64, v: f64| {
        let req = Packet {
            request_id: 1,
            body: Body::Steer(SteerRequest {
                vehicle: VehicleKey {
                    sysid: 9,
                    compid: 1,
                },
                k: 0,
                phase: Phase::Ideal,
                beam: Direction { u, v },
            }),
        };
        let r = fe_reply(&mut fe, &protocol::encode(&req).expect("encode"));
        match r.body {
            Body::SteerAck(a) => a.gain.expect("gain"),
            other => panic!("{other:?}"),
        }
    };
    fn fe_reply(fe: &mut FrontendServer, req: &[u8]) -> Packet {
        protocol::decode(&fe.on_request(0.01, 0, req).expect("reply")).expect("decode")
    }
    assert!(steer(u, v) > 0.999, "beam at the scripted position");
    assert!(steer(u + 0.1, v) < 0.7);
}
