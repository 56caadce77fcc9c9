//! The sans-I/O link state machine, driven with synthetic datagrams built by the mavlink crate (MAVLink 1 and 2) and explicit time.

use mavlink::dialects::common::*;
use mavlink::{MavHeader, MavlinkReader, MavlinkVersion, SigningConfig, SigningData};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::net::SocketAddr;
use std::time::Duration;
use uavbeam_station::link::{
    LinkConfig, LinkEvent, LinkState, OutgoingKind, RejectReason, SigningKey, TelemetryData,
    VehicleKey,
};

const A: &str = "10.0.0.1:14555";
const B: &str = "10.0.0.2:14556";

fn addr(s: &str) -> SocketAddr {
    s.parse().expect("addr")
}

fn ms(v: u64) -> Duration {
    Duration::from_millis(v)
}

fn frame(version: MavlinkVersion, sysid: u8, msg: &MavMessage) -> Vec<u8> {
    let header = MavHeader {
        system_id: u32::from(sysid),
        component_id: 1,
        sequence: 0,
    };
    let mut out = Vec::new();
    mavlink::write_versioned_msg(&mut out, version, header, msg).expect("encode");
    out
}

fn v2(sysid: u8, msg: &MavMessage) -> Vec<u8> {
    frame(MavlinkVersion::V2, sysid, msg)
}

fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_QUADROTOR,
        autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

fn gpi(t: u32) -> GLOBAL_POSITION_INT_DATA {
    GLOBAL_POSITION_INT_DATA {
        time_boot_ms: t,
        lat: -353_632_610,
        lon: 1_491_652_300,
        alt: 600_000,
        relative_alt: 16_000,
        vx: 500,
        vy: -300,
        vz: -10,
        hdg: 27_000,
    }
}

fn att(t: u32) -> ATTITUDE_DATA {
    ATTITUDE_DATA {
        time_boot_ms: t,
        roll: 0.2,
        pitch: -0.1,
        yaw: 1.0,
        rollspeed: 0.01,
        pitchspeed: 0.0,
        yawspeed: -0.02,
    }
}

fn ack(result: MavResult) -> MavMessage {
    MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        result,
        progress: 0,
        result_param2: 0,
        target_system: 250,
        target_component: 190,
    })
}

/// Decode an outgoing datagram with the crate's own reader (independent of
/// our scanner): exactly one MAVLink 2 frame.
fn decode_out(bytes: &[u8]) -> (MavHeader, MavMessage) {
    let mut r = MavlinkReader::new(bytes);
    let (h, m) = r
        .read_message::<MavMessage>(MavlinkVersion::V2)
        .expect("our frame decodes");
    assert!(
        r.read_any_message::<MavMessage>().is_err(),
        "one frame per datagram"
    );
    assert_eq!(bytes[0], 0xFD, "MAVLink 2 out");
    (h, m)
}

fn command_of(bytes: &[u8]) -> COMMAND_LONG_DATA {
    match decode_out(bytes).1 {
        MavMessage::COMMAND_LONG(c) => c,
        other => panic!("expected COMMAND_LONG, got {other:?}"),
    }
}

fn telemetry(events: &[LinkEvent]) -> Vec<(VehicleKey, TelemetryData)> {
    events
        .iter()
        .filter_map(|e| match e {
            LinkEvent::Telemetry { vehicle, data, .. } => Some((*vehicle, *data)),
            _ => None,
        })
        .collect()
}

fn rejections(events: &[LinkEvent]) -> Vec<RejectReason> {
    events
        .iter()
        .filter_map(|e| match e {
            LinkEvent::Rejected { reason, .. } => Some(*reason),
            _ => None,
        })
        .collect()
}

const V1KEY: VehicleKey = VehicleKey {
    sysid: 1,
    compid: 1,
};

fn contacted() -> LinkState {
    let mut s = LinkState::new(LinkConfig::default());
    let ev = s.on_datagram(ms(0), addr(A), &v2(1, &heartbeat()));
    assert_eq!(
        ev,
        vec![LinkEvent::VehicleNew {
            vehicle: V1KEY,
            addr: addr(A).into()
        }]
    );
    s
}

