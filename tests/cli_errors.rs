//! Bad input to the real `uavbeam` binary: each mistake is one clear line on stderr naming the bad value, with a non-zero exit, before any work starts.
//!
//! (`uavbeam-sim`'s are in sim/tests/cli_errors.rs, beside its binary.)
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Run `uavbeam ARGS` (no `RUST_LOG`, no colours, no `$UAVBEAM_CONFIG`):
/// exit code, stdout, stderr and how long it took.
fn uavbeam(args: &[&str]) -> (i32, String, String, Duration) {
    let t0 = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_uavbeam"))
        .args(args)
        .env_remove("RUST_LOG")
        .env_remove("UAVBEAM_CONFIG")
        .env("NO_COLOR", "1")
        .stdin(Stdio::null())
        .output()
        .expect("run uavbeam");
    let code = out.status.code().unwrap_or(-1);
    (code, String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned(), t0.elapsed())
}

/// `args` fails with exactly one stderr line holding every needle.
fn fails_in_one_line(args: &[&str], needles: &[&str]) -> String {
    let (code, _out, err, took) = uavbeam(args);
    assert_ne!(code, 0, "{args:?} must fail; stderr:\n{err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{args:?}: expected one line on stderr, got {}:\n{err}", lines.len());
    for n in needles {
        assert!(lines[0].contains(n), "{args:?}: {:?} lacks {n:?}", lines[0]);
    }
    // Found before any work: a flag or a file, not the end of a run.
    assert!(took < Duration::from_secs(20), "{args:?} took {took:?}");
    lines[0].to_string()
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("uavbeam-cli-errors-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir.join(name)
}

#[test]
fn missing_files_say_the_os_error_once() {
    let line = fails_in_one_line(&["gs", "--config", "/nonexistent/uavbeam.toml"], &["/nonexistent/uavbeam.toml", "No such file"]);
    assert_eq!(line.matches("No such file").count(), 1, "{line}");

    let cfg = tmp("key.toml");
    std::fs::write(&cfg, "[mavlink]\nsigning_key_file = \"/nonexistent/mav.key\"\n").unwrap();
    let line = fails_in_one_line(&["gs", "--config", cfg.to_str().unwrap()], &["/nonexistent/mav.key", "No such file"]);
    assert_eq!(line.matches("No such file").count(), 1, "{line}");

    let line = fails_in_one_line(&["replay", "/nonexistent/flight.tlog"], &["/nonexistent/flight.tlog", "No such file"]);
    assert_eq!(line.matches("No such file").count(), 1, "{line}");
}

#[test]
fn config_mistakes_are_one_line_naming_the_key() {
    // A TOML syntax error: toml draws the line over several; ours says where.
    let cfg = tmp("syntax.toml");
    std::fs::write(&cfg, "[array]\nnx = 8\n[tracker\n").unwrap();
    fails_in_one_line(&["gs", "--config", cfg.to_str().unwrap()], &["syntax.toml", "line 3"]);
    // EX_CONFIG (78): the unit's RestartPreventExitStatus keeps systemd from
    // restarting a bad configuration in a loop; `config` says the same.
    for cmd in ["gs", "config"] {
        let (code, _, _, _) = uavbeam(&[cmd, "--config", cfg.to_str().unwrap()]);
        assert_eq!(code, 78, "{cmd}");
    }
    fails_in_one_line(&["gs", "--snr", "NaN"], &["--snr", "NaN"]);
    fails_in_one_line(&["gs", "--publish", "udpout:1.2.3.4"], &["--publish", "udpout:HOST:PORT", "\"udpout:1.2.3.4\""]);
    fails_in_one_line(&["gs", "--publish", "udpin:127.0.0.1:9000"], &["--publish", "udpout:HOST:PORT", "binds"]);
    fails_in_one_line(&["gs", "--frontend", "tcp:127.0.0.1:7700"], &["--frontend", "sim", "udpout:HOST:PORT"]);
    fails_in_one_line(&["monitor", "--listen", "udpout:127.0.0.1:9000"], &["--listen", "udpin:HOST:PORT"]);
}

#[test]
fn addresses_are_shown_as_written_not_as_debug_dumps() {
    // Resolution fails at start-up; the address is written as an address.
    let line = fails_in_one_line(&["gs", "--frontend", "udpout:no-such-host.invalid:7700"], &["no-such-host.invalid:7700"]);
    assert!(!line.contains("HostPort") && !line.contains('{'), "{line}");
    let line = fails_in_one_line(&["gs", "--publish", "udpout:no-such-host.invalid:9000"], &["publish target", "no-such-host.invalid:9000"]);
    assert!(!line.contains("HostPort") && !line.contains('{'), "{line}");
}

#[test]
fn replay_flags_out_of_range_are_refused_by_value() {
    // The file is never read: the flags are checked first.
    let f = "/nonexistent/flight.tlog";
    fails_in_one_line(&["replay", f, "--snr", "NaN"], &["--snr", "'NaN'"]);
    fails_in_one_line(&["replay", f, "--fov", "0"], &["--fov", "'0'", "(0, 90]"]);
    fails_in_one_line(&["replay", f, "--fov", "120"], &["--fov", "'120'"]);
    fails_in_one_line(&["replay", f, "--min-range", "-5"], &["--min-range", "'-5'", "≥ 0"]);
    // A negative number is a value out of range, not an unknown flag.
    let line = fails_in_one_line(&["replay", f, "--gps-noise", "-3"], &["--gps-noise", "'-3'", "≥ 0"]);
    assert!(!line.contains("unexpected argument"), "{line}");
    fails_in_one_line(&["replay", f, "--max-gap", "0"], &["--max-gap", "'0'"]);
    fails_in_one_line(&["replay", f, "--sysid", "0"], &["--sysid", "'0'"]);
}

#[test]
fn an_unwritable_out_dir_is_found_before_the_run() {
    // /dev/null is a file: nothing can be made under it, even by root. The
    // tlog does not exist either, so the --out error shows it came first.
    fails_in_one_line(&["replay", "/nonexistent/flight.tlog", "--out", "/dev/null/plots"], &["--out", "/dev/null/plots"]);
    fails_in_one_line(&["experiment", "gain", "--trials", "1", "--out", "/dev/null/results"], &["--out", "/dev/null/results"]);
}

#[test]
fn an_empty_tlog_says_so() {
    let empty = tmp("empty.tlog");
    std::fs::write(&empty, b"").unwrap();
    let line = fails_in_one_line(&["replay", empty.to_str().unwrap()], &["empty.tlog", "empty file"]);
    assert!(!line.contains("GLOBAL_POSITION_INT"), "{line}");
}

#[test]
fn experiment_flags_out_of_range_are_refused_by_value() {
    fails_in_one_line(&["experiment", "hybrid", "--trials", "0"], &["--trials", "'0'", "≥ 1"]);
    fails_in_one_line(&["experiment", "hybrid", "--trials", "-2"], &["--trials", "'-2'", "≥ 1"]);
    fails_in_one_line(&["experiment", "hybrid", "--schemes", "gps-only,foo"], &["--schemes", "'foo'", "flank-track"]);
    fails_in_one_line(&["experiment", "bits", "--bits", "0"], &["--bits", "'0'"]);
    fails_in_one_line(&["experiment", "bits", "--bits", "4,9"], &["--bits", "'9'"]);
    // NaN used to reach the front end and fail there as a malformed reply.
    let line = fails_in_one_line(&["experiment", "hybrid", "--snr", "0,NaN"], &["--snr", "'NaN'"]);
    assert!(!line.contains("front end") && !line.contains("malformed"), "{line}");
    fails_in_one_line(&["experiment", "hybrid", "--snr", "-10,-200"], &["--snr", "'-200'"]);
    fails_in_one_line(&["experiment", "gain", "--blocks", "0"], &["--blocks", "'0'"]);
    fails_in_one_line(&["bench", "tracker", "--blocks", "0"], &["--blocks", "'0'"]);
    fails_in_one_line(&["bench", "tracker", "--snr-db", "inf"], &["--snr-db", "'inf'"]);
    fails_in_one_line(&["bench", "ingest", "--vehicles", "0"], &["--vehicles", "'0'"]);
}

#[test]
fn usage_errors_are_one_line_too() {
    fails_in_one_line(&["replay"], &["FILE"]);
    fails_in_one_line(&["gs", "--no-such-flag"], &["--no-such-flag"]);
    fails_in_one_line(&["experiment", "nonesuch"], &["nonesuch"]);
    // Help is not an error.
    let (code, out, _, _) = uavbeam(&["replay", "--help"]);
    assert_eq!(code, 0);
    assert!(out.contains("--gps-noise"), "{out}");
}
