//! `experiment shared-array` (issue 28): 1–16 UAVs on one 8×8 / 16×16 array with R = 1 and R = 4 RF chains under the frame schedule — every scheme's pilots taken from everyone's air time — scored by sum throughput, the 5th percentile of per-vehicle throughput and the airtime bound.
//!
//! Each flight flies V vehicles at once, one [`Scenario`] each (its own
//! truth, sensors and tracker) on a common block clock, through one
//! [`FrameScheduler`]: every frame each vehicle's block runs with the pilot
//! allowance the plan gives it ([`AllowanceFrontEnd`]: a round beyond it is
//! `OutOfTime`, the scheme keeps its best estimate), then the data symbols
//! are shared (round-robin) and the timeline scored with the uplink SINR of
//! overlapping streams from the actual beams and true directions
//! ([`sinr::throughputs`]). Layouts: `spread` — the vehicles start 100 m out
//! at evenly spaced azimuths flying radially outward; `close` (R = 4, 8
//! UAVs) — the same, with vehicle 1 started 0.2 beamwidths from vehicle 0
//! on the same heading. Flights last `--seconds`/6 (10 s by default: a
//! radial flight at 100 km/h nears the field of view's edge after ~15 s),
//! the first `--warmup`/5 not scored. The airtime bound of a frame is
//! Σ_i min(1, R/V)·SE_i: the same beams' SEs with no pilots and the data
//! symbols fully shared.
use super::airtime::{accuracy, OURS};
use super::options::{trial_seed, Options};
use super::plot::{self, Panel, Series};
use super::rows::{Check, CheckKind, ExperimentOutput, Row};
use super::setup::{compared_schemes, is_heavy, Declared, Sensing, Variant};
use nalgebra::Vector3;
use rayon::prelude::*;
use std::path::Path;
use uavbeam_core::array::Upa;
use uavbeam_core::impairments::Impairments;
use uavbeam_core::motion::TruthState;
use uavbeam_core::scenario::{BlockRecord, Scenario};
use uavbeam_core::schedule::sinr::throughputs;
use uavbeam_core::schedule::{AllowanceFrontEnd, Combiner, FrameParams, FrameScheduler, Served, Streams};

pub const NAME: &str = "shared-array";
/// UAVs per array, arrays (elements per axis) and RF chains.
pub const VEHICLES: [usize; 5] = [1, 2, 4, 8, 16];
pub const ARRAYS: [usize; 2] = [8, 16];
pub const CHAINS: [usize; 2] = [1, 4];
/// Start radius of the layouts (m) and the close pair's start separation (beamwidths).
const START_RADIUS_M: f64 = 100.0;
const CLOSE_BEAMWIDTHS: f64 = 0.2;

/// One case: the array, its chains, the UAVs and how they start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Case {
    pub n: usize,
    pub chains: usize,
    pub vehicles: usize,
    pub close: bool,
    pub combiner: Combiner,
    /// The schedule's no-pairing threshold (beamwidths; 0: pair anyone).
    pub min_separation: f64,
}

impl Case {
    fn layout(&self) -> &'static str {
        match (self.close, self.min_separation > 0.0) {
            (false, _) => "spread",
            (true, true) => "close",
            (true, false) => "close-paired",
        }
    }

    /// The seed stream: every scheme and chain count flies the same flights.
    fn seed_key(&self) -> u64 {
        (self.n as u64) << 16 | (self.vehicles as u64) << 1 | self.close as u64
    }
}

/// Every case: arrays × chains × UAVs spread (MMSE across chains); on
/// R = 4 the close pair with 4 and 8 UAVs (kept apart, and paired anyway)
/// and 8 UAVs spread decoded per chain.
pub fn cases(arrays: &[usize]) -> Vec<Case> {
    let sep = FrameParams::default().min_separation;
    let base = |n, chains, vehicles| Case { n, chains, vehicles, close: false, combiner: Combiner::Mmse, min_separation: sep };
    let mut out = Vec::new();
    for &n in arrays {
        for &chains in &CHAINS {
            out.extend(VEHICLES.iter().map(|&v| base(n, chains, v)));
        }
        // Kept apart by a threshold above the pair's separation, or paired.
        for v in [4, 8] {
            out.push(Case { close: true, min_separation: 0.5, ..base(n, 4, v) });
            out.push(Case { close: true, min_separation: 0.0, ..base(n, 4, v) });
        }
        out.push(Case { combiner: Combiner::PerChain, ..base(n, 4, 8) });
    }
    out
}

