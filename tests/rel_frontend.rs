//! Front-end trouble against the running service: a front end answering in 1–2 ms (rounds bounded by the slot), and one answering with wrong request ids or NaN magnitudes (WARN and the status line's `frontend` health).
//!
//! Run: `cargo test --release --test rel_frontend -- --nocapture --test-threads 1`
//! (prints `ROW |` lines for docs/RELIABILITY.md).
mod support;

use std::io::Write;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Duration;
use support::faults::*;
use support::station::*;
use uavbeam_sim::{FrontendOptions, FrontendParams};
use uavbeam_station::config::{Config, HostPort};
use uavbeam_station::clock::unix_time_us;
use uavbeam_station::publish::{BeamCommand, StatusLine};
use uavbeam_station::service::FrontEndSpec;

fn hp0() -> HostPort {
    HostPort::parse("127.0.0.1:0").unwrap()
}

/// Everything logged at WARN and above by this test binary, and INFO from the station.
fn logs() -> &'static Arc<Mutex<Vec<u8>>> {
    static LOG: OnceLock<Arc<Mutex<Vec<u8>>>> = OnceLock::new();
    LOG.get_or_init(|| {
        let buf = Arc::new(Mutex::new(Vec::new()));
        let b2 = buf.clone();
        let _ = tracing_subscriber::fmt()
            .with_env_filter(tracing_subscriber::EnvFilter::new("warn,uavbeam_station=info"))
            .with_ansi(false)
            .with_writer(move || Capture(b2.clone()))
            .try_init();
        buf
    })
}

struct Capture(Arc<Mutex<Vec<u8>>>);

