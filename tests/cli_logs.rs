//! The `uavbeam` binary's log: readable fields, no ANSI colours when stderr is a pipe (colours on a terminal unless `NO_COLOR`), and `-v`/`-q` on every command (`RUST_LOG` wins).
use std::io::Read;
use std::net::UdpSocket;
use std::os::fd::{FromRawFd, OwnedFd};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const SITE: &str = "47.397742,8.545594,488";

fn free_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// Runs `uavbeam <pre> gs … <post>` with stderr to `stderr`, until it has
/// published its first status line (so it is up), then SIGTERM; returns its
/// exit status and, if `stderr` was piped, what it wrote there. `env`:
/// variables set (RUST_LOG and NO_COLOR are cleared first).
fn run_gs(pre: &[&str], post: &[&str], env: &[(&str, &str)], stderr: Stdio) -> (std::process::ExitStatus, String) {
    let sub = UdpSocket::bind("127.0.0.1:0").unwrap();
    sub.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    let (mav, truth) = (free_port(), free_port());
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_uavbeam"));
    cmd.args(pre)
        .args(["gs", "--site", SITE, "--mavlink", &format!("udpin:127.0.0.1:{mav}"), "--truth", &format!("udpin:127.0.0.1:{truth}")])
        .args(["--publish", &format!("udp:{}", sub.local_addr().unwrap())])
        .args(post)
        .env_remove("RUST_LOG")
        .env_remove("NO_COLOR")
        .stdout(Stdio::null())
        .stderr(stderr);
    for (k, v) in env {
        cmd.env(k, v);
    }
    let mut child = cmd.spawn().expect("start uavbeam gs");
    // Drain a pipe as the child writes (a full pipe would block it).
    let drain = child.stderr.take().map(|mut e| {
        std::thread::spawn(move || {
            let mut s = String::new();
            let _ = e.read_to_string(&mut s);
            s
        })
    });
    let deadline = Instant::now() + Duration::from_secs(30);
    let mut buf = [0u8; 65_536];
    loop {
        if let Ok(n) = sub.recv(&mut buf) {
            if String::from_utf8_lossy(&buf[..n]).contains("\"type\":\"status\"") {
                break;
            }
        }
        if let Ok(Some(st)) = child.try_wait() {
            panic!("uavbeam gs exited early: {st}");
        }
        assert!(Instant::now() < deadline, "uavbeam gs published no status line in 30 s");
    }
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let status = child.wait().expect("wait");
    (status, drain.map(|d| d.join().unwrap()).unwrap_or_default())
}

/// [`run_gs`] with stderr piped; returns it.
fn gs_log(pre: &[&str], post: &[&str], env: &[(&str, &str)]) -> String {
    let (status, log) = run_gs(pre, post, env, Stdio::piped());
    assert!(status.success(), "{status}: {log}");
    // It stopped cleanly: the summary (not a log line, always printed) is there.
    assert!(log.contains("\"deadline_misses\""), "no summary: {log}");
    log
}

fn levels(log: &str) -> [bool; 4] {
    [" TRACE ", " DEBUG ", " INFO ", " WARN "].map(|l| log.lines().any(|x| x.contains(l)))
}

#[test]
fn piped_stderr_has_no_colours_and_readable_fields() {
    let log = gs_log(&[], &[], &[]);
    eprintln!("{log}");
    assert!(!log.contains('\u{1b}'), "ANSI escapes on a pipe: {log:?}");
    let [trace, debug, info, _] = levels(&log);
    assert!(info && !debug && !trace, "default level is info: {log}");
    let running = log.lines().find(|l| l.contains("ground station running")).unwrap_or_else(|| panic!("{log}"));
    // The site as --site takes it, not a struct dump.
    assert!(running.contains("site=47.397742,8.545594,488.0"), "{running}");
    for dump in ["Geodetic {", "Some(", "HostPort {", "FrontendStats {", "lat_deg:"] {
        assert!(!log.contains(dump), "{dump:?} in the log: {log}");
    }
}

#[test]
fn quiet_and_verbose_flags_on_either_side_of_the_subcommand() {
    // -q: warnings and errors only.
    for (pre, post) in [(&["-q"][..], &[][..]), (&[][..], &["--quiet"][..])] {
        let log = gs_log(pre, post, &[]);
        let [trace, debug, info, _] = levels(&log);
        assert!(!info && !debug && !trace, "{pre:?} {post:?}: {log}");
    }
    // -v: debug (the receive-buffer size is a DEBUG line), not trace.
    for (pre, post) in [(&["-v"][..], &[][..]), (&[][..], &["--verbose"][..])] {
        let log = gs_log(pre, post, &[]);
        let [trace, debug, info, _] = levels(&log);
        assert!(debug && info && !trace, "{pre:?} {post:?}: {log}");
        assert!(log.contains("MAVLink receive buffer"), "{log}");
    }
    // -vv: trace (the effective log filter is a TRACE line).
    let log = gs_log(&["-vv"], &[], &[]);
    assert!(levels(&log)[0] && log.contains("log filter"), "-vv shows TRACE: {log}");
    // RUST_LOG, when set, wins over -q.
    let log = gs_log(&["-q"], &[], &[("RUST_LOG", "info")]);
    assert!(levels(&log)[2], "RUST_LOG=info beats -q: {log}");
    // Every command takes them (parsed, then the command's own check fails).
    for cmd in [&["-q", "replay", "/nonexistent.tlog"][..], &["monitor", "-v", "--interval", "0"][..], &["-qq", "experiment", "--help"][..], &["bench", "-v", "--help"][..]] {
        let out = Command::new(env!("CARGO_BIN_EXE_uavbeam")).args(cmd).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!err.contains("unexpected argument"), "{cmd:?}: {err}");
    }
}

#[test]
fn colours_on_a_terminal_unless_no_color() {
    let run = |env: &[(&str, &str)]| -> String {
        let (mut master, mut slave) = (0, 0);
        // SAFETY: openpty fills two fds we then own.
        let rc = unsafe { libc::openpty(&mut master, &mut slave, std::ptr::null_mut(), std::ptr::null(), std::ptr::null()) };
        assert_eq!(rc, 0, "openpty: {}", std::io::Error::last_os_error());
        let (master, slave) = unsafe { (OwnedFd::from_raw_fd(master), OwnedFd::from_raw_fd(slave)) };
        // Read the terminal as the child writes (a full pty would block it).
        let reader = std::thread::spawn(move || {
            let mut f = std::fs::File::from(master);
            let mut out = Vec::new();
            let mut buf = [0u8; 4096];
            // EIO once the child (the last holder of the slave side) exits.
            while let Ok(n) = f.read(&mut buf) {
                if n == 0 {
                    break;
                }
                out.extend_from_slice(&buf[..n]);
            }
            String::from_utf8_lossy(&out).into_owned()
        });
        let (status, _) = run_gs(&[], &[], env, Stdio::from(slave));
        assert!(status.success(), "{status}");
        reader.join().unwrap()
    };
    let coloured = run(&[]);
    assert!(coloured.contains("ground station running") && coloured.contains('\u{1b}'), "a terminal gets colours: {coloured:?}");
    let plain = run(&[("NO_COLOR", "1")]);
    assert!(plain.contains("ground station running") && !plain.contains('\u{1b}'), "NO_COLOR: {plain:?}");
}
