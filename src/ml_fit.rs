//! Maximum-likelihood fit of the known array pattern to pilot magnitudes
//! (beyond the paper; used by the `gpr-ml` scheme).
//!
//! Each magnitude is Rician: y_i ~ Rice(ν_i, σ'²) with ν_i = A·|c_i(u, v)|,
//! c_i = w_iᴴ a_g(u, v) the beam coupling, A ≥ 0 the unknown amplitude (path
//! gain × UAV-side coupling) and σ'² = σ²/2 the per-quadrature noise. The
//! log-likelihood, up to constants, is
//!   ℓ(u, v, A) = Σ_i [ −ν_i²/(2σ'²) + ln I₀(y_i ν_i / σ'²) ],
//! maximised by Fisher scoring with step halving from the GP estimate. The
//! exact Rician form (not a Gaussian one) keeps low-SNR sidelobe beams from
//! biasing the fit.
use crate::array::{dirichlet_sum, dirichlet_sum_deriv, Beam, Upa};
use nalgebra::{Matrix3, Vector3};
use num_complex::Complex64;

/// ln I₀(x) for x ≥ 0 (Abramowitz & Stegun 9.8.1/9.8.2, |ε| < 2e-7 relative).
pub fn ln_bessel_i0(x: f64) -> f64 {
    let x = x.abs();
    if x <= 3.75 {
        let t = (x / 3.75).powi(2);
        (1.0 + t * (3.5156229 + t * (3.0899424 + t * (1.2067492 + t * (0.2659732 + t * (0.0360768 + t * 0.0045813))))))
            .ln()
    } else {
        let t = 3.75 / x;
        let p = 0.39894228
            + t * (0.01328592
                + t * (0.00225319
                    + t * (-0.00157565
                        + t * (0.00916281 + t * (-0.02057706 + t * (0.02635537 + t * (-0.01647633 + t * 0.00392377)))))));
        x + p.ln() - 0.5 * x.ln()
    }
}

/// I₁(x)/I₀(x) for x ≥ 0 (A&S 9.8.1–9.8.4).
pub fn bessel_ratio_i1_i0(x: f64) -> f64 {
    let x = x.abs();
    if x <= 3.75 {
        let t = (x / 3.75).powi(2);
        let i0 = 1.0 + t * (3.5156229 + t * (3.0899424 + t * (1.2067492 + t * (0.2659732 + t * (0.0360768 + t * 0.0045813)))));
        let i1 = x * (0.5 + t * (0.87890594 + t * (0.51498869 + t * (0.15084934 + t * (0.02658733 + t * (0.00301532 + t * 0.00032411))))));
        i1 / i0
    } else {
        let t = 3.75 / x;
        let p0 = 0.39894228
            + t * (0.01328592
                + t * (0.00225319
                    + t * (-0.00157565
                        + t * (0.00916281 + t * (-0.02057706 + t * (0.02635537 + t * (-0.01647633 + t * 0.00392377)))))));
        let p1 = 0.39894228
            + t * (-0.03988024
                + t * (-0.00362018
                    + t * (0.00163801
                        + t * (-0.01031555 + t * (0.02282967 + t * (-0.02895312 + t * (0.01787654 - t * 0.00420059)))))));
        p1 / p0
    }
}

/// |c| and its gradient wrt (u, v) for an exact/on-lattice separable beam.
fn coupling_mag_grad(upa: &Upa, b: &Beam, u: f64, v: f64) -> (f64, [f64; 2]) {
    let (sx, sy) = ((upa.nx as f64).sqrt(), (upa.ny as f64).sqrt());
    let cx = dirichlet_sum(upa.nx, u - b.u) / sx;
    let cy = dirichlet_sum(upa.ny, v - b.v) / sy;
    let dx = dirichlet_sum_deriv(upa.nx, u - b.u) / sx;
    let dy = dirichlet_sum_deriv(upa.ny, v - b.v) / sy;
    let c: Complex64 = cx * cy;
    let m = c.norm();
    if m < 1e-12 {
        return (m, [0.0, 0.0]);
    }
    let gu = (c.conj() * dx * cy).re / m;
    let gv = (c.conj() * cx * dy).re / m;
    (m, [gu, gv])
}

/// Result of the ML fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MlFit {
    pub uv: [f64; 2],
    pub amplitude: f64,
    /// Inverse Fisher information at the solution: the (u, v) block is the
    /// CRB with the amplitude unknown.
    pub cov_uv: [[f64; 2]; 2],
    pub iterations: usize,
}

