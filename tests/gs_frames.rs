//! The frame schedule in the live ground station: beam commands and status lines carry each vehicle's data share and throughput and the array's air-time split, and a vehicle beyond rf_chains / min_share is refused, counted and never given a beam.
mod support;

use support::station::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn two_vehicles_share_one_analog_array_and_a_third_is_refused_for_air_time() {
    let mut o = options();
    // Room for ⌊1 / 0.34⌋ = 2 vehicles on one chain; their floors (2 × 381
    // symbols) leave 358 for pilots, 179 guaranteed to each.
    o.frame.min_share = 0.34;
    o.status_period = std::time::Duration::from_millis(200);
    let gs = start(o).await;
    let fleet = spawn(gs.vehicle_options(21, 3, 7)).await;
    sleep_s(4.0).await;
    fleet.stop().await.unwrap();
    let status = gs.status.lock().unwrap().clone();
    let beams = gs.beams.lock().unwrap().clone();
    let summary = gs.stop().await;
    let served: Vec<u8> = {
        let mut s: Vec<u8> = beams.iter().map(|b| b.sysid).collect();
        s.sort_unstable();
        s.dedup();
        s
    };
    eprintln!("served {served:?}; refused for air time {}; last air {:?}", summary.vehicles_refused_air, status.last().and_then(|s| s.air));
    assert_eq!(served.len(), 2, "two vehicles fit the array: {served:?}");
    assert_eq!(summary.vehicles_refused_air, 1, "{summary:?}");
    let air = status.iter().rev().find_map(|s| s.air).expect("an air line");
    assert_eq!((air.rf_chains, air.symbols, air.vehicles, air.vehicles_refused), (1, 1120, 2, 1));
    assert!((air.pilots + air.data + air.idle - 1.0).abs() < 1e-9 && air.data > 0.99, "{air:?}");
    // The beams of the last 2 s (both long tracked; before the second's
    // first block the first had the frame alone): half the frame less its
    // few pilots, and throughput = share × the expected SE. A frame in
    // which one vehicle's slot was lost (a worker fell behind on a loaded
    // machine) gives the other the whole frame: rare, and never above 1.
    let end = beams.iter().map(|b| b.t_us).max().unwrap_or(0);
    let late: Vec<_> = beams.iter().filter(|b| b.share.is_some() && b.t_us + 2_000_000 >= end).collect();
    assert!(late.len() > 200, "{} beams with a share", late.len());
    let half: Vec<f64> = late.iter().filter_map(|b| b.share).filter(|s| *s > 0.45 && *s <= 0.5).collect();
    let odd: Vec<f64> = late.iter().filter_map(|b| b.share).filter(|s| !(*s > 0.45 && *s <= 0.5)).collect();
    assert!(half.len() * 100 >= late.len() * 98, "{} of {} beams at half the frame; the others {odd:?}", half.len(), late.len());
    for b in &late {
        let (share, thr) = (b.share.unwrap(), b.throughput.unwrap());
        assert!(share > 0.0 && share <= 1.0, "{share}");
        assert!(thr > 0.0 && thr <= share * 20.0, "{thr}");
    }
    let line = status.iter().rev().find(|s| s.vehicles.iter().filter(|v| v.share.is_some()).count() == 2).expect("a status line with both shares");
    for v in line.vehicles.iter().filter(|v| v.share.is_some()) {
        assert!(v.throughput.unwrap() > 0.0, "{v:?}");
    }
    for v in summary.vehicles.iter().filter(|v| served.contains(&v.sysid)) {
        assert!(v.share.is_some_and(|s| s > 0.45) && v.throughput.is_some_and(|t| t > 1.0), "{v:?}");
        // A cold start's acquisition sweep may pass the allowance (counted,
        // the beam on the prediction): tracking holds regardless.
        assert!(v.rounds_out_of_air <= 3 && v.block.gain_mean > 0.99, "{v:?}");
    }
}
