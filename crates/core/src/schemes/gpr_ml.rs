//! `gpr-ml` (beyond the paper): gpr-hybrid, then a maximum-likelihood fit of the known array pattern to every magnitude the block measured (no extra pilots), aimed at the Cramér–Rao bound.
//! Falls back to the GP estimate if the fit degenerates or leaves the candidate span.
use super::gp::profile;
use super::gpr_hybrid::GprHybrid;
use super::context::BlockContext;
use super::params::SchemeParams;
use super::scheme::{Scheme, SchemeOutput};
use crate::array::Beam;
use crate::frontend::{FrontEnd, FrontEndError};
use crate::ml_fit::fit_pattern;

pub struct GprMl {
    hybrid: GprHybrid,
    /// Blocks where the ML fit fell back to the GP estimate.
    pub fallbacks: u64,
}

impl GprMl {
    pub fn new(p: &SchemeParams) -> Self {
        GprMl { hybrid: GprHybrid::new(p), fallbacks: 0 }
    }
}

/// Records the noise variance the front end reports, so the ML fit knows σ².
struct NoiseTap<'a> {
    inner: &'a mut dyn FrontEnd,
    noise_var: Option<f64>,
}

impl FrontEnd for NoiseTap<'_> {
    fn measure(&mut self, beams: &[Beam]) -> Result<crate::frontend::Measurement, FrontEndError> {
        let m = self.inner.measure(beams)?;
        if m.noise_var.is_some() {
            self.noise_var = m.noise_var;
        }
        Ok(m)
    }
    fn steer(&mut self, beam: &Beam) -> Result<crate::frontend::SteerAck, FrontEndError> {
        self.inner.steer(beam)
    }
}

impl Scheme for GprMl {
    fn name(&self) -> &'static str {
        "gpr-ml"
    }
    fn analog(&self) -> bool {
        false
    }
    fn estimate(&mut self, ctx: &BlockContext, fe: &mut dyn FrontEnd) -> Result<SchemeOutput, FrontEndError> {
        let mut tap = NoiseTap { inner: fe, noise_var: None };
        let (out, grid, extra) = self.hybrid.run(ctx, &mut tap)?;
        // σ²: from the receiver if it knows it, else from the GP's noise
        // variance (magnitude noise ≈ σ²/2 per quadrature, in normalised units).
        let noise_var = tap
            .noise_var
            .unwrap_or_else(|| 2.0 * grid.target.magnitude_noise_var(self.hybrid_noise_var()) * grid.scale * grid.scale);
        let mut beams = grid.cs.beams();
        let mut y: Vec<f64> = grid.y.iter().map(|v| v * grid.scale).collect();
        for (x, yi) in &extra {
            beams.push(Beam::exact(x[0], x[1]));
            y.push(*yi);
        }
        let Some(span) = out.span else { return Ok(out) };
        let t0 = profile::now();
        let fit = fit_pattern(&ctx.upa, &beams, &y, noise_var, out.uv, span, 20);
        profile::add(t0, |p, ns| {
            p.ml_fit_ns += ns;
            p.ml_fits += 1;
        });
        match fit {
            Some(fit) => Ok(SchemeOutput {
                uv: fit.uv,
                angle_std: Some([fit.cov_uv[0][0].sqrt(), fit.cov_uv[1][1].sqrt()]),
                peak_magnitude: Some(fit.amplitude * (ctx.upa.len() as f64).sqrt()),
                ..out
            }),
            None => {
                self.fallbacks += 1;
                Ok(out)
            }
        }
    }
    fn reset(&mut self) {
        self.hybrid.reset_state();
    }
}

impl GprMl {
    fn hybrid_noise_var(&self) -> f64 {
        self.hybrid.hyper().noise_var
    }
}
