//! The ground-station service over loopback UDP with ephemeral ports, driven by simulated vehicles (`uavbeam-sim`): tracking accuracy against the truth, several vehicles, reboots, link loss and recovery, bad input.
mod support;

use support::station::*;
use mavlink::dialects::common::{ATTITUDE_DATA, GLOBAL_POSITION_INT_DATA, MavMessage};
use mavlink::MavHeader;
use std::time::Duration;
use uavbeam_station::link::codec::encode_v2;
use uavbeam_station::clock::unix_time_us;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn one_vehicle_tracked_within_0_01_of_truth_for_5_s() {
    let gs = start(options()).await;
    let fleet = spawn(gs.vehicle_options(1, 1, 5)).await;
    let t0 = unix_time_us();
    sleep_s(6.8).await;
    let reports = fleet.stop().await.unwrap();
    let (worst, n) = gs.max_error(1, t0 + 1_500_000, t0 + 6_500_000);
    let summary = gs.stop().await;
    eprintln!("worst |uv error| {worst:.5} over {n} beams; summary {summary:?}");
    assert!(n >= 400, "only {n} beams compared in 5 s");
    assert!(worst < 0.01, "beam off the truth by {worst}");
    let v = &reports[0].stats;
    // The GS answered with heartbeats and asked for both streams.
    assert!(v.rx_datagrams >= 5, "{v:?}");
    assert!(v.commands >= 2 && v.command_acks >= 2, "{v:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_vehicles_are_tracked_independently() {
    let gs = start(options()).await;
    let fleet = spawn(gs.vehicle_options(1, 2, 9)).await;
    let t0 = unix_time_us();
    sleep_s(4.5).await;
    fleet.stop().await.unwrap();
    let (w1, n1) = gs.max_error(1, t0 + 1_500_000, t0 + 4_300_000);
    let (w2, n2) = gs.max_error(2, t0 + 1_500_000, t0 + 4_300_000);
    // The two trajectories are far enough apart that a swapped or shared
    // track would fail the bound.
    let t = t0 + 3_000_000;
    let (a, b) = (gs.truth_at(1, t).unwrap(), gs.truth_at(2, t).unwrap());
    let apart = (a[0] - b[0]).abs().max((a[1] - b[1]).abs());
    let summary = gs.stop().await;
    eprintln!("vehicle 1: {w1:.5} over {n1}; vehicle 2: {w2:.5} over {n2}; apart {apart:.3}; {summary:?}");
    assert!(apart > 0.03, "test premise: trajectories {apart} apart");
    assert!(n1 >= 200 && n2 >= 200);
    assert!(w1 < 0.01 && w2 < 0.01, "{w1} {w2}");
    assert_eq!(summary.vehicles.len(), 2);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn reboot_triggers_a_new_stream_request_and_tracking_resumes() {
    let gs = start(options()).await;
    let mut v = gs.vehicle_options(3, 1, 2);
    // At 3 s time_boot_ms steps back ~3000 ms: more than the configured
    // 2000 ms that separates a reboot from reordering.
    v.faults.reboot_at = vec![3.0];
    let fleet = spawn(v).await;
    let t0 = unix_time_us();
    sleep_s(6.0).await;
    let reports = fleet.stop().await.unwrap();
    let (worst_after, n_after) = gs.max_error(3, t0 + 4_500_000, t0 + 5_900_000);
    let summary = gs.stop().await;
    let s = &reports[0].stats;
    eprintln!("{s:?}; after reboot {worst_after:.5} over {n_after}");
    assert_eq!(s.reboots, 1);
    // Two streams requested at first contact and again after the reboot.
    assert!(s.commands >= 4, "stream requests seen by the vehicle: {}", s.commands);
    assert!(n_after >= 100 && worst_after < 0.01, "{worst_after} over {n_after}");
    assert_eq!(summary.vehicles.len(), 1);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn link_loss_is_reported_and_recovery_resumes_tracking() {
    let mut o = options();
    // 5 silent heartbeat periods of 100 ms = 0.5 s to declare the link lost.
    o.link.heartbeat_period = Duration::from_millis(100);
    o.status_period = Duration::from_millis(100);
    let gs = start(o).await;
    let mut v = gs.vehicle_options(4, 1, 4);
    // A reboot with 1.5 s of radio silence.
    v.faults.reboot_at = vec![1.5];
    v.params.reboot_downtime = Duration::from_millis(1500);
    let fleet = spawn(v).await;
    let t0 = unix_time_us();
    sleep_s(6.0).await;
    fleet.stop().await.unwrap();
    let states: Vec<String> = gs
        .status
        .lock()
        .unwrap()
        .iter()
        .filter_map(|s| s.vehicles.iter().find(|v| v.sysid == 4).map(|v| v.link.clone()))
        .collect();
    let lost_at = states.iter().position(|s| s == "lost");
    let up_after = lost_at.and_then(|i| states[i..].iter().position(|s| s == "up"));
    let (worst, n) = gs.max_error(4, t0 + 4_500_000, t0 + 5_900_000);
    let summary = gs.stop().await;
    eprintln!("link states {states:?}; after recovery {worst:.5} over {n}; {summary:?}");
    assert!(lost_at.is_some(), "link loss never reported");
    assert!(up_after.is_some(), "link never restored");
    assert!(n >= 100 && worst < 0.01, "{worst} over {n}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_fields_are_counted_and_never_used() {
    let o = options();
    let (lat, lon, alt) = (o.site.lat_deg, o.site.lon_deg, o.site.alt_m);
    let gs = start(o).await;
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let h = |seq| MavHeader { system_id: 77, component_id: 1, sequence: seq };
    let pos = |t, la: f64, lo: f64| {
        MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: t,
            lat: (la * 1e7) as i32,
            lon: (lo * 1e7) as i32,
            alt: ((alt + 175.0) * 1e3) as i32,
            relative_alt: 175_000,
            vx: 0,
            vy: 0,
            vz: 0,
            hdg: u16::MAX,
        })
    };
    let att = |t, roll: f32| MavMessage::ATTITUDE(ATTITUDE_DATA { time_boot_ms: t, roll, pitch: 0.0, yaw: 0.0, rollspeed: 0.0, pitchspeed: 0.0, yawspeed: 0.0 });
    let bad = [
        att(100, f32::NAN),           // non-finite
        att(110, f32::INFINITY),      // non-finite
        pos(120, 0.0, 0.0),           // no fix (0/0)
        att(130, 7.0),                // roll out of range
        pos(140, lat + 0.0005, lon),  // valid…
        pos(140, lat + 0.0010, lon),  // …duplicate timestamp
    ];
    for (i, m) in bad.iter().enumerate() {
        sock.send_to(&encode_v2(h(i as u8), m, None).unwrap(), gs.mavlink).unwrap();
    }
    sock.send_to(b"\x00\x01garbage\xfd\xff", gs.mavlink).unwrap();
    sleep_s(0.5).await;
    let summary = gs.stop().await;
    eprintln!("{summary:?}");
    let v = summary.vehicles.iter().find(|v| v.sysid == 77).expect("vehicle 77 seen");
    assert_eq!(v.msgs_in, 1, "only the one valid fix is used");
    assert!(v.msgs_rejected >= 5, "rejected {}", v.msgs_rejected);
    assert!(summary.frames_rejected >= 6);
}
