//! `gpr-analog`: paper Algorithm 2. Sweep D_s with the analog codebook, fit the GP, climb its posterior mean from the strongest beam without new pilots; the estimate can fall between lattice points.
use super::gp::{ascend, fallback, output, GpState};
use super::context::BlockContext;
use super::params::SchemeParams;
use super::scheme::{Scheme, SchemeOutput};
use crate::frontend::{FrontEnd, FrontEndError};

pub struct GprAnalog {
    gp: GpState,
}

impl GprAnalog {
    pub fn new(p: &SchemeParams) -> Self {
        GprAnalog { gp: GpState::with_fit(p.gp_init, p.gp_fit) }
    }
}

impl Scheme for GprAnalog {
    fn name(&self) -> &'static str {
        "gpr-analog"
    }
    fn analog(&self) -> bool {
        true
    }
    fn estimate(&mut self, ctx: &BlockContext, fe: &mut dyn FrontEnd) -> Result<SchemeOutput, FrontEndError> {
        let g = GpState::measure_grid(ctx, fe)?;
        let p = ctx.params;
        let Some(gp) = self.gp.fit(ctx, &g) else { return Ok(fallback(&g)) };
        let a = ascend(gp, g.best_point(), &g.cs, ctx.step(p.eta), p.epsilon, p.max_iterations, None)?;
        Ok(output(&g, &a))
    }
    fn reset(&mut self) {
        self.gp.reset();
    }
}