/// The start states: radially outward from `START_RADIUS_M` at evenly
/// spaced azimuths (a random rotation per flight), at the mean speed.
fn starts(case: &Case, sensing: &Sensing, flight_seed: u64) -> Vec<TruthState> {
    let m = sensing.world().motion;
    let rot = (flight_seed % 3600) as f64 / 3600.0 * std::f64::consts::TAU;
    let (z, speed) = (m.z_enu(), m.mean_speed_kmh / 3.6);
    let step = std::f64::consts::TAU / case.vehicles as f64;
    (0..case.vehicles)
        .map(|i| {
            let mut az = rot + step * i as f64;
            if case.close && i == 1 {
                // CLOSE_BEAMWIDTHS (2/n in u per beamwidth) at the start radius.
                let r_uv = START_RADIUS_M / START_RADIUS_M.hypot(z);
                az = rot + 2.0 * (CLOSE_BEAMWIDTHS * 2.0 / case.n as f64 / (2.0 * r_uv)).asin();
            }
            let p = Vector3::new(START_RADIUS_M * az.cos(), START_RADIUS_M * az.sin(), z);
            TruthState::level(0.0, p, speed, az)
        })
        .collect()
}

/// What a unit's flights gave: per scored frame the sum throughput and the
/// bound; per vehicle and flight its mean throughput; means of the rest.
#[derive(Debug, Clone, Default)]
pub struct SharedFlown {
    pub sum: Vec<f64>,
    pub bound: Vec<f64>,
    pub per_vehicle: Vec<f64>,
    pub share: f64,
    pub pilots: f64,
    pub gain: f64,
    pub se: f64,
    pub blocks: usize,
    pub refused: u64,
    /// Mean separation of vehicles 0 and 1 (beamwidths) over the scored frames.
    pub pair_separation: f64,
}

/// One frame's score: the SINR-scored throughput of each vehicle (by the
/// frame's combiner), and the bound.
fn score(recs: &[BlockRecord], frame: &uavbeam_core::schedule::FrameSchedule<usize>, upa: &Upa, params: &FrameParams) -> (Vec<f64>, f64) {
    let at: Vec<usize> = frame.allocations.iter().map(|a| a.key).collect();
    let beams: Vec<_> = at.iter().map(|&i| recs[i].report.data_beam).collect();
    let dirs: Vec<[f64; 2]> = at.iter().map(|&i| recs[i].uv_true).collect();
    // ρ: the aligned SNR (with the array gain) that gives the block's own
    // SE through the model pattern, so that a stream alone scores its SE.
    let rho: Vec<f64> = at
        .iter()
        .zip(beams.iter().zip(&dirs))
        .map(|(&i, (b, d))| (2f64.powf(recs[i].se) - 1.0) / upa.normalised_gain(b, d[0], d[1]).max(1e-12))
        .collect();
    let streams = Streams::new(upa, &beams, &dirs, &rho);
    let mut thr = vec![0.0; recs.len()];
    for (a, t) in throughputs(frame, |i, on: &[usize]| streams.sinr(params.combiner, i, on)).into_iter().enumerate() {
        thr[at[a]] = t;
    }
    let full = (params.rf_chains as f64 / recs.len() as f64).min(1.0);
    (thr, recs.iter().map(|r| full * r.se).sum())
}

