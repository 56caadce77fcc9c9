//! `codebook`: analog beam sweep of D_s, pick the strongest beam.
use super::context::BlockContext;
use super::scheme::{argmax, Scheme, SchemeOutput};
use crate::frontend::{FrontEnd, FrontEndError};

pub struct Codebook;

impl Scheme for Codebook {
    fn name(&self) -> &'static str {
        "codebook"
    }
    fn analog(&self) -> bool {
        true
    }
    fn estimate(&mut self, ctx: &BlockContext, fe: &mut dyn FrontEnd) -> Result<SchemeOutput, FrontEndError> {
        let cs = ctx.candidate_set();
        let m = fe.measure(&cs.beams())?;
        let (i, y) = argmax(&m.magnitudes);
        // A uniform error over one grid cell has std step/√12 per axis.
        let s = [cs.step[0] / 12f64.sqrt(), cs.step[1] / 12f64.sqrt()];
        // Where the chosen beam actually points (its realised pattern's peak).
        Ok(SchemeOutput {
            uv: cs.effective_point(&ctx.upa, i),
            iterations: 1,
            span: SchemeOutput::span_of(&cs),
            peak_magnitude: Some(y),
            angle_std: Some(s),
            fit_failed: false,
        })
    }
}
