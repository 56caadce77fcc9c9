//! Several sites over a real `nats-server -js`: a UAV flies a corridor of three `uavbeam gs` processes and is handed over without losing the beam; the owner killed, a site cut off from the bus, the server restarted; two sites racing to claim.
//!
//! Each scenario prints what it measured (docs/RELIABILITY.md, docs/BENCHMARKS.md).
mod support;

use std::time::Duration;
use support::sites::{continuity, site_east, Flight, Lines, Nats, Proxy, SiteGs, Tee, TP_US};

/// The scenarios start several GS processes each: one at a time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|p| p.into_inner())
}

fn print_handovers(c: &support::sites::Continuity) {
    for (t, from, to, missing, gain) in &c.handovers {
        println!("  handover at {t}: {from} → {to}, {missing} blocks without a serve, first gain {gain:?}");
    }
}

#[test]
fn corridor_of_three_sites_hands_the_uav_over() {
    let _g = serial();
    let Some(nats) = Nats::start("corridor") else { return };
    let lines = Lines::start();
    let sites: Vec<SiteGs> = ["gs-a", "gs-b", "gs-c"]
        .iter()
        .enumerate()
        .map(|(i, id)| SiteGs::start(id, site_east(600.0 * i as f64), lines.addr, &nats.url(), "corridor"))
        .collect();
    // One radio: only gs-a hears the vehicle; gs-b and gs-c track it from
    // gs-a's relay. Every site's front end gets the truth.
    let truth: Vec<u16> = sites.iter().map(|s| s.truth).collect();
    let flight = Flight::east(sites[0].mavlink, &truth, 150.0, 7);
    // ≈ 42 m/s for 36 s: from 15 m to ≈ 1,500 m east, past gs-c at 1,200 m.
    std::thread::sleep(Duration::from_secs(36));
    flight.land();
    let beams = lines.beams();
    // From the first served block (the sites start tracking together).
    let c = continuity(&beams);
    println!(
        "corridor: {} blocks served, {} double-served pairs, {} missed by a site's own deadline, mean gain {:.6}",
        c.blocks, c.double_served, c.missing_same_site, c.mean_gain
    );
    print_handovers(&c);
    let per_site = |id: &str| beams.iter().filter(|b| b.site == id).count();
    println!("  served by gs-a {}, gs-b {}, gs-c {}", per_site("gs-a"), per_site("gs-b"), per_site("gs-c"));
    for s in &sites {
        let log = s.log_text();
        for l in log.lines().filter(|l| l.contains("handover") || l.contains("claimed") || l.contains("takeover")) {
            println!("  [{}] {}", s.id, l.split_once("Z ").map_or(l, |x| x.1));
        }
    }
    assert!(c.blocks > 2_500, "too few blocks served: {}", c.blocks);
    assert_eq!(c.double_served, 0, "a block served by two sites");
    // The UAV ends at gs-c, having passed gs-a and gs-b.
    assert_eq!(beams.last().map(|b| b.site.as_str()), Some("gs-c"));
    let order: Vec<&str> = c.handovers.iter().map(|h| h.2.as_str()).collect();
    assert!(order.ends_with(&["gs-b", "gs-c"]), "handovers {order:?}");
    for (t, from, to, missing, gain) in &c.handovers {
        assert!(*missing <= 2, "handover {from}→{to} at {t}: {missing} blocks without a serve");
        let g = gain.expect("achieved gain in the first served block");
        assert!(g >= 0.99, "handover {from}→{to}: first block's gain {g} (warm start expected)");
    }
    // Misses of a site's own deadlines (a loaded 2-core machine runs three
    // GS processes, the vehicle and the server): under 1 % of blocks.
    assert!((c.missing_same_site as f64) < 0.01 * c.blocks as f64, "{} blocks missed", c.missing_same_site);
    assert!(c.mean_gain >= 0.999, "mean gain {}", c.mean_gain);
}

/// Two sites 600 m apart that both hear the vehicle (a tee), a slow UAV
/// near the first; `fault` is applied 4 s in, once the first site serves.
fn two_sites(tag: &str, bus: impl Fn(usize, &Nats) -> String, nats: &Nats) -> (Lines, Vec<SiteGs>, Tee, Flight) {
    let lines = Lines::start();
    let sites: Vec<SiteGs> = ["gs-a", "gs-b"].iter().enumerate().map(|(i, id)| SiteGs::start(id, site_east(600.0 * i as f64), lines.addr, &bus(i, nats), tag)).collect();
    let tee = Tee::start(sites.iter().map(|s| std::net::SocketAddr::from(([127, 0, 0, 1], s.mavlink))).collect());
    let truth: Vec<u16> = sites.iter().map(|s| s.truth).collect();
    let flight = Flight::east(tee.port, &truth, 40.0, 11);
    (lines, sites, tee, flight)
}

