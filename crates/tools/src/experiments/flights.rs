//! Seeded flights of a (world, declaration) case and their reduction: each (case, variant) unit flies its flights one after another into one accumulator, so rows are deterministic for any thread count without merging per-block statistics.
use super::accumulators::SeriesAcc;
use super::options::{trial_seed, Options};
use super::rows::Row;
use super::runners::TrajectoryBlock;
use super::setup::{Declared, Sensing, Variant};
use rayon::prelude::*;
use uavbeam_core::impairments::Impairments;
use uavbeam_core::scenario::{BlockRecord, Scenario, WorldParams};
use uavbeam_core::stats::{BlockStats, ErrorStats};

/// The world (sensors, impairments) and the operator's declaration of one case.
#[derive(Debug, Clone, PartialEq)]
pub struct FlightCase {
    pub sensing: Sensing,
    pub impairments: Impairments,
    pub declared: Declared,
    /// The seed stream: cases with the same key fly the same trajectories
    /// with the same sensor errors (common random numbers across
    /// declarations and profiles).
    pub seed_key: u64,
}

impl FlightCase {
    /// An ideal world told the truth.
    pub fn ideal(sensing: Sensing, seed_key: u64) -> Self {
        FlightCase { sensing, impairments: Impairments::default(), declared: Declared::TRUE, seed_key }
    }

    /// The world of one flight: the impairments draw from the flight's seed
    /// (element errors, GPS error, blockage differ between flights, not
    /// between schemes); the ideal world is left exactly as before.
    pub fn world(&self, seed: u64) -> WorldParams {
        let mut w = self.sensing.world();
        if !self.impairments.is_ideal() {
            w.impairments = Impairments { seed, ..self.impairments.clone() };
        }
        w
    }
}

/// How long each flight is, how much of its start is not scored, how many.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightPlan {
    pub blocks: usize,
    pub warmup: usize,
    pub flights: usize,
}

impl FlightPlan {
    /// Flights of `seconds`, the first `warmup_s` not scored, at the world's
    /// block period `period_s`.
    pub fn seconds(seconds: f64, warmup_s: f64, flights: usize, period_s: f64) -> Self {
        let blocks = ((seconds / period_s).round() as usize).max(1);
        let warmup = ((warmup_s / period_s).round() as usize).min(blocks - 1);
        FlightPlan { blocks, warmup, flights: flights.max(1) }
    }

    /// The row's flights, flight length and scored length.
    pub fn tag(&self, row: &mut Row, period_s: f64) {
        row.flights = Some(self.flights);
        row.flight_s = Some(self.blocks as f64 * period_s);
        row.scored_s = Some((self.blocks - self.warmup) as f64 * period_s);
    }
}

/// The calibration estimates' error against the truth per time bin of the
/// flight, averaged over flights: [mount (deg), GPS offset (m), latency (ms)].
#[derive(Debug, Clone, Default)]
pub struct CalibrationTrace {
    /// Bin width (s) and per bin the three errors.
    pub bin_s: f64,
    pub bins: Vec<[ErrorStats; 3]>,
}

impl CalibrationTrace {
    fn push(&mut self, t: f64, err: [Option<f64>; 3]) {
        let i = (t / self.bin_s).floor().max(0.0) as usize;
        if self.bins.len() <= i {
            self.bins.resize_with(i + 1, || [ErrorStats::new(), ErrorStats::new(), ErrorStats::new()]);
        }
        for (s, e) in self.bins[i].iter_mut().zip(err) {
            if let Some(e) = e {
                s.push(e);
            }
        }
    }
}

/// The tracker's calibration estimates (`BlockReport.calibration`) minus
/// the world's truth for one block: mount (deg, the norm over yaw, tilt and
/// roll), GPS offset (m, the horizontal norm) and latency (ms, absolute);
/// `None` while the tracker reports no calibration.
fn calibration_error(r: &BlockRecord, truth: &Impairments) -> [Option<f64>; 3] {
    let Some(c) = &r.report.calibration else { return [None, None, None] };
    let norm = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>().sqrt();
    // What the pilots can see: the GPS offset plus the site-survey error
    // (only their sum moves the direction), and the latency's minimum
    // (the clock alignment absorbs it: L − J).
    let offset = [0, 1].map(|k| truth.gps_offset_enu_m[k] + truth.site_error_enu_m[k]);
    [
        Some(norm(&c.mount_deg, &truth.mount_error_deg)),
        Some(norm(&c.offset_enu_m[..2], &offset)),
        Some((c.latency_ms - (truth.telemetry_latency_ms - truth.telemetry_jitter_ms)).abs()),
    ]
}

/// What one unit's flights gave.
#[derive(Debug, Clone)]
pub struct Flown {
    pub acc: SeriesAcc,
    pub calibration: CalibrationTrace,
}

/// Fly one variant through one case's flights (seeds from the case's key,
/// not the scheme's: every scheme sees the same flights).
pub fn fly(experiment: &str, case: &FlightCase, v: &Variant, opts: &Options, plan: FlightPlan) -> anyhow::Result<Flown> {
    let scored = plan.flights * (plan.blocks - plan.warmup);
    let mut acc = SeriesAcc { block: BlockStats::with_samples(scored), ..SeriesAcc::default() };
    let mut calibration = CalibrationTrace { bin_s: 1.0, bins: Vec::new() };
    for i in 0..plan.flights {
        let seed = trial_seed(opts.seed, experiment, case.seed_key, i as u64);
        let mut sc = Scenario::new(case.world(seed), v.tracker(&case.sensing, opts, case.declared), v.scheme, seed)?;
        for k in 0..plan.blocks {
            let r = sc.step()?;
            if k >= plan.warmup {
                acc.push(&TrajectoryBlock::of(&r));
            }
            calibration.push(r.truth.t, calibration_error(&r, &case.impairments));
        }
    }
    Ok(Flown { acc, calibration })
}

/// Every (case, variant) unit in parallel, each with its own plan (the
/// heavy schemes fly less), results in `[case][variant]` order. The
/// progress bar counts flights.
pub fn fly_all(
    experiment: &str,
    cases: &[FlightCase],
    variants: &[Variant],
    plan_for: impl Fn(&Variant) -> FlightPlan + Sync,
    opts: &Options,
) -> anyhow::Result<Vec<Vec<Flown>>> {
    let nv = variants.len().max(1);
    let total: usize = cases.len() * variants.iter().map(|v| plan_for(v).flights).sum::<usize>();
    let pb = opts.progress_bar(experiment, total as u64);
    let flat: Vec<Flown> = (0..cases.len() * variants.len())
        .into_par_iter()
        .map(|idx| {
            let (c, j) = (idx / nv, idx % nv);
            let plan = plan_for(&variants[j]);
            let r = fly(experiment, &cases[c], &variants[j], opts, plan);
            pb.inc(plan.flights as u64);
            r
        })
        .collect::<anyhow::Result<_>>()?;
    pb.finish_and_clear();
    let mut out: Vec<Vec<Flown>> = Vec::with_capacity(cases.len());
    let mut it = flat.into_iter();
    for _ in 0..cases.len() {
        out.push(it.by_ref().take(variants.len()).collect());
    }
    Ok(out)
}

/// A row's statistics from a unit's accumulator: means, the 5th
/// percentile of the per-block gain.
pub fn fill(acc: &SeriesAcc, row: &mut Row) {
    acc.fill(row);
    row.gain_p5 = acc.block.gain().percentile(5.0);
}
