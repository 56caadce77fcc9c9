//! Loopback UDP: the tokio link task on an ephemeral port talking to a fake vehicle on another ephemeral port; frames recorded to a tlog.

use mavlink::dialects::common::*;
use mavlink::{MavHeader, MavlinkReader, MavlinkVersion};
use std::time::Duration;
use tokio::net::UdpSocket;
use tokio::time::timeout;
use uavbeam_station::link::task::{self, LinkTaskOptions};
use uavbeam_station::link::{LinkConfig, LinkEvent, TelemetryData, VehicleKey};
use uavbeam_station::link::tlog::TlogReader;

fn frame(msg: &MavMessage, seq: u8) -> Vec<u8> {
    let h = MavHeader {
        system_id: 7,
        component_id: 1,
        sequence: seq,
    };
    let mut out = Vec::new();
    mavlink::write_versioned_msg(&mut out, MavlinkVersion::V2, h, msg).expect("encode");
    out
}

async fn next_event(
    rx: &mut tokio::sync::mpsc::Receiver<LinkEvent>,
    want: impl Fn(&LinkEvent) -> bool,
) -> LinkEvent {
    loop {
        let ev = timeout(Duration::from_secs(5), rx.recv())
            .await
            .expect("event within 5 s")
            .expect("channel open");
        if want(&ev) {
            return ev;
        }
    }
}

#[tokio::test]
async fn loopback_vehicle_and_ground_station() {
    let dir = std::env::temp_dir().join(format!("uavbeam-link-udp-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let tlog = dir.join("link.tlog");
    let _ = std::fs::remove_file(&tlog);

    let cfg = LinkConfig {
        heartbeat_period: Duration::from_millis(200),
        command_retry: Duration::from_millis(100),
        ..LinkConfig::default()
    };
    let opts = LinkTaskOptions {
        tlog: Some(tlog.clone()),
        ..LinkTaskOptions::default()
    };
    let (gs, mut events) = task::spawn("127.0.0.1:0".parse().expect("addr"), cfg, opts)
        .await
        .expect("spawn");
    let vehicle = UdpSocket::bind("127.0.0.1:0").await.expect("bind vehicle");
    let gs_addr = gs.local_addr;

    // Heartbeat + a position, in one datagram.
    let mut dgram = frame(
        &MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            mavtype: MavType::MAV_TYPE_FIXED_WING,
            autopilot: MavAutopilot::MAV_AUTOPILOT_PX4,
            ..HEARTBEAT_DATA::default()
        }),
        0,
    );
    dgram.extend(frame(
        &MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: 1000,
            lat: 473_977_420,
            lon: 85_455_940,
            alt: 488_000,
            hdg: u16::MAX,
            ..GLOBAL_POSITION_INT_DATA::default()
        }),
        1,
    ));
    vehicle.send_to(&dgram, gs_addr).await.expect("send");

    let key = VehicleKey {
        sysid: 7,
        compid: 1,
    };
    let ev = next_event(&mut events, |e| matches!(e, LinkEvent::VehicleNew { .. })).await;
    assert_eq!(
        ev,
        LinkEvent::VehicleNew {
            vehicle: key,
            addr: vehicle.local_addr().expect("addr").into()
        }
    );
    let ev = next_event(&mut events, |e| matches!(e, LinkEvent::Telemetry { .. })).await;
    match ev {
        LinkEvent::Telemetry {
            data: TelemetryData::Position(p),
            ..
        } => {
            assert!((p.lat_deg - 47.397742).abs() < 1e-9);
            assert_eq!(p.heading_rad, None);
        }
        other => panic!("{other:?}"),
    }

    // The vehicle hears our heartbeat and the stream requests (with retries),
    // at its own address; it acknowledges each request once.
    let mut buf = [0u8; 2048];
    let (mut heartbeats, mut acked) = (0, Vec::new());
    let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
    while acked.len() < 2 || heartbeats < 2 {
        let (n, from) = tokio::time::timeout_at(deadline, vehicle.recv_from(&mut buf))
            .await
            .expect("GS traffic within 5 s")
            .expect("recv");
        assert_eq!(from, gs_addr);
        let (h, msg) = MavlinkReader::new(&buf[..n])
            .read_message::<MavMessage>(MavlinkVersion::V2)
            .expect("MAVLink 2 from the GS");
        assert_eq!((h.system_id, h.component_id), (250, 190));
        match msg {
            MavMessage::HEARTBEAT(_) => heartbeats += 1,
            MavMessage::COMMAND_LONG(c) => {
                assert_eq!(c.command, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL);
                let id = c.param1 as u32;
                if !acked.contains(&id) {
                    acked.push(id);
                    let ack = MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
                        command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                        result: MavResult::MAV_RESULT_ACCEPTED,
                        target_system: 250,
                        target_component: 190,
                        ..COMMAND_ACK_DATA::default()
                    });
                    vehicle
                        .send_to(&frame(&ack, 2), gs_addr)
                        .await
                        .expect("ack");
                }
            }
            other => panic!("unexpected {other:?}"),
        }
    }
    assert_eq!(acked, vec![33, 30]);
    next_event(&mut events, |e| {
        matches!(e, LinkEvent::StreamRequestAcked { msg_id: 30, .. })
    })
    .await;

    // Silence → link lost after 5 heartbeat periods (1 s here).
    let ev = next_event(&mut events, |e| matches!(e, LinkEvent::LinkLost { .. })).await;
    assert!(matches!(ev, LinkEvent::LinkLost { vehicle, .. } if vehicle == key));

    // A burst right before a clean stop: nothing received is lost.
    for i in 0..50u32 {
        let att = MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: 2000 + 20 * i,
            ..ATTITUDE_DATA::default()
        });
        vehicle
            .send_to(&frame(&att, 3 + i as u8), gs_addr)
            .await
            .expect("send");
    }
    let snap = gs.stop().await.expect("clean stop");
    assert_eq!(snap.counters.frames, 54);
    assert_eq!(snap.counters.vehicles_new, 1);
    assert!(snap.counters.heartbeats_sent >= 2);
    assert_eq!(snap.tlog_frames, 54);

    // Every received frame is in the tlog, flushed on stop.
    let recs: Vec<_> = TlogReader::open(&tlog)
        .expect("tlog")
        .map(|r| r.expect("record"))
        .collect();
    assert_eq!(recs.len(), 54);
    assert_eq!(recs[0].raw, dgram[..recs[0].raw.len()]);
    assert!(matches!(recs[3].msg, MavMessage::COMMAND_ACK(_)));
    let now_us = uavbeam_station::clock::unix_time_us();
    assert!(recs
        .iter()
        .all(|r| r.t_us <= now_us && now_us - r.t_us < 60_000_000));
    let _ = std::fs::remove_dir_all(&dir);
}
