//! `uavbeam sweeps FILE --codebook FILE`: replay a recorded beam-sweep campaign through the codebook schemes and score them by power loss per beam read (SPEC §10, docs/sweeps.md) — a table, `--json`, and with `--out DIR` the report, a CSV and the loss-against-reads SVG.
use crate::experiments::plot::{self, Legend, Panel, Series};
use anyhow::{bail, Context, Result};
use clap::Args;
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;
use uavbeam_core::geodesy::Geodetic;
use uavbeam_sweeps::codebook::{self, Codebook};
use uavbeam_sweeps::format::{self, Dataset, ReadOptions};
use uavbeam_sweeps::replay::{self, CalibrationSummary, ReplayOptions, SchemeSpec, SCHEMES};
use uavbeam_sweeps::score::Score;

/// `uavbeam sweeps` flags.
#[derive(Debug, Clone, Args)]
pub struct SweepsArgs {
    /// The sweeps CSV (docs/sweeps.md).
    pub file: PathBuf,
    /// The codebook TOML: the array and its beams (directions, dft-oversampled or unknown).
    #[arg(long, value_name = "FILE")]
    pub codebook: PathBuf,
    /// A scheme (gps-track, position-only, local-search, nr-beam-mgmt, exhaustive) or all.
    #[arg(long, default_value = "all")]
    pub scheme: String,
    /// Sample rate when the file has no t_s column (Hz).
    #[arg(long, value_name = "HZ")]
    pub rate: Option<f64>,
    /// The array's reference element LAT,LON,ALT_M, for lat_deg/lon_deg/alt_m fixes.
    #[arg(long, value_parser = crate::replay::args::parse_site, allow_hyphen_values = true)]
    pub site: Option<Geodetic>,
    /// Skip bad rows (counted per reason in the summary) instead of stopping at the first.
    #[arg(long)]
    pub skip_bad_rows: bool,
    /// Full sweeps the schemes that use the fixes spend on calibration first
    /// (when the codebook's directions or the array's orientation are unknown).
    #[arg(long, default_value_t = 40)]
    pub calibration_sweeps: usize,
    /// One calibration sweep every this many samples (a local search of ±1 in between).
    #[arg(long, default_value_t = 25, value_parser = clap::value_parser!(u64).range(1..))]
    pub calibration_stride: u64,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write report.json, scores.csv and loss_vs_reads.svg (the schemes' variants swept) here.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// What `sweeps` reports.
#[derive(Debug, Serialize)]
pub struct Report {
    pub file: String,
    pub samples: usize,
    pub beams: usize,
    pub array: String,
    pub ignored_columns: Vec<String>,
    pub skipped_rows: std::collections::BTreeMap<String, usize>,
    pub calibration: Option<CalibrationSummary>,
    /// gps-track's calibration filter at the end: mount error, GPS offset,
    /// latency, each with its σ.
    pub mount_estimate: Option<uavbeam_core::tracker::calibration::CalibrationReport>,
    /// The array x-axis at the end of gps-track's run (the calibration with
    /// the filter's mount estimate applied): azimuth, elevation (deg).
    pub final_axis_deg: Option<[f64; 2]>,
    pub scores: Vec<Score>,
    /// Loss against reads of every variant (with --out).
    pub curve: Vec<CurvePoint>,
    pub replay_seconds: f64,
}

#[derive(Debug, Serialize)]
pub struct CurvePoint {
    pub family: String,
    pub scheme: String,
    pub reads_per_sample: f64,
    pub mean_loss_db: f64,
    pub p95_loss_db: f64,
}

fn load(a: &SweepsArgs) -> Result<(Codebook, Dataset)> {
    let cb_name = a.codebook.display().to_string();
    let text = std::fs::read_to_string(&a.codebook).with_context(|| format!("reading the codebook {cb_name}"))?;
    let cb = codebook::parse(&text, &cb_name)?;
    let name = a.file.display().to_string();
    let f = std::fs::File::open(&a.file).with_context(|| format!("opening the sweeps file {name}"))?;
    let opts = ReadOptions { rate_hz: a.rate, site: a.site, skip_bad_rows: a.skip_bad_rows, beams: cb.beams };
    let data = format::read(std::io::BufReader::new(f), &name, &opts)?;
    Ok((cb, data))
}

fn specs(name: &str) -> Result<Vec<SchemeSpec>> {
    if name == "all" {
        return Ok(SCHEMES.iter().filter_map(|n| SchemeSpec::by_name(n)).collect());
    }
    match SchemeSpec::by_name(name) {
        Some(s) => Ok(vec![s]),
        None => bail!("--scheme {name:?}: expected one of {} or all", SCHEMES.join(", ")),
    }
}

fn print_table(r: &Report) {
    println!("{}: {} samples, {} beams, array {}", r.file, r.samples, r.beams, r.array);
    if !r.ignored_columns.is_empty() {
        println!("ignored columns: {}", r.ignored_columns.join(", "));
    }
    for (why, n) in &r.skipped_rows {
        println!("skipped rows: {n} ({why})");
    }
    if let Some(c) = &r.calibration {
        println!("calibration: {} full sweeps, array axis az {:.1}° el {:.1}°, residual {:.3}", c.sweeps, c.axis_deg[0], c.axis_deg[1], c.residual);
    }
    if let Some(m) = &r.mount_estimate {
        println!(
            "gps-track's calibration filter: mount yaw {:.2}±{:.2}° roll {:.2}±{:.2}°, offset E {:.1}±{:.1} N {:.1}±{:.1} U {:.1}±{:.1} m, latency {:.0}±{:.0} ms ({} fits)",
            m.mount_deg[0], m.mount_sigma_deg[0], m.mount_deg[2], m.mount_sigma_deg[2], m.offset_enu_m[0], m.offset_sigma_m[0], m.offset_enu_m[1], m.offset_sigma_m[1], m.offset_enu_m[2], m.offset_sigma_m[2], m.latency_ms, m.latency_sigma_ms, m.fits
        );
    }
    if let Some([az, el]) = r.final_axis_deg {
        println!("array axis with the mount estimate: az {az:.1}° el {el:.1}°");
    }
    println!("{:<24} {:>10} {:>10} {:>7} {:>7} {:>12} {:>10}", "scheme", "loss dB", "p95 dB", "top-1", "top-3", "reads/sample", "of which cal");
    for s in &r.scores {
        println!(
            "{:<24} {:>10.3} {:>10.3} {:>7.3} {:>7.3} {:>12.2} {:>10.2}",
            s.scheme, s.mean_loss_db, s.p95_loss_db, s.top1, s.top3, s.reads_per_sample, s.calibration_reads_per_sample
        );
    }
    println!("replayed in {:.2} s", r.replay_seconds);
}

fn write_out(dir: &std::path::Path, r: &Report) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    std::fs::write(dir.join("report.json"), serde_json::to_string_pretty(r)?).with_context(|| format!("writing {}/report.json", dir.display()))?;
    let mut csv = String::from("scheme,mean_loss_db,p95_loss_db,top1,top3,reads_per_sample,calibration_reads_per_sample\n");
    for s in &r.scores {
        csv += &format!("{},{:.5},{:.5},{:.5},{:.5},{:.4},{:.4}\n", s.scheme, s.mean_loss_db, s.p95_loss_db, s.top1, s.top3, s.reads_per_sample, s.calibration_reads_per_sample);
    }
    std::fs::write(dir.join("scores.csv"), csv).with_context(|| format!("writing {}/scores.csv", dir.display()))?;
    let mut panel = Panel::new("power loss against beams read", "beams read per sample (calibration included)", "mean power loss vs the strongest beam (dB)").legend(Legend::UpperRight);
    // The reference (K reads, 0 dB by definition) would squeeze the rest
    // into the left edge: it is named in the title instead.
    let mut families: Vec<&str> = r.curve.iter().map(|c| c.family.as_str()).filter(|f| *f != "exhaustive").collect();
    families.dedup();
    for f in families {
        let mut pts: Vec<(f64, f64)> = r.curve.iter().filter(|c| c.family == f).map(|c| (c.reads_per_sample, c.mean_loss_db)).collect();
        pts.sort_by(|a, b| a.0.total_cmp(&b.0));
        panel.push(Series::new(f, pts));
    }
    let title = format!("{} — exhaustive: {} reads, 0 dB", r.file, r.beams);
    plot::draw(&dir.join("loss_vs_reads.svg"), &title, &[panel], 1, (900, 600))
}

pub fn run(a: SweepsArgs) -> Result<()> {
    let (cb, data) = load(&a)?;
    let opts = ReplayOptions { calibration_sweeps: a.calibration_sweeps, calibration_stride: a.calibration_stride as usize, early_stop: true };
    let span = a.calibration_sweeps * opts.calibration_stride;
    let fixes = specs(&a.scheme)?.iter().any(|s| s.uses_fixes());
    if fixes && replay::needs_calibration(&cb) && data.samples.len() <= span {
        bail!("{}: {} samples, but calibration alone takes {span} (--calibration-sweeps × --calibration-stride)", a.file.display(), data.samples.len());
    }
    let started = Instant::now();
    let mut scores = Vec::new();
    let mut calibration = None;
    let mut mount_estimate = None;
    let mut final_axis_deg = None;
    for spec in specs(&a.scheme)? {
        let run = replay::run(&data, &cb, spec, &opts)?;
        if calibration.is_none() {
            calibration = run.calibration.as_ref().map(CalibrationSummary::of);
        }
        if mount_estimate.is_none() {
            mount_estimate = run.mount_report.clone();
            final_axis_deg = run.mount_report.as_ref().and(run.final_calibration.as_ref()).map(|c| c.geometry.axis_deg());
        }
        scores.push(run.score);
    }
    let replay_seconds = started.elapsed().as_secs_f64();
    let mut curve = Vec::new();
    if a.out.is_some() {
        for spec in specs(&a.scheme)?.iter().flat_map(|s| s.variants()) {
            let s = replay::run(&data, &cb, spec, &opts)?.score;
            curve.push(CurvePoint { family: spec.family().into(), scheme: s.scheme, reads_per_sample: s.reads_per_sample, mean_loss_db: s.mean_loss_db, p95_loss_db: s.p95_loss_db });
        }
    }
    let report = Report {
        file: a.file.display().to_string(),
        samples: data.samples.len(),
        beams: cb.beams,
        array: format!("{}x{} at {} λ", cb.array.nx, cb.array.ny, cb.array.spacing),
        ignored_columns: data.ignored_columns.clone(),
        skipped_rows: data.skipped.clone(),
        calibration,
        mount_estimate,
        final_axis_deg,
        scores,
        curve,
        replay_seconds,
    };
    if let Some(dir) = &a.out {
        write_out(dir, &report)?;
    }
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print_table(&report);
    }
    Ok(())
}
