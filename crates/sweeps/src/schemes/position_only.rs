//! `position-only`: after calibration, the beam whose calibrated direction is nearest the fix's — no beam read (the learned position-to-beam predictors of the literature, with the array's own geometry instead of a network).
use super::neighbours::Neighbours;
use super::{Step, SweepScheme};
use crate::calibrate::Calibration;
use crate::frontend::DatasetFrontEnd;
use uavbeam_core::frontend::FrontEndError;

pub struct PositionOnly {
    cal: Calibration,
    nb: Neighbours,
    last: usize,
}

impl PositionOnly {
    pub fn new(cal: Calibration) -> Self {
        let nb = Neighbours::new(&cal.directions);
        PositionOnly { cal, nb, last: 0 }
    }
}

impl SweepScheme for PositionOnly {
    fn name(&self) -> String {
        "position-only".into()
    }
    fn uses_fixes(&self) -> bool {
        true
    }
    fn select(&mut self, s: &Step, _: &mut DatasetFrontEnd) -> Result<usize, FrontEndError> {
        if let Some(uv) = self.cal.geometry.uv(&s.pos_enu) {
            self.last = self.nb.nearest(uv);
        }
        Ok(self.last)
    }
}
