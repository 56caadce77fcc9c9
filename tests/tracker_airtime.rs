//! What a block's pilots cost on the air, as the tracker reports it (issue 12, first part): rounds are the front-end batches, overhead = pilots · symbol / T_p, effective SE = (1 − overhead) · SE.
use nalgebra::Vector3;
use uavbeam_core::airtime::{effective_se, Airtime};
use uavbeam_core::frontend::sim::SimFrontEnd;
use uavbeam_core::scenario::{Scenario, WorldParams};
use uavbeam_core::tracker::{PositionFix, Tracker, TrackerParams};

fn block(scheme: &str) -> uavbeam_core::tracker::BlockReport {
    let mut tr = Tracker::new(TrackerParams::default(), scheme).expect("tracker");
    let (pred, w) = ([0.1, 0.1], (1.0f64 - 0.02).sqrt());
    tr.on_fix(PositionFix { t: 0.0, pos_enu: Vector3::new(pred[0], pred[1], w) * (175.0 / w), vel_enu: Vector3::zeros() });
    let mut fe = SimFrontEnd::new(TrackerParams::default().upa, 8, 10.0, 3);
    fe.begin_block(0.0, 0.105, 0.097, 0.2, 0.2);
    tr.run_block(0.0, &mut fe).expect("block")
}

#[test]
fn rounds_overhead_and_effective_se_follow_the_pilots_spent() {
    let symbol_s = 125e-6 / 14.0;
    for scheme in uavbeam_core::schemes::names() {
        let r = block(scheme);
        let expect_rounds = match scheme {
            "gps-only" => 0,
            "codebook" | "codebook-tracking" | "gpr-analog" => 1,
            // A first block: the P1 sweep, then P3 around its winner.
            "nr-beam-mgmt" => 2,
            // The grid, then one round per measured ascent iterate.
            "gpr-hybrid" | "gpr-ml" => 1 + r.pilots - 289,
            // The first point, then per iteration its 4 probes and the step.
            "perturbation" => 1 + 2 * r.iterations,
            // One batch when it measures at all.
            "flank-track" => usize::from(r.pilots > 0),
            other => panic!("no expectation for {other}"),
        };
        assert_eq!(r.rounds, expect_rounds, "{scheme}: {} pilots, {} iterations", r.pilots, r.iterations);
        let o = r.pilots as f64 * symbol_s / 0.010;
        assert!((r.overhead - o).abs() < 1e-12, "{scheme}: {} vs {o}", r.overhead);
        assert!((r.air_latency_us - (r.rounds as f64 * 125.0 + r.pilots as f64 * symbol_s * 1e6)).abs() < 1e-9);
        assert!((r.se_eff_pred - (1.0 - o) * r.se_pred).abs() < 1e-12, "{scheme}");
    }
    // The paper's scheme: 27 % of the block on pilots.
    let r = block("gpr-hybrid");
    assert!(r.overhead > 0.25 && r.overhead < 0.30, "{}", r.overhead);
}

#[test]
fn the_scenario_counts_pilots_against_its_own_block_period() {
    // A 20 ms block halves the overhead of the same pilots.
    let w = WorldParams { pilot_period_s: 0.020, ..WorldParams::default() };
    let mut sc = Scenario::new(w, TrackerParams::default(), "codebook", 1).expect("scenario");
    let r = sc.step().expect("block");
    let o = Airtime::default().cost(289, 1, 0.020).overhead;
    assert!((r.report.overhead - o).abs() < 1e-12, "{} vs {o}", r.report.overhead);
    assert!((r.se_eff - effective_se(r.se, o)).abs() < 1e-12);
}