impl Write for Capture {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

fn log_lines(needle: &str) -> Vec<String> {
    String::from_utf8_lossy(&logs().lock().unwrap()).lines().filter(|l| l.contains(needle)).map(str::to_string).collect()
}

/// The default front-end emulator as its own UDP server, seeded.
async fn emulator(seed: u64) -> uavbeam_sim::FrontendHandle {
    let mut params = FrontendParams::from_config(&Config::default());
    params.seed = seed;
    uavbeam_sim::spawn_frontend(FrontendOptions::new(hp0(), hp0(), params)).await.unwrap()
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_front_end_answering_in_1_to_2_ms_leaves_blocks_in_their_slot() {
    logs();
    let fe = emulator(11).await;
    // Two ground stations side by side, each through its own slow proxy:
    // rounds bounded by the slot (the service as built) and unbounded.
    let mut gss = Vec::new();
    let mut proxies = Vec::new();
    for bound in [true, false] {
        let proxy = Proxy::start(fe.listen_addr).await;
        proxy.set_mode(Mode::DelayReplies(1000, 2000));
        let mut o = options();
        o.frontend = FrontEndSpec::udp(proxy.vehicle_side, Duration::from_millis(5));
        // ≈ 10 sequential requests a block (the grid, then one per ascent step).
        o.scheme = "gpr-hybrid".into();
        o.admission.slot_bound = bound;
        gss.push(start(o).await);
        proxies.push(proxy);
    }
    let mut fleets = Vec::new();
    for (i, gs) in gss.iter().enumerate() {
        let mut v = gs.vehicle_options(1 + i as u8, 1, 5 + i as u64);
        v.truth = Some(hp(fe.truth_addr));
        fleets.push(spawn(v).await);
    }
    sleep_s(1.5).await;
    let t0 = unix_time_us();
    let before: Vec<u64> = gss.iter().map(|g| g.status.lock().unwrap().last().map_or(0, |s| s.deadline_misses)).collect();
    sleep_s(4.0).await;
    let t1 = unix_time_us();
    let after: Vec<u64> = gss.iter().map(|g| g.status.lock().unwrap().last().map_or(0, |s| s.deadline_misses)).collect();
    for f in fleets {
        f.stop().await.unwrap();
    }
    let mut rows = Vec::new();
    for (i, gs) in gss.into_iter().enumerate() {
        let sysid = 1 + i as u8;
        let beams: Vec<BeamCommand> = gs.beams_of(sysid).into_iter().filter(|b| b.t_us >= t0 && b.t_us <= t1).collect();
        let s = gs.stop().await;
        let v = s.vehicles.iter().find(|v| v.sysid == sysid).unwrap().clone();
        let rounds = median(beams.iter().filter_map(|b| b.rounds.map(f64::from)).collect());
        let compute = median(beams.iter().filter_map(|b| b.compute_us).collect());
        let cut = beams.iter().filter(|b| b.estimate.as_deref() == Some("out-of-time")).count();
        let gains: Vec<f64> = beams.iter().filter_map(|b| b.gain_achieved).collect();
        let gain = gains.iter().sum::<f64>() / gains.len().max(1) as f64;
        eprintln!("bound={} {v:?}", i == 0);
        rows.push((after[i] - before[i], beams.len(), rounds, compute, cut, gain, v.rounds_out_of_time, v.blocks_skipped));
    }
    let fes = fe.stop().await.unwrap();
    eprintln!("{fes:?}");
    let ((m_b, n_b, r_b, c_b, cut_b, g_b, oot_b, sk_b), (m_u, n_u, r_u, c_u, _, g_u, _, sk_u)) = (rows[0], rows[1]);
    row(
        "rel_frontend: slow front end (1–2 ms replies), rounds bounded by the slot",
        "UDP front end behind a proxy delaying every reply by a seeded uniform 1–2 ms; gpr-hybrid (≈ 10 sequential requests a block), 5 ms timeout",
        "4 s, 1 vehicle",
        &format!("{n_b} blocks in 4 s; median {r_b} rounds a block (ascent stopped when the next round would not finish), {oot_b} rounds not sent over the run, {cut_b} blocks on the prediction (no round fitted), {sk_b} skipped; median compute {c_b:.0} µs"),
        &format!("deadline misses {m_b} (unbounded: {m_u} misses, {n_u} blocks, median {r_u} rounds, {c_u:.0} µs, {sk_u} skipped); gain {g_b:.5} vs unbounded {g_u:.5}"),
    );
    assert!(n_b > 300, "blocks complete: {n_b}");
    assert!((m_b as f64) <= 0.02 * n_b as f64, "bounded rounds still miss: {m_b} of {n_b}");
    assert!(m_u as f64 > 0.2 * n_u.max(1) as f64 && m_u > 5 * m_b.max(1), "the unbounded twin should miss (else the test shows nothing): {m_u} of {n_u}");
    assert!(r_b >= 2.0, "the ascent still runs: median {r_b} rounds");
    assert!(g_b > 0.95, "gain {g_b}");
}

/// Whether a status line in [from, to] µs says `state` overall and for `sysid`.
fn says(status: &[StatusLine], sysid: u8, state: &str, from: u64, to: u64) -> Option<u64> {
    status
        .iter()
        .filter(|s| s.t_us >= from && s.t_us <= to)
        .find(|s| s.frontend.state == state && s.vehicles.iter().any(|v| v.sysid == sysid && v.frontend.as_deref() == Some(state)))
        .map(|s| s.t_us - from)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn wrong_request_ids_or_nan_replies_say_failing_then_ok() {
    logs();
    let fe = emulator(12).await;
    let proxy = Proxy::start(fe.listen_addr).await;
    let mut o = options();
    let period = Duration::from_millis(200);
    o.status_period = period;
    o.frontend = FrontEndSpec::udp(proxy.vehicle_side, Duration::from_millis(5));
    o.scheme = "gpr-hybrid".into();
    let gs = start(o).await;
    let mut v = gs.vehicle_options(7, 1, 5);
    v.truth = Some(hp(fe.truth_addr));
    let fleet = spawn(v).await;
    sleep_s(1.5).await;
    let p_us = period.as_micros() as u64;
    let mut phases = Vec::new();
    for (name, mode) in [("wrong request ids", Mode::WrongReplyId), ("NaN magnitudes", Mode::NanReplies)] {
        let m0 = proxy.stats().mangled;
        let bad = unix_time_us();
        proxy.set_mode(mode);
        sleep_s(1.5).await;
        let good = unix_time_us();
        proxy.set_mode(Mode::Pass);
        sleep_s(1.5).await;
        phases.push((name, bad, good, unix_time_us(), proxy.stats().mangled - m0));
    }
    fleet.stop().await.unwrap();
    let status = gs.status.lock().unwrap().clone();
    let s = gs.stop().await;
    fe.stop().await.unwrap();
    let warns = log_lines("front end trouble");
    let recovered = log_lines("front end ok again");
    eprintln!("{s:?}\n{}\n{}", warns.join("\n"), recovered.join("\n"));
    for (name, bad, good, end, mangled) in &phases {
        let failing = says(&status, 7, "failing", *bad, *good);
        let ok = says(&status, 7, "ok", *good, *end);
        let counts: Vec<_> = status.iter().filter(|s| s.t_us > *bad && s.t_us <= *good).map(|s| &s.frontend).collect();
        let (timeouts, malformed): (u64, u64) = (counts.iter().map(|c| c.counts.timeouts).sum(), counts.iter().map(|c| c.counts.malformed).sum());
        let blocks: f64 = status.iter().filter(|s| s.t_us > *bad + p_us && s.t_us <= *good).map(|s| s.rates.blocks_per_s).sum::<f64>()
            / status.iter().filter(|s| s.t_us > *bad + p_us && s.t_us <= *good).count().max(1) as f64;
        row(
            &format!("rel_frontend: front end replies with {name}"),
            "proxy between the GS and the UDP front end rewrites every reply (request id + 1000 / first magnitude NaN); gpr-hybrid, 5 ms timeout, status every 200 ms",
            &format!("{mangled} replies in 1.5 s"),
            &format!(
                "status frontend \"failing\" {:.0} ms after the fault began ({timeouts} timeouts, {malformed} malformed counted; blocks_per_s {blocks:.0}); WARN logged; \"ok\" {:.0} ms after it ended",
                failing.map_or(f64::NAN, |t| t as f64 / 1000.0),
                ok.map_or(f64::NAN, |t| t as f64 / 1000.0)
            ),
            &format!("{} WARN lines, {} recovery INFO lines over the run", warns.len(), recovered.len()),
        );
        // Within one status period (the first line wholly inside the fault
        // comes at most two periods after it began), with a margin for timers.
        assert!(failing.is_some_and(|t| t <= 2 * p_us + 150_000), "{name}: failing after {failing:?} µs");
        assert!(ok.is_some_and(|t| t <= 2 * p_us + 150_000), "{name}: ok again after {ok:?} µs");
        assert!(*mangled > 50, "{name}: the proxy rewrote {mangled} replies");
    }
    let (t, m) = (&phases[0], &phases[1]);
    let sum = |from: u64, to: u64, f: fn(&uavbeam_station::publish::FrontendStatus) -> u64| status.iter().filter(|s| s.t_us > from && s.t_us <= to).map(|s| f(&s.frontend)).sum::<u64>();
    assert!(sum(t.1, t.2, |c| c.counts.timeouts) > 20, "wrong ids are waited out as timeouts");
    assert!(sum(m.1, m.2, |c| c.counts.malformed) > 20, "NaN replies are counted as malformed");
    assert!(warns.iter().any(|l| l.contains("WARN") && l.contains("failing")), "no WARN: {warns:?}");
    assert!(warns.len() <= 10, "WARN rate-limited: {} lines", warns.len());
    assert!(recovered.len() >= 2, "recovery logged: {recovered:?}");
    assert!(s.vehicles[0].frontend_errors > 40);
}
