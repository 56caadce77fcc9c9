//! Configuration: defaults, merging, CLI overrides and error messages.

use clap::Parser;
use std::time::Duration;
use uavbeam_station::config::{Config, ConfigError, FrontendKind, GsArgs, HostPort, Predictor};
use uavbeam_station::link::GsType;

#[derive(Parser, Debug)]
struct Cli {
    #[command(flatten)]
    gs: GsArgs,
}

fn args(argv: &[&str]) -> GsArgs {
    Cli::try_parse_from(std::iter::once("uavbeam-gs").chain(argv.iter().copied()))
        .expect("flags parse")
        .gs
}

fn user(text: &str) -> Result<Config, ConfigError> {
    Config::from_sources(Some(("test.toml", text)))
}

#[test]
fn default_toml_has_the_documented_values() {
    let c = Config::default();
    assert_eq!(
        (c.site.lat_deg, c.site.lon_deg, c.site.alt_m),
        (-35.363261, 149.165230, 609.0)
    );
    assert_eq!((c.array.nx, c.array.ny, c.array.phase_bits), (8, 8, 6));
    assert_eq!((c.array.yaw_deg, c.array.tilt_deg), (0.0, 0.0));
    assert_eq!(c.uav.nu, 8);
    assert_eq!(c.tracker.scheme.as_str(), "flank-track");
    assert_eq!(c.tracker.predictor, Predictor::Paper);
    assert_eq!(c.tracker.pilot_period, Duration::from_millis(10));
    assert_eq!(
        (c.tracker.eta, c.tracker.epsilon, c.tracker.max_iterations),
        (0.01, 1e-4, 30)
    );
    assert_eq!(
        (
            c.tracker.nr_p1_points_per_beamwidth,
            c.tracker.nr_p3_half_points,
            c.tracker.nr_failure_threshold_db,
            c.tracker.nr_failure_count
        ),
        (2.0, 1, -6.0, 4)
    );
    assert_eq!((c.gpr.length_u.lo, c.gpr.length_u.hi), (0.015, 2.0));
    assert_eq!((c.gpr.sigma_n.lo, c.gpr.sigma_n.hi), (1e-4, 1.0));
    assert_eq!(c.gpr.target, uavbeam_core::schemes::GpTarget::Power);
    let m = &c.mavlink;
    assert_eq!(
        m.listen,
        HostPort {
            host: "0.0.0.0".into(),
            port: 14550
        }
    );
    assert_eq!(
        (m.link.gs_sysid, m.link.gs_compid, m.link.gs_type),
        (250, 190, GsType::AntennaTracker)
    );
    assert_eq!(m.link.position_interval, Duration::from_millis(50));
    assert_eq!(m.link.attitude_interval, Duration::from_millis(20));
    assert_eq!(m.link.heartbeat_period, Duration::from_millis(1000));
    assert_eq!(m.link.link_loss_heartbeats, 5);
    assert_eq!(
        (
            m.signing_key_file.as_ref(),
            m.link.require_signed,
            m.tlog.as_ref()
        ),
        (None, false, None)
    );
    assert_eq!(c.frontend.kind, FrontendKind::Sim);
    assert_eq!(c.frontend.timeout, Duration::from_millis(5));
    assert_eq!((c.frontend.snr_db, c.frontend.seed), (10.0, 1));
    assert_eq!(c.frontend.truth.to_string(), "127.0.0.1:14560");
    assert!(c.publish.targets.is_empty() && !c.publish.stdout);
    assert_eq!(c.publish.status_period, Duration::from_secs(1));
    // The link settings follow.
    let l = m.link_config().expect("no key file needed");
    assert_eq!(l.link_loss_after(), Duration::from_secs(5));
    assert_eq!(l.clock.stale_after, Duration::from_secs(1));
}

#[test]
fn user_file_overrides_only_what_it_sets() {
    let c = user("[array]\nphase_bits = 4\n[tracker]\nscheme = \"codebook\"\n[publish]\ntargets = [\"udpout:127.0.0.1:9000\", \"udpout:[::1]:9001\"]\n")
        .expect("valid");
    assert_eq!((c.array.phase_bits, c.array.nx), (4, 8));
    assert_eq!(c.tracker.scheme.as_str(), "codebook");
    assert_eq!(
        c.publish.targets[1],
        HostPort {
            host: "::1".into(),
            port: 9001
        }
    );
    assert_eq!(c.publish.targets[1].to_string(), "[::1]:9001");
    assert_eq!(c.tracker.eta, 0.01, "untouched key keeps its default");
    // NR beam management's keys reach the tracker.
    let c = user("[tracker]\nscheme = \"nr-beam-mgmt\"\nnr_failure_threshold_db = -10.0\nnr_failure_count = 2\nnr_p3_half_points = 2\nnr_p1_points_per_beamwidth = 3.0\n")
        .expect("valid");
    let nr = c.tracker_params().scheme.nr;
    assert_eq!(
        (nr.failure_threshold_db, nr.failure_count, nr.p3_half_points, nr.p1_points_per_beamwidth),
        (-10.0, 2, 2, 3.0)
    );
}

