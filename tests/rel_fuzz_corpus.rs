//! The fuzz targets' properties (fuzz/checks.rs) over the committed seed corpora and regression inputs, on the stable toolchain, in every `cargo test`.
//! `write_seed_corpora` (ignored) regenerates the seeds: `cargo test --release --test
//! rel_fuzz_corpus -- --ignored`.
mod support;
#[path = "../fuzz/checks.rs"]
mod checks;

use mavlink::dialects::common::*;
use support::faults::{frame, frame_v1};
use std::path::{Path, PathBuf};
use uavbeam_station::frontend::protocol::{self, Direction, Body, ErrorCode, ErrorReply, MeasureReply, MeasureRequest, Packet, Phase, SteerAck, SteerRequest};
use uavbeam_core::vehicle::VehicleKey;
use uavbeam_station::link::tlog::TlogWriter;

type Check = (&'static str, fn(&[u8]));
const TARGETS: [Check; 4] = [
    ("link_datagram", checks::link_datagram),
    ("frontend_protocol", checks::frontend_protocol),
    ("config_toml", checks::config_toml),
    ("tlog_reader", checks::tlog_reader),
];

fn fuzz_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("fuzz")
}

fn files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir).map(|r| r.filter_map(|e| e.ok().map(|e| e.path())).filter(|p| p.is_file()).collect()).unwrap_or_default();
    v.sort();
    v
}

#[test]
fn corpora_and_regressions_hold_the_fuzz_properties() {
    for (name, check) in TARGETS {
        let mut n = 0;
        for sub in ["corpus", "regressions"] {
            for f in files(&fuzz_dir().join(sub).join(name)) {
                let data = std::fs::read(&f).unwrap();
                check(&data);
                n += 1;
            }
        }
        eprintln!("{name}: {n} inputs");
        assert!(n > 0, "no seeds for {name}");
    }
}

fn write(target: &str, name: &str, data: &[u8]) {
    let dir = fuzz_dir().join("corpus").join(target);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(name), data).unwrap();
}