/// Fly one flight of a case with one variant into `out`.
fn fly_one(case: &Case, v: &Variant, tp: &uavbeam_core::tracker::TrackerParams, (sensing, imp): (&Sensing, &Impairments), seed: u64, blocks: (usize, usize), out: &mut SharedFlown) -> anyhow::Result<()> {
    let upa = tp.upa;
    let mut fleet: Vec<Scenario> = Vec::with_capacity(case.vehicles);
    for (i, s0) in starts(case, sensing, seed).into_iter().enumerate() {
        let vseed = seed.wrapping_add(0x9E37_79B9 * (i as u64 + 1));
        let mut w = sensing.world();
        if !imp.is_ideal() {
            w.impairments = Impairments { seed: vseed, ..imp.clone() };
        }
        fleet.push(Scenario::from_state(w, tp.clone(), v.scheme, s0, vseed)?);
    }
    let symbols = tp.airtime.symbols_per_frame(tp.pilot_period_s);
    let params = FrameParams { rf_chains: case.chains, combiner: case.combiner, min_separation: case.min_separation, ..FrameParams::default() };
    let mut sched = FrameScheduler::new(params, upa, symbols);
    let keys: Vec<usize> = (0..case.vehicles).collect();
    let mut per = vec![0.0; case.vehicles];
    let (total, warmup) = blocks;
    for k in 0..total {
        let mut plan = sched.begin(&keys);
        let mut recs = Vec::with_capacity(case.vehicles);
        let mut served = Vec::with_capacity(case.vehicles);
        for (i, sc) in fleet.iter_mut().enumerate() {
            let allowance = plan.allowance(i);
            let r = sc.step_with(|tr, t, fe| tr.run_block(t, &mut AllowanceFrontEnd::new(fe, allowance)))?;
            plan.spend(i, r.report.pilots);
            served.push(Served { key: i, pilots: r.report.pilots, se: r.report.se_pred, uv: r.report.uv });
            recs.push(r);
        }
        let refused = plan.refused.len() as u64;
        let frame = sched.finish(plan, &served);
        if k < warmup {
            continue;
        }
        let (thr, bound) = score(&recs, &frame, &upa, &params);
        out.sum.push(thr.iter().sum());
        out.bound.push(bound);
        out.refused += refused;
        for (p, t) in per.iter_mut().zip(&thr) {
            *p += t;
        }
        for (a, r) in frame.allocations.iter().zip(&recs) {
            out.share += a.share;
            out.pilots += r.report.pilots as f64;
            out.gain += r.gain;
            out.se += r.se;
        }
        out.blocks += recs.len();
        if recs.len() > 1 {
            out.pair_separation += uavbeam_core::schedule::allocation::separation(&upa, recs[0].uv_true, recs[1].uv_true);
        }
    }
    let scored = (total - warmup).max(1) as f64;
    out.per_vehicle.extend(per.iter().map(|p| p / scored));
    Ok(())
}

/// Flight length and warm-up in blocks for a variant.
fn plan(opts: &Options, v: &Variant, period_s: f64) -> (usize, usize) {
    let (s, w) = (opts.steady_seconds / 6.0, opts.warmup_seconds / 5.0);
    let (s, w) = if is_heavy(v.scheme) { ((s / 5.0).max(s.min(2.0)), (w / 5.0).max(w.min(0.4))) } else { (s, w) };
    let blocks = ((s / period_s).round() as usize).max(2);
    (blocks, ((w / period_s).round() as usize).min(blocks - 1))
}

/// Fly every flight of one (case, variant) unit.
fn fly(case: &Case, v: &Variant, opts: &Options, sensing: &Sensing, imp: &Impairments) -> anyhow::Result<SharedFlown> {
    let o = Options { array: Some(Upa::new(case.n, case.n)), ..opts.clone() };
    let tp = v.tracker(sensing, &o, Declared::TRUE);
    let blocks = plan(opts, v, sensing.world().pilot_period_s);
    let mut out = SharedFlown::default();
    for f in 0..opts.steady_flights() {
        let seed = trial_seed(opts.seed, NAME, case.seed_key(), f as u64);
        fly_one(case, v, &tp, (sensing, imp), seed, blocks, &mut out)?;
    }
    Ok(out)
}

fn row(case: &Case, v: &Variant, f: &SharedFlown, sensing: &Sensing, opts: &Options) -> Row {
    let mut r = v.row();
    r.kind = Some("point".into());
    r.case = Some(format!("{}x{}", case.n, case.n));
    r.rf_chains = Some(case.chains);
    r.vehicles = Some(case.vehicles);
    r.layout = Some(case.layout().into());
    r.combiner = Some(case.combiner.name().into());
    r.snr_db = Some(sensing.snr_db);
    r.flights = Some(opts.steady_flights());
    let mean = |x: &[f64]| x.iter().sum::<f64>() / x.len().max(1) as f64;
    let (sum, bound) = (mean(&f.sum), mean(&f.bound));
    r.sum_throughput = Some(sum);
    r.throughput_bound = Some(bound);
    r.bound_ratio = Some(sum / bound);
    r.throughput_p5 = uavbeam_core::stats::percentile(&f.per_vehicle, 5.0);
    let b = f.blocks.max(1) as f64;
    r.share = Some(f.share / b);
    r.pilots = Some(f.pilots / b);
    r.gain = Some(f.gain / b);
    r.se = Some(f.se / b);
    if f.refused > 0 {
        r.todo = Some(format!("{} vehicle-frames refused by admission", f.refused));
    }
    r
}