#[test]
fn new_vehicle_gets_heartbeat_and_stream_requests_retried_until_ack() {
    let mut s = contacted();
    let out = s.poll(ms(10));
    assert_eq!(out.len(), 2, "{out:?}");
    assert!(out.iter().all(|o| o.addr == addr(A)));
    // HEARTBEAT: antenna tracker, autopilot invalid, our ids.
    let (h, m) = decode_out(&out[0].bytes);
    assert_eq!((h.system_id, h.component_id), (250, 190));
    match m {
        MavMessage::HEARTBEAT(hb) => {
            assert_eq!(hb.mavtype, MavType::MAV_TYPE_ANTENNA_TRACKER);
            assert_eq!(hb.autopilot, MavAutopilot::MAV_AUTOPILOT_INVALID);
        }
        other => panic!("{other:?}"),
    }
    // SET_MESSAGE_INTERVAL for GLOBAL_POSITION_INT at 50 ms, first transmission.
    let c = command_of(&out[1].bytes);
    assert_eq!(c.command, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL);
    assert_eq!((c.param1, c.param2), (33.0, 50_000.0));
    assert_eq!(
        (c.target_system, c.target_component, c.confirmation),
        (1, 1, 0)
    );

    // Nothing due half a second later.
    assert!(s.poll(ms(500)).is_empty());
    // One period later: heartbeat again and a retry (confirmation 1).
    let out = s.poll(ms(1010));
    let kinds: Vec<_> = out.iter().map(|o| o.kind).collect();
    assert_eq!(
        kinds,
        vec![
            OutgoingKind::Heartbeat,
            OutgoingKind::StreamRequest {
                msg_id: 33,
                attempt: 2
            }
        ]
    );
    assert_eq!(command_of(&out[1].bytes).confirmation, 1);
    // Still no ack: retried again.
    let out = s.poll(ms(2020));
    assert_eq!(command_of(&out[1].bytes).confirmation, 2);

    // ACK → next request (ATTITUDE at 20 ms) goes out immediately.
    let ev = s.on_datagram(
        ms(2100),
        addr(A),
        &v2(1, &ack(MavResult::MAV_RESULT_ACCEPTED)),
    );
    assert!(
        matches!(
            ev[..],
            [LinkEvent::StreamRequestAcked {
                msg_id: 33,
                accepted: true,
                ..
            }]
        ),
        "{ev:?}"
    );
    let out = s.poll(ms(2110));
    assert_eq!(out.len(), 1);
    let c = command_of(&out[0].bytes);
    assert_eq!((c.param1, c.param2, c.confirmation), (30.0, 20_000.0, 0));
    let ev = s.on_datagram(
        ms(2200),
        addr(A),
        &v2(1, &ack(MavResult::MAV_RESULT_ACCEPTED)),
    );
    assert!(matches!(
        ev[..],
        [LinkEvent::StreamRequestAcked { msg_id: 30, .. }]
    ));
    // Done: only heartbeats from now on.
    for t in (2300..4000).step_by(100) {
        s.on_datagram(ms(t), addr(A), &v2(1, &heartbeat()));
        for o in s.poll(ms(t)) {
            assert_eq!(o.kind, OutgoingKind::Heartbeat);
        }
    }
    let c = s.counters();
    assert_eq!(
        (c.commands_sent, c.command_retries, c.command_acks),
        (4, 2, 2)
    );
    assert_eq!(s.vehicle(&V1KEY).expect("vehicle").streams_confirmed, 2);
}

