//! What the experiments share: the paper's world and sensing cases, scheme
//! variants, the trajectory and single-block runners, and the accumulators
//! that turn trials into rows (always reduced in trial order).
use super::output::Row;
use super::Options;
use uavbeam_core::array::{Beam, CandidateSet, Lattice};
use uavbeam_core::channel::{db_to_linear, LosChannel};
use uavbeam_core::crb::MagnitudeModel;
use uavbeam_core::metrics::{se_from_mae, AngleErrors, ErrorStats};
use uavbeam_core::scenario::{Scenario, WorldParams};
use uavbeam_core::schemes::SchemeParams;
use uavbeam_core::tracker::TrackerParams;
use rayon::prelude::*;

/// The perturbation baseline's δ and η in every experiment: the library
/// defaults, tuned by the sweep `experiment hybrid --sweep-perturbation`.
pub use uavbeam_core::schemes::perturbation::{TUNED_DELTA as PERTURBATION_DELTA, TUNED_ETA as PERTURBATION_ETA};

/// Sensor accuracy and pilot SNR of one experiment case (SPEC §7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensing {
    /// GPS σ_G per horizontal axis (m).
    pub sigma_g: f64,
    /// On-board EGI position σ_G,ins (m).
    pub sigma_g_ins: f64,
    /// EGI attitude σ_I (deg).
    pub sigma_i_deg: f64,
    /// Pilot SNR per element (dB).
    pub snr_db: f64,
}

impl Sensing {
    /// The world of SPEC §7 (GS at 25 m, UAV at 200 m, x, y ~ U[10, 100] m,
    /// T_GPS = 50 ms, T_INS = 20 ms, T_p = 10 ms) with these sensor errors.
    pub fn world(&self) -> WorldParams {
        let mut w = WorldParams::default();
        w.gps.sigma_h_m = self.sigma_g;
        w.egi.sigma_pos_h_m = self.sigma_g_ins;
        w.egi.sigma_att_deg = self.sigma_i_deg;
        w.snr_db = self.snr_db;
        w
    }

    /// Tracker parameters for a scheme variant: the tracker is told the GPS σ
    /// and SNR of the case (for its predicted gain/SE only).
    pub fn tracker(&self, opts: &Options, params: &SchemeParams) -> TrackerParams {
        TrackerParams {
            scheme: params.clone(),
            predictor: opts.predictor,
            gps_sigma_h: self.sigma_g,
            nominal_snr_db: self.snr_db,
            ..TrackerParams::default()
        }
    }

    /// Fill the sensing fields of a row.
    pub fn tag(&self, row: &mut Row) {
        row.sigma_g_m = Some(self.sigma_g);
        row.sigma_g_ins_m = Some(self.sigma_g_ins);
        row.sigma_i_deg = Some(self.sigma_i_deg);
        row.snr_db = Some(self.snr_db);
    }
}

/// A scheme with its parameters and legend label.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    pub label: String,
    pub scheme: &'static str,
    pub params: SchemeParams,
}

impl Variant {
    /// The scheme with the default parameters (the paper's, and the tuned
    /// perturbation δ/η).
    pub fn plain(scheme: &'static str) -> Self {
        Variant { label: scheme.to_string(), scheme, params: SchemeParams::default() }
    }

    /// A labelled variant with modified parameters.
    pub fn with(scheme: &'static str, label: &str, f: impl FnOnce(&mut SchemeParams)) -> Self {
        let mut params = SchemeParams::default();
        f(&mut params);
        Variant { label: label.to_string(), scheme, params }
    }

    /// A row for this variant (variant label only if it differs).
    pub fn row(&self) -> Row {
        let mut r = Row::new(self.scheme);
        if self.label != self.scheme {
            r.variant = Some(self.label.clone());
        }
        r
    }
}

/// Every registered scheme as a plain variant, filtered by the options.
pub fn all_schemes(opts: &Options) -> Vec<Variant> {
    uavbeam_core::schemes::names().filter(|n| opts.wants(n)).map(Variant::plain).collect()
}

/// One block of a trajectory, reduced to what the experiments use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlockSample {
    pub err: [f64; 2],
    /// Squared horizontal position error of the tracker's estimate (m²).
    pub pos_err2: f64,
    pub true_xy: [f64; 2],
    pub est_xy: [f64; 2],
    pub gain: f64,
    pub se: f64,
    pub pilots: usize,
    pub iterations: usize,
    pub rejected: bool,
}

/// Run one seeded trajectory of `blocks` blocks.
pub fn run_trajectory(sensing: &Sensing, opts: &Options, v: &Variant, seed: u64, blocks: usize) -> anyhow::Result<Vec<BlockSample>> {
    let mut sc = Scenario::new(sensing.world(), sensing.tracker(opts, &v.params), v.scheme, seed)?;
    (0..blocks)
        .map(|_| {
            let r = sc.step()?;
            let (p, t) = (r.report.pos_enu, r.truth.pos_enu);
            let (dx, dy) = (p[0] - t.x, p[1] - t.y);
            Ok(BlockSample {
                err: r.err(),
                pos_err2: dx * dx + dy * dy,
                true_xy: [t.x, t.y],
                est_xy: [p[0], p[1]],
                gain: r.gain,
                se: r.se,
                pilots: r.report.pilots,
                iterations: r.report.iterations,
                rejected: r.report.rejection.is_some(),
            })
        })
        .collect()
}

