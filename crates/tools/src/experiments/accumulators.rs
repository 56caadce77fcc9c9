//! The accumulators that turn trials into rows (always reduced in trial order): the core's block summary plus the experiments' own error statistics.
use super::runners::{OneBlock, TrajectoryBlock};
use super::setup::{Sensing, Variant};
use super::rows::Row;
use uavbeam_core::metrics::{se_from_mae, AngleErrors, ErrorStats};
use uavbeam_core::stats::BlockStats;

/// The per-axis error fields of a row.
fn fill_errors(errs: &AngleErrors, row: &mut Row) {
    row.trials = Some(errs.u.count() as usize);
    row.mse_u = Some(errs.u.mse());
    row.mse_v = Some(errs.v.mse());
    row.mae_u = Some(errs.u.mae());
    row.mae_v = Some(errs.v.mae());
    row.mae = Some(0.5 * (errs.u.mae() + errs.v.mae()));
}

/// The per-block means of a row (gain, SE, pilots, …, rejected share).
fn fill_blocks(b: &BlockStats, row: &mut Row) {
    row.gain = Some(b.gain().mean());
    row.se = Some(b.se().mean());
    row.se_eff = Some(b.se_eff().mean());
    row.pilots = Some(b.pilots().mean());
    row.rounds = Some(b.rounds().mean());
    row.overhead = Some(b.overhead().mean());
    row.iterations = Some(b.iterations().mean());
    row.rejected = Some(b.fallback_share());
}

/// Means of trajectory blocks (one scheme, one k or all k), pushed in trial order.
#[derive(Debug, Clone, Default)]
pub struct SeriesAcc {
    pub errs: AngleErrors,
    pub pos_err2: f64,
    pub block: BlockStats,
}

impl SeriesAcc {
    pub fn push(&mut self, s: &TrajectoryBlock) {
        self.errs.u.push(s.err[0]);
        self.errs.v.push(s.err[1]);
        self.pos_err2 += s.pos_err2;
        self.block.push(&s.block);
    }

    /// Fill the statistics fields of a row.
    pub fn fill(&self, row: &mut Row) {
        fill_errors(&self.errs, row);
        row.pos_rmse_m = Some((self.pos_err2 / self.block.blocks() as f64).sqrt());
        fill_blocks(&self.block, row);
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
    pub block: BlockStats,
    pub g_s: usize,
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
        self.block.push(&b.block);
        self.g_s = b.g_s;
    }

    pub fn fill(&self, row: &mut Row, snr_db: f64) {
        fill_errors(&self.errs, row);
        if self.has_crb {
            let (cu, cv) = (self.crb_u.mean(), self.crb_v.mean());
            row.crb_u = Some(cu);
            row.crb_v = Some(cv);
            row.mse_crb_u = Some(self.errs.u.mse() / cu);
            row.mse_crb_v = Some(self.errs.v.mse() / cv);
        }
        row.crb_ds_u = Some(self.crb_ds_u.mean());
        row.crb_ds_v = Some(self.crb_ds_v.mean());
        fill_blocks(&self.block, row);
        row.se_predicted = Some(se_from_mae(self.errs.u.mae(), self.errs.v.mae(), snr_db, 8, 8, 8));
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
