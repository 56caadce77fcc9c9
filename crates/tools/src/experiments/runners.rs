//! The experiments' runners: seeded trajectories and single blocks of the in-process scenario, over trials in parallel (results in trial order).
use super::setup::{Declared, Sensing, Variant};
use super::options::Options;
use uavbeam_core::array::{Beam, CandidateSet};
use uavbeam_core::channel::{db_to_linear, LosChannel};
use uavbeam_core::crb::MagnitudeModel;
use uavbeam_core::scenario::{BlockRecord, Scenario};
use uavbeam_core::stats::BlockSample;
use rayon::prelude::*;

/// One block of a trajectory, reduced to what the experiments use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryBlock {
    pub err: [f64; 2],
    /// Squared horizontal position error of the tracker's estimate (m²).
    pub pos_err2: f64,
    pub true_xy: [f64; 2],
    pub est_xy: [f64; 2],
    /// Gain, SE, pilots, rounds, overhead, iterations and fallback.
    pub block: BlockSample,
}

/// A scenario block's figures for the block summaries (untimed: the
/// experiments measure outcomes, not compute; the bench times apart).
pub fn block_figures(r: &BlockRecord) -> BlockSample {
    let p = &r.report;
    BlockSample { gain: Some(r.gain), se: Some(r.se), pilots: p.pilots, rounds: p.rounds, overhead: p.overhead, iterations: p.iterations, compute_us: None, fallback: p.rejection.is_some() }
}

impl TrajectoryBlock {
    /// A scenario block reduced to what the experiments use.
    pub fn of(r: &BlockRecord) -> Self {
        let (p, t) = (r.report.pos_enu, r.truth.pos_enu);
        let (dx, dy) = (p[0] - t.x, p[1] - t.y);
        TrajectoryBlock { err: r.err(), pos_err2: dx * dx + dy * dy, true_xy: [t.x, t.y], est_xy: [p[0], p[1]], block: block_figures(r) }
    }
}

/// Run one seeded trajectory of `blocks` blocks.
pub fn run_trajectory(sensing: &Sensing, opts: &Options, v: &Variant, seed: u64, blocks: usize) -> anyhow::Result<Vec<TrajectoryBlock>> {
    let mut sc = Scenario::new(sensing.world_in(opts, seed), v.tracker(sensing, opts, Declared::TRUE), v.scheme, seed)?;
    (0..blocks).map(|_| Ok(TrajectoryBlock::of(&sc.step()?))).collect()
}

/// All trajectories of a time-series experiment: `[case][trial][variant][k]`.
/// Trial seeds depend on (seed, experiment, case, trial), not on the scheme.
pub fn run_time_series(
    experiment: &str,
    cases: &[Sensing],
    variants: &[Variant],
    opts: &Options,
) -> anyhow::Result<Vec<Vec<Vec<Vec<TrajectoryBlock>>>>> {
    let n = opts.trials;
    let pb = opts.progress_bar(experiment, (cases.len() * n) as u64);
    // Trial-major order: every stretch of the run mixes all cases, whose
    // costs differ (SNR, array), so the progress rate — and the bar's ETA —
    // is the whole run's from the start (case-major, the cheap cases ran
    // first and the ETA sat at a few seconds while the dear ones ran on).
    let nc = cases.len().max(1);
    let flat: Vec<Vec<Vec<TrajectoryBlock>>> = (0..cases.len() * n)
        .into_par_iter()
        .map(|idx| {
            let (c, i) = (idx % nc, idx / nc);
            let seed = super::options::trial_seed(opts.seed, experiment, c as u64, i as u64);
            let r = variants.iter().map(|v| run_trajectory(&cases[c], opts, v, seed, opts.blocks)).collect();
            pb.inc(1);
            r
        })
        .collect::<anyhow::Result<_>>()?;
    pb.finish_and_clear();
    // Back to [case][trial] (trial order within a case, as before).
    let mut out: Vec<Vec<Vec<Vec<TrajectoryBlock>>>> = (0..cases.len()).map(|_| Vec::with_capacity(n)).collect();
    for (idx, r) in flat.into_iter().enumerate() {
        out[idx % nc].push(r);
    }
    Ok(out)
}

