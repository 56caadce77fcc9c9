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
    let c = user("[array]\nphase_bits = 4\n[tracker]\nscheme = \"codebook\"\n[publish]\ntargets = [\"udp:127.0.0.1:9000\", \"udp:[::1]:9001\"]\n")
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
        ("[array]\nnx = 0\n", &["array.nx", "2..=64"]),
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
            "[frontend]\nkind = \"udp:nohost\"\n",
            &["frontend.kind", "HOST:PORT"],
        ),
        (
            "[publish]\ntargets = [\"udp:127.0.0.1:9000\", \"127.0.0.1:9001\"]\n",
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
        "udp:localhost:7700",
        "--publish",
        "udp:127.0.0.1:9000",
        "--publish",
        "udp:127.0.0.1:9001",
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
        (&["--publish", "udp:1.2.3.4"], &["--publish"]),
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
    const UDP_FE: &str = "[frontend]\nkind = \"udp:127.0.0.1:7700\"\n";
    let cases: Vec<(String, &[&str])> = vec![
        (format!("{UDP_FE}timeout_ms = 1000\n"), &["frontend.timeout_ms", "tracker.pilot_period_ms (10 ms)", "1000 ms"]),
        (format!("{UDP_FE}timeout_ms = 10\n"), &["frontend.timeout_ms", "less than", "10 ms"]),
        (format!("{UDP_FE}timeout_ms = 5\n[tracker]\npilot_period_ms = 5\n"), &["frontend.timeout_ms", "(5 ms)"]),
        ("[tracker]\npilot_period_ms = 1\n".into(), &["tracker.pilot_period_ms", "2..=1000", "found 1"]),
        ("[array]\nnx = 1\nny = 1\n".into(), &["array.nx", "2..=64", "found 1"]),
        ("[array]\nny = 1\n".into(), &["array.ny", "2..=64"]),
        ("[publish]\ntargets = [\"udp:255.255.255.255:9000\"]\n".into(), &["publish.targets[0]", "broadcast", "allow_broadcast", "255.255.255.255:9000"]),
        ("[publish]\ntargets = [\"udp:127.0.0.1:9000\", \"udp:239.1.2.3:9000\"]\n".into(), &["publish.targets[1]", "multicast", "239.1.2.3"]),
        ("[publish]\ntargets = [\"udp:[ff02::1]:9000\"]\nallow_broadcast = true\n".into(), &["publish.targets[0]", "multicast"]),
        ("[publish]\ntargets = [\"udp:127.0.0.1:0\"]\n".into(), &["publish.targets[0]", "port 0", "127.0.0.1:0"]),
        ("[publish]\ntargets = [\"udp:0.0.0.0:9000\"]\n".into(), &["publish.targets[0]", "unspecified"]),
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
    let b = user("[publish]\ntargets = [\"udp:255.255.255.255:9000\", \"udp:10.0.0.255:9000\"]\nallow_broadcast = true\n").expect("broadcast allowed");
    assert!(b.publish.allow_broadcast && b.publish.targets.len() == 2);
    user("[publish]\ntargets = [\"udp:127.0.0.1:65535\", \"udp:localhost:9000\"]\n").expect("unicast");
}

#[test]
fn flags_go_through_the_same_checks() {
    let cases: &[(&[&str], &[&str])] = &[
        (&["--publish", "udp:255.255.255.255:9000"], &["--publish", "broadcast"]),
        (&["--publish", "udp:224.0.0.1:9000"], &["--publish", "multicast"]),
        (&["--publish", "udp:127.0.0.1:0"], &["--publish", "port 0"]),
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
    let msg = Config::build(&args(&["--config", f, "--frontend", "udp:127.0.0.1:7700"])).expect_err("timeout ≥ T_p").to_string();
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
