//! Ground-control stations are not vehicles (issue 14 item 3): a HEARTBEAT with MAV_TYPE_GCS, or MAV_AUTOPILOT_INVALID as QGroundControl sends, gets no stream request, no track and no vehicle line (nor a lost one), and is counted; sans-I/O with frames built by pymavlink, and on loopback with a pymavlink GCS against the running service.
mod support;
use mavlink::dialects::common::*;
use mavlink::{MavHeader, MavlinkVersion};
use std::net::SocketAddr;
use std::process::Command;
use std::time::Duration;
use tokio::net::UdpSocket;
use uavbeam_station::link::{LinkConfig, LinkEvent, LinkState, OutgoingKind, VehicleKey};
use uavbeam_station::publish::Line;
use uavbeam_station::service::{self, Sockets};

fn addr(s: &str) -> SocketAddr {
    s.parse().expect("addr")
}

fn ms(v: u64) -> Duration {
    Duration::from_millis(v)
}

fn frame(sysid: u8, compid: u8, msg: &MavMessage) -> Vec<u8> {
    let h = MavHeader { system_id: u32::from(sysid), component_id: compid, sequence: 0 };
    let mut out = Vec::new();
    mavlink::write_versioned_msg(&mut out, MavlinkVersion::V2, h, msg).expect("encode");
    out
}

fn heartbeat(mavtype: MavType, autopilot: MavAutopilot) -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA { mavtype, autopilot, system_status: MavState::MAV_STATE_ACTIVE, mavlink_version: 3, ..HEARTBEAT_DATA::default() })
}

/// A heartbeat as pymavlink builds it (QGroundControl's kind: MAV_TYPE_GCS,
/// MAV_AUTOPILOT_INVALID), and one of MAVProxy's kind with an autopilot set.
fn pymavlink_gcs_heartbeats(py: &std::path::Path) -> Vec<Vec<u8>> {
    let code = "import os; os.environ['MAVLINK20']='1'\nfrom pymavlink.dialects.v20 import common as m\n\
class W:\n  def __init__(s): s.b=b''\n  def write(s,b): s.b+=b\n\
for sys_, comp, typ, ap in [(251,190,6,8),(254,0,6,3)]:\n  w=W(); mav=m.MAVLink(w, srcSystem=sys_, srcComponent=comp)\n  mav.heartbeat_send(typ, ap, 0, 0, 4)\n  print(w.b.hex())";
    let out = Command::new(py).args(["-c", code]).output().expect("python");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| (0..l.len()).step_by(2).map(|i| u8::from_str_radix(&l[i..i + 2], 16).expect("hex")).collect())
        .collect()
}

