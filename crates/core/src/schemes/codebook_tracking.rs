//! `codebook-tracking`: communication-only tracking in the style of Huang et al.
//! 2020 — after one GPS-aided acquisition, a local codebook search around the last
//! estimate extrapolated with its estimated angular rate. Flight data is never used
//! after the first block.
use super::{argmax, BlockContext, Scheme, SchemeOutput};
use crate::array::Beam;
use crate::frontend::{FrontEnd, FrontEndError};

#[derive(Debug, Default)]
pub struct CodebookTracking {
    /// Last estimate and its time.
    last: Option<([f64; 2], f64)>,
    /// Angular rate estimate (per second).
    rate: [f64; 2],
}

impl Scheme for CodebookTracking {
    fn name(&self) -> &'static str {
        "codebook-tracking"
    }
    fn analog(&self) -> bool {
        true
    }
    fn estimate(&mut self, ctx: &BlockContext, fe: &mut dyn FrontEnd) -> Result<SchemeOutput, FrontEndError> {
        let step = ctx.grid_step();
        let cs = match self.last {
            // First acquisition: the full D_s around the GPS prediction.
            None => ctx.candidate_set(),
            Some((x, t0)) => {
                let dt = ctx.t - t0;
                let centre = [x[0] + self.rate[0] * dt, x[1] + self.rate[1] * dt];
                let w = self.window(ctx);
                ctx.grid_at(centre, [w, w])
            }
        };
        let beams: Vec<Beam> = cs.beams();
        let m = fe.measure(&beams)?;
        let (i, y) = argmax(&m.magnitudes);
        // Where the chosen beam actually points (its realised pattern's peak).
        let uv = cs.effective_point(&ctx.upa, i);
        if let Some((x, t0)) = self.last {
            let dt = ctx.t - t0;
            if dt > 0.0 {
                let a = ctx.params.tracking_rate_gain;
                for d in 0..2 {
                    self.rate[d] = a * (uv[d] - x[d]) / dt + (1.0 - a) * self.rate[d];
                }
            }
        }
        self.last = Some((uv, ctx.t));
        let s = [step[0] / 12f64.sqrt(), step[1] / 12f64.sqrt()];
        Ok(SchemeOutput {
            uv,
            iterations: 1,
            span: SchemeOutput::span_of(&cs),
            peak_magnitude: Some(y),
            angle_std: Some(s),
            fit_failed: false,
        })
    }
    fn reset(&mut self) {
        *self = Self::default();
    }
}

impl CodebookTracking {
    fn window(&self, ctx: &BlockContext) -> usize {
        // Widen with the tracker's uncertainty like the other schemes do.
        ((ctx.params.tracking_window as f64) * ctx.widen).ceil() as usize
    }
}