/// Fit (u, v, A) to magnitudes `y` of `beams`, starting at `start`, with
/// noise variance σ² per element; the solution must stay inside `span`.
/// `None` if the problem is degenerate or the fit leaves the span.
pub fn fit_pattern(
    upa: &Upa,
    beams: &[Beam],
    y: &[f64],
    noise_var: f64,
    start: [f64; 2],
    span: [[f64; 2]; 2],
    max_iterations: usize,
) -> Option<MlFit> {
    if beams.len() != y.len() || beams.len() < 3 || noise_var.is_nan() || noise_var <= 0.0 {
        return None;
    }
    let s2 = noise_var / 2.0;
    let loglik = |u: f64, v: f64, a: f64| -> f64 {
        beams
            .iter()
            .zip(y)
            .map(|(b, &yi)| {
                let nu = a * coupling_mag_grad(upa, b, u, v).0;
                -nu * nu / (2.0 * s2) + ln_bessel_i0(yi * nu / s2)
            })
            .sum()
    };
    // Amplitude start: least squares on the magnitudes.
    let (mut num, mut den) = (0.0, 0.0);
    for (b, &yi) in beams.iter().zip(y) {
        let m = coupling_mag_grad(upa, b, start[0], start[1]).0;
        num += yi * m;
        den += m * m;
    }
    if den <= 0.0 {
        return None;
    }
    let mut th = Vector3::new(start[0], start[1], num / den);
    let mut ll = loglik(th[0], th[1], th[2]);
    let mut fim = Matrix3::zeros();
    let mut iterations = 0;
    for _ in 0..max_iterations {
        iterations += 1;
        let mut score = Vector3::zeros();
        fim = Matrix3::zeros();
        for (b, &yi) in beams.iter().zip(y) {
            let (m, g) = coupling_mag_grad(upa, b, th[0], th[1]);
            let nu = th[2] * m;
            let dnu = Vector3::new(th[2] * g[0], th[2] * g[1], m);
            let dl = (-nu + yi * bessel_ratio_i1_i0(yi * nu / s2)) / s2;
            score += dnu * dl;
            fim += dnu * dnu.transpose() / s2;
        }
        let step = fim.try_inverse()? * score;
        let mut t = 1.0;
        let mut accepted = false;
        for _ in 0..12 {
            let cand = th + step * t;
            if cand[2] > 0.0 {
                let l = loglik(cand[0], cand[1], cand[2]);
                if l >= ll {
                    th = cand;
                    ll = l;
                    accepted = true;
                    break;
                }
            }
            t *= 0.5;
        }
        if !accepted || (step[0] * t).abs().max((step[1] * t).abs()) < 1e-9 {
            break;
        }
    }
    let inside = th[0] >= span[0][0] && th[0] <= span[1][0] && th[1] >= span[0][1] && th[1] <= span[1][1];
    if !inside || !th.iter().all(|x| x.is_finite()) {
        return None;
    }
    let cov = fim.try_inverse()?;
    Some(MlFit {
        uv: [th[0], th[1]],
        amplitude: th[2],
        cov_uv: [[cov[(0, 0)], cov[(0, 1)]], [cov[(1, 0)], cov[(1, 1)]]],
        iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference: I₀ and I₁ by their power series (converges for all x).
    fn series(x: f64) -> (f64, f64) {
        let (mut i0, mut i1) = (0.0, 0.0);
        let mut term = 1.0; // (x/2)^{2k}/(k!)²
        for k in 0..200 {
            let kf = k as f64;
            i0 += term;
            i1 += term * (x / 2.0) / (kf + 1.0);
            term *= (x / 2.0).powi(2) / ((kf + 1.0) * (kf + 1.0));
        }
        (i0, i1)
    }

    #[test]
    fn bessel_against_series() {
        for &x in &[0.0, 0.1, 1.0, 3.0, 3.75, 4.0, 10.0, 30.0, 80.0] {
            let (i0, i1) = series(x);
            assert!((ln_bessel_i0(x) - i0.ln()).abs() < 1e-6 * i0.ln().abs().max(1.0), "ln I0({x})");
            assert!((bessel_ratio_i1_i0(x) - i1 / i0).abs() < 1e-6, "I1/I0({x})");
        }
    }

    #[test]
    fn coupling_gradient_matches_fd() {
        let upa = Upa::default();
        let b = Beam::exact(0.11, -0.07);
        let (u, v) = (0.13, -0.05);
        let (_, g) = coupling_mag_grad(&upa, &b, u, v);
        let h = 1e-6;
        let fu = (coupling_mag_grad(&upa, &b, u + h, v).0 - coupling_mag_grad(&upa, &b, u - h, v).0) / (2.0 * h);
        let fv = (coupling_mag_grad(&upa, &b, u, v + h).0 - coupling_mag_grad(&upa, &b, u, v - h).0) / (2.0 * h);
        assert!((g[0] - fu).abs() < 1e-6 && (g[1] - fv).abs() < 1e-6, "{g:?} vs {fu} {fv}");
    }
}
