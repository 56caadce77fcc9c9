//! The GPS side of the world as it is (SPEC §9) in the in-process scenario: what reaches the tracker is the truth plus the world's offset, correlated error and latency, stamped as a GS stamps it.
use uavbeam_core::impairments::{profile, Impairments};
use uavbeam_core::scenario::{Scenario, WorldParams};
use uavbeam_core::tracker::TrackerParams;
use std::collections::BTreeMap;

/// Run `blocks` blocks of gps-only and collect (fix stamp → fix) and
/// (block time → truth), plus the mean achieved gain.
/// Fixes (stamp, ENU), the truth by block time (ms → position, velocity), the mean gain.
type Run = (Vec<(f64, [f64; 3])>, BTreeMap<i64, ([f64; 3], [f64; 3])>, f64);

fn run(imp: Impairments, blocks: usize, seed: u64) -> Run {
    let world = WorldParams { impairments: imp, ..WorldParams::default() };
    let mut sc = Scenario::new(world, TrackerParams::default(), "gps-only", seed).expect("scenario");
    let mut fixes = Vec::new();
    let mut truth = BTreeMap::new();
    let mut last = f64::NEG_INFINITY;
    let mut gain = 0.0;
    for _ in 0..blocks {
        let r = sc.step().expect("block");
        gain += r.gain;
        let p = r.truth.pos_enu;
        let v = r.truth.vel_enu;
        truth.insert((r.truth.t * 1e3).round() as i64, ([p.x, p.y, p.z], [v.x, v.y, v.z]));
        if let Some(f) = sc.tracker.last_fix() {
            if f.t > last {
                last = f.t;
                fixes.push((f.t, [f.pos_enu.x, f.pos_enu.y, f.pos_enu.z]));
            }
        }
    }
    (fixes, truth, gain / blocks as f64)
}

/// The constant offset reaches the tracker as is: the mean fix error is
/// the offset (white 2 m noise over 400 fixes: ±0.1 m per axis at 1σ).
#[test]
fn offset_is_what_the_fixes_carry() {
    let imp = profile("gps-offset").expect("profile");
    let (fixes, truth, _) = run(imp, 2000, 11);
    let mut mean = [0.0; 3];
    for (t, p) in &fixes {
        let (q, _) = truth[&((t * 1e3).round() as i64)];
        for a in 0..3 {
            mean[a] += (p[a] - q[a]) / fixes.len() as f64;
        }
    }
    for (a, want) in [2.0, -3.0, 1.0].iter().enumerate() {
        assert!((mean[a] - want).abs() < 0.4, "axis {a}: mean error {} vs offset {want}", mean[a]);
    }
}

/// A 150 ms latency (no jitter) makes every fix the truth of 150 ms before
/// its stamp: the along-track error is −speed·0.15 s on average.
#[test]
fn latency_lags_the_fix_along_track() {
    let imp = Impairments { telemetry_latency_ms: 150.0, gps_sigma_m: Some(0.5), ..Default::default() };
    let (fixes, truth, _) = run(imp, 2000, 12);
    let mut lag = 0.0;
    let mut n = 0.0;
    for (t, p) in &fixes {
        let (q, v) = truth[&((t * 1e3).round() as i64)];
        let speed = v[0].hypot(v[1]);
        let along = ((p[0] - q[0]) * v[0] + (p[1] - q[1]) * v[1]) / speed;
        lag += -along / speed;
        n += 1.0;
    }
    let lag = lag / n;
    assert!((lag - 0.150).abs() < 0.01, "mean lag {lag} s");
}

/// The offset costs gps-only gain over the same seeds: the world applies
/// it, the tracker cannot see it.
#[test]
fn offset_costs_gps_only_gain() {
    let white = Impairments { gps_sigma_m: Some(3.0), ..Default::default() };
    let offset = Impairments { gps_sigma_m: Some(3.0), ..profile("gps-offset").expect("profile") };
    let mean = |imp: &Impairments| (0..6).map(|s| run(imp.clone(), 1500, 100 + s).2).sum::<f64>() / 6.0;
    let (gw, go) = (mean(&white), mean(&offset));
    assert!(go < gw - 1e-3, "offset {go} vs white {gw}");
}
