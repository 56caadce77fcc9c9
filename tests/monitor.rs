//! `uavbeam monitor`: the pure state, the TUI rendered into test buffers (80×24 and wider: every line fits, columns by priority), the documented JSON lines shown, and `--plain` following a live in-process ground station (through a GS restart).
mod support;

use support::operator::{collect_lines, gs_options, Gs, Vehicle};
use ratatui::backend::TestBackend;
use ratatui::Terminal;
use std::collections::BTreeMap;
use std::io::Write;
use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use uavbeam_monitor::plain::{self, fields};
use uavbeam_monitor::state::{MonitorConfig, MonitorState};
use uavbeam_monitor::{run_plain, tui};
use uavbeam_station::publish::{BeamCommand, Line, LinkLine, Rates, StatusLine, VehicleLine, SCHEMA_VERSION};

fn beam(sysid: u8, k: u64, gain: f64) -> BeamCommand {
    BeamCommand {
        schema: SCHEMA_VERSION,
        t_us: 1_700_000_000_000_000 + k * 10_000,
        sysid,
        compid: 1,
        k,
        scheme: "gpr-hybrid".into(),
        u: 0.1504,
        v: -0.0868,
        az_array_deg: 30.0,
        el_array_deg: 80.0,
        bearing_deg: 26.57,
        elevation_deg: 82.7,
        phase_codes: vec![0; 64],
        pilots: 292,
        iterations: 3,
        gain_pred: Some(0.97),
        se_pred: Some(11.2),
        estimate: Some("measured".into()),
        rounds: None,
        overhead: None,
        se_eff_pred: None,
        se_eff_achieved: None,
        gps_age_ms: Some(20.0),
        enu_m: [10.0, 20.0, 175.0],
        lat_deg: -35.36,
        lon_deg: 149.16,
        alt_m: 784.0,
        gain_achieved: Some(gain),
        se_achieved: Some(11.0),
        compute_us: None,
        pred_enu_m: None,
        share: None,
        throughput: None,
        site: None,
    }
}

/// The link name the status lines report.
const LINK: &str = "udpin:0.0.0.0:14550";

fn status(uptime: f64, vehicles: &[(u8, &str)]) -> StatusLine {
    let mut rejections: BTreeMap<String, u64> = uavbeam_station::link::RejectReason::ALL.iter().map(|r| (r.as_str().to_string(), 0)).collect();
    rejections.insert("bad_crc".into(), 2);
    StatusLine {
        schema: SCHEMA_VERSION,
        t_us: 1,
        uptime_s: uptime,
        rates: Rates { datagrams_per_s: 70.0, frames_per_s: 71.0, position_per_s: 20.0, attitude_per_s: 50.0, rejected_per_s: 0.0, blocks_per_s: 100.0, pilots_per_s: 100.0, pilot_airtime: 0.0009 },
        rejections,
        deadline_misses: 3,
        vehicles: vehicles
            .iter()
            .map(|(s, l)| VehicleLine {
                sysid: *s,
                compid: 1,
                addr: "127.0.0.1:1".into(),
                link: l.to_string(),
                silent_ms: 12,
                streams_confirmed: 2,
                frontend: None,
                clock: "ok".into(),
                rejecting_ms: 0,
                rejecting_reason: None,
                via: LINK.into(),
                seq_lost: 37 + u64::from(*s),
                loss: 0.125 * f64::from(*s),
                position_per_s: 19.5,
                attitude_per_s: 48.3,
                flight_time_s: None,
                ..Default::default()
            })
            .collect(),
        publish_errors: 0,
        vehicles_refused: 0,
        vehicles_waiting: 0,
        frontend: Default::default(),
        links: vec![LinkLine { name: LINK.into(), kind: "udp".into(), state: "up".into(), peers: 2, frames_in: 4210, frames_out: 61, bytes_in: 221_043, errors: 1, seq_lost: 79, loss: 0.0433, ..Default::default() }],
        ..Default::default()
    }
}

/// Two vehicles fed for 3 s at 100 Hz, then vehicle 2 goes quiet.
fn two_vehicle_state() -> MonitorState {
    let mut st = MonitorState::new(MonitorConfig::default());
    for i in 0..300u64 {
        let t = i as f64 * 0.01;
        st.ingest(t, Line::Beam(beam(1, i + 1, 0.95)));
        if t < 1.0 {
            st.ingest(t, Line::Beam(beam(2, i + 1, 0.5)));
        }
        if i % 100 == 0 {
            st.ingest(t, Line::Status(status(60.0 + t, &[(1, "up"), (2, "lost")])));
        }
    }
    st
}

