//! `uavbeam experiment …`: the Monte Carlo experiments that reproduce the paper's figures (SPEC §7), through the same [`Scenario`](uavbeam_core::scenario::Scenario) / tracker code the service runs.
//!
//! | name | paper figure | what |
//! |---|---|---|
//! | `tracking` | Fig. pos_tracking | true vs estimated track (one seeded trajectory) and position RMSE per block k = 1…20 |
//! | `gain` | Fig. performance_tracking | normalised gain and SE per k, high and poor sensing accuracy; improvement of the proposed schemes in % |
//! | `hybrid` | Fig. hybridbf_mse | MSE(u), MSE(v) with CRB, iterations, pilots, simulated and MAE-predicted SE vs SNR |
//! | `analog` | Fig. analobf_mse | the same for the analog beamformer (gpr-analog vs codebook) |
//! | `bits` | Fig. cdb_sz | MSE vs phase-shifter bits l, with G_s |
//! | `airtime` | beyond the paper | effective SE vs SNR on 8×8/16×16/32×32, high and poor accuracy, cold start and steady state, declared sensor model off the truth; MSE vs pilots per block with the full-grid CRB |
//! | `realism` | beyond the paper | every impairment profile (SPEC §9) × every scheme × 8×8/16×16/32×32 × 0/10/20 dB in steady state; calibration convergence (not part of `all`: minutes of compute) |
//! | `shared-array` | beyond the paper | 1–16 UAVs on one 8×8/16×16 array with R = 1 and 4 RF chains under the frame schedule: sum throughput, per-vehicle p5, the airtime bound (not part of `all`) |
//!
//! # Determinism
//! Trial `i` of case `c` of experiment `e` runs with the seed
//! [`trial_seed`]`(seed, e, c, i)`, a fixed hash. Every scheme of a trial
//! uses that same seed, so all schemes see the same trajectory, GPS and EGI
//! errors (common random numbers; the pilot noise stream starts from the same
//! state too). Trials run in parallel (rayon) but results are collected and
//! reduced in trial order, so the numbers are bit-identical for any thread
//! count.
use uavbeam_core::tracker::PredictorKind;
use uavbeam_core::array::Upa;
use std::io::Write;
use std::path::{Path, PathBuf};
use uavbeam_station::config::flags;

pub mod analog;
pub mod bits;
pub mod accumulators;
pub mod airtime;
pub mod flights;
pub mod realism;
pub mod options;
pub mod runners;
pub mod shared_array;
pub mod setup;
pub mod gain;
pub mod hybrid;
pub mod rows;
pub mod plot;
pub mod tracking;

pub use options::{trial_seed, Options};
pub use rows::{Check, CheckKind, ExperimentOutput, Row};

/// Which experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Which {
    Tracking,
    Gain,
    Hybrid,
    Analog,
    Bits,
    Airtime,
    Realism,
    SharedArray,
    All,
}

impl Which {
    /// The single experiments, in the order `all` runs them (`realism`,
    /// minutes of compute at its smallest full size, runs only on its own).
    pub const EACH: [Which; 6] = [Which::Tracking, Which::Gain, Which::Hybrid, Which::Analog, Which::Bits, Which::Airtime];

    pub fn name(self) -> &'static str {
        match self {
            Which::Tracking => "tracking",
            Which::Gain => "gain",
            Which::Hybrid => "hybrid",
            Which::Analog => "analog",
            Which::Bits => "bits",
            Which::Airtime => "airtime",
            Which::Realism => "realism",
            Which::SharedArray => "shared-array",
            Which::All => "all",
        }
    }
}