/// The rows of every case and variant.
/// The rows, and per close-pair case flank-track's mean pair separation (beamwidths).
type RowsAndPairs = (Vec<Row>, Vec<(Case, f64)>);

fn rows(opts: &Options, sensing: &Sensing, imp: &Impairments) -> anyhow::Result<RowsAndPairs> {
    let arrays = opts.arrays.clone().unwrap_or_else(|| ARRAYS.to_vec());
    let cases = cases(&arrays);
    let units: Vec<(Case, Variant)> = cases
        .iter()
        .flat_map(|c| {
            let upa = Upa::new(c.n, c.n);
            let o = Options { array: Some(upa), ..opts.clone() };
            compared_schemes(&o).into_iter().filter(move |v| v.params.check(&upa).is_ok()).map(move |v| (*c, v))
        })
        .collect();
    let pb = opts.progress_bar(NAME, units.len() as u64);
    let flown: Vec<SharedFlown> = units
        .par_iter()
        .map(|(c, v)| {
            let r = fly(c, v, opts, sensing, imp);
            pb.inc(1);
            r
        })
        .collect::<anyhow::Result<_>>()?;
    pb.finish_and_clear();
    let seps = units.iter().zip(&flown).filter(|(u, _)| u.0.close && u.0.min_separation > 0.0 && u.1.label == OURS).map(|(u, f)| (u.0, f.pair_separation / (f.sum.len().max(1)) as f64)).collect();
    Ok((units.iter().zip(&flown).map(|((c, v), f)| row(c, v, f, sensing, opts)).collect(), seps))
}

fn find<'a>(rows: &'a [Row], label: &str, n: usize, chains: usize, vehicles: usize, layout: &str) -> Option<&'a Row> {
    find_with(rows, label, (n, chains, vehicles, layout), Combiner::Mmse)
}

fn find_with<'a>(rows: &'a [Row], label: &str, (n, chains, vehicles, layout): (usize, usize, usize, &str), c: Combiner) -> Option<&'a Row> {
    let case = format!("{n}x{n}");
    rows.iter().find(|r| {
        r.label() == label
            && r.case.as_deref() == Some(case.as_str())
            && r.rf_chains == Some(chains)
            && r.vehicles == Some(vehicles)
            && r.layout.as_deref() == Some(layout)
            && r.combiner.as_deref() == Some(c.name())
    })
}

/// What the close pair cost at `c`, and what the per-chain decoder costs.
fn close_note(rows: &[Row], c: &Case, sep: f64) -> Vec<String> {
    let (n, v) = (c.n, c.vehicles);
    let get = |layout: &str, comb| find_with(rows, OURS, (n, 4, v, layout), comb).and_then(|r| r.sum_throughput);
    let mut out = Vec::new();
    if let (Some(s), Some(cl), Some(p)) = (get("spread", Combiner::Mmse), get("close", Combiner::Mmse), get("close-paired", Combiner::Mmse)) {
        out.push(format!(
            "{n}x{n} R=4, {v} UAVs, two of them {sep:.2} beamwidths apart on average: kept apart they take turns on one chain's time, sum throughput {cl:.3} ({:+.1} % from spread {s:.3}); paired anyway {p:.3} ({:+.1} %)",
            100.0 * (cl / s - 1.0),
            100.0 * (p / s - 1.0)
        ));
    }
    if let (Some(s), Some(p)) = (get("spread", Combiner::Mmse), get("spread", Combiner::PerChain)) {
        out.push(format!("{n}x{n} R=4, {v} UAVs spread, decoded per chain (the sidelobe leakage all interference): sum throughput {p:.3}, {:+.1} % from MMSE", 100.0 * (p / s - 1.0)));
    }
    out
}

/// The targets on 8×8, reported (a Monte Carlo of a few flights
/// is not enforced).
fn checks(rows: &[Row]) -> Vec<Check> {
    let mut out = Vec::new();
    let ours = |c, v, l| find(rows, OURS, 8, c, v, l);
    if let Some(r) = ours(1, 8, "spread") {
        out.push(Check::at_least("flank-track sum throughput / airtime bound, 8x8 R=1 8 UAVs", r.bound_ratio.unwrap_or(f64::NAN), 0.99, CheckKind::Requirement));
        if let Some(h) = find(rows, "gpr-hybrid", 8, 1, 8, "spread") {
            let x = r.sum_throughput.unwrap_or(f64::NAN) / h.sum_throughput.unwrap_or(f64::NAN);
            out.push(Check::at_least("flank-track / gpr-hybrid sum throughput, 8x8 R=1 8 UAVs", x, 1.3, CheckKind::Requirement));
        }
        if let Some(r4) = ours(4, 8, "spread") {
            let x = r4.sum_throughput.unwrap_or(f64::NAN) / r.sum_throughput.unwrap_or(f64::NAN);
            out.push(Check::at_least("flank-track sum throughput R=4 / R=1, 8x8 8 UAVs spread", x, 3.5, CheckKind::Requirement));
        }
    }
    out
}