#[test]
fn state_rates_staleness_and_restarts() {
    let mut st = two_vehicle_state();
    let v = st.view(3.0);
    assert_eq!(v.vehicles.len(), 2);
    let a = v.vehicles[0].data.as_ref().expect("vehicle 1 live");
    assert_eq!((a.command.k, a.command.scheme.as_str(), a.command.gain_achieved), (300, "gpr-hybrid", Some(0.95)));
    assert!((a.beam_commands_per_s - 100.0).abs() <= 1.0, "{}", a.beam_commands_per_s);
    // Position from the beam command: range is |enu_m| = √(10² + 20² + 175²).
    assert!((a.range_m - 31_125f64.sqrt()).abs() < 1e-9 && a.command.alt_m == 784.0 && a.command.lat_deg == -35.36);
    // Link numbers from the status line.
    let v1 = &v.vehicles[0];
    assert_eq!((v1.via.as_deref(), v1.seq_lost, v1.loss, v1.position_per_s, v1.attitude_per_s), (Some(LINK), Some(38), Some(0.125), Some(19.5), Some(48.3)));
    assert!((a.gain_mean_1s.unwrap() - 0.95).abs() < 1e-12);
    // Vehicle 2's last line was 2.01 s ago: no data, not its old numbers.
    assert!(v.vehicles[1].data.is_none());
    assert_eq!(v.vehicles[1].link.as_deref(), Some("lost"));
    let gs = v.gs.status.as_ref().expect("status live");
    assert_eq!(gs.rejections, vec![("bad_crc".to_string(), 2)]);
    // The gain history covers the plot window only.
    assert!(v.vehicles[0].gain_history.iter().all(|(dt, _)| *dt <= 0.0 && *dt >= -10.0));
    // No status for > 3 s: the GS header says no data, links unknown.
    let v = st.view(6.5);
    assert!(v.gs.status.is_none() && v.vehicles.iter().all(|x| x.data.is_none() && x.link.is_none()));
    // A GS restart: uptime goes back, block index restarts.
    st.ingest(7.0, Line::Status(status(0.9, &[(1, "up")])));
    st.ingest(7.0, Line::Beam(beam(1, 1, 0.9)));
    let v = st.view(7.0);
    assert_eq!(v.gs.restarts, 1);
    assert_eq!(v.vehicles[0].track_restarts, 1);
    assert_eq!(v.vehicles[0].gain_history, vec![(0.0, 0.9)]);
    // Garbage is counted, not fatal; optional newer fields are shown.
    st.ingest_text(7.1, "not json\n");
    let mut with_compute = serde_json::to_value(Line::Beam(beam(1, 2, 0.9))).unwrap();
    with_compute["compute_us"] = serde_json::json!(1234.0);
    st.ingest_text(7.1, &with_compute.to_string());
    let v = st.view(7.1);
    assert_eq!(v.gs.bad_lines, 1);
    assert_eq!(v.vehicles[0].data.as_ref().unwrap().command.compute_us, Some(1234.0));
    let text = plain::render(&v);
    assert!(text.contains("compute_us=1234") && text.contains("restarts=1"), "{text}");
}

/// The screen of `view` drawn at `w`×`h`, one string per row.
fn screen(view: &uavbeam_monitor::state::MonitorView, w: u16, h: u16) -> Vec<String> {
    let mut term = Terminal::new(TestBackend::new(w, h)).unwrap();
    term.draw(|f| tui::draw(f, view, "udp:127.0.0.1:9000")).unwrap();
    let buf = term.backend().buffer();
    (0..h).map(|y| (0..w).map(|x| buf[(x, y)].symbol().to_string()).collect::<String>()).collect()
}

/// The words between a row's borders (the box-drawing characters dropped).
fn words(row: &str) -> Vec<String> {
    row.split(|c: char| c.is_whitespace() || ('\u{2500}'..='\u{257f}').contains(&c)).filter(|w| !w.is_empty()).map(str::to_string).collect()
}

