//! `uavbeam-sim sweeps` as a user runs it: the files it writes (docs/sweeps.md), the real-campaign statistics of its summary (SPEC §10), the other column forms, determinism and a bad flag.
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn sim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_uavbeam-sim"))
        .args(args)
        .env_remove("RUST_LOG")
        .env("NO_COLOR", "1")
        .output()
        .expect("run uavbeam-sim")
}

/// A fresh directory under the system's temporary directory.
fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("uavbeam-sweeps-gen-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Run `sweeps --out DIR ARGS…`: the summary JSON it prints.
fn generate(dir: &Path, args: &[&str]) -> serde_json::Value {
    let out = dir.to_str().expect("a UTF-8 temporary path");
    let mut all = vec!["sweeps", "--out", out];
    all.extend_from_slice(args);
    let o = sim(&all);
    let (stdout, stderr) = (String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    assert!(o.status.success(), "{all:?} failed:\n{stderr}");
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(lines.len(), 1, "one summary line, got:\n{stdout}");
    serde_json::from_str(lines[0]).unwrap_or_else(|e| panic!("summary is not JSON ({e}): {}", lines[0]))
}

/// A tiny CSV reader: the header's names and every row's numbers (each
/// row as many fields as the header, every field a finite number).
fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().expect("a header").split(',').map(str::to_string).collect();
    let rows = lines
        .enumerate()
        .map(|(i, l)| {
            let row: Vec<f64> = l.split(',').map(|f| f.parse::<f64>().unwrap_or_else(|_| panic!("line {}: {f:?}", i + 2))).collect();
            assert_eq!(row.len(), header.len(), "line {}: {} fields", i + 2, row.len());
            assert!(row.iter().all(|x| x.is_finite()), "line {}", i + 2);
            row
        })
        .collect();
    (header, rows)
}

fn names(fixed: &[&str], prefix: &str, k: usize) -> Vec<String> {
    fixed.iter().map(|s| s.to_string()).chain((1..=k).map(|i| format!("{prefix}{i}"))).collect()
}

fn number(v: &serde_json::Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("summary lacks {key}: {v}"))
}

fn toml_file(path: &Path) -> toml::Table {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    toml::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// The defaults (a 16-element ULA, 64 beams, typical-site) over 600
/// samples: the three files and the real campaigns' statistics.
#[test]
fn default_campaign_has_the_format_and_the_statistics() {
    let dir = temp_dir("default");
    let summary = generate(&dir, &["--samples", "600"]);
    eprintln!("{summary}");
    let (header, rows) = read_csv(&dir.join("sweeps.csv"));
    assert_eq!(header, names(&["t_s", "east_m", "north_m", "up_m", "speed_mps", "heading_deg"], "pdb_", 64));
    assert_eq!(rows.len(), 600);
    assert!(rows.windows(2).all(|w| (w[1][0] - w[0][0] - 0.1).abs() < 1e-9), "t_s at 10 Hz");
    assert!(rows.iter().all(|r| (0.0..=15.5).contains(&r[4]) && (0.0..360.0).contains(&r[5])), "speed, heading");

    let public = toml_file(&dir.join("codebook.toml"));
    assert_eq!(public["codebook"]["kind"].as_str(), Some("unknown"));
    assert_eq!(public["codebook"]["beams"].as_integer(), Some(64));
    assert_eq!((public["array"]["nx"].as_integer(), public["array"]["ny"].as_integer()), (Some(16), Some(1)));
    assert_eq!(public["array"]["spacing_wavelengths"].as_float(), Some(0.5));
    let text = std::fs::read_to_string(dir.join("codebook.toml")).expect("codebook.toml");
    assert!(!text.contains("yaw_deg") && !text.contains("tilt_deg"), "orientation withheld:\n{text}");

    let truth = toml_file(&dir.join("codebook.truth.toml"));
    assert_eq!(truth["codebook"]["kind"].as_str(), Some("directions"));
    let (yaw, tilt) = (truth["array"]["yaw_deg"].as_float().expect("yaw"), truth["array"]["tilt_deg"].as_float().expect("tilt"));
    assert!(yaw != 0.0 && tilt != 0.0, "a mount that is not 0/0: {yaw}/{tilt}");
    let u: Vec<f64> = truth["codebook"]["u"].as_array().expect("u").iter().map(|x| x.as_float().expect("a number")).collect();
    assert_eq!(u.len(), 64);
    for (k, u) in u.iter().enumerate() {
        assert!((u - (-1.0 + (2 * k + 1) as f64 / 64.0)).abs() < 1e-12, "u_{k} = {u}");
    }

    assert_eq!(summary["samples"].as_u64(), Some(600));
    assert_eq!(summary["beams"].as_u64(), Some(64));
    let gap = number(&summary, "best_minus_second_db");
    let peak = number(&summary, "peak_minus_median_db");
    let changes = number(&summary, "best_beam_changes");
    assert!((0.1..=0.25).contains(&gap), "best − second median {gap} dB");
    assert!((7.0..=10.0).contains(&peak), "peak − median {peak} dB");
    assert!((0.1..0.9).contains(&changes), "the best beam jumps: {changes}");
    let (rmin, rmax) = (number(&summary, "range_min_m"), number(&summary, "range_max_m"));
    assert!(rmin >= 15.0 && rmax <= 100.5 && rmin < rmax, "range {rmin}–{rmax} m");
    assert!(summary.get("site").is_none(), "no site for ENU positions");

    // Seeded: the same flags write the same bytes.
    let again = temp_dir("again");
    generate(&again, &["--samples", "600"]);
    for f in ["sweeps.csv", "codebook.toml", "codebook.truth.toml"] {
        assert!(std::fs::read(dir.join(f)).ok() == std::fs::read(again.join(f)).ok(), "{f} differs between runs");
    }
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&again);
}

