//! `uavbeam bench tracker`: the per-block compute time of every scheme (median, p99, ratio to the dense-GP baseline).
//!
//! `uavbeam bench tracker [--blocks N] [--seed S] [--json]` runs every scheme
//! (and the dense-GP gpr-hybrid baseline) for N consecutive pilot blocks of
//! the same seeded moving scenario on this thread and reports the per-block
//! compute time: median, p99, mean and max, with ratios to the dense baseline.
//!
//! *Compute* is the wall time of [`Tracker::run_block`] minus the time spent
//! inside the front end (the simulator's pilot synthesis stands in for
//! hardware, whose cost is not the ground station's). The world is
//! [`BenchWorld`], a [`uavbeam_core::scenario::Scenario`] whose block runs with its
//! front end wrapped by a timer (`tests/tracker_bench.rs` checks that both
//! produce identical reports). The GP schemes' internal timers
//! ([`profile`]) split the GP time into fit, ascent and appends.
use uavbeam_core::frontend::{FrontEnd, FrontEndError, Measurement, SteerAck};
use uavbeam_core::motion::TruthState;
use uavbeam_core::scenario::{BlockRecord, ScenarioError, WorldParams};
use uavbeam_core::schemes::gp::profile::{self, GpProfile};
use uavbeam_core::schemes::GpBackend;
use crate::experiments::runners::block_figures;
use uavbeam_core::stats::{percentile_sorted, BlockStats};
use uavbeam_core::tracker::TrackerParams;
use uavbeam_core::array::Beam;
use serde::Serialize;
use std::io::Write as _;
use std::time::Instant;

#[derive(Debug, Clone, clap::Args)]
pub struct TrackerBenchArgs {
    /// Consecutive pilot blocks per scheme (T_p = 10 ms each).
    #[arg(long, default_value_t = 300, value_parser = uavbeam_station::config::flags::count, allow_hyphen_values = true)]
    pub blocks: usize,
    /// Blocks for the dense-GP baseline (~0.25 s each; the first blocks of
    /// the same seeded run).
    #[arg(long, default_value_t = 40)]
    pub dense_blocks: usize,
    /// Scenario seed (start position, motion, sensor and pilot noise).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
    /// GPS σ per horizontal axis (m); the EGI position σ is set equal.
    #[arg(long, default_value_t = 5.0, value_parser = uavbeam_station::config::flags::non_negative, allow_hyphen_values = true)]
    pub sigma_g: f64,
    /// Pilot SNR per element (dB).
    #[arg(long, default_value_t = 10.0, value_parser = uavbeam_station::config::flags::snr_db, allow_hyphen_values = true)]
    pub snr_db: f64,
    /// Only these schemes (comma-separated; `gpr-hybrid-dense` is the baseline).
    #[arg(long, value_delimiter = ',')]
    pub schemes: Option<Vec<String>>,
    /// Override the GP optimiser's relative lml stop (default: the scheme default, 1e-6).
    #[arg(long, value_parser = uavbeam_station::config::flags::positive, allow_hyphen_values = true)]
    pub gp_ftol: Option<f64>,
    /// Write every block's timings to this CSV file.
    #[arg(long)]
    pub dump_blocks: Option<std::path::PathBuf>,
}

/// The name of the dense-GP gpr-hybrid baseline in bench output.
pub const DENSE_BASELINE: &str = "gpr-hybrid-dense";

/// CPU time consumed by the calling thread (ns): unaffected by preemption,
/// so on a shared machine it isolates the algorithm's own tail from the
/// scheduler's. Falls back to a monotonic wall clock off Linux.
pub fn thread_cpu_ns() -> u64 {
    #[cfg(target_os = "linux")]
    {
        let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
        // SAFETY: `ts` is a valid, writable timespec; the clock id is a constant.
        let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
        if rc == 0 {
            return ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64;
        }
    }
    monotonic_ns()
}

/// A monotonic wall clock (ns since its first use): the clock the GP
/// schemes' profiler is given (the core reads none of its own).
pub fn monotonic_ns() -> u64 {
    static T0: std::sync::OnceLock<Instant> = std::sync::OnceLock::new();
    T0.get_or_init(Instant::now).elapsed().as_nanos() as u64
}

/// A front end wrapper that accumulates the time spent inside the front end.
pub struct TimedFrontEnd<'a> {
    pub inner: &'a mut dyn FrontEnd,
    pub ns: u64,
}

