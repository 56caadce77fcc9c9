//! `uavbeam monitor --web`: the alerts of the pure state (raise, hold, clear), the API, and the dashboard in a real headless Chromium — a live GS with simulated vehicles (published values shown within one update, an alert while a vehicle's telemetry stops, cleared when it resumes) and 40 vehicles at 10 Hz (browser update latency p99 < 200 ms, a stalled WebSocket client disconnected without slowing the rest).
mod support;

use serde_json::Value;
use std::collections::BTreeMap;
use std::io::{Read, Write};
use std::net::{TcpStream, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};
use support::browser::{chromium, Browser, WebMonitor};
use support::operator::{gs_options, Gs, Vehicle};
use uavbeam_monitor::state::{MonitorConfig, MonitorState};
use uavbeam_station::publish::{BeamCommand, Line, Rates, StatusLine, VehicleLine, SCHEMA_VERSION};

fn unix_us() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).expect("clock").as_micros() as u64
}

/// A beam command of vehicle `sysid` at block `k`, circling the site.
fn beam(sysid: u8, k: u64, t_us: u64, estimate: &str, gps_age_ms: f64) -> BeamCommand {
    let a = f64::from(sysid) * 0.7 + k as f64 * 0.01;
    let r = 150.0 + 10.0 * f64::from(sysid);
    let enu = [r * a.cos(), r * a.sin(), 120.0];
    let n = (enu[0] * enu[0] + enu[1] * enu[1] + enu[2] * enu[2]).sqrt();
    BeamCommand {
        schema: SCHEMA_VERSION,
        t_us,
        sysid,
        compid: 1,
        k,
        scheme: "gpr-hybrid".into(),
        u: enu[0] / n,
        v: enu[1] / n,
        az_array_deg: 0.0,
        el_array_deg: 0.0,
        bearing_deg: 0.0,
        elevation_deg: 0.0,
        phase_codes: vec![0; 64],
        pilots: 12 + (k % 5) as u32,
        iterations: 3,
        gain_pred: Some(0.9),
        se_pred: Some(10.0),
        estimate: Some(estimate.into()),
        gps_age_ms: Some(gps_age_ms),
        enu_m: enu,
        lat_deg: -35.36,
        lon_deg: 149.16,
        alt_m: 700.0,
        gain_achieved: Some(0.8 + 0.001 * (k % 100) as f64),
        se_achieved: Some(9.5),
        compute_us: None,
        rounds: Some(2),
        overhead: Some(0.1),
        se_eff_pred: Some(9.0),
        se_eff_achieved: Some(8.5),
        pred_enu_m: Some(enu),
        share: None,
        throughput: None,
        site: None,
    }
}

fn status(uptime: f64, vehicles: &[(u8, &str)], misses: u64) -> StatusLine {
    StatusLine {
        schema: SCHEMA_VERSION,
        t_us: unix_us(),
        uptime_s: uptime,
        rates: Rates { blocks_per_s: 10.0 * vehicles.len() as f64, ..Default::default() },
        deadline_misses: misses,
        vehicles: vehicles.iter().map(|(s, l)| VehicleLine { sysid: *s, compid: 1, link: l.to_string(), silent_ms: 5, ..Default::default() }).collect(),
        ..Default::default()
    }
}

fn kinds(st: &mut MonitorState, now: f64, sysid: Option<u8>) -> Vec<&'static str> {
    st.view(now).alerts.iter().filter(|a| a.sysid == sysid).map(|a| a.kind).collect()
}

