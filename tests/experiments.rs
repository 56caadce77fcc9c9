//! Experiments through the library API: structure, determinism (same seed → identical rows for any thread count), files, and behaviour checked against independently computed expectations.
use uavbeam_tools::experiments::{run_experiment, trial_seed, write_outputs, ExperimentOutput, Options, Row, Which};

fn small() -> Options {
    Options {
        trials: 4,
        seed: 7,
        trajectories: Some(2),
        blocks: 4,
        snrs: Some(vec![0.0, 20.0]),
        // airtime's steady state: flights of 1 s, half of it scored.
        steady_seconds: 1.0,
        warmup_seconds: 0.5,
        ..Options::default()
    }
}

fn json(out: &ExperimentOutput) -> String {
    serde_json::to_string(&out.rows).unwrap()
}

fn has(row: &Row, key: &str) -> bool {
    serde_json::to_value(row).unwrap().get(key).is_some_and(|v| !v.is_null())
}

#[test]
fn every_experiment_is_deterministic_across_threads_and_well_formed() {
    for which in Which::EACH {
        let one = run_experiment(which, &Options { threads: Some(1), ..small() }).unwrap();
        let three = run_experiment(which, &Options { threads: Some(3), ..small() }).unwrap();
        assert_eq!(one.experiment, which.name());
        assert!(!one.rows.is_empty(), "{}: no rows", one.experiment);
        assert_eq!(json(&one), json(&three), "{}: rows differ between 1 and 3 threads", one.experiment);
        let other_seed = run_experiment(which, &Options { seed: 8, threads: Some(2), ..small() }).unwrap();
        assert_ne!(json(&one), json(&other_seed), "{}: the seed has no effect", one.experiment);
        assert!(one.rows.iter().all(|r| !r.scheme.is_empty()));

        let keys: &[&str] = match which {
            Which::Tracking => &["case", "k", "pos_rmse_m", "gain", "se", "true_x", "est_x"],
            Which::Gain => &["case", "k", "gain", "se", "mae", "pilots", "iterations"],
            Which::Hybrid | Which::Analog => {
                &["snr_db", "mse_u", "mse_v", "crb_u", "crb_v", "mae", "iterations", "pilots", "gain", "se", "se_predicted", "g_s"]
            }
            Which::Bits => &["bits", "g_s", "mse_u", "mse_v", "crb_u", "mae", "gain", "se"],
            Which::Airtime => &["case", "snr_db", "gain", "gain_p5", "se", "se_eff", "pilots", "rounds", "overhead", "mse_u", "crb_ds_u"],
            Which::Realism | Which::SharedArray | Which::All => unreachable!(),
        };
        let sample = one
            .rows
            .iter()
            .find(|r| r.kind.as_deref() != Some("mean") && r.kind.as_deref() != Some("improvement") && r.pilots.unwrap_or(0.0) > 0.0)
            .unwrap();
        for k in keys {
            assert!(has(sample, k), "{}: row lacks {k}: {sample:?}", one.experiment);
        }

        let dir = std::env::temp_dir().join(format!("uavbeam-exp-test-{}-{}", std::process::id(), one.experiment));
        write_outputs(&one, &dir).unwrap();
        let csv = std::fs::read_to_string(dir.join(format!("{}.csv", one.experiment))).unwrap();
        assert!(csv.starts_with("scheme,"));
        assert_eq!(csv.lines().count(), one.rows.len() + 1);
        let svg = std::fs::read_to_string(dir.join(format!("{}.svg", one.experiment))).unwrap();
        assert!(svg.contains("<svg") && svg.contains("</svg>"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn tracking_rows_cover_every_scheme_case_and_block() {
    let out = run_experiment(Which::Tracking, &small()).unwrap();
    let n_schemes = uavbeam_core::schemes::names().count();
    let per_k = out.rows.iter().filter(|r| r.is_kind("per_k")).count();
    assert_eq!(per_k, 2 * n_schemes * 4);
    assert!(out.rows.iter().filter(|r| r.is_kind("per_k")).all(|r| r.trials == Some(2)));
    // Common random numbers: every scheme sees the same truth.
    let truth: Vec<_> = out.rows.iter().filter(|r| r.is_kind("per_k") && r.k == Some(3) && r.case.as_deref() == Some("sigmaG5-snr10")).map(|r| (r.true_x, r.true_y)).collect();
    assert!(truth.windows(2).all(|w| w[0] == w[1]));
}

#[test]
fn trial_seeds_are_distinct_and_stable() {
    let a = trial_seed(1, "hybrid", 0, 0);
    assert_eq!(a, trial_seed(1, "hybrid", 0, 0));
    let others = [trial_seed(2, "hybrid", 0, 0), trial_seed(1, "analog", 0, 0), trial_seed(1, "hybrid", 1, 0), trial_seed(1, "hybrid", 0, 1)];
    assert!(others.iter().all(|&s| s != a));
}

/// gps-only steers at the first GPS fix, so its angle error is the GPS error
/// projected: u = x/r ⇒ δu ≈ ((1 − u²) δx − u v δy)/r, i.e.
/// E[δu²] = σ² E[((1 − u²)² + u²v²)/r²] over x, y ~ U[10, 100] m, z = 175 m.
/// The expectation is computed here by quadrature, independently of the library.
#[test]
fn gps_only_error_matches_the_injected_gps_geometry() {
    let sigma = 4.0;
    let z = 200.0 - 25.0;
    let n = 400;
    let (mut eu, mut ev) = (0.0, 0.0);
    for i in 0..n {
        for j in 0..n {
            let x = 10.0 + 90.0 * (i as f64 + 0.5) / n as f64;
            let y = 10.0 + 90.0 * (j as f64 + 0.5) / n as f64;
            let r2 = x * x + y * y + z * z;
            let (u, v) = (x / r2.sqrt(), y / r2.sqrt());
            eu += ((1.0 - u * u).powi(2) + u * u * v * v) / r2;
            ev += ((1.0 - v * v).powi(2) + u * u * v * v) / r2;
        }
    }
    let m = (n * n) as f64;
    let (exp_u, exp_v) = (sigma * sigma * eu / m, sigma * sigma * ev / m);
    let opts = Options { trials: 4000, seed: 3, schemes: Some(vec!["gps-only".into()]), snrs: Some(vec![10.0]), ..Options::default() };
    let out = run_experiment(Which::Hybrid, &opts).unwrap();
    let r = out.rows.iter().find(|r| r.scheme == "gps-only").unwrap();
    let (mu, mv) = (r.mse_u.unwrap(), r.mse_v.unwrap());
    assert!((mu / exp_u - 1.0).abs() < 0.08, "MSE(u) {mu:.4e} vs expected {exp_u:.4e}");
    assert!((mv / exp_v - 1.0).abs() < 0.08, "MSE(v) {mv:.4e} vs expected {exp_v:.4e}");
    assert_eq!(r.pilots, Some(0.0));
    assert!(r.crb_u.is_none(), "no pilots, no CRB");
}

#[test]
fn gpr_hybrid_mse_falls_with_snr_and_gpr_ml_is_near_the_crb() {
    let opts = Options {
        trials: 40,
        seed: 11,
        schemes: Some(vec!["gpr-hybrid".into(), "gpr-ml".into()]),
        snrs: Some(vec![0.0, 15.0, 30.0]),
        ..Options::default()
    };
    let out = run_experiment(Which::Hybrid, &opts).unwrap();
    let mse = |label: &str| -> Vec<f64> {
        out.rows.iter().filter(|r| r.label() == label).map(|r| r.mse_u.unwrap() + r.mse_v.unwrap()).collect()
    };
    let h = mse("gpr-hybrid (η=0.01)");
    assert_eq!(h.len(), 3);
    assert!(h[0] > h[1] && h[1] > h[2], "gpr-hybrid MSE not decreasing with SNR: {h:?}");
    for r in out.rows.iter().filter(|r| r.scheme == "gpr-ml") {
        let ratio = r.mse_crb_u.unwrap().max(r.mse_crb_v.unwrap());
        assert!(ratio < 2.0, "gpr-ml MSE/CRB {ratio} at {:?} dB", r.snr_db);
        assert!(r.crb_u.unwrap() > 0.0);
    }
    // The CRB of a fixed beam set scales exactly as σ² = 1/SNR (same
    // geometries at every SNR point).
    let crb: Vec<f64> = out.rows.iter().filter(|r| r.scheme == "gpr-ml").map(|r| r.crb_ds_u.unwrap()).collect();
    assert!((crb[0] / crb[1] / 10f64.powf(1.5) - 1.0).abs() < 1e-9, "{crb:?}");
}

#[test]
fn proposed_scheme_beats_gps_only_in_the_poor_accuracy_case() {
    let opts = Options { trials: 10, trajectories: Some(6), blocks: 10, schemes: Some(vec!["gps-only".into(), "gpr-hybrid".into()]), ..Options::default() };
    let out = run_experiment(Which::Gain, &opts).unwrap();
    let imp = out
        .rows
        .iter()
        .find(|r| r.is_kind("improvement") && r.case.as_deref() == Some("poor") && r.scheme == "gpr-hybrid" && r.reference.as_deref() == Some("gps-only"))
        .unwrap();
    assert!(imp.gain_improvement_pct.unwrap() > 1.0, "{imp:?}");
    assert!(imp.se_improvement_pct.unwrap() > 0.0);
}

/// The hybrid experiment's acceptance claim at test scale (seeded): with the
/// GP fitted to pilot powers (the default), gpr-hybrid has lower MSE than the
/// tuned perturbation baseline at low, middle and high SNR, with fewer
/// iterations; the paper's magnitude target has an SNR-independent floor
/// (MSE/CRB in the hundreds at 30 dB) and loses there.
#[test]
fn gpr_hybrid_beats_tuned_perturbation_with_the_power_target() {
    let opts = Options {
        trials: 150,
        seed: 5,
        schemes: Some(vec!["gpr-hybrid".into(), "perturbation".into()]),
        snrs: Some(vec![0.0, 15.0, 30.0]),
        ..Options::default()
    };
    let out = run_experiment(Which::Hybrid, &opts).unwrap();
    let rows = |label: &str| -> Vec<&Row> { out.rows.iter().filter(|r| r.is_kind("point") && r.label() == label).collect() };
    let mse = |r: &Row| r.mse_u.unwrap() + r.mse_v.unwrap();
    let (gp, pert, mag) = (rows("gpr-hybrid (η=0.01)"), rows("perturbation"), rows("gpr-hybrid (η=0.01, magnitude target)"));
    assert_eq!((gp.len(), pert.len(), mag.len()), (3, 3, 3));
    for (g, p) in gp.iter().zip(&pert) {
        assert!(mse(g) < mse(p), "{:?} dB: gpr-hybrid {:.3e} vs perturbation {:.3e}", g.snr_db, mse(g), mse(p));
        assert!(g.iterations.unwrap() < p.iterations.unwrap(), "{:?} dB: iterations", g.snr_db);
    }
    let floor = mag[2].mse_crb_u.unwrap().max(mag[2].mse_crb_v.unwrap());
    assert!(floor > 200.0, "magnitude target at 30 dB: MSE/CRB {floor}");
    assert!(mse(mag[2]) > mse(pert[2]), "the magnitude target should lose at 30 dB");
    let power = gp[2].mse_crb_u.unwrap().max(gp[2].mse_crb_v.unwrap());
    assert!(power < 100.0, "power target at 30 dB: MSE/CRB {power}");
}

/// The experiments' self-checks at the reference settings (8×8, ≥ 100
/// trials; seeded): every requirement is enforced and passes — a regression
/// of gpr-hybrid, gpr-ml, gpr-analog or the proposed schemes' gain fails
/// here (and makes `uavbeam experiment` exit non-zero) — and every check,
/// requirement or the paper's claim on a variant, is in the JSON with its
/// value, bound and verdict.
#[test]
fn required_checks_pass_at_the_reference_settings() {
    use uavbeam_tools::experiments::{Check, CheckKind};
    let hybrid = Options {
        trials: 120,
        seed: 5,
        schemes: Some(vec!["gpr-hybrid".into(), "perturbation".into(), "gpr-ml".into()]),
        ..Options::default()
    };
    let analog = Options { trials: 120, seed: 5, ..Options::default() };
    let gain = Options { trials: 100, trajectories: Some(100), seed: 5, ..Options::default() };
    assert!(hybrid.reference() && analog.reference() && gain.reference());
    // Not the reference: another array, or too few trials to tell noise from a regression.
    assert!(!Options { array: Some(uavbeam_core::array::Upa::new(16, 16)), ..hybrid.clone() }.reference());
    assert!(!Options { trials: 20, ..hybrid.clone() }.reference());
    let mut required = 0;
    for (which, opts, expect) in [(Which::Hybrid, &hybrid, 17), (Which::Analog, &analog, 1), (Which::Gain, &gain, 6)] {
        let out = run_experiment(which, opts).unwrap();
        assert_eq!(out.checks.len(), expect, "{}: {:#?}", out.experiment, out.checks);
        for c in &out.checks {
            eprintln!("{}: {}", out.experiment, c.line());
            assert_eq!(c.pass, if c.rule == ">=" { c.value >= c.bound } else { c.value <= c.bound }, "{c:?}");
            if c.kind == CheckKind::Requirement {
                required += 1;
                assert!(c.enforced, "{c:?}");
                assert!(c.pass, "{}: required check failed: {}", out.experiment, c.line());
            } else {
                assert!(!c.enforced, "a claim never fails the run: {c:?}");
            }
        }
        let json = serde_json::to_value(&out.checks).unwrap();
        for key in ["name", "value", "rule", "bound", "pass", "kind", "enforced"] {
            assert!(json[0].get(key).is_some(), "{}: check JSON lacks {key}: {}", out.experiment, json[0]);
        }
    }
    // gpr-hybrid (η=0.01) ×2 baselines ×2 comparisons, gpr-ml, gpr-analog, 3 schemes × 2 in gain.
    assert_eq!(required, 4 + 1 + 1 + 6);
    // A failing requirement counts only where enforced; a failing claim never.
    let fail = |kind, reference| Check::at_least("x", 1.0, 2.0, kind).enforce_at(reference);
    let checks = [fail(CheckKind::Requirement, true), fail(CheckKind::Requirement, false), fail(CheckKind::Claim, true), Check::at_most("y", 1.0, 2.0, CheckKind::Requirement).enforce_at(true)];
    let failed = uavbeam_tools::experiments::rows::failed_requirements(&checks);
    assert_eq!(failed.len(), 1);
    assert!(failed[0].enforced && !failed[0].pass && failed[0].kind == CheckKind::Requirement);
    assert!(!Check::at_least("nan", f64::NAN, 0.0, CheckKind::Requirement).pass);
}

/// `experiment airtime` no longer flatters: both regimes, gps-only with both
/// predictors and the ablation in every case, the declarations off the
/// truth at 10 dB. Behaviour: the declaration reaches the tracker, not the
/// world (gps-only with the paper predictor, which reads no σ, is identical
/// under every declaration; the Kalman predictor, whose settings derive
/// from it, is not); the ablation spends no pilots where flank-track does;
/// in steady state the Kalman predictor (averaging fixes over many seconds)
/// points better than the paper's (the last fix) at poor accuracy.
#[test]
fn airtime_has_both_regimes_both_predictors_the_ablation_and_the_declarations() {
    let opts = Options {
        trials: 100,
        seed: 3,
        trajectories: Some(3),
        array: Some(uavbeam_core::array::Upa::new(8, 8)),
        snrs: Some(vec![10.0]),
        schemes: Some(vec!["gps-only".into(), "flank-track".into()]),
        steady_seconds: 4.0,
        warmup_seconds: 1.0,
        ..Options::default()
    };
    let out = run_experiment(Which::Airtime, &opts).unwrap();
    let find = |case: &str, regime: &str, declared: &str, label: &str| -> &Row {
        out.rows
            .iter()
            .find(|r| {
                r.case.as_deref() == Some(case) && r.regime.as_deref() == Some(regime) && r.declared.as_deref() == Some(declared) && r.label() == label
            })
            .unwrap_or_else(|| panic!("no row {case} {regime} {declared} {label}"))
    };
    let labels = ["gps-only (paper)", "gps-only (kalman)", "flank-track", "flank-track (no pilots)"];
    for case in ["8x8-high", "8x8-poor"] {
        for regime in ["cold", "steady"] {
            for declared in ["true", "sigma_g x0.5", "sigma_g x2", "snr x0.5", "snr x2"] {
                for l in labels {
                    let r = find(case, regime, declared, l);
                    assert!(has(r, "se_eff") && has(r, "gain_p5") && has(r, "flights"), "{r:?}");
                }
                let (t, d) = (find(case, regime, "true", "gps-only (paper)"), find(case, regime, declared, "gps-only (paper)"));
                assert_eq!((t.gain, t.se_eff), (d.gain, d.se_eff), "{case} {regime} {declared}: the paper predictor reads no declaration");
            }
            let (t, d) = (find(case, regime, "true", "gps-only (kalman)"), find(case, regime, "sigma_g x2", "gps-only (kalman)"));
            assert_ne!(t.gain, d.gain, "{case} {regime}: the Kalman predictor's settings follow the declared sigma_G");
            assert_eq!(find(case, regime, "true", "flank-track (no pilots)").pilots, Some(0.0));
        }
        let steady = |l: &str| find(case, "steady", "true", l).scored_s.unwrap();
        assert!((steady("flank-track") - 3.0).abs() < 1e-9, "steady: 4 s flights, the first second not scored");
        assert_eq!(find(case, "cold", "true", "flank-track").trials, Some(3 * 20));
    }
    assert!(find("8x8-high", "cold", "true", "flank-track").pilots.unwrap() > 0.0, "cold start: flank-track acquires with pilots");
    let (paper, kalman) = (find("8x8-poor", "steady", "true", "gps-only (paper)"), find("8x8-poor", "steady", "true", "gps-only (kalman)"));
    assert!(kalman.gain.unwrap() > paper.gain.unwrap(), "steady, 5 m GPS: Kalman {kalman:?} vs paper {paper:?}");
    let verdicts: Vec<&String> = out.notes.iter().filter(|n| n.starts_with("flank-track [")).collect();
    assert_eq!(verdicts.len(), 2 * 2 * 5, "one verdict per case, regime and declaration: {verdicts:#?}");
    assert!(verdicts.iter().all(|n| n.contains("vs the best gps-only") && n.contains("(gps-only (")), "{verdicts:#?}");
}