/// `uavbeam experiment <tracking|gain|hybrid|analog|bits|airtime|realism|shared-array|all>` (`all` runs every one but realism and shared-array).
#[derive(Debug, Clone, clap::Args)]
pub struct ExperimentArgs {
    /// The experiment to run.
    #[arg(value_enum)]
    pub which: Which,
    /// Monte Carlo trials per point of hybrid/analog/bits (a trial is one
    /// block from a fresh start); tracking/gain run trials/5 trajectories of
    /// 20 blocks and airtime trials/10 (30 points × every scheme) unless
    /// --trajectories is given; airtime's steady state and realism fly
    /// trials/200 flights per case (at least 1).
    #[arg(long, default_value_t = 200, value_parser = flags::count, allow_hyphen_values = true)]
    pub trials: usize,
    /// Base seed; the same seed gives the same numbers for any thread count.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output directory for <name>.csv and <name>.svg (checked writable
    /// before the run).
    #[arg(long, default_value = "results")]
    pub out: PathBuf,
    /// Print one JSON object per experiment on stdout (tables go to stderr).
    #[arg(long)]
    pub json: bool,
    /// Worker threads (default: rayon's, one per core).
    #[arg(long, value_parser = flags::count, allow_hyphen_values = true)]
    pub threads: Option<usize>,
    /// Position predictor of the tracker.
    #[arg(long, default_value = "paper")]
    pub predictor: PredictorKind,
    /// Only these schemes (comma-separated names; default: every scheme).
    #[arg(long, value_delimiter = ',', value_parser = flags::scheme)]
    pub schemes: Option<Vec<String>>,
    /// SNR points in dB for hybrid/analog/airtime/realism (comma-separated;
    /// default 0,5,…,30; airtime −10,…,30; realism 0,10,20).
    #[arg(long, alias = "snrs", value_delimiter = ',', value_parser = flags::snr_db, allow_hyphen_values = true)]
    pub snr: Option<Vec<f64>>,
    /// realism: only these impairment profiles (comma-separated; default
    /// every profile: ideal, typical-site, one per impairment).
    #[arg(long, value_delimiter = ',', value_parser = parse_profile)]
    pub profiles: Option<Vec<String>>,
    /// The world every experiment flies (SPEC §9): a profile (typical-site,
    /// gps-offset, mount-error, …) or a file with an [impairments] section
    /// (default: ideal, the paper's world). realism: replaces its profile
    /// sweep with this one world.
    #[arg(long, value_name = "NAME|FILE", value_parser = uavbeam_station::config::impairments::impairments_arg)]
    pub impairments: Option<uavbeam_core::impairments::Impairments>,
    /// realism: only these arrays, elements per axis (comma-separated;
    /// default 8,16,32).
    #[arg(long, value_delimiter = ',', value_parser = clap::value_parser!(u16).range(1..=64))]
    pub arrays: Option<Vec<u16>>,
    /// Steady-state flight length (s) for airtime's steady regime and
    /// realism (the heavy schemes fly a tenth of it, at least 6 s).
    #[arg(long, default_value_t = 60.0, value_parser = parse_seconds)]
    pub seconds: f64,
    /// The start of each steady-state flight not scored (s).
    #[arg(long, default_value_t = 10.0, value_parser = parse_seconds)]
    pub warmup: f64,
    /// Phase-shifter bits for `bits` (comma-separated; default 3,4,5,6,7 —
    /// l = 8's paper lattice has G_s = 4225 and alone costs more than the
    /// rest of the sweep).
    #[arg(long, value_delimiter = ',', value_parser = clap::value_parser!(u8).range(1..=8), allow_hyphen_values = true)]
    pub bits: Option<Vec<u8>>,
    /// The ground station's array, NXxNY (default: the built-in 8x8); every
    /// beamwidth-dependent setting scales with it.
    #[arg(long, value_parser = parse_array)]
    pub array: Option<Upa>,
    /// Trajectories (of 20 blocks each) for the tracking and gain Monte Carlo
    /// (default: trials/5, i.e. 4×trials blocks per scheme and case, at least
    /// min(20, trials)): a trajectory runs every scheme for 20 blocks, the
    /// most expensive unit of all.
    #[arg(long, value_parser = flags::count, allow_hyphen_values = true)]
    pub trajectories: Option<usize>,
    /// Blocks per trajectory for tracking/gain (default 20).
    #[arg(long, default_value_t = 20, value_parser = flags::count, allow_hyphen_values = true)]
    pub blocks: usize,
    /// hybrid only: also sweep the perturbation baseline's δ and η and
    /// write perturbation_sweep.csv (the tuning behind its defaults here).
    #[arg(long)]
    pub sweep_perturbation: bool,
    /// No progress bar.
    #[arg(long)]
    pub no_progress: bool,
}

/// A profile name of [`uavbeam_core::impairments::PROFILES`].
fn parse_profile(s: &str) -> Result<String, String> {
    let names = uavbeam_core::impairments::PROFILES;
    if names.contains(&s) {
        Ok(s.to_string())
    } else {
        Err(format!("unknown impairment profile {s:?} (expected one of: {})", names.join(", ")))
    }
}

/// A flight length in seconds, finite and ≥ 0.
fn parse_seconds(s: &str) -> Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() && (0.0..=86_400.0).contains(&x) => Ok(x),
        _ => Err(format!("{s:?}: expected seconds in 0…86400")),
    }
}

/// `NXxNY` (e.g. `16x16`, `16x1`) → the array, 1…64 elements per axis and
/// at least 2 in all, as the config allows.
fn parse_array(s: &str) -> Result<Upa, String> {
    let (a, b) = s.split_once(['x', 'X', '×']).ok_or_else(|| format!("{s:?}: expected NXxNY, e.g. 16x16"))?;
    let n = |t: &str| match t.trim().parse::<usize>() {
        Ok(n) if (1..=64).contains(&n) => Ok(n),
        _ => Err(format!("{s:?}: elements per axis must be 1…64")),
    };
    let upa = Upa::new(n(a)?, n(b)?);
    if upa.len() < 2 {
        return Err(format!("{s:?}: at least 2 elements in all"));
    }
    Ok(upa)
}

impl Options {
    fn from_args(a: &ExperimentArgs) -> Self {
        Options {
            trials: a.trials,
            seed: a.seed,
            threads: a.threads,
            predictor: a.predictor,
            schemes: a.schemes.clone(),
            snrs: a.snr.clone(),
            bits: a.bits.clone(),
            array: a.array,
            trajectories: a.trajectories,
            blocks: a.blocks,
            sweep_perturbation: a.sweep_perturbation,
            progress: !a.no_progress,
            steady_seconds: a.seconds,
            warmup_seconds: a.warmup.min(a.seconds),
            profiles: a.profiles.clone(),
            impairments: a.impairments.clone(),
            arrays: a.arrays.as_ref().map(|v| v.iter().map(|&n| n as usize).collect()),
        }
    }
}