/// All trajectories of a time-series experiment: `[case][trial][variant][k]`.
/// Trial seeds depend on (seed, experiment, case, trial), not on the scheme.
pub fn run_time_series(
    experiment: &str,
    cases: &[Sensing],
    variants: &[Variant],
    opts: &Options,
) -> anyhow::Result<Vec<Vec<Vec<Vec<BlockSample>>>>> {
    let n = opts.trials;
    let pb = opts.progress_bar(experiment, (cases.len() * n) as u64);
    let flat: Vec<Vec<Vec<BlockSample>>> = (0..cases.len() * n)
        .into_par_iter()
        .map(|idx| {
            let (c, i) = (idx / n.max(1), idx % n.max(1));
            let seed = super::trial_seed(opts.seed, experiment, c as u64, i as u64);
            let r = variants.iter().map(|v| run_trajectory(&cases[c], opts, v, seed, opts.blocks)).collect();
            pb.inc(1);
            r
        })
        .collect::<anyhow::Result<_>>()?;
    pb.finish_and_clear();
    let mut out: Vec<Vec<Vec<Vec<BlockSample>>>> = Vec::with_capacity(cases.len());
    let mut it = flat.into_iter();
    for _ in cases {
        out.push(it.by_ref().take(n).collect());
    }
    Ok(out)
}

/// Means of block samples (one scheme, one k or all k), pushed in trial order.
#[derive(Debug, Clone, Default)]
pub struct SeriesAcc {
    pub errs: AngleErrors,
    pub pos_err2: f64,
    pub gain: f64,
    pub se: f64,
    pub pilots: f64,
    pub iterations: f64,
    pub rejected: f64,
    pub n: f64,
}

impl SeriesAcc {
    pub fn push(&mut self, s: &BlockSample) {
        self.errs.u.push(s.err[0]);
        self.errs.v.push(s.err[1]);
        self.pos_err2 += s.pos_err2;
        self.gain += s.gain;
        self.se += s.se;
        self.pilots += s.pilots as f64;
        self.iterations += s.iterations as f64;
        self.rejected += s.rejected as u8 as f64;
        self.n += 1.0;
    }

    pub fn mean_gain(&self) -> f64 {
        self.gain / self.n
    }

    pub fn mean_se(&self) -> f64 {
        self.se / self.n
    }

    /// Fill the statistics fields of a row.
    pub fn fill(&self, row: &mut Row) {
        let n = self.n;
        row.trials = Some(self.errs.u.count() as usize);
        row.mse_u = Some(self.errs.u.mse());
        row.mse_v = Some(self.errs.v.mse());
        row.mae_u = Some(self.errs.u.mae());
        row.mae_v = Some(self.errs.v.mae());
        row.mae = Some(0.5 * (self.errs.u.mae() + self.errs.v.mae()));
        row.pos_rmse_m = Some((self.pos_err2 / n).sqrt());
        row.gain = Some(self.gain / n);
        row.se = Some(self.se / n);
        row.pilots = Some(self.pilots / n);
        row.iterations = Some(self.iterations / n);
        row.rejected = Some(self.rejected / n);
    }
}

