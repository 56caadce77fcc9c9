//! Bad input to the real `uavbeam-sim` binary: one clear line on stderr naming the bad value, a non-zero exit; old connection-string spellings still work, with one warning naming the canonical form.
use std::process::{Command, Stdio};
use std::time::Duration;

/// Run `uavbeam-sim ARGS` (no `RUST_LOG`, no colours) until it exits or
/// `limit` passes (then it is killed): exit code (`None` if killed) and stderr.
fn sim(args: &[&str], limit: Duration) -> (Option<i32>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_uavbeam-sim"))
        .args(args)
        .env_remove("RUST_LOG")
        .env("NO_COLOR", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run uavbeam-sim");
    let t0 = std::time::Instant::now();
    let code = loop {
        if let Some(st) = child.try_wait().expect("wait") {
            break st.code();
        }
        if t0.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        use std::io::Read;
        let _ = e.read_to_string(&mut err);
    }
    (code, err)
}

fn fails_in_one_line(args: &[&str], needles: &[&str]) -> String {
    let (code, err) = sim(args, Duration::from_secs(20));
    let code = code.unwrap_or_else(|| panic!("{args:?} still running after 20 s:\n{err}"));
    assert_ne!(code, 0, "{args:?} must fail:\n{err}");
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "{args:?}: expected one line on stderr, got {}:\n{err}", lines.len());
    for n in needles {
        assert!(lines[0].contains(n), "{args:?}: {:?} lacks {n:?}", lines[0]);
    }
    lines[0].to_string()
}

#[test]
fn demo_and_vehicle_flags_out_of_range_are_refused_by_value() {
    fails_in_one_line(&["demo", "--vehicles", "0"], &["--vehicles", "'0'"]);
    let line = fails_in_one_line(&["demo", "--gps-sigma", "-3"], &["--gps-sigma", "'-3'", "≥ 0"]);
    assert!(!line.contains("unexpected argument"), "{line}");
    fails_in_one_line(&["demo", "--snr", "NaN"], &["--snr", "'NaN'"]);
    fails_in_one_line(&["demo", "--seconds", "0"], &["--seconds", "'0'"]);
    fails_in_one_line(&["demo", "--scheme", "best"], &["--scheme", "'best'", "flank-track"]);
    fails_in_one_line(&["capacity", "--vehicles", "8,0"], &["--vehicles", "'0'"]);
    fails_in_one_line(&["vehicle", "--gcs", "udpout:127.0.0.1:14550", "--vehicles", "0"], &["--vehicles", "'0'"]);
    fails_in_one_line(&["vehicle", "--gcs", "udpin:127.0.0.1:14550"], &["--gcs", "udpout:HOST:PORT"]);
    fails_in_one_line(&["frontend", "--listen", "udpout:127.0.0.1:15000"], &["--listen", "udpin:HOST:PORT"]);
    fails_in_one_line(&["frontend", "--listen", "udpin:127.0.0.1:15000", "--snr", "-80"], &["--snr", "'-80'"]);
}

#[test]
fn a_missing_world_file_says_the_os_error_once() {
    let line = fails_in_one_line(
        &["vehicle", "--gcs", "udpout:127.0.0.1:14550", "--config", "/nonexistent/world.toml"],
        &["/nonexistent/world.toml", "No such file"],
    );
    assert_eq!(line.matches("No such file").count(), 1, "{line}");
    let line = fails_in_one_line(&["frontend", "--listen", "udpin:127.0.0.1:15000", "--config", "/nonexistent/gs.toml"], &["/nonexistent/gs.toml"]);
    assert_eq!(line.matches("No such file").count(), 1, "{line}");
}

/// The front end's old `--listen HOST:PORT` still binds, with one WARN line
/// naming `udpin:HOST:PORT`; the canonical spelling gives none.
#[test]
fn the_old_listen_spelling_works_with_one_warning() {
    let port = std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let truth = std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let old = format!("127.0.0.1:{port}");
    let truth_arg = format!("udpin:127.0.0.1:{truth}");
    let (code, err) = sim(&["frontend", "--listen", &old, "--truth", &truth_arg], Duration::from_millis(1500));
    assert_eq!(code, None, "the front end should run until stopped:\n{err}");
    let warns: Vec<&str> = err.lines().filter(|l| l.contains("WARN")).collect();
    assert_eq!(warns.len(), 1, "{err}");
    assert!(warns[0].contains("deprecated") && warns[0].contains(&format!("udpin:127.0.0.1:{port}")), "{err}");
    let canonical = format!("udpin:127.0.0.1:{port}");
    let (code, err) = sim(&["frontend", "--listen", &canonical, "--truth", &truth_arg], Duration::from_millis(1500));
    assert_eq!(code, None, "{err}");
    assert!(!err.contains("WARN"), "{err}");
}