#[test]
fn alerts_raise_hold_and_clear_with_timestamps() {
    let cfg = MonitorConfig::default();
    let mut st = MonitorState::new(cfg);
    // 3 s of healthy blocks at 100 Hz and status lines once a second.
    let mut k = 0;
    let mut feed = |st: &mut MonitorState, from: f64, to: f64, estimate: &str, gps: f64, link: &str, misses: u64| {
        let mut t = from;
        while t < to {
            k += 1;
            st.ingest(t, Line::Beam(beam(1, k, 0, estimate, gps)));
            if k.is_multiple_of(100) {
                st.ingest(t, Line::Status(status(t, &[(1, link)], misses)));
            }
            t += 0.01;
        }
    };
    feed(&mut st, 0.0, 3.0, "measured", 50.0, "up", 0);
    assert!(kinds(&mut st, 3.0, Some(1)).is_empty(), "healthy: no alert");
    // GPS stale and blockage on most blocks: both raised, at the time they started.
    feed(&mut st, 3.0, 4.0, "blockage", 1500.0, "up", 0);
    let v = st.view(4.0);
    let mine: BTreeMap<_, _> = v.alerts.iter().filter(|a| a.sysid == Some(1)).map(|a| (a.kind, a)).collect();
    assert!(mine.contains_key("gps-stale") && mine.contains_key("beam-blocked"), "{:?}", v.alerts);
    // Raised by the first view that saw them (views come every 50–100 ms).
    assert!(mine["gps-stale"].raised == 4.0 && mine["gps-stale"].cleared.is_none());
    assert_eq!(mine["beam-blocked"].raised, 4.0);
    // Healthy again: still raised within the hold, cleared after it.
    feed(&mut st, 4.0, 5.5, "measured", 50.0, "up", 0);
    assert!(kinds(&mut st, 5.5, Some(1)).contains(&"gps-stale"), "held for {} s", cfg.alert_hold);
    feed(&mut st, 5.5, 7.5, "measured", 50.0, "up", 0);
    let v = st.view(7.5);
    assert!(v.alerts.iter().all(|a| a.sysid != Some(1)), "{:?}", v.alerts);
    let cleared: Vec<_> = v.alerts_cleared.iter().map(|a| (a.kind, a.cleared.unwrap())).collect();
    assert!(cleared.iter().any(|(k, t)| *k == "gps-stale" && *t > 6.0 && *t <= 7.5), "{cleared:?}");
    // Deadline misses growing: a GS alert; the link lost, then the beam gone.
    feed(&mut st, 7.5, 9.5, "measured", 50.0, "lost", 3);
    let now = 9.5;
    assert!(kinds(&mut st, now, None).contains(&"deadline-miss"));
    assert!(kinds(&mut st, now, Some(1)).contains(&"link-lost"));
    assert!(kinds(&mut st, now + cfg.stale_after + 0.1, Some(1)).contains(&"no-beam"));
    // No status line for status_stale_after: the GS itself has no data.
    assert!(kinds(&mut st, now + cfg.status_stale_after + 0.1, None).contains(&"gs-no-data"));
    // A fleet source's site change is a handover.
    let mut st = MonitorState::new(cfg);
    let line = |k: u64, site: &str| {
        let mut v = serde_json::to_value(Line::Beam(beam(2, k, 0, "measured", 50.0))).unwrap();
        v["site"] = site.into();
        v.to_string()
    };
    st.ingest_text(0.0, &line(1, "north"));
    st.ingest_text(0.1, &line(2, "north"));
    assert!(kinds(&mut st, 0.1, Some(2)).is_empty());
    st.ingest_text(0.2, &line(3, "south"));
    let v = st.view(0.2);
    assert_eq!(v.vehicles[0].site.as_deref(), Some("south"));
    let h = v.alerts.iter().find(|a| a.kind == "handover").expect("handover alert");
    assert_eq!((h.sysid, h.detail.as_str()), (Some(2), "north → south"));
}

/// One browser test at a time: the latency test measures the dashboard, not
/// two Chromiums and a GS sharing the cores.
static BROWSER: Mutex<()> = Mutex::new(());

/// Published beam lines seen by a subscriber, live: (receive time, sysid, k, gain_achieved, pilots).
type Seen = Arc<Mutex<Vec<(Instant, u8, u64, Option<f64>, u32)>>>;

fn subscribe(stop: Arc<AtomicBool>) -> (std::net::SocketAddr, Seen, std::thread::JoinHandle<()>) {
    let sock = UdpSocket::bind("127.0.0.1:0").unwrap();
    let addr = sock.local_addr().unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(100))).unwrap();
    let seen: Seen = Arc::default();
    let out = seen.clone();
    let join = std::thread::spawn(move || {
        let mut buf = vec![0u8; 65_536];
        while !stop.load(Ordering::Relaxed) {
            if let Ok((n, _)) = sock.recv_from(&mut buf) {
                for l in String::from_utf8_lossy(&buf[..n]).lines() {
                    if let Ok(Line::Beam(b)) = Line::parse(l) {
                        out.lock().unwrap().push((Instant::now(), b.sysid, b.k, b.gain_achieved, b.pilots));
                    }
                }
            }
        }
    });
    (addr, seen, join)
}

