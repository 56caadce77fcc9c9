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
pub mod geometry;
pub mod log;
pub mod report;
pub mod run;
pub mod truth;

use uavbeam_core::geodesy::Geodetic;
use uavbeam_core::tracker::{PredictorKind, TrackerParams};
use uavbeam_station::config::flags;
use anyhow::Context;
use rayon::prelude::*;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;

pub use run::{Prepared, RunSettings, SchemeRow, SchemeRun, Skips};

/// `uavbeam replay` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct ReplayArgs {
    /// The flight log (.tlog: MAVLink 1/2 frames with 8-byte µs timestamps).
    pub file: PathBuf,
    /// Ground-station site LAT,LON,ALT_M (WGS84, m MSL). Default: 10 m
    /// behind the take-off point, on the take-off ground (see --standoff).
    #[arg(long, value_parser = parse_site, allow_hyphen_values = true)]
    pub site: Option<Geodetic>,
    /// Array boresight AZ_DEG,EL_DEG (compass azimuth, elevation above the
    /// horizon). Default: toward the centroid of the airborne fixes.
    #[arg(long, value_parser = parse_pair, allow_hyphen_values = true)]
    pub boresight: Option<(f64, f64)>,
    /// Default site's distance behind the take-off point (m).
    #[arg(long, default_value_t = 10.0, value_parser = flags::non_negative, allow_hyphen_values = true)]
    pub standoff: f64,
    /// Scheme to run, or `all`.
    #[arg(long, default_value = "all")]
    pub scheme: String,
    /// Pilot SNR per element (dB).
    #[arg(long, default_value_t = 10.0, value_parser = flags::snr_db, allow_hyphen_values = true)]
    pub snr: f64,
    /// Horizontal noise added to every fix the GS sees (σ per axis, m).
    #[arg(long = "gps-noise", default_value_t = 0.0, value_parser = flags::non_negative, allow_hyphen_values = true)]
    pub gps_noise: f64,
    /// Seed of the pilot, GPS-noise and EGI noise streams.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Predictor between fixes (default: the GS configuration's).
    #[arg(long)]
    pub predictor: Option<PredictorKind>,
    /// A ground-station config file (as for `uavbeam gs --config`): its
    /// array, UAV, tracker and GPR settings are used, so the replay runs the
    /// tracker exactly as that GS would. Default: the built-in defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Replay this vehicle (MAVLink sysid). Default: the one with most fixes.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..), allow_hyphen_values = true)]
    pub sysid: Option<u8>,
    /// Skip blocks with the vehicle closer than this (m).
    #[arg(long = "min-range", default_value_t = 3.0, value_parser = flags::non_negative, allow_hyphen_values = true)]
    pub min_range: f64,
    /// Half-angle of the array's field of view (deg, within (0, 90]).
    #[arg(long, default_value_t = 60.0, value_parser = flags::fov_deg, allow_hyphen_values = true)]
    pub fov: f64,
    /// Longest gap between fixes the truth interpolates across (s).
    #[arg(long = "max-gap", default_value_t = 2.0, value_parser = flags::positive, allow_hyphen_values = true)]
    pub max_gap: f64,
    /// Write CSV and SVG plots here (checked writable before the run).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the result as JSON on stdout (the human summary goes to stderr).
    #[arg(long)]
    pub json: bool,
}

fn parse_site(s: &str) -> Result<Geodetic, String> {
    let v: Vec<f64> = s.split(',').map(|x| x.trim().parse::<f64>().map_err(|e| format!("{x:?}: {e}"))).collect::<Result<_, _>>()?;
    match v[..] {
        [lat, lon, alt] => Geodetic::new(lat, lon, alt).map_err(|e| e.to_string()),
        _ => Err(format!("expected LAT,LON,ALT_M, got {s:?}")),
    }
}

fn parse_pair(s: &str) -> Result<(f64, f64), String> {
    let v: Vec<f64> = s.split(',').map(|x| x.trim().parse::<f64>().map_err(|e| format!("{x:?}: {e}"))).collect::<Result<_, _>>()?;
    match v[..] {
        [a, b] if a.is_finite() && (-90.0..=90.0).contains(&b) => Ok((a, b)),
        [_, _] => Err(format!("elevation must be within -90..90 degrees: {s:?}")),
        _ => Err(format!("expected AZ_DEG,EL_DEG, got {s:?}")),
    }
}

/// The whole replay result (`--json`).
#[derive(Debug, Clone, Serialize)]
pub struct ReplayResult {
    pub replay: String,
    pub rows: Vec<SchemeRow>,
    pub skipped: Skips,
    pub blocks_total: u64,
    pub block_window_s: [f64; 2],
    pub installation: geometry::Installation,
    pub log: log::LogSummary,
    pub fixes_without_altitude: u64,
    pub settings: SettingsEcho,
    pub wall_s: f64,
}

/// The settings, echoed.
#[derive(Debug, Clone, Serialize)]
pub struct SettingsEcho {
    pub snr_db: f64,
    pub gps_noise_m: f64,
    pub seed: u64,
    pub predictor: String,
    pub pilot_period_ms: f64,
    pub min_range_m: f64,
    pub fov_deg: f64,
    pub max_gap_s: f64,
    pub min_elevation_deg: f64,
    pub candidate_set: usize,
}

impl ReplayArgs {
    /// The run settings: the GS configuration's tracker, overridden by the flags.
    pub fn settings(&self) -> anyhow::Result<RunSettings> {
        let cfg = match &self.config {
            Some(p) => uavbeam_station::config::Config::from_file(p)?,
            None => uavbeam_station::config::Config::from_sources(None)?,
        };
        let mut tracker = cfg.tracker_params();
        if let Some(p) = self.predictor {
            tracker.predictor = p;
        }
        tracker.nominal_snr_db = self.snr;
        let pilot_period_s = cfg.tracker.pilot_period.as_secs_f64();
        Ok(RunSettings {
            pilot_period_s,
            tracker,
            snr_db: self.snr,
            gps_noise_m: self.gps_noise,
            seed: self.seed,
            min_range_m: self.min_range,
            fov_deg: self.fov,
            max_gap_s: self.max_gap,
            ..RunSettings::default()
        })
    }

    /// The schemes `--scheme` names.
    pub fn schemes(&self) -> anyhow::Result<Vec<String>> {
        if self.scheme == "all" {
            return Ok(uavbeam_core::schemes::names().map(String::from).collect());
        }
        let list: Vec<String> = self.scheme.split(',').map(|s| s.trim().to_string()).collect();
        for s in &list {
            uavbeam_core::schemes::build(s, &Default::default()).map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        Ok(list)
    }
}

/// What a replay needs before running: the log, the prepared flight, the
/// settings and the schemes.
pub struct Loaded {
    pub flight: log::FlightLog,
    pub prepared: Prepared,
    pub settings: RunSettings,
    pub schemes: Vec<String>,
}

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
