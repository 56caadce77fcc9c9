//! `perturbation`: adaptive beamforming by perturbation (Fakharzadeh 2009, Zhao 2018).
//! From the prediction, each iteration measures x ± δe_j on both axes (4 pilots), forms
//! the finite-difference gradient, steps uphill and measures the new point (1 pilot),
//! until the measured magnitude changes by less than ε or t_max is reached. Perturbed
//! beams are off-grid, so this is a hybrid (exact-beam) scheme.
use super::{BlockContext, Scheme, SchemeOutput};
use crate::array::Beam;
use crate::frontend::{FrontEnd, FrontEndError};

pub struct Perturbation;

/// The default perturbation size δ and gradient step η (`SchemeParams`),
/// tuned by `experiment hybrid --sweep-perturbation` over 0–30 dB with the
/// GP schemes' ε and t_max (docs/RESULTS.md §3.1); the paper gives none.
pub const TUNED_DELTA: f64 = 0.125;
pub const TUNED_ETA: f64 = 0.02;

/// The finite-difference gradient from the four perturbed magnitudes
/// (u+δ, u−δ, v+δ, v−δ).
pub fn fd_gradient(y: &[f64; 4], delta: [f64; 2]) -> [f64; 2] {
    [(y[0] - y[1]) / (2.0 * delta[0]), (y[2] - y[3]) / (2.0 * delta[1])]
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
        let d = [p.perturbation_delta * s[0], p.perturbation_delta * s[1]];
        let eta = ctx.step(p.perturbation_eta);
        // Stay inside the span D_s would have: the same search region as the
        // GP schemes, so the comparison is like for like.
        let cs = ctx.candidate_set();
        let mut x = ctx.pred;
        let y0 = fe.measure(&[Beam::exact(x[0], x[1])])?.magnitudes[0];
        // Normalise by the first magnitude so η is scale-free, as for the GP
        // schemes (the receiver does not know the absolute path gain).
        // (1/y0 overflows for a subnormal y0: then leave the scale alone
        // rather than steer the next probes toward NaN.)
        let scale = if y0 > 0.0 && (1.0 / y0).is_finite() { 1.0 / y0 } else { 1.0 };
        let mut y_prev = y0 * scale;
        let mut iterations = 0;
        while iterations < p.max_iterations {
            iterations += 1;
            let probe = [
                Beam::exact(x[0] + d[0], x[1]),
                Beam::exact(x[0] - d[0], x[1]),
                Beam::exact(x[0], x[1] + d[1]),
                Beam::exact(x[0], x[1] - d[1]),
            ];
            let m = fe.measure(&probe)?.magnitudes;
            let g = fd_gradient(&[m[0] * scale, m[1] * scale, m[2] * scale, m[3] * scale], d);
            x = cs.clamp(x[0] + eta[0] * g[0], x[1] + eta[1] * g[1]);
            let y = fe.measure(&[Beam::exact(x[0], x[1])])?.magnitudes[0] * scale;
            let change = (y - y_prev).abs();
            y_prev = y;
            if change < p.epsilon {
                break;
            }
        }
        Ok(SchemeOutput {
            uv: x,
            iterations,
            span: SchemeOutput::span_of(&cs),
            peak_magnitude: Some(y_prev / scale),
            angle_std: None,
        })
    }
}
