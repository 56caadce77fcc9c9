//! `uavbeam replay`: a synthetic log with what real logs contain (MAVLink 1 and 2, corrupt frames, noise, no-fix positions, a reboot, a gap), the real ArduCopter log (skipped when shared/ is absent), errors and truncation at every byte, determinism, and a live GS run recorded to a tlog and replayed.
mod support;

use clap::Parser;
use mavlink::dialects::common::*;
use mavlink::{MavHeader, MavlinkVersion};
use nalgebra::Vector3;
use std::io::Cursor;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;
use uavbeam_core::geodesy::{Geodetic, LocalFrame};
use uavbeam_tools::replay::log::FlightLog;
use uavbeam_tools::replay::run::{self, ReplayFrontEnd};
use uavbeam_core::array::Beam;
use uavbeam_core::frontend::{FrontEnd, FrontEndError, Measurement, SteerAck};
use uavbeam_tools::replay::{self as rp, ReplayArgs};
use uavbeam_station::link::tlog::TlogReader;

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    args: ReplayArgs,
}

fn args(file: &Path, extra: &[&str]) -> ReplayArgs {
    let mut v = vec!["replay".to_string(), file.display().to_string()];
    v.extend(extra.iter().map(|s| s.to_string()));
    Cli::try_parse_from(v).expect("arguments").args
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("uavbeam-replay-test-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d.join(name)
}

const T0_US: u64 = 1_700_000_000_000_000;

/// A synthetic 12 s flight: 10 Hz positions, 20 Hz attitude, heartbeats;
/// a no-fix start, MAVLink 1 and 2 frames, a corrupt frame, line noise,
/// a reboot at 6 s and a 3 s radio gap at 8–11 s.
fn synthetic_tlog() -> (Vec<u8>, Geodetic) {
    let site = Geodetic::new(-35.3632, 149.1652, 600.0).unwrap();
    let lf = LocalFrame::new(site).unwrap();
    let mut out = Vec::new();
    let mut seq = 0u8;
    let mut push = |out: &mut Vec<u8>, t: f64, v: MavlinkVersion, msg: &MavMessage| {
        seq = seq.wrapping_add(1);
        let h = MavHeader { system_id: 1, component_id: 1, sequence: seq };
        out.extend_from_slice(&(T0_US + (t * 1e6) as u64).to_be_bytes());
        mavlink::write_versioned_msg(out, v, h, msg).unwrap();
    };
    for i in 0..240u32 {
        let t = i as f64 * 0.05;
        if (8.0..11.0).contains(&t) {
            continue;
        }
        // Boot clock: restarts at 6 s (reboot).
        let boot_ms = if t < 6.0 { 5_000 + (t * 1e3) as u32 } else { 300 + ((t - 6.0) * 1e3) as u32 };
        let version = if i % 3 == 0 { MavlinkVersion::V1 } else { MavlinkVersion::V2 };
        // 20 m east of the site, flying north at 5 m/s, 30 m up, weaving.
        let pos = Vector3::new(20.0 + 3.0 * (0.5 * t).sin(), -10.0 + 5.0 * t, 30.0);
        let vel = Vector3::new(1.5 * (0.5 * t).cos(), 5.0, 0.0);
        if i % 20 == 0 {
            push(&mut out, t, version, &MavMessage::HEARTBEAT(HEARTBEAT_DATA { mavtype: MavType::MAV_TYPE_QUADROTOR, mavlink_version: 3, ..Default::default() }));
        }
        push(&mut out, t + 0.01, version, &MavMessage::ATTITUDE(ATTITUDE_DATA { time_boot_ms: boot_ms, roll: 0.1, pitch: -0.05, yaw: 0.0, ..Default::default() }));
        if i % 2 == 0 {
            let g = lf.to_geodetic(&pos);
            let fix = i >= 4;
            let gpi = GLOBAL_POSITION_INT_DATA {
                time_boot_ms: boot_ms,
                lat: if fix { (g.lat_deg * 1e7).round() as i32 } else { 0 },
                lon: if fix { (g.lon_deg * 1e7).round() as i32 } else { 0 },
                alt: (g.alt_m * 1e3).round() as i32,
                relative_alt: 30_000,
                vx: (vel.y * 100.0) as i16,
                vy: (vel.x * 100.0) as i16,
                vz: 0,
                hdg: u16::MAX,
            };
            push(&mut out, t + 0.02, version, &MavMessage::GLOBAL_POSITION_INT(gpi));
        }
        if i == 50 {
            // A corrupt record: valid framing, wrong checksum.
            let start = out.len();
            push(&mut out, t + 0.03, MavlinkVersion::V2, &MavMessage::ATTITUDE(ATTITUDE_DATA { time_boot_ms: boot_ms, ..Default::default() }));
            let last = out.len() - 1;
            out[last] ^= 0x5A;
            assert!(out.len() > start);
        }
        if i == 70 {
            out.extend_from_slice(b"\x00\xffradio noise\xfd\xfe");
        }
    }
    (out, site)
}

fn write_synthetic() -> (PathBuf, Geodetic) {
    let (bytes, site) = synthetic_tlog();
    let p = tmp("synthetic.tlog");
    std::fs::write(&p, bytes).unwrap();
    (p, site)
}

#[test]
fn synthetic_log_with_real_log_features() {
    let (path, site) = write_synthetic();
    let log = FlightLog::read(&path, None).expect("read");
    let s = log.summary();
    eprintln!("{}", serde_json::to_string_pretty(&s).unwrap());
    assert_eq!(s.vehicle, "1/1");
    assert_eq!(s.corrupt_frames, 1);
    assert!(s.resyncs >= 1, "the noise was resynchronised over");
    assert_eq!(s.reboots_at_s.len(), 1);
    assert!((s.reboots_at_s[0] - 6.0).abs() < 0.1);
    assert_eq!(s.rejected.get("no_fix"), Some(&2));
    assert_eq!(s.link_lost.len(), 0, "a 3 s gap is not a lost link (5 heartbeats)");
    // Replay it with the GS placed at the synthetic site, panel facing east.
    let site_arg = format!("--site={},{},{}", site.lat_deg, site.lon_deg, site.alt_m);
    let a = args(&path, &[&site_arg, "--scheme", "gps-only,gpr-hybrid"]);
    let (r, _, runs) = rp::replay(&a, true).expect("replay");
    eprintln!("{}", uavbeam_tools::replay::report::table_text(&r));
    // The gap is skipped, not interpolated; the rest runs.
    assert!(r.skipped.truth_gap >= 250, "{:?}", r.skipped);
    let rows: Vec<_> = r.rows.iter().map(|x| (x.scheme.as_str(), x.blocks)).collect();
    assert_eq!(rows[0].0, "gps-only");
    assert!(rows.iter().all(|(_, b)| *b > 600), "{rows:?}");
    assert!(r.rows[1].gain_mean > 0.99, "{:?}", r.rows[1]);
    assert_eq!(runs[0].blocks.len() as u64, r.rows[0].blocks);
    // The reboot restarted time_boot_ms, but the fixes stay in order on the receive clock.
    let knots: Vec<f64> = log.fixes().map(|f| f.t).collect();
    assert!(knots.windows(2).all(|w| w[1] > w[0]), "fix times monotonic");
    // Outputs.
    let out = tmp("out");
    let files = uavbeam_tools::replay::report::write_all(&out, &r, &rp::load(&a).unwrap().prepared, &runs).unwrap();
    assert_eq!(files.len(), 4);
    let csv = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    assert!(csv.starts_with("scheme,blocks,gain_mean,gain_p5,se_mean,se_eff_mean,err_deg_mean,pilots_mean,rounds_mean,overhead_mean") && csv.contains("\ngpr-hybrid,"));
    assert!(std::fs::read_to_string(out.join("gain.svg")).unwrap().contains("<svg"));
    // JSON shape.
    let j = serde_json::to_value(&r).unwrap();
    for k in ["scheme", "gain_mean", "gain_p5", "se_mean", "err_deg_mean", "pilots_mean", "blocks"] {
        assert!(j["rows"][0].get(k).is_some(), "{k}");
    }
    assert!(j["replay"].is_string() && j["skipped"]["truth_gap"].is_u64() && j["installation"]["boresight_az_deg"].is_f64());
}

#[test]
fn deterministic_per_seed_and_independent_of_parallelism() {
    let (path, site) = write_synthetic();
    let site_arg = format!("--site={},{},{}", site.lat_deg, site.lon_deg, site.alt_m);
    let both = args(&path, &[&site_arg, "--scheme", "gpr-hybrid,codebook", "--gps-noise", "2", "--seed", "5"]);
    let (_, _, a) = rp::replay(&both, true).unwrap();
    let (_, _, b) = rp::replay(&both, true).unwrap();
    let one = args(&path, &[&site_arg, "--scheme", "gpr-hybrid", "--gps-noise", "2", "--seed", "5"]);
    let (_, _, c) = rp::replay(&one, true).unwrap();
    let decisions = |r: &run::SchemeRun| r.blocks.iter().map(|x| (x.k, x.uv, x.gain, x.pilots, x.iterations)).collect::<Vec<_>>();
    assert_eq!(decisions(&a[0]), decisions(&b[0]));
    assert_eq!(decisions(&a[1]), decisions(&b[1]));
    assert_eq!(decisions(&a[0]), decisions(&c[0]), "running alongside another scheme changes nothing");
    let other = args(&path, &[&site_arg, "--scheme", "gpr-hybrid", "--gps-noise", "2", "--seed", "6"]);
    let (_, _, d) = rp::replay(&other, true).unwrap();
    assert_ne!(decisions(&a[0]), decisions(&d[0]), "another seed, other noise");
}

#[test]
fn clear_errors_for_unreadable_or_non_tlog_input() {
    let msg = |p: &Path| format!("{:#}", rp::load(&args(p, &[])).err().expect("an error"));
    let missing = msg(Path::new("/nonexistent/flight.tlog"));
    assert!(missing.contains("cannot read tlog /nonexistent/flight.tlog") && missing.contains("No such file"), "{missing}");
    let text = tmp("notes.txt");
    std::fs::write(&text, "this is not a telemetry log\n".repeat(50)).unwrap();
    let e = msg(&text);
    assert!(e.contains("not a tlog") && e.contains("text file"), "{e}");
    let bin = tmp("dataflash.bin");
    std::fs::write(&bin, [0xA3u8, 0x95, 0x80, 0x80, 0x00, 0x01].repeat(200)).unwrap();
    let e = msg(&bin);
    assert!(e.contains("not a tlog") && e.contains("DataFlash"), "{e}");
    let empty = tmp("empty.tlog");
    std::fs::write(&empty, b"").unwrap();
    let e = msg(&empty);
    assert!(e.contains("empty.tlog: empty file") && !e.contains("GLOBAL_POSITION_INT"), "{e}");
    let dir = std::env::temp_dir();
    let e = msg(&dir);
    assert!(e.contains("replay") && e.contains("tlog"), "{e}");
    // A scheme that does not exist, before reading anything.
    let e = format!("{:#}", rp::load(&args(&text, &["--scheme", "nope"])).err().unwrap());
    assert!(e.contains("unknown scheme \"nope\""), "{e}");
    assert!(Cli::try_parse_from(["replay", "x.tlog", "--boresight", "10,95"]).is_err());
    assert!(Cli::try_parse_from(["replay", "x.tlog", "--site", "1,2"]).is_err());
}

#[test]
fn truncated_at_every_byte_never_panics() {
    let (bytes, site) = synthetic_tlog();
    // A short prefix of the log keeps this quick: ~3 s of flight.
    let cut = bytes.len() / 4;
    let settings = run::RunSettings::default();
    let mut ok = 0;
    for n in 0..=cut {
        let r = TlogReader::new(Cursor::new(&bytes[..n])).map_err(|e| e.to_string()).and_then(|rd| FlightLog::from_reader(rd, None, "cut").map_err(|e| e.to_string()));
        let Ok(log) = r else { continue };
        let Ok(inst) = uavbeam_tools::replay::geometry::choose(&run::valid_positions(&log), Some(site), None, 10.0) else { continue };
        let Ok(p) = run::prepare(&log, inst, &settings) else { continue };
        run::run_scheme(&p, "gps-only", &settings, false, &|_| {}).expect("gps-only runs");
        ok += 1;
    }
    assert!(ok > cut / 2, "{ok} of {cut} prefixes replayed");
}

#[test]
fn real_arducopter_log() {
    let Some(path) = support::prerequisites::shared_file("data/flightlogs/dronekit-python_ArduCopter_2015-07-05_real.tlog") else {
        return;
    };
    let a = args(&path, &["--scheme", "gps-only,gpr-hybrid"]);
    let (r, l, _) = rp::replay(&a, false).expect("replay");
    eprint!("{}{}", uavbeam_tools::replay::report::setup_text(&a, &l), uavbeam_tools::replay::report::table_text(&r));
    let s = &r.log;
    assert_eq!((s.position_msgs, s.attitude_msgs), (2833, 2829));
    assert_eq!(s.corrupt_frames, 1314);
    assert_eq!(s.reboots_at_s.len(), 1);
    assert_eq!(s.rejected.get("no_fix"), Some(&(2833 - 2684)));
    // The default installation: on the take-off ground, 10 m back, panel at the flight.
    let i = &r.installation;
    assert!(i.site_source.contains("10 m from the take-off point"));
    assert!((i.site_alt_m - 589.74).abs() < 0.05, "{}", i.site_alt_m);
    assert!(i.boresight_el_deg > 5.0 && i.boresight_el_deg < 30.0);
    // The flight is scored, the parking skipped.
    assert!(r.rows[0].blocks > 30_000 && r.skipped.below_min_elevation > 30_000, "{:?}", r.skipped);
    let (gps, gpr) = (&r.rows[0], &r.rows[1]);
    assert_eq!((gps.scheme.as_str(), gpr.scheme.as_str()), ("gps-only", "gpr-hybrid"));
    assert!(gpr.gain_mean > gps.gain_mean + 0.03, "gpr-hybrid {} vs gps-only {}", gpr.gain_mean, gps.gain_mean);
    assert!(gpr.gain_p5 > gps.gain_p5 && gpr.se_mean > gps.se_mean && gpr.err_deg_mean < gps.err_deg_mean);
}

/// A live GS run recorded to a tlog, then replayed: what holds.
#[test]
fn live_run_recorded_and_replayed() {
    let tlog = tmp("live.tlog");
    let _ = std::fs::remove_file(&tlog);
    let sub = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    let sub_addr = sub.local_addr().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let collected = support::operator::collect_lines(sub, stop.clone());
    let gs = support::operator::Gs::start(support::operator::gs_options(vec![sub_addr], Some(tlog.clone()), 11));
    let site = gs.site;
    let v = support::operator::Vehicle::fly(7, site, gs.mavlink, gs.truth, 11);
    std::thread::sleep(Duration::from_secs(6));
    v.land();
    let summary = gs.stop();
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let live: Vec<f64> = collected
        .join()
        .unwrap()
        .iter()
        .filter_map(|(_, l)| match uavbeam_station::publish::Line::parse(l) {
            Ok(uavbeam_station::publish::Line::Beam(b)) => b.gain_achieved,
            _ => None,
        })
        .collect();
    assert!(live.len() > 300, "{} live blocks", live.len());
    let live_mean = live.iter().sum::<f64>() / live.len() as f64;

    // Replay the recording with the live run's installation and scheme.
    let site_arg = format!("--site={},{},{}", site.lat_deg, site.lon_deg, site.alt_m);
    let a = args(&tlog, &[&site_arg, "--boresight", "0,90", "--scheme", "gpr-hybrid", "--snr", "10"]);
    let (r, l, runs) = rp::replay(&a, true).expect("replay the recording");
    eprint!("{}{}", uavbeam_tools::replay::report::setup_text(&a, &l), uavbeam_tools::replay::report::table_text(&r));
    let row = &r.rows[0];
    eprintln!("live: {} blocks, mean gain {live_mean:.5}; replay: {} blocks, mean gain {:.5}; GS tlog frames {}", live.len(), row.blocks, row.gain_mean, summary.tlog_frames);
    assert_eq!(r.log.corrupt_frames, 0);
    assert_eq!(r.log.vehicle, "7/1");
    // Same flight time ± the first fix's latency and the last block.
    assert!((row.blocks as f64 - live.len() as f64).abs() < 0.15 * live.len() as f64, "{} vs {}", row.blocks, live.len());
    // Statistically the same: both keep the beam on the vehicle.
    assert!(live_mean > 0.99 && row.gain_mean > 0.99);
    assert!((row.gain_mean - live_mean).abs() < 0.005, "replay {} vs live {live_mean}", row.gain_mean);

    // Decision-exact given the same measurements: record the front end's
    // magnitudes during one replay, feed them back in a second one.
    let p = &l.prepared;
    let mut rec = Recording { inner: run::sim_front_end(&l.settings), log: Vec::new() };
    let first = run::run_scheme_with(p, "gpr-hybrid", &l.settings, true, &mut rec, &|_| {}).unwrap();
    let mut other = l.settings.clone();
    other.seed = 999; // a different noise stream: only the tape decides
    let mut play = Playback { inner: run::sim_front_end(&other), tape: rec.log.into() };
    let second = run::run_scheme_with(p, "gpr-hybrid", &other, true, &mut play, &|_| {}).unwrap();
    assert!(play.tape.is_empty());
    let decisions = |r: &run::SchemeRun| r.blocks.iter().map(|x| (x.k, x.uv, x.pilots, x.iterations)).collect::<Vec<_>>();
    assert_eq!(decisions(&first), decisions(&second));
    assert_eq!(decisions(&first), decisions(&runs[0]));
}

/// Records are ordered by their tlog timestamps, not file order (two
/// recordings appended the wrong way round read like the ordered log).
#[test]
fn out_of_order_recordings_are_sorted_by_timestamp() {
    let (bytes, _) = synthetic_tlog();
    // Split at a record boundary: the first record stamped after 7 s.
    let stamp = (T0_US + 7_000_000).to_be_bytes();
    let cut = (0..bytes.len() - 8).find(|&i| bytes[i..i + 8] >= stamp[..] && bytes[i..i + 3] == stamp[..3] && TlogReader::new(Cursor::new(&bytes[i..])).is_ok()).expect("a record after 7 s");
    let mut swapped = bytes[cut..].to_vec();
    swapped.extend_from_slice(&bytes[..cut]);
    let read = |b: &[u8]| FlightLog::from_reader(TlogReader::new(Cursor::new(b)).unwrap(), None, "x").unwrap();
    let (a, b) = (read(&bytes), read(&swapped));
    assert_eq!(a.backwards_records, 0);
    assert!(b.backwards_records >= 1);
    let times = |l: &FlightLog| l.fixes().map(|f| (f.t, f.pos.lat_deg)).collect::<Vec<_>>();
    assert_eq!(times(&a), times(&b));
    assert_eq!(a.reboots, b.reboots);
}

/// Records every measurement of the wrapped front end.
pub struct Recording<F> {
    pub inner: F,
    pub log: Vec<Measurement>,
}

impl<F: ReplayFrontEnd> FrontEnd for Recording<F> {
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        let m = self.inner.measure(beams)?;
        self.log.push(m.clone());
        Ok(m)
    }
    fn steer(&mut self, beam: &Beam) -> Result<SteerAck, FrontEndError> {
        self.inner.steer(beam)
    }
}