#[test]
fn refused_request_is_reported_and_not_retried() {
    let mut s = contacted();
    s.poll(ms(0));
    let ev = s.on_datagram(
        ms(100),
        addr(A),
        &v2(1, &ack(MavResult::MAV_RESULT_UNSUPPORTED)),
    );
    assert!(matches!(
        ev[..],
        [LinkEvent::StreamRequestAcked {
            msg_id: 33,
            accepted: false,
            ..
        }]
    ));
    assert_eq!(s.counters().command_failures, 1);
    // An ack for somebody else's command is ignored.
    let mut other = ack(MavResult::MAV_RESULT_ACCEPTED);
    if let MavMessage::COMMAND_ACK(a) = &mut other {
        a.target_system = 42;
    }
    s.poll(ms(110));
    assert!(s.on_datagram(ms(120), addr(A), &v2(1, &other)).is_empty());
}

#[test]
fn reboot_triggers_new_stream_requests() {
    let mut s = contacted();
    s.poll(ms(0));
    s.on_datagram(
        ms(10),
        addr(A),
        &v2(1, &ack(MavResult::MAV_RESULT_ACCEPTED)),
    );
    s.poll(ms(20));
    s.on_datagram(
        ms(30),
        addr(A),
        &v2(1, &ack(MavResult::MAV_RESULT_ACCEPTED)),
    );
    assert!(s.poll(ms(40)).is_empty());
    let ev = s.on_datagram(
        ms(100),
        addr(A),
        &v2(1, &MavMessage::ATTITUDE(att(600_000))),
    );
    assert_eq!(telemetry(&ev).len(), 1);
    let ev = s.on_datagram(
        ms(200),
        addr(A),
        &v2(1, &MavMessage::ATTITUDE(att(600_100))),
    );
    assert_eq!(telemetry(&ev).len(), 1);
    // time_boot_ms back to 1.2 s: reboot, and the message itself is used.
    let ev = s.on_datagram(ms(5000), addr(A), &v2(1, &MavMessage::ATTITUDE(att(1_200))));
    assert_eq!(ev[0], LinkEvent::VehicleRebooted { vehicle: V1KEY });
    assert_eq!(telemetry(&ev).len(), 1);
    let out = s.poll(ms(5010));
    let c = command_of(
        &out.iter()
            .find(|o| o.kind != OutgoingKind::Heartbeat)
            .expect("request")
            .bytes,
    );
    assert_eq!(c.param1, 33.0);
    assert_eq!(s.counters().reboots, 1);
    // Positions restart from the new time base too.
    let ev = s.on_datagram(
        ms(5020),
        addr(A),
        &v2(1, &MavMessage::GLOBAL_POSITION_INT(gpi(1_220))),
    );
    assert_eq!(telemetry(&ev).len(), 1);
}

#[test]
fn silence_loses_the_link_after_five_heartbeat_periods_then_restores() {
    let mut s = contacted();
    assert!(s.tick(ms(4999)).is_empty());
    let ev = s.tick(ms(5000));
    assert_eq!(
        ev,
        vec![LinkEvent::LinkLost {
            vehicle: V1KEY,
            silent_for: ms(5000)
        }]
    );
    assert!(s.tick(ms(6000)).is_empty(), "reported once");
    // While lost: heartbeats continue, stream requests pause.
    let out = s.poll(ms(6000));
    assert!(out.iter().all(|o| o.kind == OutgoingKind::Heartbeat) && !out.is_empty());
    let ev = s.on_datagram(
        ms(7000),
        addr(A),
        &v2(1, &MavMessage::GLOBAL_POSITION_INT(gpi(7_000))),
    );
    assert_eq!(
        ev[0],
        LinkEvent::LinkRestored {
            vehicle: V1KEY,
            silent_for: ms(7000)
        }
    );
    assert_eq!(telemetry(&ev).len(), 1);
    assert!(s
        .poll(ms(7001))
        .iter()
        .any(|o| matches!(o.kind, OutgoingKind::StreamRequest { .. })));
    let c = s.counters();
    assert_eq!((c.links_lost, c.links_restored), (1, 1));
    // Eventually forgotten.
    let ev = s.tick(ms(7000 + 600_000));
    assert_eq!(ev, vec![LinkEvent::VehicleEvicted { vehicle: V1KEY }]);
    assert_eq!(s.vehicle_count(), 0);
}

