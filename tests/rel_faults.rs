//! Faults against the running service: lost front-end replies (UDP front end), 50 % telemetry loss, a 10 s telemetry blackout, a GS restart mid-flight and a full disk under the tlog.
//!
//! Run: `cargo test --release --test rel_faults -- --nocapture --test-threads 1`
//! (prints `ROW |` lines for docs/RELIABILITY.md).
mod support;

use support::station::*;
use support::faults::*;
use std::time::Duration;
use uavbeam_station::config::{Config, HostPort};
use uavbeam_station::service::FrontEndSpec;
use uavbeam_station::clock::unix_time_us;
use uavbeam_sim::{FrontendOptions, FrontendParams};

fn hp0() -> HostPort {
    HostPort::parse("127.0.0.1:0").unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn frontend_lost_replies_cost_blocks_not_the_track() {
    let _ = tracing_subscriber::fmt().with_env_filter(tracing_subscriber::EnvFilter::from_default_env()).try_init();
    let mut params = FrontendParams::from_config(&Config::default());
    params.seed = 11;
    let fe = uavbeam_sim::spawn_frontend(FrontendOptions::new(hp0(), hp0(), params)).await.unwrap();
    let proxy = Proxy::start(fe.listen_addr).await;
    let mut o = options();
    o.frontend = FrontEndSpec::udp(proxy.vehicle_side, Duration::from_millis(5));
    // A scheme that measures every block, ≈ 11 requests each (the default
    // flank-track measures rarely: few requests to lose).
    o.scheme = "gpr-hybrid".into();
    let gs = start(o).await;
    let mut v = gs.vehicle_options(1, 1, 5);
    v.truth = Some(hp(fe.truth_addr));
    let fleet = spawn(v).await;
    sleep_s(1.5).await;
    let mut windows = Vec::new();
    for (name, mode) in [("no loss", Mode::Pass), ("10 % replies lost", Mode::DropReplies(0.1)), ("50 % replies lost", Mode::DropReplies(0.5)), ("no loss again", Mode::Pass)] {
        let before = proxy.stats().dropped;
        proxy.set_mode(mode);
        let t0 = unix_time_us();
        sleep_s(2.0).await;
        windows.push((name, t0, unix_time_us(), proxy.stats().dropped - before));
        eprintln!("{name}: {:?}", proxy.stats());
    }
    fleet.stop().await.unwrap();
    let beams = gs.beams.lock().unwrap().clone();
    let summary = gs.stop().await;
    let fes = fe.stop().await.unwrap();
    eprintln!("{summary:?}\n{fes:?}");
    let v = &summary.vehicles[0];
    let mut gains = Vec::new();
    for (name, t0, t1, dropped) in &windows {
        let (g, n) = window_gain(&beams, 1, *t0, *t1);
        row(
            &format!("rel_faults: front end, {name}"),
            "UDP front end behind a proxy dropping replies (5 ms timeout)",
            &format!("{dropped} replies dropped in 2 s"),
            &format!("{:.0} blocks/s completed", n as f64 / 2.0),
            &format!("gain {g:.5} over completed blocks"),
        );
        gains.push((g, n));
    }
    row(
        "rel_faults: front end, whole run",
        "as above",
        "8 s",
        &format!("{} blocks skipped (counted), {} completed", v.blocks_skipped, v.block.blocks),
        &format!("deadline misses {}; gain {:.5}", v.deadline_misses, v.block.gain_mean),
    );
    assert!(v.blocks_skipped > 0, "lost replies were not counted as skipped blocks");
    // One lost reply costs its block (≈11 requests each): at 10 % loss about a
    // third of the blocks complete, at 50 % almost none; the track survives.
    assert!(gains[0].1 > 100 && gains[3].1 > 100, "{gains:?}");
    assert!(gains[1].1 > 10, "blocks still complete at 10 % reply loss: {gains:?}");
    for (g, n) in &gains {
        assert!(*n == 0 || *g > 0.95, "completed blocks keep the beam: {gains:?}");
    }
    assert!(gains[3].0 >= 0.99 * gains[0].0, "recovered after the loss: {gains:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn telemetry_loss_and_a_10_s_blackout() {
    let mut o = options();
    o.status_period = Duration::from_millis(100);
    let clean = start(o.clone()).await;
    let gs = start(o).await;
    let pc = Proxy::start(clean.mavlink).await;
    let pa = Proxy::start(gs.mavlink).await;
    // Vehicle 1: blackout through the proxy. Vehicle 2: 50 % loss each way (sim Faults.loss).
    let mut v1c = clean.vehicle_options(1, 1, 5);
    v1c.gcs = hp(pc.vehicle_side);
    let mut v1a = gs.vehicle_options(1, 1, 5);
    v1a.gcs = hp(pa.vehicle_side);
    let v2c = clean.vehicle_options(2, 1, 6);
    let mut v2a = gs.vehicle_options(2, 1, 6);
    v2a.faults.loss = 0.5;
    let fleets = [spawn(v1c).await, spawn(v1a).await, spawn(v2c).await, spawn(v2a).await];
    sleep_s(2.0).await;
    let b0 = unix_time_us();
    pa.set_mode(Mode::Blackout);
    sleep_s(10.0).await;
    pa.set_mode(Mode::Pass);
    let b1 = unix_time_us();
    sleep_s(3.0).await;
    let end = unix_time_us();
    let status = gs.status.lock().unwrap().clone();
    let mut reports = Vec::new();
    for f in fleets {
        reports.push(f.stop().await.unwrap());
    }
    let (bc, ba) = (clean.beams.lock().unwrap().clone(), gs.beams.lock().unwrap().clone());
    let (err_after, n_after) = gs.max_error(1, b1 + 1_000_000, end);
    let (err_1s, _) = gs.max_error(1, b1 + 300_000, b1 + 1_000_000);
    let sc = clean.stop().await;
    let sa = gs.stop().await;
    eprintln!("clean {sc:?}\nattacked {sa:?}");

    // The link state of vehicle 1 over time.
    let link_at = |t: u64| status.iter().rfind(|s| s.t_us <= t).and_then(|s| s.vehicles.iter().find(|v| v.sysid == 1)).map(|v| v.link.clone());
    let lost_at = status.iter().find(|s| s.t_us > b0 && s.vehicles.iter().any(|v| v.sysid == 1 && v.link == "lost")).map(|s| (s.t_us - b0) as f64 * 1e-6);
    let up_again = status.iter().find(|s| s.t_us > b1 && s.vehicles.iter().any(|v| v.sysid == 1 && v.link == "up")).map(|s| (s.t_us - b1) as f64 * 1e-6);
    let (g_bo, n_bo) = window_gain(&ba, 1, b0, b1);
    let (g_bo_c, _) = window_gain(&bc, 1, b0, b1);
    let min_bo = window_min_gain(&ba, 1, b0, b1);
    let (g_re, n_re) = window_gain(&ba, 1, b1, b1 + 1_000_000);
    let (g_re_c, _) = window_gain(&bc, 1, b1, b1 + 1_000_000);
    let (g_af, _) = window_gain(&ba, 1, b1 + 1_000_000, end);
    let (g_af_c, _) = window_gain(&bc, 1, b1 + 1_000_000, end);
    row(
        "rel_faults: 10 s telemetry blackout",
        "proxy drops everything both ways",
        "10 s",
        &format!("link lost after {:.1} s, beams kept coming ({n_bo} in the blackout, coasting + pilots), link up {:.2} s after", lost_at.unwrap_or(f64::NAN), up_again.unwrap_or(f64::NAN)),
        &format!("gain in blackout {g_bo:.5} (min {min_bo:.4}) vs clean {g_bo_c:.5}; first 1 s after {g_re:.5} vs {g_re_c:.5}; then {g_af:.5} vs {g_af_c:.5}, |uv err| ≤ {err_after:.4} ({n_after} beams)"),
    );
    let h2c = sc.vehicles.iter().find(|v| v.sysid == 2).unwrap();
    let h2a = sa.vehicles.iter().find(|v| v.sysid == 2).unwrap();
    let lost = reports[3][0].stats.tx_lost;
    row(
        "rel_faults: 50 % telemetry loss",
        "sim Faults.loss = 0.5 (each direction)",
        &format!("{lost} vehicle datagrams lost over {:.0} s", sa.uptime_s),
        &format!("msgs used {} vs clean {}", h2a.msgs_in, h2c.msgs_in),
        &format!("gain {:.5} vs clean {:.5}; misses {} vs {}", h2a.block.gain_mean, h2c.block.gain_mean, h2a.deadline_misses, h2c.deadline_misses),
    );
    assert!(lost_at.is_some_and(|t| (4.5..7.0).contains(&t)), "link lost after 5 heartbeats: {lost_at:?}");
    assert_eq!(link_at(b1 - 500_000).as_deref(), Some("lost"));
    assert!(up_again.is_some_and(|t| t < 1.0), "link restored: {up_again:?}");
    assert!(n_bo > 500, "the track coasts: {n_bo} beams in the blackout");
    assert!(g_re >= 0.99 * g_re_c && n_re > 50, "reacquired within 1 s: {g_re} vs {g_re_c}");
    assert!(err_after < 0.01 && err_1s < 0.01, "on the truth after the blackout: {err_1s} {err_after}");
    assert!(g_af >= 0.99 * g_af_c);
    assert!(h2a.block.gain_mean >= 0.99 * h2c.block.gain_mean, "50 % loss: {} vs {}", h2a.block.gain_mean, h2c.block.gain_mean);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn gs_restart_mid_flight_resumes_from_telemetry() {
    let o = options();
    let gs1 = start(o.clone()).await;
    let p = Proxy::start(gs1.mavlink).await;
    let t = Proxy::start(gs1.truth_relay).await;
    let mut v = gs1.vehicle_options(1, 1, 5);
    v.gcs = hp(p.vehicle_side);
    v.truth = Some(hp(t.vehicle_side));
    let fleet = spawn(v).await;
    sleep_s(2.5).await;
    let cmds_before = fleet.snapshot()[0].stats.commands;
    let s1 = gs1.stop().await;
    // A new process would bind the same port; the proxy stands for that port.
    let gs2 = start(o).await;
    let restart = unix_time_us();
    p.set_target(gs2.mavlink);
    t.set_target(gs2.truth_relay);
    sleep_s(3.0).await;
    let reports = fleet.stop().await.unwrap();
    let beams = gs2.beams_of(1);
    let first = beams.first().map(|b| (b.t_us.saturating_sub(restart)) as f64 * 1e-3);
    let (err, n) = gs2.max_error(1, restart + 1_000_000, restart + 3_000_000);
    let (g, _) = window_gain(&beams, 1, restart + 1_000_000, restart + 3_000_000);
    let s2 = gs2.stop().await;
    let cmds_after = reports[0].stats.commands;
    row(
        "rel_faults: GS restart mid-flight",
        "GS stopped after 2.5 s, a fresh GS on the same address",
        "1 restart",
        &format!("first beam {:.0} ms after the restart; stream requests re-sent ({} → {})", first.unwrap_or(f64::NAN), cmds_before, cmds_after),
        &format!("gain {g:.5}, |uv err| ≤ {err:.4} over {n} beams from 1 s after; before restart gain {:.5}", s1.vehicles[0].block.gain_mean),
    );
    assert!(first.is_some_and(|ms| ms < 1000.0), "tracking resumed: {first:?}");
    assert!(cmds_after >= cmds_before + 2, "the new GS asked for the streams");
    assert!(n > 100 && err < 0.01, "{err} over {n}");
    assert!(s2.vehicles[0].block.gain_mean > 0.99);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn full_disk_under_the_tlog_is_reported_and_tracking_goes_on() {
    let mut o = options();
    o.tlog = Some("/dev/full".into());
    let gs = start(o).await;
    let fleet = spawn(gs.vehicle_options(1, 1, 5)).await;
    let t0 = unix_time_us();
    sleep_s(3.0).await;
    fleet.stop().await.unwrap();
    let (err, n) = gs.max_error(1, t0 + 1_500_000, t0 + 3_000_000);
    let s = gs.stop().await;
    let v = &s.vehicles[0];
    row(
        "rel_faults: disk full under the tlog",
        "tlog = /dev/full (every write fails with ENOSPC)",
        &format!("{} frames received", s.frames_in),
        &format!("{} tlog errors reported (summary, log rate-limited), service went on", s.tlog_errors),
        &format!("gain {:.5}, |uv err| ≤ {err:.4} over {n} beams", v.block.gain_mean),
    );
    assert!(s.tlog_errors > 0, "tlog failure reported");
    assert!(n > 100 && err < 0.01 && v.block.gain_mean > 0.99);
}

/// A device that takes `room` bytes, then fails every write with ENOSPC
/// (and, like a real file system, may take part of a write first).
struct FillingDisk {
    data: std::sync::Arc<std::sync::Mutex<Vec<u8>>>,
    room: usize,
}

impl std::io::Write for FillingDisk {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let mut d = self.data.lock().unwrap();
        let left = self.room.saturating_sub(d.len());
        if left == 0 {
            return Err(std::io::Error::from_raw_os_error(28)); // ENOSPC
        }
        let n = left.min(buf.len());
        d.extend_from_slice(&buf[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn a_filling_disk_leaves_only_whole_records_then_a_counted_failure() {
    use mavlink::dialects::common::*;
    use uavbeam_station::link::tlog::{TlogReader, TlogWriter};
    let data = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    // Room for a few thousand records, buffered as in the service (64 KiB).
    let disk = FillingDisk { data: data.clone(), room: 100_000 };
    let mut w = TlogWriter::new(std::io::BufWriter::with_capacity(64 * 1024, disk));
    let (mut ok, mut failed) = (0u64, 0u64);
    for i in 0..5000u32 {
        let m = MavMessage::ATTITUDE(ATTITUDE_DATA { time_boot_ms: i, roll: 0.1, ..Default::default() });
        let f = frame(1, 1, i as u8, &m);
        match w.write_frame(1_700_000_000_000_000 + u64::from(i), &f) {
            Ok(()) => ok += 1,
            Err(_) => failed += 1,
        }
    }
    let final_flush_failed = w.finish().is_err();
    let bytes = data.lock().unwrap().clone();
    let r = TlogReader::new(&bytes[..]).expect("a tlog");
    let msgs: Vec<_> = r.filter_map(Result::ok).collect();
    // Messages read back are consecutive from the first: nothing torn inside.
    for (i, m) in msgs.iter().enumerate() {
        assert_eq!(m.t_us, 1_700_000_000_000_000 + i as u64);
    }
    row(
        "rel_faults: disk filling up under the tlog",
        "writer whose device takes 100 000 bytes then fails with ENOSPC",
        "5000 ATTITUDE records (28 bytes each)",
        &format!("{ok} writes buffered, {failed} failed, final flush failed: {final_flush_failed} (all reported); file holds {} bytes", bytes.len()),
        &format!("{} records read back, all in order, none torn", msgs.len()),
    );
    assert!(final_flush_failed && failed > 0 && msgs.len() >= 3000, "{} read, {failed} failed", msgs.len());
}