impl<F: ReplayFrontEnd> ReplayFrontEnd for Recording<F> {
    fn begin_block(&mut self, t: f64, u: f64, v: f64, u_a: f64, u_a_hat: f64) {
        self.inner.begin_block(t, u, v, u_a, u_a_hat)
    }
    fn evaluate(&self, beam: &Beam) -> Option<(f64, f64)> {
        self.inner.evaluate(beam)
    }
}

/// Plays recorded measurements back (in order) instead of measuring; the
/// wrapped front end still sets the truth for evaluation.
pub struct Playback<F> {
    pub inner: F,
    pub tape: std::collections::VecDeque<Measurement>,
}

impl<F: ReplayFrontEnd> FrontEnd for Playback<F> {
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        let m = self.tape.pop_front().ok_or_else(|| FrontEndError::Refused("playback tape ended".into()))?;
        if m.magnitudes.len() != beams.len() {
            return Err(FrontEndError::Malformed(format!("tape has {} magnitudes, {} beams asked", m.magnitudes.len(), beams.len())));
        }
        Ok(m)
    }
    fn steer(&mut self, beam: &Beam) -> Result<SteerAck, FrontEndError> {
        self.inner.steer(beam)
    }
}

impl<F: ReplayFrontEnd> ReplayFrontEnd for Playback<F> {
    fn begin_block(&mut self, t: f64, u: f64, v: f64, u_a: f64, u_a_hat: f64) {
        self.inner.begin_block(t, u, v, u_a, u_a_hat)
    }
    fn evaluate(&self, beam: &Beam) -> Option<(f64, f64)> {
        self.inner.evaluate(beam)
    }
}

