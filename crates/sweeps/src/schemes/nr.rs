//! `nr-beam-mgmt` on a codebook: 3GPP-style beam management — a P1 sweep of every `stride`-th beam every `p1_period` samples or on beam failure, then a P3 refinement of the serving beam and its neighbours every sample.
use super::neighbours::Neighbours;
use super::{strongest, Step, SweepScheme};
use crate::frontend::DatasetFrontEnd;
use uavbeam_core::frontend::FrontEndError;

/// Serving beam this far (dB) below its reference is a failure instance;
/// this many in a row declare beam failure (a P1 sweep at the next sample).
pub const FAILURE_DB: f64 = 6.0;
pub const FAILURE_COUNT: u32 = 2;

pub struct NrBeamMgmt {
    stride: usize,
    p1_period: usize,
    nb: Neighbours,
    serving: Option<usize>,
    since_p1: usize,
    ref_db: f64,
    failures: u32,
}

impl NrBeamMgmt {
    pub fn new(stride: usize, p1_period: usize, dirs: &[[f64; 2]]) -> Self {
        NrBeamMgmt { stride: stride.max(1), p1_period: p1_period.max(1), nb: Neighbours::new(dirs), serving: None, since_p1: 0, ref_db: f64::NAN, failures: 0 }
    }

    /// P1: every stride-th beam along u, then P2 around the best of them.
    fn p1(&mut self, fe: &mut DatasetFrontEnd) -> Result<usize, FrontEndError> {
        let n = self.nb.len();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| self.nb.dir(a)[0].total_cmp(&self.nb.dir(b)[0]));
        let coarse: Vec<usize> = order.iter().copied().step_by(self.stride).collect();
        let p = fe.read(&coarse)?;
        let (c, _) = strongest(&coarse, &p);
        let fine: Vec<usize> = self.nb.window(c, self.stride / 2).into_iter().filter(|k| !coarse.contains(k)).collect();
        let (mut best, mut bp) = strongest(&coarse, &p);
        if !fine.is_empty() {
            let pf = fe.read(&fine)?;
            let (k, pk) = strongest(&fine, &pf);
            if pk > bp {
                (best, bp) = (k, pk);
            }
        }
        self.ref_db = 10.0 * bp.max(1e-300).log10();
        self.since_p1 = 0;
        self.failures = 0;
        Ok(best)
    }
}

impl SweepScheme for NrBeamMgmt {
    fn name(&self) -> String {
        format!("nr-beam-mgmt(P1/{})", self.p1_period)
    }
    fn uses_fixes(&self) -> bool {
        false
    }
    fn select(&mut self, _: &Step, fe: &mut DatasetFrontEnd) -> Result<usize, FrontEndError> {
        let due = self.since_p1 >= self.p1_period || self.failures >= FAILURE_COUNT;
        let k = match self.serving {
            Some(s) if !due => {
                self.since_p1 += 1;
                let w = self.nb.window(s, 1);
                let p = fe.read(&w)?;
                let (k, pk) = strongest(&w, &p);
                let db = 10.0 * pk.max(1e-300).log10();
                self.failures = if db < self.ref_db - FAILURE_DB { self.failures + 1 } else { 0 };
                self.ref_db += 0.1 * (db - self.ref_db);
                k
            }
            _ => self.p1(fe)?,
        };
        self.serving = Some(k);
        Ok(k)
    }
}