#[test]
#[ignore]
fn write_seed_corpora() {
    // link_datagram: telemetry of a vehicle (v2, v1, signed), acks, several
    // frames in one datagram, datagrams separated by 0xAA.
    let gpi = |t: u32, lat: i32| MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA { time_boot_ms: t, lat, lon: 1_491_652_300, alt: 700_000, relative_alt: 100_000, vx: 100, vy: -50, vz: 0, hdg: 9000 });
    let att = |t: u32| MavMessage::ATTITUDE(ATTITUDE_DATA { time_boot_ms: t, roll: 0.1, pitch: -0.05, yaw: 1.0, rollspeed: 0.01, pitchspeed: 0.0, yawspeed: 0.02 });
    let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA { autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, mavtype: MavType::MAV_TYPE_QUADROTOR, ..Default::default() });
    let ack = MavMessage::COMMAND_ACK(COMMAND_ACK_DATA { command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, result: MavResult::MAV_RESULT_ACCEPTED, ..Default::default() });
    let mut flight = Vec::new();
    for i in 0..8u32 {
        flight.extend(frame(1, 1, i as u8, &gpi(1000 + 50 * i, -353_632_610 + 100 * i as i32)));
        flight.push(0xAA);
        flight.extend(frame(1, 1, i as u8, &att(1000 + 50 * i)));
        flight.push(0xAA);
    }
    write("link_datagram", "flight_v2", &flight);
    let mut v1 = frame_v1(2, 1, 0, &hb);
    v1.push(0xAA);
    v1.extend(frame_v1(2, 1, 1, &gpi(500, -353_600_000)));
    v1.push(0xAA);
    v1.extend(frame_v1(2, 1, 2, &ack));
    write("link_datagram", "v1_hb_gpi_ack", &v1);
    let mut multi = frame(3, 1, 0, &hb);
    multi.extend(frame(3, 1, 1, &gpi(100, -353_632_610)));
    multi.extend(frame_v1(3, 1, 2, &att(100)));
    write("link_datagram", "one_datagram_three_frames", &multi);
    let sd = mavlink::SigningData::from_config(mavlink::SigningConfig::new([7; 32], 0, true, false));
    let mut signed = vec![0x80];
    for i in 0..4u32 {
        let mut b = Vec::new();
        let h = mavlink::MavHeader { system_id: 4, component_id: 1, sequence: i as u8 };
        mavlink::write_v2_msg_signed(&mut b, h, &gpi(200 + 50 * i, -353_632_610), Some(&sd)).unwrap();
        signed.push(0xAA);
        signed.extend(b);
    }
    write("link_datagram", "signed_key7", &signed);
    let mut jump = frame(5, 1, 0, &gpi(1000, -353_632_610));
    jump.push(0xAA);
    jump.extend(frame(5, 1, 1, &gpi(1050, -353_542_678)));
    write("link_datagram", "position_jump", &jump);

    // frontend_protocol: one packet of each body.
    let v = VehicleKey { sysid: 1, compid: 1 };
    let beams = vec![Direction { u: 0.1, v: -0.2 }, Direction { u: 0.3, v: 0.25 }];
    let packets = [
        ("measure_ideal", Body::Measure(MeasureRequest { vehicle: v, k: 7, phase: Phase::Ideal, beams: beams.clone() })),
        ("measure_quantised", Body::Measure(MeasureRequest { vehicle: v, k: 8, phase: Phase::Quantised { bits: 6 }, beams: beams.clone() })),
        ("measure_codes", Body::Measure(MeasureRequest { vehicle: v, k: 9, phase: Phase::Codes { bits: 2, n_elements: 4, codes: vec![0, 1, 2, 3, 3, 2, 1, 0] }, beams })),
        ("measure_reply", Body::MeasureReply(MeasureReply { vehicle: v, t_meas_us: 1_700_000_000_000_000, duration_us: 120, magnitudes: vec![0.5, 0.25] })),
        ("steer", Body::Steer(SteerRequest { vehicle: v, k: 10, phase: Phase::Quantised { bits: 6 }, beam: Direction { u: 0.0, v: 0.5 } })),
        ("steer_ack", Body::SteerAck(SteerAck { vehicle: v, t_us: 1_700_000_000_000_001, gain: Some(0.99), se: Some(12.3) })),
        ("error", Body::Error(ErrorReply { code: ErrorCode::UnknownVehicle, message: "no such vehicle".into() })),
    ];
    for (name, body) in packets {
        match protocol::encode(&Packet { request_id: 42, body }) {
            Ok(b) => write("frontend_protocol", name, &b),
            Err(e) => eprintln!("seed {name} not encodable: {e}"),
        }
    }

    // config_toml: the defaults and a few overrides.
    let default = std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("config/default.toml")).unwrap();
    write("config_toml", "default", default.as_bytes());
    write("config_toml", "mavlink", b"[mavlink]\nmax_vehicles = 8\nevict_after_s = 30\nrequire_signed = false\nheartbeat_period_ms = 200\n");
    write("config_toml", "tracker", b"[tracker]\nscheme = \"gpr-analog\"\npredictor = \"kalman\"\npilot_period_ms = 20\n[array]\nnx = 4\nny = 4\n");
    write("config_toml", "site", b"[site]\nlat = 47.5\nlon = -122.3\nalt_m = 30.0\n");

    // tlog_reader: a recorded flight.
    let mut w = TlogWriter::new(Vec::new());
    for i in 0..20u32 {
        let m = if i % 2 == 0 { gpi(1000 + 50 * i, -353_632_610) } else { att(1000 + 50 * i) };
        let f = if i % 5 == 0 { frame_v1(1, 1, i as u8, &m) } else { frame(1, 1, i as u8, &m) };
        w.write_frame(1_700_000_000_000_000 + u64::from(i) * 50_000, &f).unwrap();
    }
    let bytes = w.finish().unwrap();
    write("tlog_reader", "flight", &bytes);
    write("tlog_reader", "truncated_tail", &bytes[..bytes.len() - 7]);
}