/// The page's row of a vehicle: {k, gain, pilots} as it shows them, or null.
const ROW: &str = "const r = document.querySelector('tr[data-key=\"%KEY%\"]'); return r && r.dataset.k ? {k: +r.dataset.k, gain: r.dataset.gain, pilots: +r.dataset.pilots} : null;";
const ACTIVE: &str = "return [...document.querySelectorAll('#alerts li[data-who=\"%KEY%\"][data-active=\"true\"]')].map(l => l.dataset.kind);";

#[test]
fn dashboard_in_chromium_follows_a_live_gs() {
    let Some((chrome, driver)) = chromium() else { return };
    let _one = BROWSER.lock().unwrap_or_else(|e| e.into_inner());
    let mon = WebMonitor::start(&[]);
    let stop = Arc::new(AtomicBool::new(false));
    let (sub, seen, sub_join) = subscribe(stop.clone());
    let mut opts = gs_options(vec![mon.listen, sub], None, 11);
    opts.block_detail_hz = 5.0;
    // A scheme that spends pilots every block (flank-track carries most), for the heat map.
    opts.scheme = "gpr-hybrid".into();
    let gs = Gs::start(opts);
    let v42 = Vehicle::fly(42, gs.site, gs.mavlink, gs.truth, 1);
    let v43 = Vehicle::fly(43, gs.site, gs.mavlink, gs.truth, 2);
    let browser = Browser::start(&chrome, &driver, 1600, 1000);
    browser.goto(&mon.url);
    for key in ["42/1", "43/1"] {
        browser.wait_for(&format!("vehicle {key} on the page"), &ROW.replace("%KEY%", key), Duration::from_secs(30));
    }

    // The values shown are a published line's, and no older than the newest
    // line published one update (50 ms snapshot + frame + WebDriver) before.
    let margin = Duration::from_millis(250);
    std::thread::sleep(Duration::from_secs(1));
    let mut lags = Vec::new();
    for _ in 0..15 {
        let t_read = Instant::now();
        let shown = browser.eval(&ROW.replace("%KEY%", "42/1"));
        let k = shown["k"].as_u64().expect("k shown");
        let gain: f64 = shown["gain"].as_str().and_then(|g| g.parse().ok()).expect("gain shown");
        let lines = seen.lock().unwrap().clone();
        // The latest line with that k (a re-admitted vehicle starts again at k = 1).
        let line = lines.iter().rev().find(|l| l.1 == 42 && l.2 == k).unwrap_or_else(|| panic!("block {k} of 42/1 shown but not published"));
        assert!((line.3.expect("gain_achieved") - gain).abs() < 1e-12, "shown gain {gain} != published {:?}", line.3);
        assert_eq!(line.4 as u64, shown["pilots"].as_u64().unwrap());
        let newest_before = lines.iter().filter(|l| l.1 == 42 && l.0 + margin <= t_read).map(|l| l.2).max().unwrap_or(0);
        assert!(k >= newest_before, "page shows block {k}, but block {newest_before} was published {margin:?} before the read");
        let newest = lines.iter().filter(|l| l.1 == 42 && l.0 <= t_read).map(|l| l.2).max().unwrap_or(k);
        lags.push(newest.saturating_sub(k));
        std::thread::sleep(Duration::from_millis(200));
    }
    eprintln!("values: 15 reads matched published lines; blocks behind the newest published at the read: {lags:?}");

    // Block detail lines (5 Hz): the heat map of 42/1's pilots.
    let t0 = Instant::now();
    let pilots = loop {
        let n = browser.eval("const v = window.uavbeam.view.vehicles.find(v => v.sysid === 42); return v && v.block && v.block.beams.length && document.getElementById('heat-caption').textContent.includes('pilots') ? v.block.beams.length : 0;");
        if n.as_u64().unwrap_or(0) > 0 {
            break n;
        }
        let (_, v) = mon.get_json("/api/vehicles/42/1");
        assert!(t0.elapsed() < Duration::from_secs(20), "no heat map: pilots {} block {}", v["vehicle"]["data"]["pilots"], v["vehicle"]["block"]);
        std::thread::sleep(Duration::from_millis(200));
    };
    eprintln!("heat map: {pilots} pilots of a block of 42/1");

    // The API beside the page.
    let (code, all) = mon.get_json("/api/vehicles");
    assert_eq!(code, 200);
    let ids: Vec<u64> = all["vehicles"].as_array().unwrap().iter().map(|v| v["sysid"].as_u64().unwrap()).collect();
    assert!(ids.contains(&42) && ids.contains(&43), "{ids:?}");
    let (code, one) = mon.get_json("/api/vehicles/42/1");
    assert_eq!(code, 200);
    assert!(one["history"].as_array().unwrap().len() > 10 && one["vehicle"]["data"]["k"].as_u64().is_some(), "{one}");
    assert_eq!(mon.get_json("/api/vehicles/99/1").0, 404);
    let (_, health) = mon.get_json("/api/health");
    assert!(health["gs"]["status"]["uptime_s"].as_f64().unwrap() > 0.0 && health["web"]["clients"].as_u64() == Some(1), "{health}");
    assert!(health["gs"]["array"]["fov_deg"].as_f64().is_some(), "{health}");

    // Vehicle 43's telemetry stops: an alert on the page; it resumes: cleared.
    let t0 = Instant::now();
    v43.land();
    let raised = browser.wait_for(
        "an alert for 43/1",
        &format!("{} return k.filter(x => x === 'link-lost' || x === 'no-beam');", ACTIVE.replace("%KEY%", "43/1").replace("return ", "const k = ")),
        Duration::from_secs(20),
    );
    let raised_after = t0.elapsed();
    assert!(browser.eval(&ACTIVE.replace("%KEY%", "42/1")).as_array().unwrap().iter().all(|k| k != "link-lost" && k != "no-beam"), "42 still flying");
    let banner = browser.eval("return document.getElementById('banner').textContent;");
    assert!(banner.as_str().unwrap().contains("43/1"), "the banner names it: {banner}");
    std::thread::sleep(Duration::from_secs(3));
    let t1 = Instant::now();
    let v43 = Vehicle::fly(43, gs.site, gs.mavlink, gs.truth, 3);
    browser.wait_for(
        "43/1's alert cleared",
        &format!(
            "{} const row = document.querySelector('tr[data-key=\"43/1\"]'); const cleared = document.querySelector('#alerts li[data-who=\"43/1\"][data-active=\"false\"]'); return row && row.dataset.k && cleared && !k.some(x => x === 'link-lost' || x === 'no-beam');",
            ACTIVE.replace("%KEY%", "43/1").replace("return ", "const k = ")
        ),
        Duration::from_secs(30),
    );
    eprintln!("alert {raised} raised {:.1} s after 43/1's telemetry stopped; cleared {:.1} s after it resumed", raised_after.as_secs_f64(), t1.elapsed().as_secs_f64());

    // The screenshot (docs/img/dashboard.png is one of these).
    std::thread::sleep(Duration::from_secs(4));
    let png = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("dashboard.png");
    browser.screenshot(&png);
    eprintln!("screenshot: {}", png.display());
    let errors = browser.eval("return window.uavbeam.snapshots;");
    assert!(errors.as_u64().unwrap() > 100, "snapshots received: {errors}");
    drop(browser);
    v42.land();
    v43.land();
    gs.stop();
    stop.store(true, Ordering::Relaxed);
    sub_join.join().unwrap();
}