#[test]
fn every_scheme_name_is_accepted() {
    for s in [
        "gps-only",
        "codebook",
        "codebook-tracking",
        "nr-beam-mgmt",
        "perturbation",
        "gpr-analog",
        "gpr-hybrid",
        "gpr-ml",
    ] {
        let c = user(&format!("[tracker]\nscheme = \"{s}\"\n")).expect(s);
        assert_eq!(c.tracker.scheme.as_str(), s);
    }
    assert_eq!(
        user("[tracker]\npredictor = \"kalman\"\n")
            .expect("kalman")
            .tracker
            .predictor,
        Predictor::Kalman
    );
}

/// Each bad key or value gives an error naming the key (and what was expected).
#[test]
fn bad_keys_and_values_name_the_key() {
    let cases: &[(&str, &[&str])] = &[
        ("[array]\nnxx = 8\n", &["nxx", "array"]),
        ("[arrays]\nnx = 8\n", &["arrays"]),
        ("[array]\nnx = \"eight\"\n", &["array.nx"]),
        ("[array]\nnx = 0\n", &["array.nx", "1..=64"]),
        (
            "[array]\nphase_bits = 12\n",
            &["array.phase_bits", "1..=8", "12"],
        ),
        ("[array]\ntilt_deg = 95.0\n", &["array.tilt_deg"]),
        ("[array]\nfov_deg = 120.0\n", &["array.fov_deg", "120"]),
        ("[tracker]\nmax_worker_load = 1.5\n", &["tracker.max_worker_load", "1.5"]),
        ("[array]\nelement_exponent = -1.0\n", &["array.element_exponent"]),
        ("[site]\nlat = 91.0\n", &["site.lat", "[-90, 90]"]),
        ("[site]\nlon = -181\n", &["site.lon"]),
        ("[site]\nalt_m = nan\n", &["site.alt_m"]),
        ("[uav]\nnu = -1\n", &["uav.nu"]),
        (
            "[tracker]\nscheme = \"gpr\"\n",
            &["tracker.scheme", "gpr-hybrid", "\"gpr\""],
        ),
        (
            "[tracker]\npredictor = \"ekf\"\n",
            &["tracker.predictor", "kalman"],
        ),
        ("[tracker]\neta = -0.1\n", &["tracker.eta", "> 0"]),
        (
            "[tracker]\npilot_period_ms = 0\n",
            &["tracker.pilot_period_ms"],
        ),
        (
            "[gpr]\nsigma_n = [1.0, 0.5]\n",
            &["gpr.sigma_n", "lower < upper"],
        ),
        ("[gpr]\nlength_u = [0.1]\n", &["length_u"]),
        (
            "[gpr]\ntarget = \"log\"\n",
            &["gpr.target", "magnitude", "\"log\""],
        ),
        (
            "[mavlink]\nlisten = \"udpinn:0.0.0.0:14550\"\n",
            &["mavlink.listen", "udpin:HOST:PORT"],
        ),
        (
            "[mavlink]\nlisten = \"udpin:0.0.0.0:99999\"\n",
            &["mavlink.listen", "port"],
        ),
        (
            "[mavlink]\ngs_sysid = 0\n",
            &["mavlink.gs_sysid", "1..=255"],
        ),
        (
            "[mavlink]\ngs_type = \"rover\"\n",
            &["mavlink.gs_type", "antenna-tracker"],
        ),
        (
            "[mavlink]\nrequire_signed = true\n",
            &["mavlink.require_signed", "signing_key_file"],
        ),
        (
            "[mavlink]\nheartbeat_period_ms = 10\n",
            &["mavlink.heartbeat_period_ms"],
        ),
        ("[mavlink]\nevict_after_s = 2\n", &["mavlink.evict_after_s"]),
        (
            "[frontend]\nkind = \"tcp:1.2.3.4:5\"\n",
            &["frontend.kind", "sim"],
        ),
        (
            "[frontend]\nkind = \"udpout:nohost\"\n",
            &["frontend.kind", "HOST:PORT"],
        ),
        (
            "[publish]\ntargets = [\"udpout:127.0.0.1:9000\", \"127.0.0.1:9001\"]\n",
            &["publish.targets[1]"],
        ),
        ("[publish]\nstdout = \"yes\"\n", &["publish.stdout"]),
        ("[array\nnx = 8\n", &["test.toml", "line 1"]),
    ];
    for (text, needles) in cases {
        let err = user(text)
            .err()
            .unwrap_or_else(|| panic!("{text:?} must be rejected"));
        let msg = err.to_string();
        for n in *needles {
            assert!(msg.contains(n), "{text:?}: error {msg:?} lacks {n:?}");
        }
    }
}

