//! `experiment realism` at test scale: its rows' structure (every compared scheme per profile, array and SNR, the calibration rows), determinism across threads, and that the world applies the profile (a GPS offset costs gps-only gain on the same seeds).
use uavbeam_tools::experiments::{run_experiment, write_outputs, Options, Row, Which};

/// One profile pair, 8×8, 10 dB, 3 s flights (the heavy schemes excluded:
/// their short flights are airtime's business and cost most of a run).
fn short(profiles: &[&str], threads: usize) -> Options {
    Options {
        trials: 100,
        seed: 11,
        threads: Some(threads),
        trajectories: Some(2),
        arrays: Some(vec![8]),
        snrs: Some(vec![10.0]),
        profiles: Some(profiles.iter().map(|s| s.to_string()).collect()),
        schemes: Some(vec!["gps-only".into(), "flank-track".into(), "nr-beam-mgmt".into()]),
        steady_seconds: 3.0,
        warmup_seconds: 1.0,
        ..Options::default()
    }
}

fn point<'a>(rows: &'a [Row], profile: &str, label: &str) -> &'a Row {
    rows.iter()
        .find(|r| r.is_kind("point") && r.profile.as_deref() == Some(profile) && r.label() == label)
        .unwrap_or_else(|| panic!("no {profile} / {label} row"))
}

#[test]
fn realism_rows_cover_every_profile_and_scheme_and_are_deterministic() {
    let out = run_experiment(Which::Realism, &short(&["ideal", "typical-site"], 1)).unwrap();
    let again = run_experiment(Which::Realism, &short(&["ideal", "typical-site"], 2)).unwrap();
    assert_eq!(serde_json::to_string(&out.rows).unwrap(), serde_json::to_string(&again.rows).unwrap(), "rows differ between 1 and 2 threads");
    for profile in ["ideal", "typical-site"] {
        for label in ["gps-only (paper)", "gps-only (kalman)", "flank-track", "flank-track (no pilots)", "nr-beam-mgmt"] {
            let r = point(&out.rows, profile, label);
            assert_eq!((r.case.as_deref(), r.array, r.snr_db, r.regime.as_deref()), (Some("8x8"), Some(8), Some(10.0), Some("steady")), "{r:?}");
            assert_eq!((r.flights, r.trials), (Some(2), Some(2 * 200)), "2 flights of 3 s, the last 2 s scored: {r:?}");
            for x in [r.gain, r.gain_p5, r.pilots, r.rounds, r.se, r.se_eff] {
                assert!(x.is_some_and(f64::is_finite), "{r:?}");
            }
        }
    }
    assert_eq!(point(&out.rows, "ideal", "flank-track (no pilots)").pilots, Some(0.0));
    // Calibration rows exist for the profile that has a truth to converge to.
    assert!(out.rows.iter().any(|r| r.is_kind("calibration") && r.profile.as_deref() == Some("typical-site")));
    assert!(!out.rows.iter().any(|r| r.is_kind("calibration") && r.profile.as_deref() == Some("ideal")));
    assert!(out.notes.iter().any(|n| n.starts_with("flank-track [typical-site, 8x8, steady, declared true]") && n.contains("best gps-only")), "{:#?}", out.notes);
    let dir = std::env::temp_dir().join(format!("uavbeam-realism-test-{}", std::process::id()));
    write_outputs(&out, &dir).unwrap();
    let csv = std::fs::read_to_string(dir.join("realism.csv")).unwrap();
    assert!(csv.starts_with("scheme,") && csv.lines().next().unwrap().contains("profile"));
    assert_eq!(csv.lines().count(), out.rows.len() + 1);
    let svg = std::fs::read_to_string(dir.join("realism.svg")).unwrap();
    assert!(svg.contains("<svg") && svg.contains("</svg>"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The world applies the profile: a constant GPS offset of (2, −3) m (SPEC
/// §9) on the same seeds costs gps-only gain with either predictor — the
/// offset is a bias no averaging of fixes removes, ≈ 3.6 m at ≈ 200 m, a
/// tenth of the 8×8 beam's half-width. Needs the world's GPS impairments
/// (issue 26, the lead's Scenario change).
#[test]
fn a_gps_offset_costs_gps_only_gain_on_the_same_seeds() {
    let out = run_experiment(Which::Realism, &short(&["ideal", "gps-offset"], 2)).unwrap();
    for label in ["gps-only (paper)", "gps-only (kalman)"] {
        let (ideal, offset) = (point(&out.rows, "ideal", label), point(&out.rows, "gps-offset", label));
        assert!(offset.gain.unwrap() < ideal.gain.unwrap() - 1e-4, "{label}: ideal {:?} vs gps-offset {:?}", ideal.gain, offset.gain);
    }
}