#[test]
fn two_vehicles_with_their_own_addresses() {
    let mut s = LinkState::new(LinkConfig::default());
    s.on_datagram(ms(0), addr(A), &v2(1, &heartbeat()));
    s.on_datagram(ms(1), addr(B), &frame(MavlinkVersion::V1, 2, &heartbeat()));
    let out = s.poll(ms(2));
    let hb: Vec<_> = out
        .iter()
        .filter(|o| o.kind == OutgoingKind::Heartbeat)
        .map(|o| o.addr)
        .collect();
    assert_eq!(hb, vec![addr(A), addr(B)]);
    for o in out.iter().filter(|o| o.kind != OutgoingKind::Heartbeat) {
        let c = command_of(&o.bytes);
        let expected = if o.addr == addr(A) { 1 } else { 2 };
        assert_eq!(
            c.target_system, expected,
            "request goes to its vehicle's address"
        );
    }
    let ev = s.on_datagram(
        ms(10),
        addr(B),
        &v2(2, &MavMessage::GLOBAL_POSITION_INT(gpi(100))),
    );
    let t = telemetry(&ev);
    assert_eq!(
        t[0].0,
        VehicleKey {
            sysid: 2,
            compid: 1
        }
    );
    // Both at the same message time: separate histories, no "duplicate".
    let ev = s.on_datagram(
        ms(11),
        addr(A),
        &v2(1, &MavMessage::GLOBAL_POSITION_INT(gpi(100))),
    );
    assert_eq!(telemetry(&ev)[0].0, V1KEY);
    // Vehicle 2 moves to a new address; replies follow it.
    s.on_datagram(ms(20), addr("10.0.0.3:999"), &v2(2, &heartbeat()));
    let out = s.poll(ms(1100));
    let hb: Vec<_> = out
        .iter()
        .filter(|o| o.kind == OutgoingKind::Heartbeat)
        .map(|o| o.addr)
        .collect();
    assert_eq!(hb, vec![addr(A), addr("10.0.0.3:999")]);
    assert_eq!(s.counters().address_changes, 1);
    assert_eq!(s.vehicle_status(ms(1100)).len(), 2);
}

#[test]
fn si_conversion_and_timestamps_reach_the_tracker() {
    let mut s = contacted();
    let ev = s.on_datagram(
        ms(40),
        addr(A),
        &v2(1, &MavMessage::GLOBAL_POSITION_INT(gpi(1234))),
    );
    match ev.as_slice() {
        [LinkEvent::Telemetry {
            vehicle,
            rx,
            data: TelemetryData::Position(p),
        }] => {
            assert_eq!((*vehicle, *rx), (V1KEY, ms(40)));
            assert_eq!(p.time_boot_ms, 1234);
            assert!((p.lat_deg - -35.363261).abs() < 1e-9 && (p.lon_deg - 149.16523).abs() < 1e-9);
            assert_eq!((p.alt_msl_m, p.rel_alt_m), (600.0, 16.0));
            assert_eq!(p.vel_ned_mps, [5.0, -3.0, -0.1]);
            assert!((p.heading_rad.expect("heading") - 270f64.to_radians()).abs() < 1e-12);
        }
        other => panic!("{other:?}"),
    }
    let unknown_hdg = GLOBAL_POSITION_INT_DATA {
        hdg: u16::MAX,
        ..gpi(1300)
    };
    let ev = s.on_datagram(
        ms(50),
        addr(A),
        &v2(1, &MavMessage::GLOBAL_POSITION_INT(unknown_hdg)),
    );
    match telemetry(&ev)[0].1 {
        TelemetryData::Position(p) => {
            assert_eq!(p.heading_rad, None, "UINT16_MAX is not a heading")
        }
        other => panic!("{other:?}"),
    }
}

/// Build a syntactically complete MAVLink 2 frame with an arbitrary id.
fn raw_v2(msg_id: u32, payload: &[u8]) -> Vec<u8> {
    let mut f = vec![0xFD, payload.len() as u8, 0, 0, 0, 1, 1];
    f.extend_from_slice(&msg_id.to_le_bytes()[..3]);
    f.extend_from_slice(payload);
    f.extend_from_slice(&[0x12, 0x34]);
    f
}

