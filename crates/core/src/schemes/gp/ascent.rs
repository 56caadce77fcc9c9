//! The ascent on the GP posterior mean (paper Algorithms 1 and 2 with SPEC's errata) and its conversion to a scheme output.
use super::profile;
use super::state::{AscentGp, GridData};
use crate::schemes::scheme::SchemeOutput;
use crate::array::{Beam, CandidateSet};
use crate::frontend::{FrontEnd, FrontEndError};

/// How an ascent ended.
pub struct Ascent {
    pub x: [f64; 2],
    pub f: f64,
    pub iterations: usize,
}

/// Ascend the posterior mean from `x0`. With `measure`, each iterate is
/// measured (one pilot, hybrid) and appended to the training set before the
/// next gradient; without, the posterior is fixed (analog). A measurement
/// out of time ([`FrontEndError::OutOfTime`]) ends the ascent at the last
/// iterate reached (the best estimate so far), not the block.
pub fn ascend(
    gp: &mut dyn AscentGp,
    x0: [f64; 2],
    cs: &CandidateSet,
    eta: [f64; 2],
    epsilon: f64,
    max_iterations: usize,
    mut measure: Option<&mut dyn FnMut([f64; 2]) -> Result<f64, FrontEndError>>,
) -> Result<Ascent, FrontEndError> {
    let t_start = profile::now();
    let (mut t_measure, mut t_append, mut appends) = (0u64, 0u64, 0u64);
    let mut x = x0;
    // The gradient for the next step is taken where the convergence check
    // already evaluated the posterior mean (same point, same model).
    let (mut f_prev, mut g) = gp.mean_and_grad(x);
    let mut iterations = 0;
    while iterations < max_iterations {
        iterations += 1;
        let x_new = cs.clamp(x[0] + eta[0] * g[0], x[1] + eta[1] * g[1]);
        if !(x_new[0].is_finite() && x_new[1].is_finite()) {
            // A degenerate posterior: never ask the front end for a NaN beam.
            break;
        }
        if let Some(m) = measure.as_mut() {
            let t0 = profile::now();
            let y = match m(x_new) {
                Ok(y) => y,
                Err(FrontEndError::OutOfTime) => {
                    // The step was not taken: x (and f_prev) stay the estimate.
                    iterations -= 1;
                    break;
                }
                Err(e) => return Err(e),
            };
            let t1 = profile::now();
            let appended = gp.add_point(x_new, y);
            if let (Some(t0), Some(t1), Some(t2)) = (t0, t1, profile::now()) {
                t_measure += t1 - t0;
                t_append += t2 - t1;
                appends += 1;
            }
            if appended.is_err() {
                // A point the GP cannot take (numerically a duplicate): stop here.
                x = x_new;
                break;
            }
        }
        // The change is judged on the posterior mean at the iterate (for the
        // hybrid scheme it already includes the new measurement): comparing
        // raw noisy magnitudes would stop at random.
        let (f, g_new) = gp.mean_and_grad(x_new);
        x = x_new;
        g = g_new;
        let change = (f - f_prev).abs();
        f_prev = f;
        if change < epsilon {
            break;
        }
    }
    profile::add(t_start, |p, ns| {
        p.measure_ns += t_measure;
        p.append_ns += t_append;
        p.appends += appends;
        p.ascent_ns += ns.saturating_sub(t_measure + t_append);
        p.ascent_iterations += iterations as u64;
    });
    Ok(Ascent { x, f: f_prev, iterations })
}

/// Output for a GP scheme's estimate.
///
/// Its angular std is reported as the grid-cell bound step/√12 of the
/// strongest beam the ascent starts from: conservative (the GP estimate is
/// typically ~7× better), but without *some* value the Kalman predictor
/// treats the GP schemes' positions as uninformative (covariance 1e6) and
/// their predictions degrade to GPS-only, and the predicted gain falls back
/// to the GPS error.
pub fn output(g: &GridData, a: &Ascent) -> SchemeOutput {
    let s = [g.cs.step[0] / 12f64.sqrt(), g.cs.step[1] / 12f64.sqrt()];
    SchemeOutput {
        uv: a.x,
        iterations: a.iterations,
        span: SchemeOutput::span_of(&g.cs),
        peak_magnitude: Some(g.target.magnitude(a.f) * g.scale),
        angle_std: Some(s),
        fit_failed: false,
    }
}

/// Output when the GP fit failed: the strongest measured beam.
pub fn fallback(g: &GridData) -> SchemeOutput {
    let s = [g.cs.step[0] / 12f64.sqrt(), g.cs.step[1] / 12f64.sqrt()];
    SchemeOutput {
        uv: g.best_point(),
        iterations: 0,
        span: SchemeOutput::span_of(&g.cs),
        peak_magnitude: Some(g.scale),
        angle_std: Some(s),
        fit_failed: true,
    }
}

/// An exact (hybrid) beam measurement as a closure for [`ascend`].
/// Returns the normalised magnitude; the caller converts it to the fit target.
pub fn measure_exact<'a>(fe: &'a mut dyn FrontEnd, scale: f64) -> impl FnMut([f64; 2]) -> Result<f64, FrontEndError> + 'a {
    move |x: [f64; 2]| Ok(fe.measure(&[Beam::exact(x[0], x[1])])?.magnitudes[0] / scale)
}