#[test]
fn cli_flags_override_the_file() {
    let a = args(&[
        "--site",
        "-35.1, 149.2, 612.5",
        "--mavlink",
        "udpin:127.0.0.1:14551",
        "--frontend",
        "udpout:localhost:7700",
        "--publish",
        "udpout:127.0.0.1:9000",
        "--publish",
        "udpout:127.0.0.1:9001",
        "--tlog",
        "/tmp/x.tlog",
        "--scheme",
        "perturbation",
        "--stdout",
    ]);
    let c = Config::build(&a).expect("valid");
    assert_eq!(
        (c.site.lat_deg, c.site.lon_deg, c.site.alt_m),
        (-35.1, 149.2, 612.5)
    );
    assert_eq!(
        c.mavlink.listen.resolve().expect("ip").to_string(),
        "127.0.0.1:14551"
    );
    assert_eq!(
        c.frontend.kind,
        FrontendKind::Udp(HostPort {
            host: "localhost".into(),
            port: 7700
        })
    );
    assert_eq!(c.publish.targets.len(), 2);
    assert_eq!(
        c.mavlink.tlog.as_deref(),
        Some(std::path::Path::new("/tmp/x.tlog"))
    );
    assert_eq!(c.tracker.scheme.as_str(), "perturbation");
    assert!(c.publish.stdout);
    // No flags: the defaults.
    assert_eq!(
        Config::build(&args(&[])).expect("defaults"),
        Config::default()
    );
}

#[test]
fn bad_flags_name_the_flag() {
    let cases: &[(&[&str], &[&str])] = &[
        (&["--site", "1,2"], &["--site", "LAT,LON,ALT_M"]),
        (&["--site", "95,2,3"], &["--site", "[-90, 90]"]),
        (&["--mavlink", "udpoot:1.2.3.4:5"], &["--mavlink", "udpin"]),
        (&["--frontend", "hw"], &["--frontend", "sim"]),
        (&["--publish", "udpout:1.2.3.4"], &["--publish"]),
        (&["--scheme", "best"], &["--scheme", "gps-only"]),
    ];
    for (argv, needles) in cases {
        let msg = Config::build(&args(argv))
            .expect_err("must fail")
            .to_string();
        for n in *needles {
            assert!(msg.contains(n), "{argv:?}: {msg:?} lacks {n:?}");
        }
    }
}