#[test]
fn each_rejection_reason_is_triggered_and_counted() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut s = contacted();
    s.on_datagram(
        ms(1),
        addr(A),
        &v2(1, &MavMessage::GLOBAL_POSITION_INT(gpi(1000))),
    );
    s.on_datagram(ms(1), addr(A), &v2(1, &MavMessage::ATTITUDE(att(1000))));
    let good_att = v2(1, &MavMessage::ATTITUDE(att(2000)));
    let mut bad_crc = good_att.clone();
    bad_crc[14] ^= 0x01;
    let random: Vec<u8> = (0..200)
        .map(|_| loop {
            let b: u8 = rng.random();
            if b != 0xFD && b != 0xFE {
                break b;
            }
        })
        .collect();
    assert!(!uavbeam_station::link::codec::is_known_message(
        0x00AB_CDEF & 0xFF_FFFF
    ));
    let cases: Vec<(&str, Vec<u8>, RejectReason, Option<&str>)> = vec![
        (
            "NaN in ATTITUDE",
            v2(
                1,
                &MavMessage::ATTITUDE(ATTITUDE_DATA {
                    roll: f32::NAN,
                    ..att(1100)
                }),
            ),
            RejectReason::NonFinite,
            Some("roll"),
        ),
        (
            "lat/lon 0/0",
            v2(
                1,
                &MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                    lat: 0,
                    lon: 0,
                    ..gpi(1100)
                }),
            ),
            RejectReason::NoFix,
            Some("lat/lon"),
        ),
        (
            "lat out of range",
            v2(
                1,
                &MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                    lat: 910_000_000,
                    ..gpi(1100)
                }),
            ),
            RejectReason::OutOfRange,
            Some("lat"),
        ),
        (
            "duplicate timestamp",
            v2(1, &MavMessage::GLOBAL_POSITION_INT(gpi(1000))),
            RejectReason::Duplicate,
            Some("time_boot_ms"),
        ),
        (
            "reordered (older) timestamp",
            v2(1, &MavMessage::GLOBAL_POSITION_INT(gpi(900))),
            RejectReason::OutOfOrder,
            Some("time_boot_ms"),
        ),
        ("CRC error", bad_crc, RejectReason::BadCrc, None),
        ("random bytes", random, RejectReason::Noise, None),
        (
            "truncated frame",
            good_att[..good_att.len() - 4].to_vec(),
            RejectReason::Truncated,
            None,
        ),
        (
            "unknown message id",
            raw_v2(0x00AB_CDEF, &[1, 2, 3]),
            RejectReason::UnknownMessage,
            None,
        ),
        (
            "unsupported incompat flags",
            {
                let mut f = good_att.clone();
                f[2] = 0x04;
                f
            },
            RejectReason::UnsupportedFlags,
            None,
        ),
    ];
    for (name, bytes, reason, field) in &cases {
        let before = s.counters().rejected_for(*reason);
        let ev = s.on_datagram(ms(10), addr(A), bytes);
        assert!(
            telemetry(&ev).is_empty(),
            "{name}: nothing reaches the tracker"
        );
        assert_eq!(rejections(&ev), vec![*reason], "{name}: {ev:?}");
        if let Some(LinkEvent::Rejected { field: f, .. }) = ev.first() {
            assert_eq!(f, field, "{name}");
        }
        assert_eq!(s.counters().rejected_for(*reason), before + 1, "{name}");
    }
    // Stale: sent at 1.5 s vehicle time but received 3 s late.
    let ev = s.on_datagram(
        ms(4500),
        addr(A),
        &v2(1, &MavMessage::GLOBAL_POSITION_INT(gpi(1500))),
    );
    assert_eq!(rejections(&ev), vec![RejectReason::Stale]);
    // The good frame still works after all that.
    let ev = s.on_datagram(ms(2000), addr(A), &good_att);
    assert_eq!(telemetry(&ev).len(), 1, "{ev:?}");
    let counters = s.counters();
    assert_eq!(counters.rejected_total(), cases.len() as u64 + 1);
    assert_eq!(counters.rejected["bad_crc"], 1);
}