impl FrontEnd for TimedFrontEnd<'_> {
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        let t0 = Instant::now();
        let r = self.inner.measure(beams);
        self.ns += t0.elapsed().as_nanos() as u64;
        r
    }
    fn steer(&mut self, beam: &Beam) -> Result<SteerAck, FrontEndError> {
        let t0 = Instant::now();
        let r = self.inner.steer(beam);
        self.ns += t0.elapsed().as_nanos() as u64;
        r
    }
}

/// The simulated world of [`uavbeam_core::scenario::Scenario`], step for step (same
/// seed → same truth, sensors, pilots and tracker decisions), with the
/// tracker's front end wrapped by a [`TimedFrontEnd`].
pub struct BenchWorld {
    pub scenario: uavbeam_core::scenario::Scenario,
}

/// One block of a [`BenchWorld`] with its timings.
pub struct TimedBlock {
    pub record: BlockRecord,
    /// Wall time of `Tracker::run_block` (ns).
    pub total_ns: u64,
    /// Thread CPU time of `Tracker::run_block` (ns).
    pub cpu_ns: u64,
    /// Of which inside the front end (ns).
    pub frontend_ns: u64,
}

impl TimedBlock {
    /// Tracker compute excluding the front end (ns).
    pub fn compute_ns(&self) -> u64 {
        self.total_ns.saturating_sub(self.frontend_ns)
    }

    /// Tracker CPU time excluding the front end (ns).
    pub fn compute_cpu_ns(&self) -> u64 {
        self.cpu_ns.saturating_sub(self.frontend_ns)
    }
}

impl BenchWorld {
    /// As [`uavbeam_core::scenario::Scenario::new`].
    pub fn new(world: WorldParams, tp: TrackerParams, scheme: &str, seed: u64) -> Result<Self, ScenarioError> {
        Ok(BenchWorld { scenario: uavbeam_core::scenario::Scenario::new(world, tp, scheme, seed)? })
    }

    pub fn truth(&self) -> &TruthState {
        self.scenario.truth()
    }

    /// [`uavbeam_core::scenario::Scenario::step`], timing the tracker's block and
    /// the time it spends inside the front end.
    pub fn step(&mut self) -> Result<TimedBlock, ScenarioError> {
        let (mut total_ns, mut cpu_ns, mut frontend_ns) = (0, 0, 0);
        let record = self.scenario.step_with(|tracker, t, fe| {
            let mut timed = TimedFrontEnd { inner: fe, ns: 0 };
            let (c0, t0) = (thread_cpu_ns(), Instant::now());
            let report = tracker.run_block(t, &mut timed);
            total_ns = t0.elapsed().as_nanos() as u64;
            cpu_ns = thread_cpu_ns().saturating_sub(c0);
            frontend_ns = timed.ns;
            report
        })?;
        Ok(TimedBlock { record, total_ns, cpu_ns, frontend_ns })
    }
}

/// Order statistics of per-block times (µs).
#[derive(Debug, Clone, Copy, Serialize, PartialEq, Default)]
pub struct Stats {
    pub median_us: f64,
    pub p99_us: f64,
    pub mean_us: f64,
    pub max_us: f64,
}

impl Stats {
    /// Percentiles of `ns` by the core's one definition
    /// ([`percentile_sorted`]); NaN when empty.
    pub fn of(ns: &[u64]) -> Stats {
        let mut v: Vec<f64> = ns.iter().map(|&x| x as f64 / 1e3).collect();
        v.sort_by(f64::total_cmp);
        let q = |p: f64| percentile_sorted(&v, p).unwrap_or(f64::NAN);
        Stats {
            median_us: q(50.0),
            p99_us: q(99.0),
            mean_us: v.iter().sum::<f64>() / v.len() as f64,
            max_us: v.last().copied().unwrap_or(f64::NAN),
        }
    }
}

/// Where a GP scheme's block time goes, from the schemes' timers: per-block
/// medians (robust to the odd preempted block on a shared machine) and means
/// (µs; wall time), phase by phase.
#[derive(Debug, Clone, Copy, Serialize, PartialEq, Default)]
pub struct Breakdown {
    /// Hyperparameter optimisation and final fit.
    pub fit: Stats,
    /// Optimiser objective evaluations per block (mean).
    pub fit_evals: f64,
    /// Ascent: posterior mean/gradient, clamping, bookkeeping.
    pub ascent: Stats,
    /// Appending the measured iterates to the GP.
    pub append: Stats,
    /// gpr-ml's pattern fit.
    pub ml_fit: Stats,
    /// The rest of the tracker's block (candidate set, beams, normalisation,
    /// prediction, position update, phase codes): per-block compute minus the above.
    pub other: Stats,
}