/// Open a WebSocket by hand and never read from it.
fn stalled_client(url: &str) -> TcpStream {
    let hostport = url.trim_start_matches("http://").trim_end_matches('/');
    let mut s = TcpStream::connect(hostport).expect("connect");
    write!(s, "GET /ws HTTP/1.1\r\nHost: {hostport}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n").unwrap();
    let mut head = [0u8; 12];
    s.read_exact(&mut head).expect("handshake answer");
    assert!(head.starts_with(b"HTTP/1.1 101"), "{:?}", String::from_utf8_lossy(&head));
    s
}

#[test]
fn dashboard_keeps_up_with_40_vehicles_at_10_hz() {
    let Some((chrome, driver)) = chromium() else { return };
    let _one = BROWSER.lock().unwrap_or_else(|e| e.into_inner());
    let mon = WebMonitor::start(&[]);
    let tx = UdpSocket::bind("127.0.0.1:0").unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    // 40 vehicles, each a beam line every 100 ms (spread over the period),
    // and a status line a second: what a GS publishes at T_p = 100 ms.
    let publisher = {
        let (stop, target) = (stop.clone(), mon.listen);
        std::thread::spawn(move || {
            let start = Instant::now();
            let ids: Vec<(u8, &str)> = (1..=40).map(|s| (s, "up")).collect();
            let mut k = 0u64;
            let mut sent = 0u64;
            while !stop.load(Ordering::Relaxed) {
                k += 1;
                let period_start = start + Duration::from_millis(100) * k as u32;
                for s in 1..=40u8 {
                    let at = period_start + Duration::from_micros(2500) * u32::from(s - 1);
                    if let Some(d) = at.checked_duration_since(Instant::now()) {
                        std::thread::sleep(d);
                    }
                    let line = serde_json::to_string(&Line::Beam(beam(s, k, unix_us(), "measured", 40.0))).unwrap();
                    tx.send_to(format!("{line}\n").as_bytes(), target).unwrap();
                    sent += 1;
                }
                if k.is_multiple_of(10) {
                    let line = serde_json::to_string(&Line::Status(status(start.elapsed().as_secs_f64(), &ids, 0))).unwrap();
                    tx.send_to(format!("{line}\n").as_bytes(), target).unwrap();
                }
            }
            sent
        })
    };
    let browser = Browser::start(&chrome, &driver, 1600, 1000);
    browser.goto(&mon.url);
    browser.wait_for("40 vehicles on the page", "return document.querySelectorAll('#vtable tbody tr').length === 40 && document.querySelectorAll('#vtable tbody tr.stale').length === 0;", Duration::from_secs(30));
    // A second client that stops reading: disconnected after the stall
    // timeout, while the browser keeps its pace.
    let stalled = stalled_client(&mon.url);
    std::thread::sleep(Duration::from_secs(2));
    browser.eval("window.uavbeam.latency = []; return 0;");
    let measure = Duration::from_secs(15);
    std::thread::sleep(measure);
    let lat: Vec<f64> = serde_json::from_value(browser.eval("return window.uavbeam.latency;")).unwrap();
    let mut render: Vec<f64> = serde_json::from_value(browser.eval("return window.uavbeam.renderMs;")).unwrap();
    render.sort_by(f64::total_cmp);
    eprintln!("render per snapshot: p50 {:.1} ms, p99 {:.1} ms ({} frames)", render[render.len() / 2], render[render.len() * 99 / 100], render.len());
    let png = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("dashboard-40.png");
    browser.screenshot(&png);
    // Wait out the stall timeout (5 s) with margin for the socket buffers to fill.
    let t0 = Instant::now();
    let mut health = Value::Null;
    while t0.elapsed() < Duration::from_secs(40) {
        health = mon.get_json("/api/health").1;
        if health["web"]["stalled_disconnects"].as_u64().unwrap_or(0) >= 1 {
            break;
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    stop.store(true, Ordering::Relaxed);
    let sent = publisher.join().unwrap();
    drop(stalled);
    let mut sorted = lat.clone();
    sorted.sort_by(f64::total_cmp);
    let q = |p: f64| sorted[((sorted.len() - 1) as f64 * p).round() as usize];
    assert!(sorted.len() > 40 * 10 * 5, "only {} updates seen in {measure:?}", sorted.len());
    eprintln!(
        "40 vehicles at 10 Hz ({sent} lines sent): {} row updates in {:?}; browser update latency (block t_us → next frame after the DOM update): p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms; screenshot {}",
        sorted.len(),
        measure,
        q(0.5),
        q(0.99),
        sorted[sorted.len() - 1],
        png.display()
    );
    assert!(q(0.99) < 200.0, "p99 latency {:.1} ms", q(0.99));
    assert!(health["web"]["stalled_disconnects"].as_u64().unwrap_or(0) >= 1, "the stalled client was not disconnected: {health}");
    let log = mon.stderr.lock().unwrap().join("\n");
    assert!(log.contains("took no snapshot for 5.0 s: disconnected"), "no log line for the stalled client:\n{log}");
    eprintln!("stalled client: disconnected after {:.1} s of the wait; web counters {}", t0.elapsed().as_secs_f64(), health["web"]);
}