/// The first block served by `site` after `after_us`, and the last block
/// served by anyone before it.
fn takeover(beams: &[support::sites::Served], site: &str, after_us: u64) -> Option<(u64, u64)> {
    let first = beams.iter().find(|b| b.site == site && b.t_us > after_us)?;
    let before = beams.iter().filter(|b| b.t_us < first.t_us && b.site != site).map(|b| b.t_us).max()?;
    Some((before, first.t_us))
}

fn unix_us() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_micros() as u64)
}

#[test]
fn owner_killed_another_site_serves_within_the_lease() {
    let _g = serial();
    let Some(nats) = Nats::start("kill") else { return };
    let (lines, mut sites, _tee, flight) = two_sites("kill", |_, n| n.url(), &nats);
    std::thread::sleep(Duration::from_secs(4));
    let owner = lines.beams().last().map(|b| b.site.clone()).expect("someone serves");
    let other = if owner == "gs-a" { "gs-b" } else { "gs-a" };
    let killed_at = unix_us();
    let i = sites.iter().position(|s| s.id == owner).expect("owner");
    sites[i].kill();
    std::thread::sleep(Duration::from_secs(3));
    flight.land();
    let beams = lines.beams();
    let c = continuity(&beams);
    let (last, first) = takeover(&beams, other, killed_at.saturating_sub(1_000_000)).expect("takeover");
    let gap_ms = (first - last) as f64 / 1e3;
    let after_kill_ms = first.saturating_sub(killed_at) as f64 / 1e3;
    println!("owner {owner} killed: {other} serves {gap_ms:.0} ms after {owner}'s last block ({after_kill_ms:.0} ms after the SIGKILL); {} double-served pairs", c.double_served);
    print_handovers(&c);
    assert_eq!(c.double_served, 0);
    assert!(after_kill_ms <= 1_000.0, "takeover {after_kill_ms} ms after the kill (lease 500 ms)");
    // And it keeps serving.
    let tail = beams.iter().filter(|b| b.t_us > first).count() as u64;
    let expected = (beams.last().map_or(first, |b| b.t_us) - first) / TP_US;
    assert!(tail as f64 >= 0.95 * expected as f64, "{tail} of {expected} blocks after the takeover");
}

#[test]
fn site_cut_off_from_the_bus_stops_at_its_lease_and_rejoins_cleanly() {
    let _g = serial();
    let Some(nats) = Nats::start("cut") else { return };
    let proxy = Proxy::start(nats.port);
    // gs-a reaches the bus through the proxy.
    let (lines, sites, _tee, flight) = two_sites("cut", |i, n| if i == 0 { proxy.url() } else { n.url() }, &nats);
    lines.wait_served_by("gs-a", Duration::from_secs(10));
    std::thread::sleep(Duration::from_secs(3));
    let owner_before = lines.beams().last().map(|b| b.site.clone()).expect("served");
    let cut_at = unix_us();
    proxy.cut();
    std::thread::sleep(Duration::from_secs(3));
    let restored_at = unix_us();
    proxy.restore();
    std::thread::sleep(Duration::from_secs(5));
    flight.land();
    let beams = lines.beams();
    let c = continuity(&beams);
    println!("bus cut at {cut_at} (owner {owner_before}), restored at {restored_at}: {} double-served pairs", c.double_served);
    print_handovers(&c);
    assert_eq!(owner_before, "gs-a", "the UAV starts at gs-a");
    assert_eq!(c.double_served, 0, "a block served by two sites");
    // gs-a serves no block that ends after its lease could have run out.
    let lease_us = 500_000;
    let a_during = beams.iter().filter(|b| b.site == "gs-a" && b.t_us > cut_at + lease_us && b.t_us < restored_at).count();
    assert_eq!(a_during, 0, "gs-a kept serving after its lease lapsed while cut off");
    let (last, first) = takeover(&beams, "gs-b", cut_at).expect("gs-b takes over");
    println!("  gs-b serves {:.0} ms after gs-a's last block ({:.0} ms after the cut)", (first - last) as f64 / 1e3, first.saturating_sub(cut_at) as f64 / 1e3);
    assert!(first.saturating_sub(cut_at) <= 1_500_000);
    // After the restore every block is served again by one site.
    let after = beams.iter().filter(|b| b.t_us > restored_at + 1_000_000).count() as u64;
    let span = beams.last().map_or(0, |b| b.t_us).saturating_sub(restored_at + 1_000_000) / TP_US;
    assert!(after as f64 >= 0.95 * span as f64, "{after} of {span} blocks served after the rejoin");
    assert!(sites[0].log_text().contains("bus connected"), "gs-a reconnected");
}

