//! The `uavbeam-sim` binary: `-v`/`-q` on every command, no ANSI colours with stderr piped, and the demo summary's legend (the one `uavbeam replay` prints, from `uavbeam_core::legend`).
use std::process::{Command, Output};

fn sim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_uavbeam-sim"))
        .args(args)
        .env_remove("RUST_LOG")
        .env_remove("NO_COLOR")
        .output()
        .expect("run uavbeam-sim")
}

fn has_level(log: &str, level: &str) -> bool {
    log.lines().any(|l| l.contains(&format!(" {level} ")))
}

#[test]
fn demo_prints_the_legend_and_logs_by_the_flags() {
    let out = sim(&["demo", "--seconds", "1"]);
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    eprintln!("{stdout}\n{stderr}");
    assert!(out.status.success(), "{stderr}");
    assert!(!stderr.contains('\u{1b}') && !stdout.contains('\u{1b}'), "ANSI escapes on a pipe");
    assert!(has_level(&stderr, "INFO") && !has_level(&stderr, "DEBUG"), "default level is info");
    // The table, then its legend: each column with a meaning, the meanings
    // replay's legend gives its own names of the same columns.
    let lines: Vec<&str> = stdout.lines().collect();
    assert!(lines[0].split_whitespace().eq(uavbeam_sim::demo::COLUMNS), "{}", lines[0]);
    let legend = *lines.last().unwrap();
    assert_eq!(legend, uavbeam_core::legend::legend(&uavbeam_sim::demo::COLUMNS));
    for (demo, replay) in [("gain_mean", "gain"), ("se_mean", "SE"), ("se_eff", "SE_eff"), ("overhead", "air_%"), ("pilots/block", "pilots")] {
        let meaning = uavbeam_core::legend::meaning(replay).expect("replay's column has a meaning");
        assert!(legend.contains(&format!("{demo}: {meaning}")), "{demo}: {legend}");
    }
    for c in ["gain_p5", "rounds/block", "misses", "msgs_in", "rejected"] {
        assert!(legend.contains(&format!("{c}: ")), "{c} not explained: {legend}");
    }
    // The live view ran (stderr), one line per second.
    assert!(stderr.contains("demo: 1 vehicle(s)"), "{stderr}");

    // -q: no INFO, and no live view; the summary still on stdout.
    let out = sim(&["-q", "demo", "--seconds", "1"]);
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success() && !has_level(&stderr, "INFO") && !stderr.contains("demo: 1 vehicle(s)"), "{stderr}");
    assert!(stdout.lines().last().is_some_and(|l| l.starts_with("(gain_mean: ")), "{stdout}");
    // -v after the subcommand: DEBUG lines (the GS's receive buffer).
    let out = sim(&["demo", "--seconds", "1", "-v", "--no-live"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success() && has_level(&stderr, "DEBUG") && stderr.contains("MAVLink receive buffer"), "{stderr}");
    assert!(!stderr.contains("demo: 1 vehicle(s)"), "--no-live: {stderr}");
}

#[test]
fn every_command_takes_v_and_q() {
    for cmd in ["vehicle", "frontend", "demo", "capacity"] {
        for flag in ["-q", "-qq", "-v", "-vv", "--verbose", "--quiet"] {
            // Before and after the subcommand; --help stops after parsing.
            for args in [[flag, cmd, "--help"], [cmd, flag, "--help"]] {
                let out = sim(&args);
                assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
            }
        }
    }
    // An unknown flag still fails: the check above can fail.
    assert!(!sim(&["demo", "-x", "--help"]).status.success());
}
