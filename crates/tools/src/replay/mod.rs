//! `uavbeam replay FILE.tlog`: run the tracker offline over a recorded flight.
//!
//! * The log ([`log`]) goes through the GS's own link state machine and clock
//!   mapping, so the replay sees exactly the fixes, attitude, reboots and
//!   link losses the live service would have (corrupt frames counted and
//!   skipped by the tlog reader; positions without a GPS fix rejected).
//! * The truth ([`truth`]) is the log's own trajectory: cubic Hermite
//!   positions through the fixes (their velocities as tangents), slerped
//!   attitude. The GS sees the fixes when they were received, stamped with
//!   their own time, optionally with injected horizontal noise
//!   (`--gps-noise`); the pilots are simulated from the truth
//!   ([`SimFrontEnd`](uavbeam_core::frontend::sim::SimFrontEnd) at `--snr`).
//! * The installation ([`geometry`]): site and boresight, defaults explained
//!   there, both settable.
//! * Blocks run every T_p from the first fix's arrival to the last fix;
//!   blocks without truth (dropouts), too close, below the minimum elevation
//!   or outside the field of view are skipped and counted.
//!
//! Every scheme runs on its own tracker and seeded front end, in parallel
//! (rayon); the result depends only on the log, the options and the seed.
pub mod args;
pub mod geometry;
pub mod log;
pub mod report;
pub mod result;
pub mod run;
pub mod truth;

use anyhow::Context;
use rayon::prelude::*;
use std::time::Instant;
use uavbeam_core::tracker::TrackerParams;
use uavbeam_station::config::flags;

pub use args::ReplayArgs;
pub use result::{Loaded, ReplayResult, SettingsEcho};
pub use run::{Prepared, RunSettings, SchemeRow, SchemeRun, Skips};

/// Read the log and prepare the truth, installation and GS event stream.
pub fn load(args: &ReplayArgs) -> anyhow::Result<Loaded> {
    let schemes = args.schemes()?;
    if !(args.standoff.is_finite() && args.standoff >= 0.0) {
        anyhow::bail!("--standoff must be a non-negative distance");
    }
    if !(args.gps_noise.is_finite() && args.gps_noise >= 0.0) {
        anyhow::bail!("--gps-noise must be a non-negative distance");
    }
    let flight = log::FlightLog::read(&args.file, args.sysid).with_context(|| format!("replay {}", args.file.display()))?;
    let settings = args.settings()?;
    let installation = geometry::choose(&run::valid_positions(&flight), args.site, args.boresight, args.standoff)
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.file.display()))?;
    let prepared = run::prepare(&flight, installation, &settings).map_err(|e| anyhow::anyhow!("{}: {e}", args.file.display()))?;
    Ok(Loaded { flight, prepared, settings, schemes })
}

/// Run every scheme (in parallel) over a loaded flight.
pub fn run_schemes(l: &Loaded, keep_blocks: bool, progress: &(dyn Fn(usize, u64) + Sync)) -> anyhow::Result<Vec<SchemeRun>> {
    l.schemes
        .par_iter()
        .enumerate()
        .map(|(i, s)| run::run_scheme(&l.prepared, s, &l.settings, keep_blocks, &|n| progress(i, n)))
        .collect::<Result<_, _>>()
        .map_err(|e| anyhow::anyhow!(e))
}

/// The result of a run.
pub fn result(args: &ReplayArgs, l: &Loaded, runs: &[SchemeRun], started: Instant) -> ReplayResult {
    let (prepared, settings) = (&l.prepared, &l.settings);
    ReplayResult {
        replay: args.file.display().to_string(),
        rows: runs.iter().map(|r| r.row.clone()).collect(),
        skipped: runs.first().map(|r| r.skips).unwrap_or_default(),
        blocks_total: prepared.blocks,
        block_window_s: [prepared.t_start, prepared.t_end],
        installation: prepared.installation.clone(),
        log: l.flight.summary(),
        fixes_without_altitude: prepared.fixes_without_altitude,
        settings: SettingsEcho {
            snr_db: settings.snr_db,
            gps_noise_m: settings.gps_noise_m,
            seed: settings.seed,
            predictor: format!("{:?}", settings.tracker.predictor).to_lowercase(),
            pilot_period_ms: settings.pilot_period_s * 1e3,
            min_range_m: settings.min_range_m,
            fov_deg: settings.fov_deg,
            max_gap_s: settings.max_gap_s,
            min_elevation_deg: settings.tracker.min_elevation_deg,
            candidate_set: candidate_set_size(&settings.tracker),
        },
        wall_s: started.elapsed().as_secs_f64(),
    }
}

/// Load, prepare and run without printing; `keep_blocks` keeps every block.
pub fn replay(args: &ReplayArgs, keep_blocks: bool) -> anyhow::Result<(ReplayResult, Loaded, Vec<SchemeRun>)> {
    let started = Instant::now();
    let l = load(args)?;
    let runs = run_schemes(&l, keep_blocks, &|_, _| {})?;
    let r = result(args, &l, &runs, started);
    Ok((r, l, runs))
}

fn candidate_set_size(p: &TrackerParams) -> usize {
    let ctx = uavbeam_core::schemes::BlockContext::new(0, 0.0, [0.0, 0.0], p.upa, &p.scheme, 1.0);
    ctx.candidate_set().len()
}

/// The `uavbeam replay` command.
pub fn run(args: ReplayArgs) -> anyhow::Result<()> {
    let started = Instant::now();
    if let Some(dir) = &args.out {
        // Before the replay, not after it.
        flags::writable_dir("--out", dir)?;
    }
    let l = load(&args)?;
    eprint!("{}", report::setup_text(&args, &l));
    // One bar per scheme, over the blocks it scores: the schemes' costs per
    // block differ a thousandfold (gps-only µs, gpr-ml ms), so one bar over
    // all of them had its rate set by the cheap ones and an ETA of a second
    // or two while the expensive ones ran on; skipped blocks cost nothing and
    // are not counted either.
    let scored = run::scored_blocks(&l.prepared, &l.settings);
    let bars = indicatif::MultiProgress::new();
    let style = indicatif::ProgressStyle::with_template("{prefix:>18} [{elapsed_precise}] [{bar:40}] {percent:>3}% of {len} blocks, eta {eta}")
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    let per: Vec<indicatif::ProgressBar> = l
        .schemes
        .iter()
        .map(|name| {
            let b = bars.add(indicatif::ProgressBar::new(scored).with_style(style.clone()).with_prefix(name.clone()));
            b.enable_steady_tick(std::time::Duration::from_millis(250));
            b
        })
        .collect();
    let runs = run_schemes(&l, args.out.is_some(), &|i, n| {
        // A scheme waiting for a thread starts its clock when it starts.
        if per[i].position() == 0 {
            per[i].reset();
        }
        per[i].inc(n);
        if per[i].position() >= scored {
            per[i].finish();
        }
    });
    for b in &per {
        b.finish_and_clear();
    }
    let runs = runs?;
    let result = result(&args, &l, &runs, started);
    let table = report::table_text(&result);
    if args.json {
        eprint!("{table}");
        println!("{}", serde_json::to_string_pretty(&result)?);
    } else {
        print!("{table}");
    }
    if let Some(dir) = &args.out {
        for f in report::write_all(dir, &result, &l.prepared, &runs)? {
            eprintln!("wrote {}", f.display());
        }
    }
    Ok(())
}