#[test]
fn nats_server_restart_resumes_service_without_a_double_serve() {
    let _g = serial();
    let Some(mut nats) = Nats::start("restart") else { return };
    let (lines, _sites, _tee, flight) = two_sites("restart", |_, n| n.url(), &nats);
    lines.wait_served_by("gs-a", Duration::from_secs(10));
    std::thread::sleep(Duration::from_secs(3));
    let down_at = unix_us();
    nats.restart(Duration::from_millis(300));
    let up_at = unix_us();
    std::thread::sleep(Duration::from_secs(5));
    flight.land();
    let beams = lines.beams();
    let c = continuity(&beams);
    let served_in = |a: u64, b: u64| beams.iter().filter(|x| x.t_us >= a && x.t_us < b).count() as u64;
    let gap = beams.windows(2).filter(|w| w[0].t_us >= down_at.saturating_sub(1_000_000)).map(|w| w[1].t_us - w[0].t_us).max().unwrap_or(0);
    println!(
        "nats-server down {:.0} ms: longest gap in service {:.0} ms; {} double-served pairs; served after: {} of {} blocks",
        (up_at - down_at) as f64 / 1e3,
        gap as f64 / 1e3,
        c.double_served,
        served_in(up_at + 2_000_000, up_at + 4_000_000),
        2_000_000 / TP_US
    );
    print_handovers(&c);
    assert_eq!(c.double_served, 0);
    assert!(served_in(up_at + 2_000_000, up_at + 4_000_000) as f64 >= 0.95 * (2_000_000 / TP_US) as f64, "service did not resume");
}

#[test]
fn two_sites_claiming_the_same_record_at_once_exactly_one_wins() {
    let _g = serial();
    let Some(nats) = Nats::start("race") else { return };
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().expect("runtime");
    rt.block_on(async {
        use uavbeam_core::handover::{decide, Action, Candidacy, Candidate, HandoverParams, SharedEstimate};
        use uavbeam_station::bus::owner;
        let p = HandoverParams::default();
        let est = SharedEstimate { t_unix_us: 0, lat_deg: 0.0, lon_deg: 0.0, alt_m: 0.0, vel_ned_mps: [0.0; 3], pos_sigma_m: 1.0, bearing_deg: 0.0, elevation_deg: 45.0, angle_std_deg: None, gain_pred: 1.0 };
        let mut stores = Vec::new();
        for site in ["gs-a", "gs-b"] {
            let c = uavbeam_station::bus::connect(&nats.url(), site).await.expect("connect");
            stores.push(owner::bucket(&async_nats::jetstream::new(c), "race").await.expect("bucket"));
        }
        let (mut first_claims, mut takeovers) = ([0u32; 2], [0u32; 2]);
        for round in 0..40u64 {
            let key = format!("v{round}_1");
            // Both create the record at once.
            let acts: Vec<Action> = ["gs-a", "gs-b"].iter().map(|s| decide(s, 1_000, &Candidate { score_db: Some(10.0), estimate: est }, None, &mut Candidacy::default(), &p)).collect();
            let (a, b) = tokio::join!(owner::write(&stores[0], &key, &acts[0]), owner::write(&stores[1], &key, &acts[1]));
            let won: Vec<bool> = [a, b].iter().map(|w| matches!(w, owner::Written::Ok(_))).collect();
            assert_eq!(won.iter().filter(|w| **w).count(), 1, "round {round}: create {won:?}");
            first_claims[usize::from(won[1])] += 1;
            // The lease lapses: both take over on the same revision at once.
            let entry = stores[0].entry(&key).await.expect("entry").expect("record");
            let rec: uavbeam_core::handover::TrackRecord = serde_json::from_slice(&entry.value).expect("record json");
            let late = rec.lease_until_us + 10 * p.lease_us;
            let acts: Vec<Action> = ["gs-c", "gs-d"].iter().map(|s| decide(s, late, &Candidate { score_db: Some(10.0), estimate: est }, Some((&rec, entry.revision)), &mut Candidacy::default(), &p)).collect();
            assert!(acts.iter().all(|a| matches!(a, Action::Update { .. })));
            let (a, b) = tokio::join!(owner::write(&stores[0], &key, &acts[0]), owner::write(&stores[1], &key, &acts[1]));
            let won: Vec<bool> = [a, b].iter().map(|w| matches!(w, owner::Written::Ok(_))).collect();
            assert_eq!(won.iter().filter(|w| **w).count(), 1, "round {round}: takeover {won:?}");
            takeovers[usize::from(won[1])] += 1;
            let after: uavbeam_core::handover::TrackRecord = serde_json::from_slice(&stores[1].entry(&key).await.expect("entry").expect("record").value).expect("json");
            assert_eq!(after.owner, if won[0] { "gs-c" } else { "gs-d" });
            assert_eq!(after.term, rec.term + 1);
        }
        println!("CAS races: 40 creates won {first_claims:?} (site 0, site 1), 40 takeovers won {takeovers:?}; exactly one winner every time");
    });
}

