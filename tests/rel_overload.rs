//! Overload: 255 simulated vehicles appear at once — admission control keeps the vehicles already tracked on their deadlines and refuses the rest with a counter (and, ignored by default, the same fleet with admission off: the before figure).
//!
//! Run: `cargo test --release --test rel_overload -- --nocapture --test-threads 1`
//! (prints `ROW |` lines for docs/RELIABILITY.md; `-- --ignored` for the run without admission control).
mod support;

use std::collections::BTreeMap;
use std::time::Duration;
use support::faults::row;
use support::station::*;
use uavbeam_station::clock::unix_time_us;

const SECONDS: f64 = 12.0;

struct Outcome {
    table: usize,
    tracked: Vec<(u8, u64, u64, f64)>,
    first_wave: Vec<u8>,
    /// Distinct vehicles tracked at some time.
    tracked_distinct: usize,
    summary: uavbeam_station::service::Summary,
    status_refused: u64,
    status_waiting_max: u64,
    compute_median: f64,
}

/// 255 vehicles at once against a GS running `scheme`.
async fn fleet_of_255(scheme: &str, admission: bool) -> Outcome {
    let mut o = options();
    o.scheme = scheme.into();
    o.status_period = Duration::from_millis(500);
    if !admission {
        o.admission.utilisation = f64::INFINITY;
        o.link.max_vehicles = 255;
    }
    let table = o.link.max_vehicles;
    let gs = start(o).await;
    let t0 = unix_time_us();
    let fleet = spawn(gs.vehicle_options(1, 255, 9)).await;
    sleep_s(SECONDS).await;
    fleet.stop().await.unwrap();
    let beams = gs.beams.lock().unwrap().clone();
    let status = gs.status.lock().unwrap().clone();
    let summary = gs.stop().await;
    // First beam of each vehicle: the first wave is the vehicles tracked within 1 s.
    let mut first: BTreeMap<u8, u64> = BTreeMap::new();
    for b in &beams {
        first.entry(b.sysid).or_insert(b.t_us);
    }
    let tracked_distinct = summary.vehicles.iter().filter(|v| v.block.blocks > 0).map(|v| v.sysid).collect::<std::collections::BTreeSet<_>>().len();
    let first_wave: Vec<u8> = first.iter().filter(|(_, t)| **t < t0 + 1_000_000).map(|(s, _)| *s).collect();
    let tracked = summary.vehicles.iter().filter(|v| v.block.blocks > 0).map(|v| (v.sysid, v.block.blocks, v.deadline_misses, v.block.compute_us_median)).collect::<Vec<_>>();
    let mut med: Vec<f64> = tracked.iter().map(|t| t.3).collect();
    med.sort_by(f64::total_cmp);
    let compute_median = med.get(med.len() / 2).copied().unwrap_or(f64::NAN);
    let last = status.last().cloned();
    Outcome {
        table,
        tracked,
        first_wave,
        tracked_distinct,
        status_refused: last.map_or(0, |s| s.vehicles_refused),
        status_waiting_max: status.iter().map(|s| s.vehicles_waiting).max().unwrap_or(0),
        summary,
        compute_median,
    }
}

