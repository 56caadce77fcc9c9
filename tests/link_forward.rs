//! Forwarding to a GCS (issue 14 item 2): `--forward udpout:…` with a pymavlink GCS listening there and a pymavlink vehicle on the GS's UDP link; the GCS sees the vehicle's telemetry and heartbeat and the GS's heartbeat through the GS, never a stream request, and its MAV_CMD_REQUEST_MESSAGE reaches the vehicle, whose COMMAND_ACK comes back; the GCS is no vehicle, and the forwarded frames are counted per link.
mod support;
use std::process::Command;
use std::time::Duration;
use support::links::{free_udp_port, lo, mean, report, start};
use uavbeam_station::link::Endpoint;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn gcs_sees_the_vehicle_and_its_command_reaches_it() {
    let Some(py) = support::prerequisites::venv_python() else { return };
    let port = free_udp_port();
    let gs = start(vec![], vec![Endpoint::UdpOut(lo(port))]).await;
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/link_gcs.py");
    let py2 = py.clone();
    let gcs = tokio::task::spawn_blocking(move || {
        Command::new(py2).args([script, "--connect", &format!("udpin:127.0.0.1:{port}"), "--duration", "6.5", "--request", "42"]).output().expect("run the GCS")
    });
    tokio::time::sleep(Duration::from_millis(300)).await;
    let vehicle = gs.vehicle(&py, 42, &format!("udpout:{}", gs.udp), 6.0, 3);
    let (gcs, vehicle) = (report(&gcs.await.unwrap(), "GCS"), report(&vehicle.await.unwrap(), "vehicle"));
    tokio::time::sleep(Duration::from_millis(600)).await;
    let status = gs.last_status();
    let gains = gs.gains(42);
    let summary = gs.stop().await;
    eprintln!("GCS {gcs}\nvehicle {vehicle}");

    let n = |k: &str| gcs["counts"][k].as_u64().unwrap_or(0);
    assert!(n("42:GLOBAL_POSITION_INT") > 60 && n("42:ATTITUDE") > 150 && n("42:HEARTBEAT") >= 4, "the vehicle's telemetry through the GS: {gcs}");
    assert!(n("250:HEARTBEAT") >= 4, "the GS's own heartbeat: {gcs}");
    assert_eq!(gcs["set_interval_511"], 0, "no stream request to the GCS: {gcs}");
    assert_eq!(gcs["ack"]["result"], 0, "the vehicle's COMMAND_ACK (ACCEPTED) came back: {gcs}");
    let reqs = vehicle["request_message"].as_array().expect("list");
    assert!(!reqs.is_empty() && reqs.iter().all(|r| r[0] == 255 && r[1] == 190 && r[2] == 24), "the GCS's command reached the vehicle: {vehicle}");
    assert!(vehicle["set_interval"].as_u64().unwrap_or(0) >= 2, "{vehicle}");

    // The GCS is no vehicle; the tracking is as without it.
    assert!(status.vehicles.iter().all(|v| v.sysid == 42), "{:?}", status.vehicles);
    assert!(summary.vehicles.iter().all(|v| v.sysid == 42));
    assert!(gains.len() > 350 && mean(&gains) > 0.99, "{} beams, mean gain {}", gains.len(), mean(&gains));

    let fwd = status.links.iter().find(|l| l.role == "gcs").expect("the forward link");
    let veh = status.links.iter().find(|l| l.role == "vehicles").expect("the vehicle link");
    eprintln!("forward link {fwd:?}\nvehicle link {veh:?}");
    assert_eq!((fwd.kind.as_str(), fwd.state.as_str(), fwd.peers), ("udpout", "up", 1));
    assert!(fwd.forwarded > 300 && fwd.frames_out >= fwd.forwarded + 4, "vehicle frames and our heartbeats to the GCS: {fwd:?}");
    assert!(fwd.frames_in >= 5, "the GCS's frames in: {fwd:?}");
    assert!(veh.forwarded >= reqs.len() as u64, "the GCS's frames to the vehicle: {veh:?}");
}