/// The outcome of one block run from a fresh start (one noisy GPS fix).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OneBlock {
    pub err: [f64; 2],
    /// Gain, SE, pilots, rounds, overhead, iterations and fallback.
    pub block: BlockSample,
    /// CRB [u, v] of the beams this scheme measured (None without pilots;
    /// +∞ if singular).
    pub crb: Option<[f64; 2]>,
    /// CRB [u, v] of D_s centred on the true direction.
    pub crb_ds: [f64; 2],
    /// G_s of the candidate set.
    pub g_s: usize,
}

/// Run the first block of a seeded world (its prediction is the first GPS
/// fix) and compute the CRBs at the block's true direction, noise σ² = 1/SNR
/// and actual UAV-side coupling |a_uᴴ f|.
pub fn run_one_block(sensing: &Sensing, opts: &Options, v: &Variant, seed: u64) -> anyhow::Result<OneBlock> {
    let tp = v.tracker(sensing, opts, Declared::TRUE);
    let upa = tp.upa;
    let mut sc = Scenario::new(sensing.world_in(opts, seed), tp, v.scheme, seed)?;
    sc.fe.beam_log = Some(Vec::new());
    let r = sc.step()?;
    let beams: Vec<Beam> = sc.fe.beam_log.take().unwrap_or_default();
    let [u, v_true] = r.uv_true;
    let channel = LosChannel { upa, nu: sc.fe.nu, u, v: v_true, u_a: r.u_a };
    let model = MagnitudeModel::with_uav_amplitude(upa, channel.uav_coupling(r.u_a_hat).norm());
    let noise_var = 1.0 / db_to_linear(sensing.snr_db);
    let crb = (!beams.is_empty()).then(|| model.crb_per_axis(&beams, u, v_true, noise_var));
    let m = v.params.half_points(1.0);
    let ds = CandidateSet::grid([u, v_true], v.params.grid_step(&upa), [m, m], v.params.bits);
    let crb_ds = model.crb_per_axis(&ds.beams(), u, v_true, noise_var);
    Ok(OneBlock {
        err: r.err(),
        block: block_figures(&r),
        crb,
        crb_ds,
        g_s: ds.len(),
    })
}

/// Single-block trials for a list of points (SNR values or bit counts):
/// `[point][trial][variant]`. Every point uses the same trial seeds (the
/// same geometries and GPS errors at every SNR / bits: common random numbers).
pub fn run_points<P: Sync>(
    experiment: &str,
    points: &[P],
    variants_at: impl Fn(&P) -> (Sensing, Vec<Variant>) + Sync,
    opts: &Options,
) -> anyhow::Result<Vec<Vec<Vec<OneBlock>>>> {
    let pb = opts.progress_bar(experiment, (points.len() * opts.trials) as u64);
    // Trial-major, as in [`run_time_series`]: the points' costs differ
    // (iterations fall with SNR, G_s grows with bits).
    let np = points.len().max(1);
    let flat: Vec<Vec<OneBlock>> = (0..points.len() * opts.trials)
        .into_par_iter()
        .map(|idx| {
            let (p, i) = (idx % np, idx / np);
            let seed = super::options::trial_seed(opts.seed, experiment, 0, i as u64);
            let (sensing, variants) = variants_at(&points[p]);
            let r = variants.iter().map(|v| run_one_block(&sensing, opts, v, seed)).collect();
            pb.inc(1);
            r
        })
        .collect::<anyhow::Result<_>>()?;
    pb.finish_and_clear();
    let mut out: Vec<Vec<Vec<OneBlock>>> = (0..points.len()).map(|_| Vec::with_capacity(opts.trials)).collect();
    for (idx, r) in flat.into_iter().enumerate() {
        out[idx % np].push(r);
    }
    Ok(out)
}