/// One scheme's results.
#[derive(Debug, Clone, Serialize)]
pub struct SchemeBench {
    pub scheme: String,
    pub blocks: usize,
    /// Tracker wall time per block, front end excluded.
    pub compute: Stats,
    /// Same, excluding the first (cold-start) block.
    pub steady: Stats,
    /// Thread CPU time per block, front end excluded (immune to preemption;
    /// includes ~0.5 µs of clock reads).
    pub cpu: Stats,
    pub first_block_us: f64,
    /// Front-end (simulator) time per block, for reference (µs).
    pub frontend_mean_us: f64,
    /// scheme ÷ dense baseline, wall median / p99 / mean (if measured).
    pub ratio_median: Option<f64>,
    pub ratio_p99: Option<f64>,
    pub ratio_mean: Option<f64>,
    /// scheme ÷ dense baseline, CPU median / p99.
    pub ratio_cpu_median: Option<f64>,
    pub ratio_cpu_p99: Option<f64>,
    /// scheme ÷ gpr-hybrid (the paper's scheme, measured in the same run),
    /// wall median / p99.
    pub vs_hybrid_median: Option<f64>,
    pub vs_hybrid_p99: Option<f64>,
    pub breakdown: Breakdown,
    pub pilots_mean: f64,
    /// Mean measurement rounds, pilot air-time overhead and effective SE
    /// (1 − overhead)·SE per block.
    pub rounds_mean: f64,
    pub overhead_mean: f64,
    pub se_eff_mean: f64,
    pub iterations_mean: f64,
    /// RMS per-axis angle error and mean achieved gain (sanity: same world).
    pub rmse: f64,
    pub gain_mean: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct TrackerBenchReport {
    pub seed: u64,
    pub blocks: usize,
    pub sigma_g_m: f64,
    pub snr_db: f64,
    pub g_s: usize,
    pub gp_ftol: f64,
    pub schemes: Vec<SchemeBench>,
    pub command: String,
}

/// The bench world: σ_G = σ_G,ins = `sigma_g`, σ_I = 0.05°, `snr_db`.
pub fn bench_world(sigma_g: f64, snr_db: f64) -> WorldParams {
    let mut w = WorldParams::default();
    w.gps.sigma_h_m = sigma_g;
    w.egi.sigma_pos_h_m = sigma_g;
    w.egi.sigma_att_deg = 0.05;
    w.snr_db = snr_db;
    w
}

/// Run one scheme (`gpr-hybrid-dense` = gpr-hybrid on the dense GP) for
/// `blocks` blocks of the seeded world.
pub fn bench_scheme(
    name: &str,
    world: &WorldParams,
    base: &TrackerParams,
    blocks: usize,
    seed: u64,
    mut dump: Option<&mut dyn std::io::Write>,
) -> anyhow::Result<SchemeBench> {
    let mut tp = base.clone();
    let scheme = if name == DENSE_BASELINE {
        tp.scheme.gp_fit.backend = GpBackend::Dense;
        "gpr-hybrid"
    } else {
        name
    };
    let mut w = BenchWorld::new(world.clone(), tp, scheme, seed)?;
    let (mut compute, mut cpu, mut fe) = (Vec::with_capacity(blocks), Vec::with_capacity(blocks), 0u64);
    // Per-block phase times: fit, ascent, append, ml-fit, other.
    let mut phase: [Vec<u64>; 5] = Default::default();
    let mut e2 = 0.0;
    let mut figures = BlockStats::new();
    profile::start(monotonic_ns);
    let mut prev = profile::snapshot();
    for _ in 0..blocks {
        let b = w.step()?;
        compute.push(b.compute_ns());
        cpu.push(b.compute_cpu_ns());
        fe += b.frontend_ns;
        let now = profile::snapshot();
        let d = [
            now.fit_ns - prev.fit_ns,
            now.ascent_ns - prev.ascent_ns,
            now.append_ns - prev.append_ns,
            now.ml_fit_ns - prev.ml_fit_ns,
        ];
        for (v, x) in phase.iter_mut().zip(d) {
            v.push(x);
        }
        phase[4].push(b.compute_ns().saturating_sub(d.iter().sum()));
        let r = &b.record;
        if let Some(out) = dump.as_mut() {
            writeln!(
                out,
                "{name},{},{},{},{},{},{},{},{},{}",
                r.report.k,
                b.compute_ns(),
                b.compute_cpu_ns(),
                b.frontend_ns,
                d[0],
                now.fit_evals - prev.fit_evals,
                d[1],
                d[2],
                d[3]
            )?;
        }
        prev = now;
        figures.push(&block_figures(r));
        let e = r.err();
        e2 += e[0] * e[0] + e[1] * e[1];
    }
    let prof: GpProfile = profile::stop();
    let n = blocks.max(1) as f64;
    let breakdown = Breakdown {
        fit: Stats::of(&phase[0]),
        fit_evals: prof.fit_evals as f64 / n,
        ascent: Stats::of(&phase[1]),
        append: Stats::of(&phase[2]),
        ml_fit: Stats::of(&phase[3]),
        other: Stats::of(&phase[4]),
    };
    Ok(SchemeBench {
        scheme: name.to_string(),
        blocks,
        compute: Stats::of(&compute),
        steady: Stats::of(compute.get(1..).unwrap_or(&[])),
        cpu: Stats::of(&cpu),
        first_block_us: compute.first().map_or(f64::NAN, |&x| x as f64 / 1e3),
        frontend_mean_us: fe as f64 / n / 1e3,
        ratio_median: None,
        ratio_p99: None,
        ratio_mean: None,
        ratio_cpu_median: None,
        ratio_cpu_p99: None,
        vs_hybrid_median: None,
        vs_hybrid_p99: None,
        breakdown,
        pilots_mean: figures.pilots().mean(),
        rounds_mean: figures.rounds().mean(),
        overhead_mean: figures.overhead().mean(),
        se_eff_mean: figures.se_eff().mean(),
        iterations_mean: figures.iterations().mean(),
        rmse: (e2 / n / 2.0).sqrt(),
        gain_mean: figures.gain().mean(),
    })
}

/// The whole tracker benchmark.
pub fn tracker_bench(a: &TrackerBenchArgs) -> anyhow::Result<TrackerBenchReport> {
    anyhow::ensure!(a.blocks >= 1, "--blocks must be at least 1");
    let world = bench_world(a.sigma_g, a.snr_db);
    let mut tp = TrackerParams::default();
    if let Some(f) = a.gp_ftol {
        anyhow::ensure!(f > 0.0 && f.is_finite(), "--gp-ftol must be positive");
        tp.scheme.gp_fit.ftol = f;
    }
    let mut names: Vec<String> = uavbeam_core::schemes::names().map(String::from).collect();
    names.push(DENSE_BASELINE.to_string());
    if let Some(only) = &a.schemes {
        for s in only {
            anyhow::ensure!(names.contains(s), "unknown scheme {s:?} (expected one of {})", names.join(", "));
        }
        names.retain(|n| only.contains(n));
    }
    // Warm-up (caches, frequency): a few blocks of gpr-hybrid, not recorded.
    bench_scheme("gpr-hybrid", &world, &tp, 20.min(a.blocks), a.seed, None)?;
    let mut dump = match &a.dump_blocks {
        Some(p) => {
            let mut f = std::io::BufWriter::new(std::fs::File::create(p)?);
            writeln!(f, "scheme,k,compute_ns,cpu_ns,frontend_ns,fit_ns,fit_evals,ascent_ns,append_ns,ml_fit_ns")?;
            Some(f)
        }
        None => None,
    };
    let mut out = Vec::new();
    for name in &names {
        let blocks = if name == DENSE_BASELINE { a.dense_blocks.clamp(1, a.blocks) } else { a.blocks };
        out.push(bench_scheme(name, &world, &tp, blocks, a.seed, dump.as_mut().map(|d| d as &mut dyn std::io::Write))?);
    }
    if let Some((base, base_cpu)) = out.iter().find(|s| s.scheme == DENSE_BASELINE).map(|s| (s.compute, s.cpu)) {
        for s in &mut out {
            s.ratio_median = Some(s.compute.median_us / base.median_us);
            s.ratio_p99 = Some(s.compute.p99_us / base.p99_us);
            s.ratio_mean = Some(s.compute.mean_us / base.mean_us);
            s.ratio_cpu_median = Some(s.cpu.median_us / base_cpu.median_us);
            s.ratio_cpu_p99 = Some(s.cpu.p99_us / base_cpu.p99_us);
        }
    }
    if let Some(h) = out.iter().find(|s| s.scheme == "gpr-hybrid").map(|s| s.compute) {
        for s in &mut out {
            s.vs_hybrid_median = Some(s.compute.median_us / h.median_us);
            s.vs_hybrid_p99 = Some(s.compute.p99_us / h.p99_us);
        }
    }
    let g_s = uavbeam_core::schemes::BlockContext::new(1, 0.0, [0.0, 0.0], tp.upa, &tp.scheme, 1.0)
        .candidate_set()
        .len();
    Ok(TrackerBenchReport {
        seed: a.seed,
        blocks: a.blocks,
        sigma_g_m: a.sigma_g,
        snr_db: a.snr_db,
        g_s,
        gp_ftol: tp.scheme.gp_fit.ftol,
        schemes: out,
        command: format!(
            "uavbeam bench tracker --blocks {} --dense-blocks {} --seed {}{}",
            a.blocks,
            a.dense_blocks,
            a.seed,
            a.gp_ftol.map_or(String::new(), |f| format!(" --gp-ftol {f:e}"))
        ),
    })
}

impl TrackerBenchReport {
    /// Plain-text tables.
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let r = |x: Option<f64>| {
            x.map_or("-".to_string(), |v| if v >= 0.01 { format!("{v:.3}") } else { format!("{v:.2e}") })
        };
        let _ = writeln!(
            s,
            "tracker compute per block, front end excluded, one thread — seed {}, G_s = {}, σ_G = {} m, {} dB, GP ftol {:e}",
            self.seed, self.g_s, self.sigma_g_m, self.snr_db, self.gp_ftol
        );
        let _ = writeln!(
            s,
            "ratios: ÷ = scheme ÷ {DENSE_BASELINE} (the same gpr-hybrid on the dense Cholesky GP); ÷hyb = scheme ÷ gpr-hybrid (wall)\n"
        );
        let _ = writeln!(
            s,
            "{:<18} {:>6} | {:>9} {:>9} {:>9} {:>9} | {:>8} {:>8} {:>8} | {:>9} {:>9} {:>9} | {:>8} {:>8} | {:>8} {:>8} | {:>6} {:>6} {:>6} {:>5} {:>7} {:>6} {:>7}",
            "", "", "wall", "", "", "", "", "", "", "cpu", "", "", "", "", "", "", "", "", "", "", "", "", ""
        );
        let _ = writeln!(
            s,
            "{:<18} {:>6} | {:>9} {:>9} {:>9} {:>9} | {:>8} {:>8} {:>8} | {:>9} {:>9} {:>9} | {:>8} {:>8} | {:>8} {:>8} | {:>6} {:>6} {:>6} {:>5} {:>7} {:>6} {:>7}",
            "scheme", "blocks", "median µs", "p99 µs", "mean µs", "max µs", "÷ med", "÷ p99", "÷ mean", "median µs", "p99 µs", "mean µs",
            "÷ med", "÷ p99", "÷hyb med", "÷hyb p99", "pilots", "rounds", "air %", "iters", "rmse", "gain", "SE_eff"
        );
        for b in &self.schemes {
            let _ = writeln!(
                s,
                "{:<18} {:>6} | {:>9.1} {:>9.1} {:>9.1} {:>9.1} | {:>8} {:>8} {:>8} | {:>9.1} {:>9.1} {:>9.1} | {:>8} {:>8} | {:>8} {:>8} | {:>6.1} {:>6.2} {:>6.2} {:>5.2} {:>7.5} {:>6.4} {:>7.3}",
                b.scheme,
                b.blocks,
                b.compute.median_us,
                b.compute.p99_us,
                b.compute.mean_us,
                b.compute.max_us,
                r(b.ratio_median),
                r(b.ratio_p99),
                r(b.ratio_mean),
                b.cpu.median_us,
                b.cpu.p99_us,
                b.cpu.mean_us,
                r(b.ratio_cpu_median),
                r(b.ratio_cpu_p99),
                r(b.vs_hybrid_median),
                r(b.vs_hybrid_p99),
                b.pilots_mean,
                b.rounds_mean,
                100.0 * b.overhead_mean,
                b.iterations_mean,
                b.rmse,
                b.gain_mean,
                b.se_eff_mean
            );
        }
        let _ = writeln!(s, "\nwhere the time goes (GP schemes' timers, wall µs per block: median / mean):");
        let _ = writeln!(
            s,
            "{:<18} {:>15} {:>6} {:>15} {:>15} {:>15} {:>15} {:>9}",
            "scheme", "fit", "evals", "ascent", "appends", "ml-fit", "other", "first blk"
        );
        let m = |x: &Stats| format!("{:.1} / {:.1}", x.median_us, x.mean_us);
        for b in self.schemes.iter().filter(|b| b.breakdown.fit.mean_us > 0.0) {
            let d = &b.breakdown;
            let _ = writeln!(
                s,
                "{:<18} {:>15} {:>6.2} {:>15} {:>15} {:>15} {:>15} {:>9.1}",
                b.scheme,
                m(&d.fit),
                d.fit_evals,
                m(&d.ascent),
                m(&d.append),
                m(&d.ml_fit),
                m(&d.other),
                b.first_block_us
            );
        }
        let _ = writeln!(s, "\nreproduce: {}", self.command);
        s
    }
}
