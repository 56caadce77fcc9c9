//! The simulated world against the ground station, every part on its own loopback sockets: simulated vehicles (`uavbeam-sim`), the front-end emulator server (reached by the GS through the UDP front-end protocol), and the GS.
//! Three vehicles at once with a fault each — a 2 s GPS outage (the beam must hold
//! without flight data, as the paper claims), a reboot, and 20 % telemetry loss — all
//! tracked.
mod support;

use support::station::*;
use std::time::Duration;
use uavbeam_station::service::FrontEndSpec;
use uavbeam_station::clock::unix_time_us;
use uavbeam_sim::{spawn_frontend, FrontendOptions, FrontendParams, Outage};

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn three_vehicles_with_outage_reboot_and_loss_are_tracked() {
    let cfg = uavbeam_station::config::Config::from_sources(None).unwrap();
    let mut params = FrontendParams::from_config(&cfg);
    params.snr_db = 10.0;
    let fe = spawn_frontend(FrontendOptions::new(hp("127.0.0.1:0".parse().unwrap()), hp("127.0.0.1:0".parse().unwrap()), params))
        .await
        .expect("front-end emulator");
    let mut o = options();
    o.frontend = FrontEndSpec::udp(fe.listen_addr, Duration::from_millis(5));
    let gs = start_with(o, Some(fe.truth_addr)).await;

    let mut outage = gs.vehicle_options(1, 1, 21);
    outage.faults.gps_outages = vec![Outage { start_s: 2.0, duration_s: 2.0 }];
    let mut reboot = gs.vehicle_options(2, 1, 22);
    reboot.faults.reboot_at = vec![3.0];
    let mut lossy = gs.vehicle_options(3, 1, 23);
    lossy.faults.loss = 0.2;
    let t0 = unix_time_us();
    let fleets = [spawn(outage).await, spawn(reboot).await, spawn(lossy).await];
    sleep_s(7.0).await;
    let mut reports = Vec::new();
    for f in fleets {
        reports.extend(f.stop().await.unwrap());
    }
    let s = |x: f64| t0 + (x * 1e6) as u64;

    // 1: the beam holds through the GPS outage.
    let during = gs.gains(1, s(2.1), s(4.0));
    let min_during = during.iter().cloned().fold(f64::INFINITY, f64::min);
    let (err1, n1) = gs.max_error(1, s(4.5), s(6.8));
    // 2: tracking resumes after the reboot.
    let (err2, n2) = gs.max_error(2, s(4.5), s(6.8));
    // 3: tracked through 20 % loss.
    let (err3, n3) = gs.max_error(3, s(1.5), s(6.8));
    let gains: Vec<f64> = (1..=3).map(|v| mean(&gs.gains(v, s(1.0), s(6.8)))).collect();
    let fe_stats = fe.stop().await.unwrap();
    let summary = gs.stop().await;
    eprintln!("outage: {} beams, min gain {min_during:.4}; errors {err1:.5}/{n1} {err2:.5}/{n2} {err3:.5}/{n3}; mean gains {gains:?}", during.len());
    eprintln!("front end {fe_stats:?}\nvehicles {:?}", reports.iter().map(|r| r.stats).collect::<Vec<_>>());
    assert!(reports[0].stats.positions_suppressed > 30, "premise: the outage suppressed fixes");
    assert_eq!(reports[1].stats.reboots, 1);
    assert!(reports[2].stats.tx_lost > 50, "premise: 20 % loss dropped telemetry");
    assert!(during.len() > 150, "beams during the outage: {}", during.len());
    assert!(min_during >= 0.9, "gain fell to {min_during} during the GPS outage");
    for (e, n) in [(err1, n1), (err2, n2), (err3, n3)] {
        assert!(n >= 150 && e < 0.01, "error {e} over {n} beams");
    }
    assert!(gains.iter().all(|g| *g >= 0.97), "{gains:?}");
    assert_eq!(summary.vehicles.len(), 3);
}