#[test]
fn monitor_on_the_bus_shows_the_fleet_across_sites() {
    let _g = serial();
    let Some(nats) = Nats::start("monitor") else { return };
    let lines = Lines::start();
    let sites: Vec<SiteGs> = ["gs-a", "gs-b"].iter().enumerate().map(|(i, id)| SiteGs::start(id, site_east(600.0 * i as f64), lines.addr, &nats.url(), "monitor")).collect();
    let truth: Vec<u16> = sites.iter().map(|s| s.truth).collect();
    let flight = Flight::east(sites[0].mavlink, &truth, 150.0, 3);
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_uavbeam"))
        .args(["monitor", "--bus", &nats.url(), "--plain", "--duration", "6"])
        .env("NO_COLOR", "1")
        .output()
        .expect("monitor");
    flight.land();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "monitor failed: {}", String::from_utf8_lossy(&out.stderr));
    let last_block: Vec<&str> = text.split("\nt=").last().unwrap_or("").lines().collect();
    println!("monitor --bus, last block:\n{}", last_block.join("\n"));
    // Both sites listed from their own status lines, the vehicle with its serving site, owner and lease age.
    for s in ["site=gs-a", "site=gs-b"] {
        assert!(last_block.iter().any(|l| l.starts_with(s) && l.contains("live=true") && l.contains("bus=connected")), "{s} missing");
    }
    let v = last_block.iter().find(|l| l.starts_with("vehicle=1/1")).expect("vehicle row");
    let beams = lines.beams();
    let serving = beams.last().map(|b| b.site.clone()).expect("served");
    assert!(v.contains(&format!("site={serving}")) && v.contains(&format!("owner={serving}")), "{v} (serving {serving})");
    let lease: u64 = v.split("lease_age_ms=").nth(1).and_then(|x| x.split_whitespace().next()).and_then(|x| x.parse().ok()).expect("lease age");
    assert!(lease < 500, "lease age {lease} ms");
}

#[test]
fn demo_with_sites_flies_the_corridor_and_refuses_without_a_server() {
    let _g = serial();
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().expect("runtime");
    // No server on this port: a clear refusal, before anything starts.
    let dead = format!("nats://127.0.0.1:{}", support::sites::free_port());
    let o = uavbeam_sim::demo::DemoOptions { live: false, seconds: 5.0, ..Default::default() };
    let err = rt.block_on(uavbeam_sim::sites::run_sites(o, 2, &dead)).expect_err("no server");
    let msg = format!("{err:#}");
    println!("refusal: {msg}");
    assert!(msg.contains("no NATS server answers") && msg.contains("nats-server -js"), "{msg}");
    let Some(nats) = Nats::start("demo") else { return };
    let o = uavbeam_sim::demo::DemoOptions { live: false, seconds: 25.0, gps_sigma: 2.0, ..Default::default() };
    let s = rt.block_on(uavbeam_sim::sites::run_sites(o, 2, &nats.url())).expect("demo");
    print!("{}", uavbeam_sim::sites::summary_table(&s));
    let v = &s.vehicles[0];
    assert!(v.handovers >= 1 && v.double_served == 0 && v.max_handover_gap_blocks <= 2, "{v:?}");
    assert!(s.sites.iter().all(|r| r.blocks_served > 100), "{:?}", s.sites);
    assert!(v.gain_mean >= 0.999, "{v:?}");
}
