//! `gps-only`: steer toward the prediction from flight data; no pilots.
use super::context::BlockContext;
use super::scheme::{Scheme, SchemeOutput};
use crate::frontend::{FrontEnd, FrontEndError};

pub struct GpsOnly;

impl Scheme for GpsOnly {
    fn name(&self) -> &'static str {
        "gps-only"
    }
    /// The data beam toward an arbitrary predicted direction needs the exact
    /// (hybrid) beamformer; quantising it would add a loss the paper's
    /// GPS-only baseline does not have.
    fn analog(&self) -> bool {
        false
    }
    fn estimate(&mut self, ctx: &BlockContext, _fe: &mut dyn FrontEnd) -> Result<SchemeOutput, FrontEndError> {
        Ok(SchemeOutput { uv: ctx.pred, iterations: 0, span: None, peak_magnitude: None, angle_std: None, fit_failed: false })
    }
}