#[test]
fn several_frames_in_one_datagram_mixed_versions() {
    let mut s = LinkState::new(LinkConfig::default());
    let mut dgram = frame(MavlinkVersion::V1, 1, &heartbeat());
    dgram.extend(v2(1, &MavMessage::GLOBAL_POSITION_INT(gpi(100))));
    dgram.extend(frame(
        MavlinkVersion::V1,
        1,
        &MavMessage::ATTITUDE(att(100)),
    ));
    dgram.extend([0x00, 0x01, 0x02]); // trailing noise
    dgram.extend(v2(1, &MavMessage::ATTITUDE(att(120))));
    let ev = s.on_datagram(ms(0), addr(A), &dgram);
    assert!(matches!(ev[0], LinkEvent::VehicleNew { .. }));
    assert_eq!(telemetry(&ev).len(), 3);
    assert_eq!(rejections(&ev), vec![RejectReason::Noise]);
    let c = s.counters();
    assert_eq!((c.frames, c.frames_v1, c.frames_v2), (4, 2, 2));
    assert_eq!(
        (c.msg_count(0), c.msg_count(30), c.msg_count(33)),
        (1, 2, 1)
    );
}

#[test]
fn non_vehicles_are_ignored_and_the_table_is_bounded() {
    let cfg = LinkConfig {
        max_vehicles: 2,
        ..LinkConfig::default()
    };
    let mut s = LinkState::new(cfg);
    // Another ground station's heartbeat does not create a vehicle.
    let gcs = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        mavtype: MavType::MAV_TYPE_GCS,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        ..HEARTBEAT_DATA::default()
    });
    assert!(s.on_datagram(ms(0), addr(A), &v2(255, &gcs)).is_empty());
    assert_eq!((s.vehicle_count(), s.counters().ignored), (0, 1));
    s.on_datagram(ms(0), addr(A), &v2(1, &heartbeat()));
    s.on_datagram(ms(0), addr(A), &v2(2, &heartbeat()));
    let ev = s.on_datagram(ms(0), addr(A), &v2(3, &heartbeat()));
    assert_eq!(rejections(&ev), vec![RejectReason::TableFull]);
    // Vehicle 1 keeps talking, 2 goes silent and is lost: 3 may displace it.
    s.on_datagram(ms(4000), addr(A), &v2(1, &heartbeat()));
    s.tick(ms(6000));
    let ev = s.on_datagram(ms(6000), addr(A), &v2(3, &heartbeat()));
    assert_eq!(
        ev[0],
        LinkEvent::VehicleEvicted {
            vehicle: VehicleKey {
                sysid: 2,
                compid: 1
            }
        }
    );
    assert!(matches!(ev[1], LinkEvent::VehicleNew { .. }));
    assert_eq!(s.vehicle_count(), 2);
}

/// The vehicle's signing state (its timestamp increases with every frame).
fn vehicle_signer(key: [u8; 32]) -> SigningData {
    SigningData::from_config(SigningConfig::new(key, 1, true, false))
}

fn signed_frame(sd: &SigningData, sysid: u8, msg: &MavMessage) -> Vec<u8> {
    let header = MavHeader {
        system_id: u32::from(sysid),
        component_id: 1,
        sequence: 0,
    };
    let mut out = Vec::new();
    mavlink::write_v2_msg_signed(&mut out, header, msg, Some(sd)).expect("sign");
    out
}