#[test]
fn config_file_on_disk_and_signing_key() {
    let dir = std::env::temp_dir().join(format!("uavbeam-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let key = dir.join("mav.key");
    std::fs::write(
        &key,
        "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff\n",
    )
    .expect("key");
    let file = dir.join("gs.toml");
    std::fs::write(
        &file,
        format!(
            "[mavlink]\nsigning_key_file = {:?}\nrequire_signed = true\n",
            key.display().to_string()
        ),
    )
    .expect("cfg");
    let c = Config::build(&GsArgs {
        config: Some(file.clone()),
        ..GsArgs::default()
    })
    .expect("valid");
    let l = c.mavlink.link_config().expect("key loads");
    assert!(l.require_signed && l.signing_key.is_some());
    assert!(
        !format!("{l:?}").contains("0011223344"),
        "the key is never printed"
    );
    // A missing file names itself.
    let missing = dir.join("nope.toml");
    let msg = Config::from_file(&missing)
        .expect_err("missing")
        .to_string();
    assert!(msg.contains("nope.toml"), "{msg}");
    // A bad key file names itself.
    std::fs::write(&key, "not a key").expect("key");
    let msg = c.mavlink.link_config().expect_err("bad key").to_string();
    assert!(
        msg.contains("mav.key") && msg.contains("64 hex digits"),
        "{msg}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The built-in configuration is the paper's setting: mapped to tracker
/// parameters it gives the core's defaults (so the service, the replay and
/// the experiments start from one set of parameters).
#[test]
fn built_in_config_maps_to_the_core_default_tracker() {
    let mut p = Config::default().tracker_params();
    let core = uavbeam_core::tracker::TrackerParams::default();
    // The file writes σ bounds, the core variances: √10² is 10 to the last bit.
    let (lo, hi) = p.scheme.gp_bounds.signal_var;
    let (clo, chi) = core.scheme.gp_bounds.signal_var;
    assert!((lo - clo).abs() <= 1e-15 * clo && (hi - chi).abs() <= 1e-15 * chi, "{lo} {hi}");
    p.scheme.gp_bounds.signal_var = core.scheme.gp_bounds.signal_var;
    assert_eq!(p, core);
}

#[test]
fn scheme_settings_that_cannot_work_on_the_array_are_refused_by_key() {
    // Defaults work on every array the config allows, at every accepted resolution.
    for n in [8, 16, 32, 64] {
        for bits in 1..=8 {
            let c = user(&format!("[array]\nnx = {n}\nny = {n}\nphase_bits = {bits}\n"));
            assert!(c.is_ok(), "{n}x{n} l={bits}: {c:?}");
        }
    }
    let key = |text: &str| match user(text) {
        Err(ConfigError::Invalid { key, .. }) => key,
        other => panic!("{text:?} was not refused: {other:?}"),
    };
    // η = 0.05 overshoots the 16×16 main lobe's peak (limit π²(N²−1)/6 · η(8/N)² < 2).
    assert_eq!(key("[array]\nnx = 16\nny = 16\n[tracker]\neta = 0.05\n"), "tracker.eta");
    // (1- and 2-bit shifters are accepted since issue 13: integrity checks
    // keep their pilots from misleading; 0 and 9+ are out of range.)
    assert_eq!(key("[array]\nphase_bits = 0\n"), "array.phase_bits");
    assert_eq!(key("[tracker]\npoints_per_beamwidth = 0.3\n"), "tracker.points_per_beamwidth");
    assert_eq!(key("[tracker]\npoints_per_beamwidth = 20.0\n"), "tracker.points_per_beamwidth");
    assert_eq!(key("[gpr]\nlength_u = [0.5, 2.0]\n"), "gpr.length_u");
    // nr-beam-mgmt: sweeps of at most 64 beams, a threshold below the reference.
    assert_eq!(key("[tracker]\nnr_p1_points_per_beamwidth = 4.0\n"), "tracker.nr_p1_points_per_beamwidth");
    assert_eq!(key("[tracker]\nsearch_half_width = 2.0\n"), "tracker.nr_p1_points_per_beamwidth");
    assert_eq!(key("[tracker]\nnr_p3_half_points = 0\n"), "tracker.nr_p3_half_points");
    assert_eq!(key("[tracker]\nnr_p3_half_points = 4\n"), "tracker.nr_p3_half_points");
    assert_eq!(key("[tracker]\nnr_failure_threshold_db = 0.0\n"), "tracker.nr_failure_threshold_db");
    assert_eq!(key("[tracker]\nnr_failure_count = 0\n"), "tracker.nr_failure_count");
    let c = user("[tracker]\nsearch_half_width = 2.0\nnr_p1_points_per_beamwidth = 1.0\n").expect("5 × 5 P1 over 2 × 2/N");
    assert_eq!(c.tracker_params().scheme.nr.p1_points_per_beamwidth, 1.0);
    let msg = user("[array]\nnx = 16\nny = 16\n[tracker]\neta = 0.05\n").unwrap_err().to_string();
    assert!(msg.contains("0.0191") && msg.contains("16×16"), "{msg}");
}

#[test]
fn the_section_list_is_the_default_files_sections() {
    let table: toml::Table = uavbeam_station::config::DEFAULT_TOML.parse().expect("default toml");
    let mut in_file: Vec<&str> = table.keys().map(String::as_str).collect();
    let mut listed = uavbeam_station::config::SECTIONS.to_vec();
    in_file.sort_unstable();
    listed.sort_unstable();
    assert_eq!(in_file, listed);
}

/// Issue #13: settings the service accepted although they cannot work are
/// refused, each with one line naming the key and the value.
#[test]
fn configs_that_cannot_work_are_refused_by_key() {
    const UDP_FE: &str = "[frontend]\nkind = \"udpout:127.0.0.1:7700\"\n";
    let cases: Vec<(String, &[&str])> = vec![
        (format!("{UDP_FE}timeout_ms = 1000\n"), &["frontend.timeout_ms", "tracker.pilot_period_ms (10 ms)", "1000 ms"]),
        (format!("{UDP_FE}timeout_ms = 10\n"), &["frontend.timeout_ms", "less than", "10 ms"]),
        (format!("{UDP_FE}timeout_ms = 5\n[tracker]\npilot_period_ms = 5\n"), &["frontend.timeout_ms", "(5 ms)"]),
        ("[tracker]\npilot_period_ms = 1\n".into(), &["tracker.pilot_period_ms", "2..=1000", "found 1"]),
        // One element per axis is a ULA (issue 27); one in all is not an array.
        ("[array]\nnx = 1\nny = 1\n".into(), &["array.ny", "at least 2 elements", "found 1"]),
        ("[array]\nny = 0\n".into(), &["array.ny", "1..=64"]),
        ("[publish]\ntargets = [\"udpout:255.255.255.255:9000\"]\n".into(), &["publish.targets[0]", "broadcast", "allow_broadcast", "255.255.255.255:9000"]),
        ("[publish]\ntargets = [\"udpout:127.0.0.1:9000\", \"udpout:239.1.2.3:9000\"]\n".into(), &["publish.targets[1]", "multicast", "239.1.2.3"]),
        ("[publish]\ntargets = [\"udpout:[ff02::1]:9000\"]\nallow_broadcast = true\n".into(), &["publish.targets[0]", "multicast"]),
        ("[publish]\ntargets = [\"udpout:127.0.0.1:0\"]\n".into(), &["publish.targets[0]", "port 0", "127.0.0.1:0"]),
        ("[publish]\ntargets = [\"udpout:0.0.0.0:9000\"]\n".into(), &["publish.targets[0]", "unspecified"]),
    ];
    for (text, needles) in &cases {
        let msg = user(text).err().unwrap_or_else(|| panic!("{text:?} must be rejected")).to_string();
        assert!(!msg.contains('\n'), "one line: {msg:?}");
        for n in *needles {
            assert!(msg.contains(n), "{text:?}: error {msg:?} lacks {n:?}");
        }
    }
    // The boundaries that work.
    let ok = user(&format!("{UDP_FE}timeout_ms = 9\n")).expect("timeout just below T_p");
    assert_eq!(ok.frontend.timeout, Duration::from_millis(9));
    // The in-process simulator has no request timeout to miss.
    user("[frontend]\ntimeout_ms = 1000\n").expect("sim ignores the timeout");
    assert_eq!(user("[tracker]\npilot_period_ms = 2\n").expect("T_p 2 ms").tracker.pilot_period, Duration::from_millis(2));
    let a = user("[array]\nnx = 2\nny = 2\n").expect("2×2");
    assert_eq!((a.array.nx, a.array.ny), (2, 2));
    let l = user("[array]\nnx = 16\nny = 1\n").expect("16×1 ULA");
    assert_eq!((l.array.nx, l.array.ny), (16, 1));
    user("[array]\nnx = 2\nny = 1\n").expect("2 elements in all");
    let b = user("[publish]\ntargets = [\"udpout:255.255.255.255:9000\", \"udpout:10.0.0.255:9000\"]\nallow_broadcast = true\n").expect("broadcast allowed");
    assert!(b.publish.allow_broadcast && b.publish.targets.len() == 2);
    user("[publish]\ntargets = [\"udpout:127.0.0.1:65535\", \"udpout:localhost:9000\"]\n").expect("unicast");
}

#[test]
fn flags_go_through_the_same_checks() {
    let cases: &[(&[&str], &[&str])] = &[
        (&["--publish", "udpout:255.255.255.255:9000"], &["--publish", "broadcast"]),
        (&["--publish", "udpout:224.0.0.1:9000"], &["--publish", "multicast"]),
        (&["--publish", "udpout:127.0.0.1:0"], &["--publish", "port 0"]),
    ];
    for (argv, needles) in cases {
        let msg = Config::build(&args(argv)).expect_err("must fail").to_string();
        for n in *needles {
            assert!(msg.contains(n), "{argv:?}: {msg:?} lacks {n:?}");
        }
    }
    // --frontend udp:… with a file whose timeout only the simulator could ignore.
    let dir = std::env::temp_dir().join(format!("uavbeam-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp dir");
    let file = dir.join("slow-fe.toml");
    std::fs::write(&file, "[frontend]\ntimeout_ms = 50\n").expect("write");
    let f = file.to_str().expect("utf-8 path");
    assert!(Config::build(&args(&["--config", f])).is_ok());
    let msg = Config::build(&args(&["--config", f, "--frontend", "udpout:127.0.0.1:7700"])).expect_err("timeout ≥ T_p").to_string();
    assert!(msg.contains("frontend.timeout_ms") && msg.contains("50 ms"), "{msg}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// A subnet-directed broadcast address cannot be told from its text: the
/// sink refuses it when opened unless broadcast is allowed, and with
/// `allow_broadcast` lines really arrive (loopback's 127.255.255.255).
#[test]
fn broadcast_sinks_fail_at_start_or_work() {
    use uavbeam_station::publish::{Sink, UdpSink};
    let rx = std::net::UdpSocket::bind("0.0.0.0:0").expect("bind");
    rx.set_read_timeout(Some(Duration::from_secs(2))).expect("timeout");
    let port = rx.local_addr().expect("addr").port();
    let bcast: std::net::SocketAddr = format!("127.255.255.255:{port}").parse().expect("addr");
    let err = UdpSink::new(bcast).expect_err("broadcast without the option").to_string();
    assert!(err.contains("allow_broadcast"), "{err}");
    let mut sink = UdpSink::with_broadcast(bcast, true).expect("with the option");
    sink.send_line("{\"type\":\"status\"}\n").expect("sent");
    let mut buf = [0u8; 64];
    let n = rx.recv(&mut buf).expect("a broadcast line arrives");
    assert_eq!(&buf[..n], b"{\"type\":\"status\"}\n");
}

/// The field of view reaches the tracker (and the emulator) through the one mapping.
#[test]
fn the_field_of_view_reaches_the_tracker() {
    let c = user("[array]\nfov_deg = 60.0\nelement_exponent = 1.2\n").expect("config");
    let fov = c.tracker_params().fov;
    assert_eq!((fov.max_off_boresight_deg, fov.element_exponent), (60.0, 1.2));
    assert_eq!(Config::default().tracker_params().fov, uavbeam_core::fov::FieldOfView::default());
}

/// Admission control's load bound reaches the service.
#[test]
fn the_worker_load_bound_reaches_the_service() {
    let c = user("[tracker]\nmax_worker_load = 0.3\n").expect("config");
    let o = uavbeam_station::service::ServiceOptions::from_config(&c).expect("options");
    assert_eq!(o.admission.utilisation, 0.3);
    let d = uavbeam_station::service::ServiceOptions::from_config(&Config::default()).expect("options");
    assert_eq!(d.admission.utilisation, 0.5);
}

/// One connection-string style, pymavlink's: `udpin:` for what we bind,
/// `udpout:` for what we send to, `udp:` = udpin. Old spellings parse and
/// are flagged (the caller warns); the wrong direction is refused.
#[test]
fn udp_connection_strings_follow_pymavlink() {
    use uavbeam_station::config::Direction::{In, Out};
    let hp = |h: &str, p: u16| HostPort { host: h.into(), port: p };
    let ok: &[(&str, uavbeam_station::config::Direction, HostPort, bool)] = &[
        ("udpin:0.0.0.0:14550", In, hp("0.0.0.0", 14550), false),
        ("udp:0.0.0.0:14550", In, hp("0.0.0.0", 14550), false),
        ("127.0.0.1:9000", In, hp("127.0.0.1", 9000), true),
        ("udpin:[::1]:9000", In, hp("::1", 9000), false),
        ("udpout:127.0.0.1:9000", Out, hp("127.0.0.1", 9000), false),
        ("udpout:localhost:7700", Out, hp("localhost", 7700), false),
        ("udp:127.0.0.1:9000", Out, hp("127.0.0.1", 9000), true),
        ("udpout:[::1]:9001", Out, hp("::1", 9001), false),
    ];
    for (s, dir, want, deprecated) in ok {
        let (got, dep) = HostPort::parse_udp(s, *dir).unwrap_or_else(|e| panic!("{s}: {e}"));
        assert_eq!((&got, dep), (want, *deprecated), "{s}");
        // The canonical form parses to the same address, without a flag.
        assert_eq!(HostPort::parse_udp(&got.canonical(*dir), *dir), Ok((got.clone(), false)), "{s}");
    }
    let bad: &[(&str, uavbeam_station::config::Direction, &str)] = &[
        ("udpout:127.0.0.1:9000", In, "udpin:HOST:PORT"),
        ("udpin:127.0.0.1:9000", Out, "udpout:HOST:PORT"),
        ("127.0.0.1:9000", Out, "udpout:HOST:PORT"),
        ("tcp:127.0.0.1:5760", In, "udpin:HOST:PORT"),
        ("serial:/dev/ttyUSB0:57600", Out, "udpout:HOST:PORT"),
        ("udpout:127.0.0.1", Out, "PORT"),
        ("udpin:127.0.0.1:70000", In, "port"),
    ];
    for (s, dir, needle) in bad {
        let e = HostPort::parse_udp(s, *dir).expect_err(s);
        assert!(e.contains(needle), "{s}: {e}");
    }
}

fn uavbeam(args: &[&str], env: &[(&str, &str)]) -> (i32, String, String) {
    let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_uavbeam"));
    cmd.args(args).env_remove("RUST_LOG").env_remove("UAVBEAM_CONFIG").env("NO_COLOR", "1");
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().expect("run uavbeam");
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

fn tmp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("uavbeam-config-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("tmp");
    d
}

/// A printed configuration parses back to the same configuration, for the
/// defaults and for one that changes a key of every section.
#[test]
fn the_printed_config_parses_back_to_the_same() {
    let d = tmp_dir("print");
    let key = d.join("mav.key");
    std::fs::write(&key, "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff\n").expect("key");
    let changed = format!(
        "[site]\nlat = 47.397742\nlon = 8.545594\nalt_m = 488.25\n\
         [array]\nnx = 16\nny = 4\nphase_bits = 5\nyaw_deg = -12.5\ntilt_deg = 30.0\nfov_deg = 60.0\nelement_exponent = 1.2\n\
         [uav]\nnu = 4\n\
         [tracker]\nscheme = \"gpr-hybrid\"\npredictor = \"kalman\"\npilot_period_ms = 20\nmax_worker_load = 0.3\neta = 0.02\nepsilon = 3e-5\nmax_iterations = 12\n\
         nr_failure_threshold_db = -4.5\nnr_failure_count = 3\n\
         [airtime]\nsymbol_us = 17.857142857142858\nturnaround_us = 250.0\n\
         [gpr]\nsigma_n = [0.001, 0.5]\ntarget = \"magnitude\"\n\
         [mavlink]\nlisten = \"udpin:[::1]:14551\"\ngs_sysid = 200\ngs_type = \"gcs\"\nstale_after_ms = 700\nsigning_key_file = {:?}\nrequire_signed = true\ntlog = \"/var/lib/uavbeam/gs.tlog\"\n\
         [frontend]\nkind = \"udpout:fe.local:7700\"\ntimeout_ms = 4\ntruth = \"udpin:0.0.0.0:14600\"\nsnr_db = -3.25\nseed = 9\n\
         [publish]\ntargets = [\"udpout:127.0.0.1:9000\", \"udpout:[::1]:9001\", \"udpout:localhost:9002\"]\nstdout = true\nstatus_period_ms = 500\n",
        key.display().to_string()
    );
    let changed = user(&changed).expect("valid");
    assert_ne!(changed, Config::default());
    for c in [Config::default(), changed] {
        let text = c.to_toml().expect("printable");
        let back = Config::from_sources(Some(("printed", &text))).unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(back, c, "{text}");
        // Every key printed: parsed alone (no defaults under it) it is complete.
        let table: toml::Table = text.parse().expect("TOML");
        for section in uavbeam_station::config::SECTIONS {
            assert!(table.contains_key(section), "[{section}] missing:\n{text}");
        }
    }
    // The binary: the effective configuration of a file plus flags, on stdout.
    let file = d.join("gs.toml");
    std::fs::write(&file, "[array]\nphase_bits = 4\n").expect("cfg");
    let f = file.to_str().expect("utf-8");
    let argv = ["--config", f, "--scheme", "gps-only", "--publish", "udpout:127.0.0.1:9100", "--site", "-35.1,149.2,612.5"];
    let (code, out, err) = uavbeam(&[&["config", "--print"][..], &argv[..]].concat(), &[]);
    assert_eq!(code, 0, "{err}");
    let want = Config::build(&args(&argv)).expect("valid");
    assert_eq!(Config::from_sources(Some(("stdout", &out))).expect("parses"), want, "{out}");
    assert!(out.contains("phase_bits = 4") && out.contains("\"udpout:127.0.0.1:9100\""), "{out}");
    assert!(err.contains(f) && err.contains("--config") && !err.contains("WARN"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}

/// `--config FILE`, else `$UAVBEAM_CONFIG`, else the system file if it
/// exists, else the built-ins; the binary says which it used.
#[test]
fn the_config_file_is_searched_for() {
    use uavbeam_station::config::ConfigSource;
    use std::ffi::OsStr;
    use std::path::Path;
    let d = tmp_dir("search");
    let system = d.join("uavbeam.toml");
    let (flag, env) = (Path::new("/x/flag.toml"), OsStr::new("/x/env.toml"));
    assert_eq!(ConfigSource::locate(Some(flag), Some(env), &system), ConfigSource::Flag(flag.into()));
    assert_eq!(ConfigSource::locate(None, Some(env), &system), ConfigSource::Env("/x/env.toml".into()));
    assert_eq!(ConfigSource::locate(None, None, &system), ConfigSource::BuiltIn, "no system file yet");
    std::fs::write(&system, "[uav]\nnu = 4\n").expect("system file");
    assert_eq!(ConfigSource::locate(None, None, &system), ConfigSource::System(system.clone()));
    assert_eq!(ConfigSource::locate(None, Some(OsStr::new("")), &system), ConfigSource::System(system.clone()), "empty = unset");
    assert_eq!(ConfigSource::locate(None, Some(env), &system), ConfigSource::Env("/x/env.toml".into()));
    let (c, _) = Config::load_from(&GsArgs::default(), ConfigSource::System(system.clone())).expect("valid");
    assert_eq!(c.uav.nu, 4);

    // Through the binary, with $UAVBEAM_CONFIG.
    let env_file = d.join("env.toml");
    std::fs::write(&env_file, "[array]\nphase_bits = 3\n").expect("env file");
    let e = env_file.to_str().expect("utf-8");
    let (code, out, err) = uavbeam(&["config", "--print"], &[("UAVBEAM_CONFIG", e)]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("phase_bits = 3"), "{out}");
    assert!(err.contains(e) && err.contains("$UAVBEAM_CONFIG"), "{err}");
    // --config wins over it.
    let s = system.to_str().expect("utf-8");
    let (code, out, err) = uavbeam(&["config", "--print", "--config", s], &[("UAVBEAM_CONFIG", e)]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("phase_bits = 6") && out.contains("nu = 4"), "{out}");
    // A file named by the variable must exist, like --config's.
    let (code, _, err) = uavbeam(&["config"], &[("UAVBEAM_CONFIG", "/nonexistent/uavbeam.toml")]);
    assert_ne!(code, 0);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("/nonexistent/uavbeam.toml"), "{err}");
    if !Path::new(uavbeam_station::config::SYSTEM_CONFIG).exists() {
        let (code, _, err) = uavbeam(&["config"], &[]);
        assert_eq!(code, 0, "{err}");
        assert!(err.contains("built-in defaults"), "{err}");
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// The old spellings (`--publish udp:…` meaning send, `--frontend udp:…`,
/// `monitor --listen HOST:PORT`) still work, each with one WARN line naming
/// the canonical form; the canonical forms give none.
#[test]
fn old_connection_strings_work_with_one_warning_each() {
    let (code, out, err) = uavbeam(&["config", "--print", "--publish", "udp:127.0.0.1:9000", "--frontend", "udp:127.0.0.1:7700"], &[]);
    assert_eq!(code, 0, "{err}");
    let warns: Vec<&str> = err.lines().filter(|l| l.contains("WARN")).collect();
    assert_eq!(warns.len(), 2, "{err}");
    assert!(warns.iter().any(|w| w.contains("--publish") && w.contains("write udpout:127.0.0.1:9000")), "{err}");
    assert!(warns.iter().any(|w| w.contains("--frontend") && w.contains("write udpout:127.0.0.1:7700")), "{err}");
    assert!(out.contains("targets = [\"udpout:127.0.0.1:9000\"]") && out.contains("kind = \"udpout:127.0.0.1:7700\""), "{out}");
    // In a file too, naming the key.
    let d = tmp_dir("old");
    let f = d.join("old.toml");
    std::fs::write(&f, "[publish]\ntargets = [\"udp:127.0.0.1:9000\"]\n").expect("cfg");
    let (code, _, err) = uavbeam(&["config", "--config", f.to_str().expect("utf-8")], &[]);
    assert_eq!(code, 0, "{err}");
    assert!(err.lines().filter(|l| l.contains("WARN")).all(|w| w.contains("publish.targets[0]") && w.contains("udpout:127.0.0.1:9000")), "{err}");
    assert_eq!(err.lines().filter(|l| l.contains("WARN")).count(), 1, "{err}");
    // The monitor's bare HOST:PORT.
    let (code, _, err) = uavbeam(&["monitor", "--plain", "--duration", "0.2", "--listen", "127.0.0.1:0"], &[]);
    assert_eq!(code, 0, "{err}");
    let warns: Vec<&str> = err.lines().filter(|l| l.contains("WARN")).collect();
    assert!(warns.len() == 1 && warns[0].contains("write udpin:127.0.0.1:0"), "{err}");
    let (code, _, err) = uavbeam(&["monitor", "--plain", "--duration", "0.2", "--listen", "udpin:127.0.0.1:0"], &[]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("WARN"), "{err}");
    let _ = std::fs::remove_dir_all(&d);
}
