//! The array's field of view through the live service (issue 13): a UAV behind the array plane is flagged `outside-fov` with no pilots and no mirror-image beam or position; a UAV 10 km out at 500 m (below 5° elevation) costs no maximal searches and no block of its own overruns its slot, facing it or not.
mod support;

use support::faults::row;
use support::station::*;
use uavbeam_core::frames::ArrayMount;
use uavbeam_station::clock::unix_time_us;
use uavbeam_station::service::Summary;

/// The tests run one at a time: deadlines are what they measure.
static SERIAL: tokio::sync::Mutex<()> = tokio::sync::Mutex::const_new(());

/// Fly one simulated vehicle for `secs` with `motion` set by `set`, against
/// a GS whose options `opts` sets; returns the beams after the first 0.5 s
/// and the summary.
async fn fly(
    opts: impl FnOnce(&mut uavbeam_station::service::ServiceOptions),
    set: impl FnOnce(&mut uavbeam_core::motion::MotionParams),
    secs: f64,
) -> (Vec<uavbeam_station::publish::BeamCommand>, Summary) {
    let mut o = options();
    opts(&mut o);
    let gs = start(o).await;
    let mut v = gs.vehicle_options(1, 1, 7);
    set(&mut v.params.motion);
    let fleet = spawn(v).await;
    let t0 = unix_time_us();
    sleep_s(secs).await;
    fleet.stop().await.expect("fleet");
    let beams: Vec<_> = gs.beams_of(1).into_iter().filter(|b| b.t_us > t0 + 500_000).collect();
    let summary = gs.stop().await;
    (beams, summary)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_uav_behind_the_array_is_flagged_and_never_gets_a_mirror_beam() {
    let _serial = SERIAL.lock().await;
    // A zenith-facing array 25 m up, the UAV 8 m above ground 70–100 m out:
    // 6–10° below the array plane. Before: the GS fitted the mirror image
    // (18.6° off), published a mirrored position and claimed gain 0.97.
    let (beams, summary) = fly(
        |_| {},
        |m| {
            m.uav_height_m = 8.0;
            m.start_xy_min_m = 70.0;
            m.start_xy_max_m = 100.0;
        },
        2.5,
    )
    .await;
    assert!(beams.len() > 100, "only {} beams; {summary:?}", beams.len());
    let flagged = beams.iter().filter(|b| b.estimate.as_deref() == Some("outside-fov")).count();
    let pilots: u64 = beams.iter().map(|b| b.pilots as u64).sum();
    let claimed = beams.iter().filter_map(|b| b.gain_pred).fold(0.0, f64::max);
    let achieved = beams.iter().filter_map(|b| b.gain_achieved).fold(0.0, f64::max);
    // The published position stays on the GPS side of the plane (z < 0),
    // not its mirror above it.
    let mirrored = beams.iter().filter(|b| b.enu_m[2] > 0.0).count();
    row(
        "behind the array",
        "UAV 6–10° below the plane of a zenith-facing array",
        &format!("{} beams in 2 s", beams.len()),
        &format!("outside-fov {flagged}, {pilots} pilots, {mirrored} positions above the plane"),
        &format!("gain_pred ≤ {claimed:.3}, achieved ≤ {achieved:.3} (element pattern: nothing behind)"),
    );
    assert_eq!(flagged, beams.len(), "every block flagged outside-fov");
    assert_eq!(pilots, 0, "no pilots behind the array");
    assert_eq!(mirrored, 0, "no mirror-image position");
    assert!(claimed <= 1e-9, "no gain claimed behind the array: {claimed}");
    assert!(achieved <= 1e-9, "the emulator's element pattern gives nothing behind the plane: {achieved}");
}

/// p99 block compute (µs) over the published beams.
fn p99_compute(beams: &[uavbeam_station::publish::BeamCommand]) -> f64 {
    let mut c: Vec<f64> = beams.iter().filter_map(|b| b.compute_us).collect();
    c.sort_by(f64::total_cmp);
    c.get((c.len() as f64 * 0.99) as usize).copied().unwrap_or(f64::NAN)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_far_low_uav_costs_no_maximal_searches_or_deadline_misses() {
    let _serial = SERIAL.lock().await;
    // 10 km out (7.07 km north and east), 500 m above the array: 2.9°
    // elevation. Before: the position update was rejected every block, the
    // search widened to its cap: 1,099 pilots per block, p99 19 ms, 175
    // misses in 8 s.
    let far = |m: &mut uavbeam_core::motion::MotionParams| {
        m.uav_height_m = 525.0;
        m.start_xy_min_m = 7_070.0;
        m.start_xy_max_m = 7_072.0;
    };
    let mut failures = Vec::new();
    for (name, mount, scheme) in [
        ("zenith array", None, "gpr-hybrid"),
        ("array facing it (az 45°, el 3°)", Some(ArrayMount::from_boresight(45.0, 3.0)), "gpr-hybrid"),
        ("array facing it, flank-track", Some(ArrayMount::from_boresight(45.0, 3.0)), "flank-track"),
    ] {
        let (beams, summary) = fly(
            |o| {
                o.tracker.mount = mount.unwrap_or(o.tracker.mount);
                o.scheme = scheme.to_string();
            },
            far,
            3.0,
        )
        .await;
        let n = beams.len().max(1) as f64;
        let pilots = beams.iter().map(|b| b.pilots as f64).sum::<f64>() / n;
        let gain = beams.iter().filter_map(|b| b.gain_achieved).sum::<f64>() / n;
        let p99 = p99_compute(&beams);
        let flags: std::collections::BTreeMap<String, usize> = beams.iter().fold(Default::default(), |mut m, b| {
            *m.entry(b.estimate.clone().unwrap_or_default()).or_default() += 1;
            m
        });
        row(
            &format!("10 km / 500 m UAV, {name}"),
            &format!("{scheme}, 2.9° elevation"),
            &format!("{} beams in 2.5 s", beams.len()),
            &format!("{pilots:.1} pilots/block, flags {flags:?}, deadline misses {}", summary.deadline_misses),
            &format!("p99 compute {p99:.0} µs, gain {gain:.4}"),
        );
        // A miss the block caused is one whose own compute overran its
        // slot: none. A miss the OS caused (the worker woken late on a busy
        // 2-core CI host: 4 of 246 seen, every compute < 3.1 ms) is bounded
        // at 1 %; the widened search missed 22 % (175 in 8 s, p99 19 ms).
        // The 1 ms is for the low UAV's cost; gpr-hybrid facing it
        // pays its own nominal grid fit (0.6–1 ms p99 here, 3 ms seen in
        // CI), held to half the slot.
        let tp_us = options().pilot_period.as_secs_f64() * 1e6;
        let overran = beams.iter().filter(|b| b.compute_us.is_some_and(|c| c >= tp_us)).count();
        let cap = if mount.is_some() && scheme == "gpr-hybrid" { 5000.0 } else { 1000.0 };
        let late_ok = (0.01 * beams.len() as f64).ceil() as u64;
        if beams.len() < 150 || overran > 0 || summary.deadline_misses > late_ok || p99.is_nan() || p99 > cap {
            failures.push(format!(
                "{name}: {} beams, {overran} overran their slot, {} misses (≤ {late_ok}), p99 {p99:.0} µs (≤ {cap:.0})",
                beams.len(),
                summary.deadline_misses
            ));
        }
        // Not widened: gpr-hybrid's nominal grid (17 × 17 + its ascent), not
        // the 33 × 33 cap.
        if mount.is_some() && (gain < 0.99 || pilots > 400.0) {
            failures.push(format!("{name}: gain {gain:.4}, {pilots:.1} pilots per block"));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
