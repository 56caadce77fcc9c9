//! `perturbation`: adaptive beamforming by perturbation (Fakharzadeh 2009, Zhao 2018).
//! From the prediction, each iteration measures x ± δe_j on both axes (4 pilots; 2 on the one axis a ULA resolves), forms
//! the finite-difference gradient, steps uphill and measures the new point (1 pilot),
//! until the measured magnitude changes by less than ε or t_max is reached. A step
//! that measures markedly worse is not taken (the best probe is, if it gained; else
//! δ halves).
//! Perturbed beams are off-grid, so this is a hybrid (exact-beam) scheme.
use super::context::BlockContext;
use super::scheme::{argmax, Scheme, SchemeOutput};
use crate::array::Beam;
use crate::frontend::{FrontEnd, FrontEndError};

pub struct Perturbation;

/// The default perturbation size δ and gradient step η, tuned by
/// `experiment hybrid --sweep-perturbation` (defined with the settings).
pub use super::params::{TUNED_DELTA, TUNED_ETA};

/// A step whose magnitude falls by more than this fraction (2.5 dB) is not
/// taken: well beyond the pilot noise at any SNR the schemes work at (≈ 10 %
/// at 0 dB per element on 8×8; 10 % here cost 0.0013 of gain there), it is
/// what a step over the peak or probes past the first null produce.
pub const SLUMP: f64 = 0.25;

/// The finite-difference gradient from the four perturbed magnitudes
/// (u+δ, u−δ, v+δ, v−δ).
pub fn fd_gradient(y: &[f64; 4], delta: [f64; 2]) -> [f64; 2] {
    [(y[0] - y[1]) / (2.0 * delta[0]), (y[2] - y[3]) / (2.0 * delta[1])]
}

/// The probe pairs x ± δ_a e_a of the resolved axes `axes`, in that order
/// (u+, u−, v+, v− on a UPA).
fn probes(x: [f64; 2], d: [f64; 2], axes: &[usize]) -> Vec<[f64; 2]> {
    let mut out = Vec::with_capacity(2 * axes.len());
    for &a in axes {
        for sign in [1.0, -1.0] {
            let mut q = x;
            q[a] += sign * d[a];
            out.push(q);
        }
    }
    out
}

/// The finite-difference gradient of the probe magnitudes `m` ([`probes`]'
/// order) scaled by `k`: [`fd_gradient`] on a UPA, 0 along an axis not probed.
fn axis_gradient(m: &[f64], k: f64, d: [f64; 2], axes: &[usize]) -> [f64; 2] {
    let mut g = [0.0; 2];
    for (i, &a) in axes.iter().enumerate() {
        g[a] = (m[2 * i] * k - m[2 * i + 1] * k) / (2.0 * d[a]);
    }
    g
}

impl Scheme for Perturbation {
    fn name(&self) -> &'static str {
        "perturbation"
    }
    fn analog(&self) -> bool {
        false
    }
    fn estimate(&mut self, ctx: &BlockContext, fe: &mut dyn FrontEnd) -> Result<SchemeOutput, FrontEndError> {
        let p = ctx.params;
        // δ and η are written for the reference array: scaled per axis.
        let s = ctx.aperture_scale();
        let d0 = [p.perturbation_delta * s[0], p.perturbation_delta * s[1]];
        let mut d = d0;
        let eta = ctx.step(p.perturbation_eta);
        // Stay inside the span D_s would have: the same search region as the
        // GP schemes, so the comparison is like for like.
        let cs = ctx.candidate_set();
        // Probe only the axes the array resolves: along a one-element axis
        // the pattern is flat and a probe pair would measure nothing.
        let axes: Vec<usize> = (0..2).filter(|&a| ctx.upa.resolves()[a]).collect();
        let mut x = ctx.pred;
        let y0 = fe.measure(&[Beam::exact(x[0], x[1])])?.magnitudes[0];
        // Magnitudes are normalised by the current point's, so η and ε are
        // scale-free, as for the GP schemes (the receiver does not know the
        // absolute path gain), and the step does not stay inflated when the
        // ascent starts far down the main lobe (normalising every step by a
        // small first magnitude steepens every slope by its inverse).
        // (1/y overflows for a subnormal y: then leave the scale alone rather
        // than steer the next probes toward NaN.)
        let scale = |y: f64| if y > 0.0 && (1.0 / y).is_finite() { 1.0 / y } else { 1.0 };
        let mut y_prev = y0;
        let mut iterations = 0;
        while iterations < p.max_iterations {
            iterations += 1;
            let probe = probes(x, d, &axes);
            let beams: Vec<Beam> = probe.iter().map(|q| Beam::exact(q[0], q[1])).collect();
            // Out of time after the first round: stop at the best point so far.
            let m = match fe.measure(&beams) {
                Ok(m) => m.magnitudes,
                Err(FrontEndError::OutOfTime) => break,
                Err(e) => return Err(e),
            };
            let k = scale(y_prev);
            let g = axis_gradient(&m, k, d, &axes);
            // The gradient is a difference over ±δ: a step longer than δ
            // extrapolates it past where it was measured.
            let step = |a: usize| (eta[a] * g[a]).clamp(-d[a], d[a]);
            let x_new = cs.clamp(x[0] + step(0), x[1] + step(1));
            let (best, y_best) = argmax(&m);
            let y = match fe.measure(&[Beam::exact(x_new[0], x_new[1])]) {
                Ok(m) => m.magnitudes[0],
                Err(FrontEndError::OutOfTime) => {
                    // The step cannot be measured: a probe that gained is the best point.
                    if y_best > y_prev {
                        x = cs.clamp(probe[best][0], probe[best][1]);
                        y_prev = y_best;
                    }
                    break;
                }
                Err(e) => return Err(e),
            };
            // A drop of more than SLUMP is an overshoot or a probe past the
            // null, not pilot noise; smaller changes are judged by ε as usual.
            let y = if y >= (1.0 - SLUMP) * y_prev {
                x = x_new;
                y
            } else if y_best > y_prev {
                // The step lost but a probe gained: take the measured gain.
                x = cs.clamp(probe[best][0], probe[best][1]);
                y_best
            } else {
                // Everything measured is worse: the probes straddle the peak
                // or, far down the main lobe (a prediction off by a good part
                // of a beamwidth, as on large arrays), reach past the first
                // null where the differences mislead. Probe closer.
                d = [d[0] / 2.0, d[1] / 2.0];
                if d[0] < d0[0] / 16.0 {
                    break;
                }
                continue;
            };
            let change = (y - y_prev).abs() * scale(y_prev);
            y_prev = y;
            if change < p.epsilon {
                break;
            }
        }
        Ok(SchemeOutput {
            uv: x,
            iterations,
            span: SchemeOutput::span_of(&cs),
            peak_magnitude: Some(y_prev),
            angle_std: None,
            fit_failed: false,
        })
    }
}
