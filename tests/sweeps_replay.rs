//! `uavbeam sweeps` end to end on campaigns `uavbeam-sim sweeps` writes (a 16-element ULA, 64 beams withheld as unknown, typical-site errors): the targets of issue 27 per scheme, both position and power forms, the outputs of `--out`, and every kind of bad input as one line naming the file.
use clap::Parser;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("uavbeam-sweeps-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// Write a campaign with `uavbeam-sim sweeps` flags; its summary.
fn generate(out: &Path, extra: &[&str]) -> uavbeam_sim::sweeps::Summary {
    let mut argv = vec!["uavbeam-sim", "sweeps", "--out", out.to_str().unwrap()];
    argv.extend_from_slice(extra);
    let cli = uavbeam_sim::cli::Cli::try_parse_from(argv).expect("flags");
    let uavbeam_sim::cli::Command::Sweeps(a) = cli.command else { panic!("not sweeps") };
    uavbeam_sim::sweeps::run(&a.options().expect("options")).expect("generate")
}

fn sweeps(args: &[&str]) -> (bool, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_uavbeam")).arg("sweeps").args(args).output().expect("run uavbeam");
    (o.status.success(), String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

fn score<'a>(report: &'a Value, prefix: &str) -> &'a Value {
    report["scores"].as_array().unwrap().iter().find(|s| s["scheme"].as_str().unwrap().starts_with(prefix)).unwrap_or_else(|| panic!("{prefix}"))
}

fn f(v: &Value, k: &str) -> f64 {
    v[k].as_f64().unwrap_or_else(|| panic!("{k} in {v}"))
}

/// The targets on the synthetic 16-element / 64-beam campaign,
/// causal, calibration counted.
#[test]
fn targets_on_the_synthetic_campaign() {
    let d = dir("targets");
    let sum = generate(&d, &["--samples", "4000", "--seed", "3"]);
    assert!(sum.best_minus_second_db < 0.3 && (6.0..11.0).contains(&sum.peak_minus_median_db), "{sum:?}");
    let out = d.join("out");
    let (ok, stdout, stderr) = sweeps(&[d.join("sweeps.csv").to_str().unwrap(), "--codebook", d.join("codebook.toml").to_str().unwrap(), "--json", "--out", out.to_str().unwrap()]);
    assert!(ok, "{stderr}");
    let r: Value = serde_json::from_str(&stdout).expect("json");
    let (track, pos, ex, nr, local) = (score(&r, "gps-track"), score(&r, "position-only"), score(&r, "exhaustive"), score(&r, "nr-beam-mgmt"), score(&r, "local-search"));
    eprintln!("{}", serde_json::to_string_pretty(&r["scores"]).unwrap());
    assert!(f(track, "mean_loss_db") <= 0.1 && f(track, "reads_per_sample") <= 5.0, "{track}");
    assert!(f(pos, "mean_loss_db") <= 0.8, "{pos}");
    assert_eq!((f(ex, "mean_loss_db"), f(ex, "reads_per_sample"), f(ex, "top1")), (0.0, 64.0, 1.0));
    assert!(f(track, "mean_loss_db") < f(nr, "mean_loss_db") && f(track, "mean_loss_db") < f(local, "mean_loss_db"), "{track} {nr} {local}");
    // gps-track stops calibrating once its fit predicts the next sweeps
    // (12 at least, 40 at most).
    let sweeps = r["calibration"]["sweeps"].as_u64().unwrap_or(0);
    assert!((12..=40).contains(&sweeps), "{}", r["calibration"]);
    // Calibration against the truth file: the generator's array is yawed 20°
    // (frames.rs: its x-axis at compass 70°, level). The axis is found up to
    // its sign (a ULA's u and −u are the same codebook reversed).
    let truth = std::fs::read_to_string(d.join("codebook.truth.toml")).expect("truth");
    assert!(truth.contains("yaw_deg = 20.0"), "{truth}");
    let axis = |v: &Value| [v[0].as_f64().unwrap(), v[1].as_f64().unwrap()];
    let off = |[az, el]: [f64; 2]| {
        let d = (az - 70.0).rem_euclid(180.0);
        (d.min(180.0 - d), el.abs())
    };
    let (first, last) = (off(axis(&r["calibration"]["axis_deg"])), off(axis(&r["final_axis_deg"])));
    eprintln!("axis off (az, el): {first:?} from the sweeps, {last:?} with the mount estimate");
    assert!(first.0 < 8.0 && first.1 < 8.0 && last.0 < 3.0 && last.1 < 5.0, "{first:?} {last:?}");
    // --out: the report, the table and the curve (one line per family).
    let svg = std::fs::read_to_string(out.join("loss_vs_reads.svg")).expect("svg");
    assert!(svg.starts_with("<svg") && svg.matches("<polyline").count() >= 3, "{}", &svg[..200.min(svg.len())]);
    let csv = std::fs::read_to_string(out.join("scores.csv")).expect("csv");
    assert_eq!(csv.lines().count(), 6, "{csv}");
    let rep: Value = serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    assert!(rep["curve"].as_array().unwrap().len() >= 12);
}

/// Geodetic fixes with --site, linear powers, no time column with --rate:
/// the same campaign scores as its ENU / dB twin.
#[test]
fn geodetic_linear_untimed_form() {
    let (a, b) = (dir("enu"), dir("geo"));
    generate(&a, &["--samples", "1500"]);
    let sum = generate(&b, &["--samples", "1500", "--position", "geodetic", "--power", "linear", "--no-time"]);
    let site = sum.site.expect("a site");
    let run = |d: &Path, extra: &[&str]| {
        let mut args = vec![d.join("sweeps.csv").to_str().unwrap().to_string(), "--codebook".into(), d.join("codebook.toml").to_str().unwrap().to_string(), "--json".into(), "--scheme".into(), "gps-track".into()];
        args.extend(extra.iter().map(|s| s.to_string()));
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let (ok, out, err) = sweeps(&refs);
        assert!(ok, "{err}");
        serde_json::from_str::<Value>(&out).unwrap()
    };
    let x = run(&a, &[]);
    let y = run(&b, &["--site", &site, "--rate", "10"]);
    let (sx, sy) = (score(&x, "gps-track"), score(&y, "gps-track"));
    assert!((f(sx, "mean_loss_db") - f(sy, "mean_loss_db")).abs() < 0.05, "{sx} {sy}");
    let (ok, _, err) = sweeps(&[b.join("sweeps.csv").to_str().unwrap(), "--codebook", b.join("codebook.toml").to_str().unwrap()]);
    assert!(!ok && err.contains("--site"), "{err}");
}

/// Bad input: one line naming the file (and the line and column of a bad
/// row); with --skip-bad-rows the rows are skipped and counted.
#[test]
fn bad_input_is_named() {
    let d = dir("bad");
    let cb = d.join("cb.toml");
    std::fs::write(&cb, "[array]\nnx = 4\nny = 1\n[codebook]\nbeams = 3\nkind = \"dft-oversampled\"\n").unwrap();
    let cases = [
        ("nan.csv", "t_s,east_m,north_m,up_m,p_1,p_2,p_3\n0,1,2,30,1,2,3\n0.1,1,2,30,1,NaN,3\n", "nan.csv:3:6: p_2 = NaN is not finite"),
        ("neg.csv", "t_s,east_m,north_m,up_m,p_1,p_2,p_3\n0,1,2,30,1,-2,3\n", "neg.csv:2:6: p_2 = -2 is a negative linear power"),
        ("count.csv", "t_s,east_m,north_m,up_m,p_1,p_2\n0,1,2,30,1,2\n", "count.csv: 2 power columns, but the codebook has 3 beams"),
        ("time.csv", "t_s,east_m,north_m,up_m,p_1,p_2,p_3\n0,1,2,30,1,2,3\n0,1,2,30,1,2,3\n", "time.csv:3:1: t_s = 0 does not increase (previous 0)"),
        ("short.csv", "t_s,east_m,north_m,up_m,p_1,p_2,p_3\n0,1,2,30,1,2\n", "short.csv:2:7: 6 fields, the header has 7"),
    ];
    for (name, text, want) in cases {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        let (ok, _, err) = sweeps(&[p.to_str().unwrap(), "--codebook", cb.to_str().unwrap()]);
        assert!(!ok, "{name}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains(want), "{name}: {err}");
    }
    let bad_cb = d.join("bad.toml");
    std::fs::write(&bad_cb, "[array]\nnx = 4\nny = 1\n[codebook]\nbeams = 3\nkind = \"grid\"\n").unwrap();
    let (ok, _, err) = sweeps(&[d.join("nan.csv").to_str().unwrap(), "--codebook", bad_cb.to_str().unwrap()]);
    assert!(!ok && err.contains("bad.toml: kind = \"grid\""), "{err}");
    // Skipped and counted: the NaN row of nan.csv, with enough good rows.
    let mut text = String::from("t_s,east_m,north_m,up_m,p_1,p_2,p_3\n");
    for i in 0..50 {
        text += &format!("{},{},20,30,{},{},1\n", i as f64 * 0.1, i, if i == 7 { "NaN".to_string() } else { "1".into() }, 3 + i % 2);
    }
    let p = d.join("skip.csv");
    std::fs::write(&p, text).unwrap();
    let (ok, out, err) = sweeps(&[p.to_str().unwrap(), "--codebook", cb.to_str().unwrap(), "--skip-bad-rows", "--scheme", "exhaustive", "--json"]);
    assert!(ok, "{err}");
    let r: Value = serde_json::from_str(&out).unwrap();
    assert_eq!((r["samples"].as_u64(), r["skipped_rows"]["not finite"].as_u64()), (Some(49), Some(1)), "{r}");
}
