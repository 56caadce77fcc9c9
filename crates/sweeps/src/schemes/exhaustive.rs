//! `exhaustive`: read all K beams every sample and take the strongest — the reference (0 dB loss by definition).
use super::{full_sweep, Step, SweepScheme};
use crate::frontend::DatasetFrontEnd;
use uavbeam_core::frontend::FrontEndError;

pub struct Exhaustive;

impl SweepScheme for Exhaustive {
    fn name(&self) -> String {
        "exhaustive".into()
    }
    fn uses_fixes(&self) -> bool {
        false
    }
    fn select(&mut self, _: &Step, fe: &mut DatasetFrontEnd) -> Result<usize, FrontEndError> {
        Ok(full_sweep(fe)?.0)
    }
}