fn report(name: &str, scheme: &str, r: &Outcome) -> (u64, u64) {
    let s = &r.summary;
    let blocks: u64 = r.tracked.iter().map(|t| t.1).sum();
    let misses: u64 = r.tracked.iter().map(|t| t.2).sum();
    let first_misses: u64 = r.tracked.iter().filter(|t| r.first_wave.contains(&t.0)).map(|t| t.2).sum();
    let zero = r.tracked.iter().filter(|t| t.2 == 0).count();
    let per: Vec<u64> = r.tracked.iter().map(|t| t.1).collect();
    eprintln!("{name}: tracked (sysid, blocks, misses, compute µs) {:?}", r.tracked);
    eprintln!("{name}: summary misses {} refused {} table {} dropped {}", s.deadline_misses, s.vehicles_refused, s.vehicles_refused_table, s.telemetry_dropped_refused);
    row(
        &format!("rel_overload: 255 vehicles at once, {name}"),
        &format!("255 simulated vehicles (in-process fleet, 20/50 Hz telemetry) appear together; {scheme}, 2 workers, table {}", r.table),
        &format!("{SECONDS:.0} s"),
        &format!(
            "{} vehicles tracked ({} in the first second; {} tracker lifetimes), {} refused by admission control (at most {} waiting at once), {} at the full table, {} shed after misses; {} telemetry messages of refused vehicles dropped at the station",
            r.tracked_distinct,
            r.first_wave.len(),
            r.tracked.len(),
            s.vehicles_refused,
            r.status_waiting_max,
            s.vehicles_refused_table,
            s.vehicles_shed,
            s.telemetry_dropped_refused
        ),
        &format!(
            "deadline misses {misses} over {blocks} reported blocks ({first_misses} on the first-wave vehicles; {zero} of {} tracker lifetimes with none; {} counted by the workers incl. lost slots; {} reports dropped at the station's full queue); blocks per tracker {}–{}; median compute {:.0} µs; status vehicles_refused {}",
            r.tracked.len(),
            s.deadline_misses,
            s.worker_reports_dropped,
            per.iter().min().unwrap_or(&0),
            per.iter().max().unwrap_or(&0),
            r.compute_median,
            r.status_refused
        ),
    );
    (misses, blocks)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_fleet_of_255_at_once_keeps_the_admitted_on_their_deadlines() {
    // gpr-hybrid's blocks (≈ 0.4 ms) fill two workers with ≈ 16 vehicles, far
    // below the table: admission by load, not the table, is what holds.
    let r = fleet_of_255("gpr-hybrid", true).await;
    let (misses, blocks) = report("admission control on", "gpr-hybrid", &r);
    let s = &r.summary;
    // (≥: a vehicle lost to a starved fleet may be displaced, and another refused in its place.)
    assert!(s.vehicles_refused_table >= (255 - r.table) as u64, "the rest of the fleet is refused at the full table, counted once each: {}", s.vehicles_refused_table);
    assert!(s.vehicles_refused > 0, "admission control refused nobody");
    assert!(r.tracked_distinct >= 8 && r.tracked_distinct + 8 < r.table, "{} vehicles tracked of {} in the table", r.tracked_distinct, r.table);
    // (The last status line may precede the last refusals.)
    assert!(r.status_refused >= s.vehicles_refused_table && r.status_refused <= s.vehicles_refused + s.vehicles_refused_table, "status line vehicles_refused {}", r.status_refused);
    assert!(s.telemetry_dropped_refused > 0);
    // The first-wave vehicles keep their deadlines. Measured since the
    // tracker threads run at real-time priority: 0 misses in 57,270 and in
    // 33,084 blocks, 68 in 23,593 and 184 in 55,270 (0.33 %) in other runs
    // (before, at nice −10: 0.5–3.6 %, each miss a worker waking 10–16 ms
    // late). This 2-core machine also runs the 255 simulated vehicles and
    // their emulator, whose truth lock the workers share, so the bound is
    // 1 % of blocks: far from the ≈ 100 % without admission control.
    let first_blocks: u64 = r.tracked.iter().filter(|t| r.first_wave.contains(&t.0)).map(|t| t.1).sum();
    let first_misses: u64 = r.tracked.iter().filter(|t| r.first_wave.contains(&t.0)).map(|t| t.2).sum();
    assert!(!r.first_wave.is_empty());
    assert!(first_misses as f64 <= 0.01 * first_blocks as f64, "first wave: {first_misses} misses over {first_blocks} blocks");
    assert!(misses as f64 <= 0.01 * blocks as f64, "{misses} misses over {blocks} blocks");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
#[ignore = "the before figure: 255 vehicles with admission control off and a table of 255 (≈ 12 s of a saturated machine)"]
async fn a_fleet_of_255_without_admission_control() {
    let r = fleet_of_255("gpr-hybrid", false).await;
    report("admission control off, table 255", "gpr-hybrid", &r);
}