pub fn run(opts: &Options) -> anyhow::Result<ExperimentOutput> {
    let snr = opts.snrs.as_ref().and_then(|s| s.first().copied()).unwrap_or(10.0);
    let sensing = accuracy("poor", snr);
    let imp = opts.impairments.clone().unwrap_or_default();
    let (rows, seps) = rows(opts, &sensing, &imp)?;
    let checks = checks(&rows);
    let mut notes = vec![format!(
        "{} flight(s) per case of {:.0} s ({:.0} s not scored; heavy schemes a fifth), {snr:+.0} dB, poor accuracy, world {}; round-robin, min_share 0.02, min_separation 0.25 beamwidths (close: 0.5, close-paired: 0), MMSE across the chains unless said",
        opts.steady_flights(),
        opts.steady_seconds / 6.0,
        opts.warmup_seconds / 5.0,
        if imp.is_ideal() { "ideal" } else { "as given" }
    )];
    for (c, sep) in seps {
        notes.extend(close_note(&rows, &c, sep));
    }
    Ok(ExperimentOutput {
        experiment: NAME,
        rows,
        table_columns: vec!["scheme", "variant", "case", "rf_chains", "combiner", "vehicles", "layout", "pilots", "gain", "share", "sum_throughput", "throughput_p5", "throughput_bound", "bound_ratio"],
        table_kinds: vec!["point"],
        notes,
        extra_csv: Vec::new(),
        checks,
    })
}

/// Sum throughput and the per-vehicle p5 vs UAVs per (array, chains), spread layout.
pub fn plot(out: &ExperimentOutput, path: &Path) -> anyhow::Result<()> {
    let pts: Vec<&Row> = out.rows.iter().filter(|r| r.is_kind("point") && r.layout.as_deref() == Some("spread") && r.combiner.as_deref() == Some("mmse")).collect();
    let mut keys: Vec<(String, usize)> = Vec::new();
    let mut labels: Vec<String> = Vec::new();
    for r in &pts {
        let k = (r.case.clone().unwrap_or_default(), r.rf_chains.unwrap_or(1));
        if !keys.contains(&k) {
            keys.push(k);
        }
        if !labels.iter().any(|l| l == r.label()) {
            labels.push(r.label().to_string());
        }
    }
    let mut panels = Vec::new();
    for (case, chains) in &keys {
        let here: Vec<&&Row> = pts.iter().filter(|r| r.case.as_ref() == Some(case) && r.rf_chains == Some(*chains)).collect();
        let mut s = Panel::new(format!("Sum throughput, {case}, R = {chains}"), "UAVs on the array", "bit/s/Hz");
        let mut p = Panel::new(format!("Per-vehicle throughput p5, {case}, R = {chains}"), "UAVs on the array", "bit/s/Hz (log10)").log();
        for l in &labels {
            let mine: Vec<&&&Row> = here.iter().filter(|r| r.label() == l).collect();
            let sum: Vec<(f64, f64)> = mine.iter().filter_map(|r| Some((r.vehicles? as f64, r.sum_throughput?))).collect();
            let p5: Vec<(f64, f64)> = mine.iter().filter_map(|r| Some((r.vehicles? as f64, r.throughput_p5?))).filter(|x| x.1 > 0.0).collect();
            if !sum.is_empty() {
                s.push(Series::new(l.clone(), sum));
            }
            if !p5.is_empty() {
                p.push(Series::new(l.clone(), p5));
            }
        }
        if let Some(b) = here.iter().filter(|r| r.scheme == OURS && r.variant.is_none()).map(|r| Some((r.vehicles? as f64, r.throughput_bound?))).collect::<Option<Vec<_>>>() {
            s.push(Series::new("airtime bound (flank-track's SE, no pilots)", b).dashed());
        }
        panels.push(s);
        panels.push(p);
    }
    plot::draw_shared(path, "One array, many UAVs: every scheme's pilots paid from everyone's air time", &panels, 2, (640, 400), 4)
}