#[test]
fn gcs_heartbeats_make_no_vehicle_and_no_stream_request() {
    let mut s = LinkState::new(LinkConfig::default());
    let mut frames = vec![
        frame(255, 190, &heartbeat(MavType::MAV_TYPE_GCS, MavAutopilot::MAV_AUTOPILOT_INVALID)),
        // A GCS that names an autopilot is still a GCS; a tracker with no autopilot is not a vehicle either.
        frame(253, 1, &heartbeat(MavType::MAV_TYPE_GCS, MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA)),
        frame(252, 1, &heartbeat(MavType::MAV_TYPE_ANTENNA_TRACKER, MavAutopilot::MAV_AUTOPILOT_INVALID)),
    ];
    if let Some(py) = support::prerequisites::venv_python() {
        frames.extend(pymavlink_gcs_heartbeats(&py));
    }
    let n = frames.len() as u64;
    for (i, f) in frames.iter().enumerate() {
        for k in 0..3 {
            let ev = s.on_datagram(ms(1000 * k + i as u64), addr("10.0.0.9:14550"), f);
            assert!(ev.is_empty(), "frame {i}: {ev:?}");
        }
    }
    assert_eq!(s.vehicle_count(), 0);
    assert_eq!(s.counters().gcs_peers, n, "each GCS counted once");
    // Its telemetry does not make it a vehicle either.
    let gpi = MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA { time_boot_ms: 10, lat: 1, lon: 1, hdg: 0, ..Default::default() });
    assert!(s.on_datagram(ms(3000), addr("10.0.0.9:14550"), &frame(255, 190, &gpi)).is_empty());
    // No HEARTBEAT and no stream request goes to it, ever; nothing is lost.
    for t in [3000, 4000, 10_000, 700_000] {
        assert!(s.poll(ms(t)).is_empty(), "at {t} ms");
        assert!(s.tick(ms(t)).is_empty(), "at {t} ms");
    }
    assert!(s.vehicle_status(ms(700_000)).is_empty());

    // A vehicle that sent telemetry before it said it is a GCS leaves the table.
    let mut s = LinkState::new(LinkConfig::default());
    let ev = s.on_datagram(ms(0), addr("10.0.0.9:14550"), &frame(200, 1, &gpi));
    assert!(matches!(ev[0], LinkEvent::VehicleNew { .. }), "{ev:?}");
    let ev = s.on_datagram(ms(5), addr("10.0.0.9:14550"), &frame(200, 1, &heartbeat(MavType::MAV_TYPE_GCS, MavAutopilot::MAV_AUTOPILOT_INVALID)));
    assert_eq!(ev, vec![LinkEvent::VehicleEvicted { vehicle: VehicleKey { sysid: 200, compid: 1 } }]);
    assert_eq!(s.vehicle_count(), 0);
    // A real vehicle beside the GCS is tracked as before.
    let ev = s.on_datagram(ms(10), addr("10.0.0.8:14550"), &frame(1, 1, &heartbeat(MavType::MAV_TYPE_QUADROTOR, MavAutopilot::MAV_AUTOPILOT_PX4)));
    assert!(matches!(ev[0], LinkEvent::VehicleNew { .. }));
    let out = s.poll(ms(20));
    assert!(out.iter().any(|o| matches!(o.kind, OutgoingKind::StreamRequest { .. })));
    assert!(out.iter().all(|o| o.addr == addr("10.0.0.8:14550")), "{out:?}");
}

/// The running service and a pymavlink GCS sending QGroundControl's
/// heartbeat straight at its vehicle port: no COMMAND_LONG 511 comes back,
/// the status lines list no vehicle, and count one GCS.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn no_stream_requests_to_a_gcs_on_loopback() {
    let Some(py) = support::prerequisites::venv_python() else { return };
    let mavlink = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let truth = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let sub = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let gs_addr = mavlink.local_addr().unwrap();
    let mut opts = support::station::options();
    opts.publish_targets = vec![sub.local_addr().unwrap()];
    opts.status_period = Duration::from_millis(250);
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let gs = tokio::spawn(service::run(opts, Sockets { mavlink, truth: Some(truth), metrics: None }, async {
        let _ = stop_rx.await;
    }));
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/link_gcs.py");
    let gcs = tokio::task::spawn_blocking(move || {
        Command::new(py).args([script, "--connect", &format!("udpout:{gs_addr}"), "--duration", "3.5"]).output().expect("run the pymavlink GCS")
    });
    let mut statuses = Vec::new();
    let mut buf = vec![0u8; 65536];
    let deadline = tokio::time::Instant::now() + Duration::from_secs(4);
    while let Ok(Ok(n)) = tokio::time::timeout_at(deadline, sub.recv(&mut buf)).await {
        for line in String::from_utf8_lossy(&buf[..n]).lines() {
            if let Ok(Line::Status(s)) = Line::parse(line) {
                statuses.push(s);
            }
        }
    }
    let out = gcs.await.unwrap();
    assert!(out.status.success(), "GCS failed: {}", String::from_utf8_lossy(&out.stderr));
    let _ = stop_tx.send(());
    let summary = gs.await.unwrap().expect("service ran");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("GCS report");
    eprintln!("GCS report {report}");
    assert_eq!(report["set_interval_511"], 0, "stream requests sent to the GCS: {report}");
    assert!(statuses.len() >= 8, "{} status lines", statuses.len());
    assert!(statuses.iter().all(|s| s.vehicles.is_empty()), "the GCS never appears as a vehicle");
    assert_eq!(statuses.last().map(|s| s.gcs_peers), Some(1));
    assert!(summary.vehicles.is_empty(), "no vehicle tracked: {:?}", summary.vehicles);
}
