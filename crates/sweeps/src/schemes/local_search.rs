//! `local-search`: communication-only tracking without GPS — a full sweep to acquire, then the beams within ±k of the last choice every sample, the strongest kept; a full sweep again when the strongest falls far below the track's level.
use super::neighbours::Neighbours;
use super::{full_sweep, strongest, Step, SweepScheme};
use crate::frontend::DatasetFrontEnd;
use uavbeam_core::frontend::FrontEndError;

/// A window this far (dB) below the track's level holds a sidelobe, not the UAV.
pub const LOST_DB: f64 = 12.0;

pub struct LocalSearch {
    k: usize,
    nb: Neighbours,
    last: Option<usize>,
    level_db: f64,
}

impl LocalSearch {
    /// `dirs`: the codebook's directions as far as known (only their order
    /// along u matters: for an unknown codebook, the beam index order).
    pub fn new(k: usize, dirs: &[[f64; 2]]) -> Self {
        LocalSearch { k: k.max(1), nb: Neighbours::new(dirs), last: None, level_db: f64::NAN }
    }
}

impl LocalSearch {
    /// Continue from beam `k` measured at power `p` (by someone else's sweep).
    pub fn follow(&mut self, k: usize, p: f64) {
        self.last = Some(k);
        self.level_db = 10.0 * p.max(1e-300).log10();
    }
}

impl SweepScheme for LocalSearch {
    fn name(&self) -> String {
        format!("local-search(±{})", self.k)
    }
    fn uses_fixes(&self) -> bool {
        false
    }
    fn select(&mut self, _: &Step, fe: &mut DatasetFrontEnd) -> Result<usize, FrontEndError> {
        let Some(last) = self.last else {
            let (k, p) = full_sweep(fe)?;
            self.last = Some(k);
            self.level_db = 10.0 * p[k].max(1e-300).log10();
            return Ok(k);
        };
        let w = self.nb.window(last, self.k);
        let p = fe.read(&w)?;
        let (k, pk) = strongest(&w, &p);
        let db = 10.0 * pk.max(1e-300).log10();
        if db < self.level_db - LOST_DB {
            // Lost: acquire again at the next sample.
            self.last = None;
        } else {
            self.last = Some(k);
            self.level_db += 0.1 * (db - self.level_db);
        }
        Ok(k)
    }
}