/// Run one experiment through the library (no files, no printing).
pub fn run_experiment(which: Which, opts: &Options) -> anyhow::Result<ExperimentOutput> {
    opts.install(|| match which {
        Which::Tracking => tracking::run(opts),
        Which::Gain => gain::run(opts),
        Which::Hybrid => hybrid::run(opts),
        Which::Analog => analog::run(opts),
        Which::Bits => bits::run(opts),
        Which::Airtime => airtime::run(opts),
        Which::Realism => realism::run(opts),
        Which::SharedArray => shared_array::run(opts),
        Which::All => anyhow::bail!("`all` is not a single experiment"),
    })?
}

/// Write `<dir>/<name>.csv` and `<dir>/<name>.svg` (plus any extra CSVs).
pub fn write_outputs(out: &ExperimentOutput, dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir)?;
    rows::write_csv(&out.rows, &dir.join(format!("{}.csv", out.experiment)))?;
    for (name, rows) in &out.extra_csv {
        rows::write_csv(rows, &dir.join(format!("{name}.csv")))?;
    }
    let svg = dir.join(format!("{}.svg", out.experiment));
    match out.experiment {
        "tracking" => tracking::plot(out, &svg),
        "gain" => gain::plot(out, &svg),
        "hybrid" => hybrid::plot(out, &svg),
        "analog" => analog::plot(out, &svg),
        "bits" => bits::plot(out, &svg),
        "airtime" => airtime::plot(out, &svg),
        "realism" => realism::plot(out, &svg),
        "shared-array" => shared_array::plot(out, &svg),
        other => anyhow::bail!("no plot for {other}"),
    }
}

/// The CLI entry point.
pub fn run(args: ExperimentArgs) -> anyhow::Result<()> {
    // Before the run, not after it.
    flags::writable_dir("--out", &args.out)?;
    let opts = Options::from_args(&args);
    let list: Vec<Which> = if args.which == Which::All { Which::EACH.to_vec() } else { vec![args.which] };
    let t_all = std::time::Instant::now();
    let mut failed: Vec<String> = Vec::new();
    for which in list {
        let t0 = std::time::Instant::now();
        let out = run_experiment(which, &opts)?;
        let wall = t0.elapsed().as_secs_f64();
        write_outputs(&out, &args.out)?;
        let table = rows::render_table(&out);
        let mut size = if matches!(which, Which::Tracking | Which::Gain | Which::Airtime) {
            let n = match which {
                Which::Airtime => out.rows.first().and_then(|r| r.trials).map_or(0, |t| t / opts.blocks.max(1)),
                _ => opts.trajectories(),
            };
            let steady = match which {
                Which::Airtime => format!(" (cold); {} flights of {:.0} s (steady)", opts.steady_flights(), opts.steady_seconds),
                _ => String::new(),
            };
            format!("{n} trajectories of {} blocks{steady}", opts.blocks)
        } else if which == Which::Realism {
            format!("{} flights of {:.0} s per case", opts.steady_flights(), opts.steady_seconds)
        } else if which == Which::SharedArray {
            format!("{} flights of {:.0} s per case", opts.steady_flights(), opts.steady_seconds / 6.0)
        } else {
            format!("{} trials", opts.trials)
        };
        if let Some(a) = opts.array {
            size += &format!(", {}x{} array", a.nx, a.ny);
        }
        let footer = format!(
            "{}: {size}, seed {}, {:.1} s wall; wrote {}/{}.csv and .svg\n",
            out.experiment,
            opts.seed,
            wall,
            args.out.display(),
            out.experiment
        );
        if args.json {
            eprint!("{table}{footer}");
            let obj = serde_json::json!({ "experiment": out.experiment, "rows": out.rows, "checks": out.checks });
            let mut stdout = std::io::stdout().lock();
            writeln!(stdout, "{}", serde_json::to_string(&obj)?)?;
            stdout.flush()?;
        } else {
            print!("{table}{footer}");
        }
        failed.extend(rows::failed_requirements(&out.checks).iter().map(|c| format!("{}: {}", out.experiment, c.name)));
    }
    if args.which == Which::All {
        eprintln!("all experiments: {:.1} s wall", t_all.elapsed().as_secs_f64());
    }
    // Every output is written first: a regression is looked at, not lost.
    if !failed.is_empty() {
        anyhow::bail!("{} required check(s) failed at the reference settings: {}", failed.len(), failed.join("; "));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_array_accepts_a_ula_and_refuses_a_single_element() {
        assert_eq!(parse_array("16x1"), Ok(Upa::new(16, 1)));
        assert_eq!(parse_array("1×16"), Ok(Upa::new(1, 16)));
        assert!(parse_array("1x1").is_err());
        assert!(parse_array("16x0").is_err());
    }
}
