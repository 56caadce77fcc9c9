//! The accumulators that turn trials into rows (always reduced in trial order).
use super::runners::{BlockSample, OneBlock};
use super::setup::{Sensing, Variant};
use super::rows::Row;
use uavbeam_core::metrics::{se_from_mae, AngleErrors, ErrorStats};

/// Means of block samples (one scheme, one k or all k), pushed in trial order.
#[derive(Debug, Clone, Default)]
pub struct SeriesAcc {
    pub errs: AngleErrors,
    pub pos_err2: f64,
    pub gain: f64,
    pub se: f64,
    pub se_eff: f64,
    pub pilots: f64,
    pub rounds: f64,
    pub overhead: f64,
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
        self.se_eff += s.se_eff;
        self.pilots += s.pilots as f64;
        self.rounds += s.rounds as f64;
        self.overhead += s.overhead;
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
        row.se_eff = Some(self.se_eff / n);
        row.pilots = Some(self.pilots / n);
        row.rounds = Some(self.rounds / n);
        row.overhead = Some(self.overhead / n);
        row.iterations = Some(self.iterations / n);
        row.rejected = Some(self.rejected / n);
    }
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
    pub rounds: f64,
    pub overhead: f64,
    pub gain: f64,
    pub se: f64,
    pub se_eff: f64,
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
        self.rounds += b.rounds as f64;
        self.overhead += b.overhead;
        self.gain += b.gain;
        self.se += b.se;
        self.se_eff += b.se_eff;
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
        row.rounds = Some(self.rounds / n);
        row.overhead = Some(self.overhead / n);
        row.gain = Some(self.gain / n);
        row.se = Some(self.se / n);
        row.se_eff = Some(self.se_eff / n);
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
