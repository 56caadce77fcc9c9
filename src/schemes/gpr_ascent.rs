//! What the GP schemes share: the per-block lattice fit (warm-started from
//! the previous block's hyperparameters) and the ascent on the posterior mean
//! (paper Algorithms 1 and 2 with SPEC's errata: loop *while* the change
//! exceeds ε, step *uphill* x ← x + η g, stay inside the candidate span).
//!
//! Magnitudes are normalised by the block's largest measurement before the
//! fit, so η and ε are scale-free: a receiver does not know its absolute path
//! gain, and the same settings then work at any SNR or range.
use super::{argmax, BlockContext, SchemeOutput};
use crate::array::{Beam, CandidateSet};
use crate::frontend::{FrontEnd, FrontEndError};
use crate::gpr::{Hyper, LatticeGp, MeanMode, OptimOptions, Posterior};

/// Cross-block GP state: the fitted model (its buffers are reused) and the
/// hyperparameters to warm-start from.
pub struct GpState {
    model: Option<LatticeGp>,
    hyper: Hyper,
    init: Hyper,
    /// Blocks where the GP fit failed and the scheme fell back to the
    /// strongest measured beam.
    pub fit_failures: u64,
}

/// The lattice measurements of one block.
pub struct GridData {
    pub cs: CandidateSet,
    /// Normalised magnitudes (max = 1), u-major like the candidate set.
    pub y: Vec<f64>,
    /// Normalisation: absolute = normalised × scale.
    pub scale: f64,
    /// Index of the strongest beam.
    pub best: usize,
}

/// How an ascent ended.
pub struct Ascent {
    pub x: [f64; 2],
    pub f: f64,
    pub iterations: usize,
}

impl GpState {
    pub fn new(init: Hyper) -> Self {
        GpState { model: None, hyper: init, init, fit_failures: 0 }
    }

    pub fn reset(&mut self) {
        self.hyper = self.init;
        self.model = None;
    }

    pub fn hyper(&self) -> Hyper {
        self.hyper
    }

    /// Measure D_s and normalise.
    pub fn measure_grid(ctx: &BlockContext, fe: &mut dyn FrontEnd) -> Result<GridData, FrontEndError> {
        let cs = ctx.candidate_set();
        let m = fe.measure(&cs.beams())?;
        let (best, ymax) = argmax(&m.magnitudes);
        let scale = if ymax > 0.0 { ymax } else { 1.0 };
        let y = m.magnitudes.iter().map(|v| v / scale).collect();
        Ok(GridData { cs, y, scale, best })
    }

    /// Fit the GP to the grid with ML hyperparameters, warm-started.
    /// `None` if the fit failed (counted; the caller falls back).
    pub fn fit(&mut self, ctx: &BlockContext, g: &GridData) -> Option<&mut LatticeGp> {
        let bounds = ctx.params.gp_bounds;
        let opts = OptimOptions::tracking();
        let start = bounds.clamp(&self.hyper);
        let result = match self.model.as_mut() {
            Some(m) => m.reoptimise(&g.cs.us, &g.cs.vs, &g.y, start, &bounds, &opts).map(|r| r.hyper),
            None => LatticeGp::optimise(&g.cs.us, &g.cs.vs, &g.y, MeanMode::SampleMean, start, &bounds, &opts).map(|(m, r)| {
                self.model = Some(m);
                r.hyper
            }),
        };
        match result {
            Ok(h) => {
                self.hyper = h;
                self.model.as_mut()
            }
            Err(e) => {
                tracing::debug!(error = %e, "GP fit failed; falling back to the strongest beam");
                self.fit_failures += 1;
                self.model = None;
                self.hyper = self.init;
                None
            }
        }
    }
}

/// Ascend the posterior mean from `x0`. With `measure`, each iterate is
/// measured (one pilot, hybrid) and appended to the training set before the
/// next gradient; without, the posterior is fixed (analog).
pub fn ascend(
    gp: &mut LatticeGp,
    x0: [f64; 2],
    cs: &CandidateSet,
    eta: f64,
    epsilon: f64,
    max_iterations: usize,
    mut measure: Option<&mut dyn FnMut([f64; 2]) -> Result<f64, FrontEndError>>,
) -> Result<Ascent, FrontEndError> {
    let mut x = x0;
    let mut f_prev = gp.mean(x);
    let mut iterations = 0;
    while iterations < max_iterations {
        iterations += 1;
        let (_, g) = gp.mean_and_grad(x);
        let x_new = cs.clamp(x[0] + eta * g[0], x[1] + eta * g[1]);
        if let Some(m) = measure.as_mut() {
            let y = m(x_new)?;
            if gp.append(x_new, y).is_err() {
                // A point the GP cannot take (numerically a duplicate): stop here.
                x = x_new;
                break;
            }
        }
        // The change is judged on the posterior mean at the iterate (for the
        // hybrid scheme it already includes the new measurement): comparing
        // raw noisy magnitudes would stop at random.
        let f = gp.mean(x_new);
        x = x_new;
        let change = (f - f_prev).abs();
        f_prev = f;
        if change < epsilon {
            break;
        }
    }
    Ok(Ascent { x, f: f_prev, iterations })
}

/// Output for a GP scheme's estimate.
pub fn output(g: &GridData, a: &Ascent) -> SchemeOutput {
    SchemeOutput {
        uv: a.x,
        iterations: a.iterations,
        span: SchemeOutput::span_of(&g.cs),
        peak_magnitude: Some(a.f.max(0.0) * g.scale),
        angle_std: None,
    }
}

/// Output when the GP fit failed: the strongest measured beam.
pub fn fallback(g: &GridData) -> SchemeOutput {
    let s = g.cs.lattice.step / 12f64.sqrt();
    SchemeOutput {
        uv: g.cs.point(g.best),
        iterations: 0,
        span: SchemeOutput::span_of(&g.cs),
        peak_magnitude: Some(g.scale),
        angle_std: Some([s, s]),
    }
}

/// An exact (hybrid) beam measurement as a closure for [`ascend`].
pub fn measure_exact<'a>(fe: &'a mut dyn FrontEnd, scale: f64) -> impl FnMut([f64; 2]) -> Result<f64, FrontEndError> + 'a {
    move |x: [f64; 2]| Ok(fe.measure(&[Beam::exact(x[0], x[1])])?.magnitudes[0] / scale)
}