/// Every row of a `w`×`h` screen of the two-vehicle state fits: boxes keep
/// both borders, the table header holds only whole column names with the
/// priority ones among them, vehicle 1's row only whole values (computed
/// here from the lines fed in, not by the monitor), vehicle 2's says "no
/// data", the link row and the header's rates are whole. Returns the headers
/// shown and the screen.
fn check_screen(w: u16, h: u16) -> (Vec<String>, String) {
    let mut st = two_vehicle_state();
    let view = st.view(3.0);
    let rows = screen(&view, w, h);
    let text = rows.join("\n");
    eprintln!("{w}×{h}:\n{text}");
    let find = |needle: &str| rows.iter().position(|r| r.contains(needle)).unwrap_or_else(|| panic!("{needle:?} not on the {w}×{h} screen:\n{text}"));
    for (y, r) in rows.iter().enumerate().take(h as usize - 1) {
        let (first, last) = (r.chars().next().unwrap(), r.chars().last().unwrap());
        assert!("┌│└".contains(first) && "┐│┘".contains(last), "row {y} lost a border:\n{text}");
    }
    assert!(rows[0].contains("uavbeam monitor") && rows[0].contains("udp:127.0.0.1:9000"));
    find("GS up");
    let rates = &rows[find("position 20.0/s")];
    let rates = rates.trim_matches(|c: char| c == '│' || c.is_whitespace());
    assert!(rates.ends_with("/s") || rates.ends_with(" %"), "rates line cut: {rates:?}");

    // The table header: whole column names only, the priority ones present.
    let vocabulary: Vec<String> = tui::vehicle_columns().iter().flat_map(|c| c.header.split(' ').map(str::to_string).collect::<Vec<_>>()).collect();
    let header_y = find("G ach");
    let header = words(&rows[header_y]);
    for word in &header {
        assert!(vocabulary.contains(word), "{word:?} is not a whole column name: {:?}", rows[header_y]);
    }
    let header_line = rows[header_y].clone();
    for name in ["vehicle", "link", "loss %", "pos/s", "att/s", "range m", "alt m", "brg°", "elev°", "G pred", "G ach"] {
        assert!(header_line.contains(name), "{w}×{h}: priority column {name:?} missing: {header_line}");
    }

    // Vehicle 1: every word a whole value of one of its columns.
    let range = format!("{:.0}", (10f64 * 10.0 + 20.0 * 20.0 + 175.0 * 175.0).sqrt());
    let expected: Vec<String> = [
        "1/1", "up", LINK, "12.5", "19.5", "48.3", range.as_str(), "784", "26.6", "82.7", "0.9700", "0.9500", "gpr-hybrid", "292", "-", "11.20", "11.00", "-35.360000",
        "149.160000", "175", "30.0", "80.0", "+0.1504", "-0.0868", "measured", "3", "20", "100",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let r1 = find("│1/1 ");
    let r2 = find("│2/1 ");
    assert!(header_y < r1 && r1 < r2);
    for word in words(&rows[r1]) {
        assert!(expected.contains(&word), "{w}×{h}: {word:?} in vehicle 1's row is not a whole value: {}", rows[r1]);
    }
    for cell in [range.as_str(), "784", "26.6", "82.7", "0.9700", "0.9500", "12.5", "19.5", "48.3"] {
        assert!(words(&rows[r1]).iter().any(|x| x == cell), "{w}×{h}: vehicle 1's row lacks {cell:?}: {}", rows[r1]);
    }
    // Vehicle 2: link numbers still (from the status line), no stale beam numbers.
    assert!(rows[r2].contains("lost") && rows[r2].contains("no data") && rows[r2].contains("25.0") && !rows[r2].contains("0.5000"), "{}", rows[r2]);

    // The links panel: the link's row whole (loss 4.33 % → 4.3, 79 lost).
    let l = find(&format!("│{LINK} "));
    let lw = words(&rows[l]);
    for cell in [LINK, "up", "4.3", "79"] {
        assert!(lw.iter().any(|x| x == cell), "link row lacks {cell:?}: {}", rows[l]);
    }
    for word in &lw {
        assert!([LINK, "udp", "up", "2", "4.3", "79", "4210", "61", "221043", "1"].contains(&word.as_str()), "{word:?} in the link row is not a whole value: {}", rows[l]);
    }
    find("bad_crc");
    find("gain, last 10 s");
    // The footer says which frame the angles are in.
    assert!(rows[h as usize - 1].contains(tui::SITE_FRAME_NOTE), "{}", rows[h as usize - 1]);
    (header.clone(), text)
}

#[test]
fn tui_fits_80x24_and_shows_more_columns_when_wider() {
    let (narrow, _) = check_screen(80, 24);
    let (wide, text) = check_screen(160, 40);
    assert!(wide.len() > narrow.len(), "{narrow:?} vs {wide:?}");
    for name in ["scheme", "lat°", "lon°", "az°", "el°", "arr", "via", "pilots"] {
        assert!(wide.iter().any(|h| h == name), "160 columns: {name:?} missing from {wide:?}");
    }
    assert!(text.contains(tui::ARRAY_FRAME_NOTE), "the array-frame columns shown, their note too");
    // At 80 the array-frame columns are not there, and neither is their note.
    let mut st = two_vehicle_state();
    let narrow_text = screen(&st.view(3.0), 80, 24).join("\n");
    assert!(!narrow.iter().any(|h| h == "arr") && !narrow_text.contains(tui::ARRAY_FRAME_NOTE));
    // Nothing received yet: the header says so.
    let mut empty = MonitorState::new(MonitorConfig::default());
    let text = screen(&empty.view(0.0), 80, 24).join("");
    assert!(text.contains("GS: no data") && text.contains("vehicles (0)"));
}

#[test]
fn the_documented_lines_are_shown_with_position_loss_and_rates() {
    // The examples of docs/beam-command.md, as a GS would send them.
    let doc = include_str!("../docs/beam-command.md");
    let blocks: Vec<&str> = doc.split("```json").skip(1).filter_map(|b| b.split("```").next()).map(str::trim).collect();
    // A beam, a status and (schema 4) a block detail example.
    assert_eq!(blocks.len(), 3);
    let mut st = MonitorState::new(MonitorConfig::default());
    for i in 0..10 {
        st.ingest_text(0.1 * f64::from(i), &format!("{}\n{}\n", blocks[0], blocks[1]));
    }
    let view = st.view(1.0);
    assert_eq!(view.gs.bad_lines, 0);
    let text = plain::render(&view);
    eprintln!("{text}");
    let lines: Vec<&str> = text.lines().collect();
    let gs = fields(lines[0]);
    assert_eq!((gs["gs"].as_str(), gs["pilots_per_s"].as_str(), gs["links"].as_str()), ("up", "100.0", "1"));
    let v = fields(lines[1]);
    // range = |enu_m| of the example, [10, 20, 175].
    for (k, want) in [
        ("vehicle", "1/1"),
        ("via", "udpin:0.0.0.0:14550"),
        ("seq_lost", "3"),
        ("loss", "0.0400"),
        ("position_per_s", "20.0"),
        ("attitude_per_s", "48.0"),
        ("range_m", &format!("{:.1}", 31_125f64.sqrt())),
        ("alt_m", "784.0"),
        ("lat_deg", "-35.3600000"),
        ("lon_deg", "149.1600000"),
        ("enu_m", "10.0,20.0,175.0"),
        ("az_array_deg", "30.00"),
        ("bearing_deg", "26.57"),
        ("beam_commands_per_s", "10.0"),
    ] {
        assert_eq!(v.get(k).map(String::as_str), Some(want), "{k} in {}", lines[1]);
    }
    let l = fields(lines[2]);
    for (k, want) in [("link_name", "udpin:0.0.0.0:14550"), ("kind", "udpin"), ("state", "up"), ("peers", "1"), ("frames_in", "4210"), ("frames_out", "61"), ("bytes_in", "221043"), ("errors", "0"), ("seq_lost", "3"), ("loss", "0.0400")] {
        assert_eq!(l.get(k).map(String::as_str), Some(want), "{k} in {}", lines[2]);
    }
    // The terminal view at 80×24 shows the same numbers.
    let rows = screen(&view, 80, 24);
    let row = rows.iter().find(|r| r.contains("│1/1 ")).unwrap_or_else(|| panic!("{}", rows.join("\n")));
    for cell in ["176", "784", "26.6", "82.7", "4.0", "20.0", "48.0", "0.9700", "0.9500"] {
        assert!(words(row).iter().any(|w| w == cell), "{cell:?} not in {row}");
    }
    // A schema-2 GS's `beams_per_s` was pilots per second: shown as pilots.
    let old = blocks[1].replace(&format!("\"schema\":{SCHEMA_VERSION}"), "\"schema\":2").replace("pilots_per_s\":100.0", "beams_per_s\":37.0");
    st.ingest_text(1.0, &old);
    let gs = fields(plain::render(&st.view(1.0)).lines().next().unwrap());
    assert_eq!(gs["pilots_per_s"], "37.0");
    assert!(screen(&st.view(1.0), 80, 24).iter().any(|r| r.contains("pilots 37/s")));
}

/// A `Write` into shared memory.
#[derive(Clone, Default)]
struct Shared(Arc<Mutex<Vec<u8>>>);
impl Write for Shared {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn plain_monitor_follows_a_live_gs_through_a_restart() {
    let mon = UdpSocket::bind("127.0.0.1:0").unwrap();
    let mon_addr = mon.local_addr().unwrap();
    let sub = UdpSocket::bind("127.0.0.1:0").unwrap();
    let sub_addr = sub.local_addr().unwrap();
    let stop = Arc::new(AtomicBool::new(false));
    let collected = collect_lines(sub, stop.clone());
    let out = Shared::default();
    let monitor = {
        let (stop, mut out) = (stop.clone(), out.clone());
        std::thread::spawn(move || run_plain(&mon, &mut out, MonitorConfig::default(), Duration::from_millis(500), None, &stop))
    };

    let flight = |seed: u64, secs: u64| {
        let gs = Gs::start(gs_options(vec![mon_addr, sub_addr], None, seed));
        let v = Vehicle::fly(42, gs.site, gs.mavlink, gs.truth, seed);
        std::thread::sleep(Duration::from_secs(secs));
        v.land();
        gs.stop()
    };
    let s1 = flight(7, 5);
    std::thread::sleep(Duration::from_millis(3500));
    let s2 = flight(8, 4);
    std::thread::sleep(Duration::from_millis(700));
    stop.store(true, Ordering::Relaxed);
    monitor.join().unwrap().expect("monitor ran");
    let published = collected.join().unwrap();
    eprintln!("GS runs: {} and {} blocks", s1.vehicles.iter().map(|v| v.block.blocks).sum::<u64>(), s2.vehicles.iter().map(|v| v.block.blocks).sum::<u64>());

    // What the GS published: gain_achieved per block index.
    let mut gains: BTreeMap<u64, Vec<f64>> = BTreeMap::new();
    for (_, l) in &published {
        if let Ok(Line::Beam(b)) = Line::parse(l) {
            gains.entry(b.k).or_default().extend(b.gain_achieved);
        }
    }
    assert!(gains.len() > 200, "only {} beam lines published", gains.len());

    let text = String::from_utf8(out.0.lock().unwrap().clone()).unwrap();
    eprintln!("{text}");
    let lines: Vec<&str> = text.lines().collect();
    let (mut live_blocks, mut matched, mut no_data_seen, mut restarts) = (0, 0, false, 0u64);
    let mut after_gap_live = false;
    for (i, l) in lines.iter().enumerate() {
        let f = fields(l);
        if l.starts_with("t=") {
            restarts = restarts.max(f["restarts"].parse().unwrap());
            if f.get("gs").map(String::as_str) == Some("no-data") && f["vehicles"] == "1" && f["live"] == "0" {
                // The vehicle row says no data, not stale numbers.
                assert!(lines[i + 1].contains("vehicle=42/1") && lines[i + 1].contains("no-data") && !lines[i + 1].contains("gain="), "{}", lines[i + 1]);
                no_data_seen = true;
            }
            if f.get("gs").map(String::as_str) == Some("up") && f["live"] == "1" {
                let v = fields(lines[i + 1]);
                assert_eq!(f["vehicles"], "1", "{l}");
                assert_eq!(v["vehicle"], "42/1");
                assert_eq!(v["scheme"], "flank-track");
                // Rates: blocks per second (monitor-side) and MAVLink from status.
                let num = |m: &BTreeMap<String, String>, k: &str| m[k].parse::<f64>().unwrap_or_else(|_| panic!("{k} in {m:?}"));
                let first_second = num(&f, "uptime_s") < 2.5;
                if !first_second {
                    assert_eq!(v["link"], "up", "{}", lines[i + 1]);
                    let (pos, att) = (num(&f, "position_per_s"), num(&f, "attitude_per_s"));
                    assert!((12.0..=28.0).contains(&pos), "position rate {pos}: {l}");
                    assert!((30.0..=65.0).contains(&att), "attitude rate {att}: {l}");
                    let bps = num(&v, "beam_commands_per_s");
                    // (Only while lines are arriving: after a GS stops, the
                    // last numbers stay up to --stale-after as the rate decays.)
                    if num(&v, "beam_age_s") < 0.2 {
                        assert!((50.0..=130.0).contains(&bps), "blocks per second {bps}: {}", lines[i + 1]);
                    }
                }
                // The gain shown is the published gain of that block.
                let k: u64 = v["k"].parse().unwrap();
                let shown = num(&v, "gain");
                if gains.get(&k).is_some_and(|g| g.iter().any(|x| (x - shown).abs() <= 5.1e-5)) {
                    matched += 1;
                }
                live_blocks += 1;
                after_gap_live |= no_data_seen;
            }
        }
    }
    assert!(live_blocks >= 8, "{live_blocks} live blocks in the monitor output");
    assert_eq!(matched, live_blocks, "every gain shown matches a published line");
    assert!(no_data_seen, "while the GS was down the monitor showed no data");
    assert!(after_gap_live, "the monitor showed the restarted GS");
    assert!(restarts >= 1, "the restart was counted");
}