#[test]
fn signing_required_rejects_unsigned_and_wrongly_signed_frames() {
    let key = [7u8; 32];
    let cfg = LinkConfig {
        signing_key: Some(SigningKey::from_bytes(key)),
        require_signed: true,
        ..LinkConfig::default()
    };
    let mut s = LinkState::new(cfg);
    let ev = s.on_datagram(ms(0), addr(B), &v2(1, &heartbeat()));
    assert_eq!(rejections(&ev), vec![RejectReason::Unsigned]);
    let ev = s.on_datagram(
        ms(0),
        addr(B),
        &signed_frame(&vehicle_signer([8u8; 32]), 1, &heartbeat()),
    );
    assert_eq!(rejections(&ev), vec![RejectReason::BadSignature]);
    let ev = s.on_datagram(ms(0), addr(B), &frame(MavlinkVersion::V1, 1, &heartbeat()));
    assert_eq!(
        rejections(&ev),
        vec![RejectReason::Unsigned],
        "MAVLink 1 cannot be signed"
    );
    assert_eq!(
        s.vehicle_count(),
        0,
        "no address learned from a failed frame"
    );
    let signer = vehicle_signer(key);
    let ev = s.on_datagram(ms(10), addr(A), &signed_frame(&signer, 1, &heartbeat()));
    assert_eq!(
        ev,
        vec![LinkEvent::VehicleNew {
            vehicle: V1KEY,
            addr: addr(A).into()
        }]
    );
    // A replayed (identical) signed frame fails the timestamp rule.
    let replay = signed_frame(&signer, 1, &MavMessage::GLOBAL_POSITION_INT(gpi(50)));
    assert_eq!(telemetry(&s.on_datagram(ms(20), addr(A), &replay)).len(), 1);
    assert_eq!(
        rejections(&s.on_datagram(ms(21), addr(B), &replay)),
        vec![RejectReason::BadSignature]
    );
    assert_eq!(s.vehicle(&V1KEY).expect("vehicle").addr, addr(A));
    // Our own frames are signed.
    for o in s.poll(ms(30)) {
        assert_eq!(o.bytes[2] & 0x01, 0x01, "signed flag");
        let mut r = MavlinkReader::new(&o.bytes[..]);
        let sd = SigningData::from_config(SigningConfig::new(key, 0, false, false));
        r.read_any_message_signed::<MavMessage>(Some(&sd))
            .expect("valid signature");
    }
}

/// Seeded fuzz: random datagrams and randomly damaged valid frames never
/// panic, and whatever reaches the tracker is finite and in range.
#[test]
fn fuzzed_datagrams_never_leak_invalid_telemetry() {
    let mut rng = ChaCha8Rng::seed_from_u64(0xBEEF);
    let mut s = contacted();
    let mut accepted = 0;
    for i in 0..20_000u32 {
        let mut d = match i % 3 {
            0 => v2(1, &MavMessage::GLOBAL_POSITION_INT(gpi(10 * i))),
            1 => frame(MavlinkVersion::V1, 1, &MavMessage::ATTITUDE(att(10 * i))),
            _ => (0..rng.random_range(0..300))
                .map(|_| rng.random())
                .collect(),
        };
        if !d.is_empty() && rng.random_bool(0.5) {
            for _ in 0..rng.random_range(1..4) {
                let at = rng.random_range(0..d.len());
                d[at] = rng.random();
            }
            if rng.random_bool(0.2) {
                d.truncate(rng.random_range(0..d.len()));
            }
        }
        for e in s.on_datagram(ms(u64::from(i)), addr(A), &d) {
            if let LinkEvent::Telemetry { data, .. } = e {
                accepted += 1;
                match data {
                    TelemetryData::Position(p) => {
                        assert!(p.lat_deg.abs() <= 90.0 && p.lon_deg.abs() <= 180.0);
                        assert!(p.vel_ned_mps.iter().all(|v| v.is_finite()));
                    }
                    TelemetryData::Attitude(a) => {
                        assert!(
                            a.roll_rad.is_finite()
                                && a.pitch_rad.abs() <= std::f64::consts::FRAC_PI_2
                        );
                    }
                }
            }
        }
    }
    assert!(accepted > 3000, "undamaged frames get through: {accepted}");
    assert!(s.counters().rejected_total() > 5000);
}
