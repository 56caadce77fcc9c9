//! `experiment shared-array` at test scale: the targets on 8×8 (flank-track within 1 % of the airtime bound with 8 UAVs on one analog array and ≥ 1.3× gpr-hybrid; R = 4 ≥ 3.5× R = 1 spread), a close pair's cost, the per-chain decoder's, and determinism across threads.
use uavbeam_tools::experiments::{run_experiment, write_outputs, Options, Row, Which};

fn short(threads: usize) -> Options {
    Options {
        trials: 100,
        seed: 5,
        threads: Some(threads),
        arrays: Some(vec![8]),
        schemes: Some(vec!["flank-track".into(), "gpr-hybrid".into(), "gps-only".into()]),
        // Flights of seconds/6 = 4 s, the first warmup/5 = 0.4 s not scored.
        steady_seconds: 24.0,
        warmup_seconds: 2.0,
        ..Options::default()
    }
}

fn row<'a>(rows: &'a [Row], label: &str, chains: usize, vehicles: usize, layout: &str, combiner: &str) -> &'a Row {
    rows.iter()
        .find(|r| r.label() == label && r.rf_chains == Some(chains) && r.vehicles == Some(vehicles) && r.layout.as_deref() == Some(layout) && r.combiner.as_deref() == Some(combiner))
        .unwrap_or_else(|| panic!("no {label} R={chains} {vehicles} {layout} {combiner} row"))
}

#[test]
fn shared_array_meets_the_targets_and_is_deterministic() {
    let out = run_experiment(Which::SharedArray, &short(1)).unwrap();
    let again = run_experiment(Which::SharedArray, &short(2)).unwrap();
    assert_eq!(serde_json::to_string(&out.rows).unwrap(), serde_json::to_string(&again.rows).unwrap(), "rows differ between 1 and 2 threads");
    for c in &out.checks {
        assert!(c.pass, "{}", c.line());
    }
    assert_eq!(out.checks.len(), 3, "{:?}", out.checks);
    let ours = |c, v, l, m| row(&out.rows, "flank-track", c, v, l, m);
    // One UAV alone on an analog array: its whole frame but its pilots.
    let alone = ours(1, 1, "spread", "mmse");
    assert!(alone.share.unwrap() > 0.99 && alone.bound_ratio.unwrap() > 0.99, "{alone:?}");
    // Eight share one chain: an eighth each; the p5 of per-vehicle throughput near sum/8.
    let eight = ours(1, 8, "spread", "mmse");
    assert!((eight.share.unwrap() - 0.125).abs() < 0.001, "{eight:?}");
    assert!(eight.throughput_p5.unwrap() > 0.95 * eight.sum_throughput.unwrap() / 8.0, "{eight:?}");
    // gpr-hybrid's pilots come out of everyone's data.
    let hybrid = row(&out.rows, "gpr-hybrid", 1, 8, "spread", "mmse");
    assert!(hybrid.share.unwrap() < 0.05 && hybrid.pilots.unwrap() > 50.0, "{hybrid:?}");
    // Four UAVs on four chains, two of them close: kept apart they share one
    // chain's time (a quarter of the sum lost), paired the MMSE keeps most.
    let (spread, apart, paired) = (ours(4, 4, "spread", "mmse"), ours(4, 4, "close", "mmse"), ours(4, 4, "close-paired", "mmse"));
    let (s, a, p) = (spread.sum_throughput.unwrap(), apart.sum_throughput.unwrap(), paired.sum_throughput.unwrap());
    assert!(a < 0.8 * s && a > 0.7 * s, "kept apart: {a} vs {s}");
    assert!(p > a && p < s, "paired: {p}, apart {a}, spread {s}");
    // Decoding per chain leaves the sidelobes as interference.
    let per_chain = ours(4, 8, "spread", "per-chain");
    assert!(per_chain.sum_throughput.unwrap() < 0.9 * ours(4, 8, "spread", "mmse").sum_throughput.unwrap(), "{per_chain:?}");
    let dir = std::env::temp_dir().join(format!("uavbeam-shared-array-test-{}", std::process::id()));
    write_outputs(&out, &dir).unwrap();
    let csv = std::fs::read_to_string(dir.join("shared-array.csv")).unwrap();
    assert!(csv.lines().next().unwrap().contains("sum_throughput"));
    assert_eq!(csv.lines().count(), out.rows.len() + 1);
    let svg = std::fs::read_to_string(dir.join("shared-array.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("Sum throughput"));
    let _ = std::fs::remove_dir_all(&dir);
}
