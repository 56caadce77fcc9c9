//! `gpr-hybrid`: paper Algorithm 1. As `gpr-analog`, but every ascent iterate is measured with an exact (off-grid) beam and added to the training set before the next gradient: G_s + iterations pilots.
use super::gp::{ascend, fallback, measure_exact, output, GpState, GridData};
use super::context::BlockContext;
use super::params::SchemeParams;
use super::scheme::{Scheme, SchemeOutput};
use crate::frontend::{FrontEnd, FrontEndError};

/// A measured ascent iterate: beam direction and absolute magnitude.
pub type MeasuredIterate = ([f64; 2], f64);

pub struct GprHybrid {
    gp: GpState,
}

impl GprHybrid {
    pub fn new(p: &SchemeParams) -> Self {
        GprHybrid { gp: GpState::with_fit(p.gp_init, p.gp_fit) }
    }

    /// Run Algorithm 1 and also return the grid data (gpr-ml reuses every
    /// measurement). The appended iterates stay in the GP model.
    pub fn run(&mut self, ctx: &BlockContext, fe: &mut dyn FrontEnd) -> Result<(SchemeOutput, GridData, Vec<MeasuredIterate>), FrontEndError> {
        let g = GpState::measure_grid(ctx, fe)?;
        let p = ctx.params;
        let Some(gp) = self.gp.fit(ctx, &g) else { return Ok((fallback(&g), g, Vec::new())) };
        let mut extra = Vec::new();
        let (scale, target) = (g.scale, g.target);
        let mut meas = measure_exact(fe, scale);
        let mut recording = |x: [f64; 2]| {
            let y = meas(x)?;
            extra.push((x, y * scale));
            Ok(target.of(y))
        };
        let a = ascend(gp, g.best_point(), &g.cs, ctx.step(p.eta), p.epsilon, p.max_iterations, Some(&mut recording))?;
        Ok((output(&g, &a), g, extra))
    }
}

impl GprHybrid {
    pub fn hyper(&self) -> crate::gpr::Hyper {
        self.gp.hyper()
    }
    pub fn reset_state(&mut self) {
        self.gp.reset();
    }
}

impl Scheme for GprHybrid {
    fn name(&self) -> &'static str {
        "gpr-hybrid"
    }
    fn analog(&self) -> bool {
        false
    }
    fn estimate(&mut self, ctx: &BlockContext, fe: &mut dyn FrontEnd) -> Result<SchemeOutput, FrontEndError> {
        Ok(self.run(ctx, fe)?.0)
    }
    fn reset(&mut self) {
        self.gp.reset();
    }
}