/// The outcome of one block run from a fresh start (one noisy GPS fix).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OneBlock {
    pub err: [f64; 2],
    pub iterations: usize,
    pub pilots: usize,
    pub gain: f64,
    pub se: f64,
    pub rejected: bool,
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
    let tp = sensing.tracker(opts, &v.params);
    let upa = tp.upa;
    let mut sc = Scenario::new(sensing.world(), tp, v.scheme, seed)?;
    sc.fe.beam_log = Some(Vec::new());
    let r = sc.step()?;
    let beams: Vec<Beam> = sc.fe.beam_log.take().unwrap_or_default();
    let [u, v_true] = r.uv_true;
    let channel = LosChannel { upa, nu: sc.fe.nu, u, v: v_true, u_a: r.u_a };
    let model = MagnitudeModel::with_uav_amplitude(upa, channel.uav_coupling(r.u_a_hat).norm());
    let noise_var = 1.0 / db_to_linear(sensing.snr_db);
    let crb = (!beams.is_empty()).then(|| model.crb_per_axis(&beams, u, v_true, noise_var));
    let hw = v.params.half_width_factor;
    let ds = CandidateSet::around(u, v_true, hw * 2.0 / upa.nx as f64, hw * 2.0 / upa.ny as f64, Lattice::new(v.params.bits));
    let crb_ds = model.crb_per_axis(&ds.beams(), u, v_true, noise_var);
    Ok(OneBlock {
        err: r.err(),
        iterations: r.report.iterations,
        pilots: r.report.pilots,
        gain: r.gain,
        se: r.se,
        rejected: r.report.rejection.is_some(),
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
    let n = opts.trials.max(1);
    let pb = opts.progress_bar(experiment, (points.len() * opts.trials) as u64);
    let flat: Vec<Vec<OneBlock>> = (0..points.len() * opts.trials)
        .into_par_iter()
        .map(|idx| {
            let (p, i) = (idx / n, idx % n);
            let seed = super::trial_seed(opts.seed, experiment, 0, i as u64);
            let (sensing, variants) = variants_at(&points[p]);
            let r = variants.iter().map(|v| run_one_block(&sensing, opts, v, seed)).collect();
            pb.inc(1);
            r
        })
        .collect::<anyhow::Result<_>>()?;
    pb.finish_and_clear();
    let mut out = Vec::with_capacity(points.len());
    let mut it = flat.into_iter();
    for _ in points {
        out.push(it.by_ref().take(opts.trials).collect());
    }
    Ok(out)
}

/// Means over single-block trials, pushed in trial order.
#[derive(Debug, Clone, Default)]
pub struct PointAcc {
    pub errs: AngleErrors,
    pub crb_u: ErrorStats,
    pub crb_v: ErrorStats,
    pub crb_ds_u: ErrorStats,
    pub crb_ds_v: ErrorStats,
    pub iterations: f64,
    pub pilots: f64,
    pub gain: f64,
    pub se: f64,
    pub rejected: f64,
    pub g_s: usize,
    pub n: f64,
    pub has_crb: bool,
}

impl PointAcc {
    pub fn push(&mut self, b: &OneBlock) {
        self.errs.u.push(b.err[0]);
        self.errs.v.push(b.err[1]);
        if let Some(c) = b.crb {
            self.has_crb = true;
            self.crb_u.push(c[0]);
            self.crb_v.push(c[1]);
        }
        self.crb_ds_u.push(b.crb_ds[0]);
        self.crb_ds_v.push(b.crb_ds[1]);
        self.iterations += b.iterations as f64;
        self.pilots += b.pilots as f64;
        self.gain += b.gain;
        self.se += b.se;
        self.rejected += b.rejected as u8 as f64;
        self.g_s = b.g_s;
        self.n += 1.0;
    }

    pub fn fill(&self, row: &mut Row, snr_db: f64) {
        let n = self.n;
        let (mse_u, mse_v) = (self.errs.u.mse(), self.errs.v.mse());
        row.trials = Some(self.errs.u.count() as usize);
        row.mse_u = Some(mse_u);
        row.mse_v = Some(mse_v);
        if self.has_crb {
            let (cu, cv) = (self.crb_u.mean(), self.crb_v.mean());
            row.crb_u = Some(cu);
            row.crb_v = Some(cv);
            row.mse_crb_u = Some(mse_u / cu);
            row.mse_crb_v = Some(mse_v / cv);
        }
        row.crb_ds_u = Some(self.crb_ds_u.mean());
        row.crb_ds_v = Some(self.crb_ds_v.mean());
        row.mae_u = Some(self.errs.u.mae());
        row.mae_v = Some(self.errs.v.mae());
        row.mae = Some(0.5 * (self.errs.u.mae() + self.errs.v.mae()));
        row.iterations = Some(self.iterations / n);
        row.pilots = Some(self.pilots / n);
        row.gain = Some(self.gain / n);
        row.se = Some(self.se / n);
        row.se_predicted = Some(se_from_mae(self.errs.u.mae(), self.errs.v.mae(), snr_db, 8, 8, 8));
        row.rejected = Some(self.rejected / n);
        row.g_s = Some(self.g_s);
    }
}

/// Reduce `[point][trial][variant]` into one row per (point, variant).
pub fn point_rows<P>(
    points: &[P],
    results: &[Vec<Vec<OneBlock>>],
    variants_at: impl Fn(&P) -> (Sensing, Vec<Variant>),
    mut tag: impl FnMut(&P, &mut Row),
) -> Vec<Row> {
    let mut rows = Vec::new();
    for (p, trials) in points.iter().zip(results) {
        let (sensing, variants) = variants_at(p);
        for (j, v) in variants.iter().enumerate() {
            let mut acc = PointAcc::default();
            for t in trials {
                acc.push(&t[j]);
            }
            let mut row = v.row();
            row.kind = Some("point".into());
            sensing.tag(&mut row);
            if v.scheme.starts_with("gpr") {
                row.eta = Some(v.params.eta);
                row.epsilon = Some(v.params.epsilon);
            } else if v.scheme == "perturbation" {
                row.eta = Some(v.params.perturbation_eta);
                row.delta = Some(v.params.perturbation_delta);
                row.epsilon = Some(v.params.epsilon);
            }
            row.bits = Some(v.params.bits);
            acc.fill(&mut row, sensing.snr_db);
            tag(p, &mut row);
            rows.push(row);
        }
    }
    rows
}