/// Geodetic positions, linear powers, no time column; the summary names
/// the site the fixes are relative to.
#[test]
fn geodetic_linear_without_time() {
    let dir = temp_dir("geodetic");
    let summary = generate(&dir, &["--samples", "50", "--position", "geodetic", "--power", "linear", "--no-time"]);
    let (header, rows) = read_csv(&dir.join("sweeps.csv"));
    assert_eq!(header, names(&["lat_deg", "lon_deg", "alt_m", "speed_mps", "heading_deg"], "p_", 64));
    assert_eq!(rows.len(), 50);
    assert!(rows.iter().all(|r| r[5..].iter().all(|p| *p > 0.0)), "linear powers are positive");
    let site: Vec<f64> = summary["site"]
        .as_str()
        .expect("the site for --site")
        .split(',')
        .map(|x| x.parse().expect("a number"))
        .collect();
    assert_eq!(site.len(), 3);
    for r in &rows {
        // Within ~100 m of the site: 0.002° of latitude is ≈ 220 m.
        assert!((r[0] - site[0]).abs() < 0.002 && (r[1] - site[1]).abs() < 0.003, "{r:?} vs {site:?}");
        assert!(r[2] > site[2] && r[2] < site[2] + 80.0, "altitude {} over the site's {}", r[2], site[2]);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A bad value: non-zero exit, one line naming the flag.
#[test]
fn bad_flag_values_fail_in_one_line() {
    for (args, needle) in [
        (&["--beams", "0"][..], "--beams"),
        (&["--array", "8x8", "--beams", "64"][..], "--beams"),
        (&["--rate", "-1"][..], "--rate"),
    ] {
        let dir = temp_dir("bad");
        let out = dir.to_str().expect("UTF-8");
        let mut all = vec!["sweeps", "--out", out];
        all.extend_from_slice(args);
        let o = sim(&all);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{all:?} must fail");
        let lines: Vec<&str> = err.lines().collect();
        assert_eq!(lines.len(), 1, "{all:?}: one line on stderr:\n{err}");
        assert!(lines[0].contains(needle), "{all:?}: {:?} lacks {needle}", lines[0]);
        assert!(!dir.join("sweeps.csv").exists(), "{all:?} wrote a file");
    }
}
