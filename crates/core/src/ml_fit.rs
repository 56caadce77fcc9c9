//! Maximum-likelihood fit of the known array pattern to pilot magnitudes (beyond the paper; used by the `gpr-ml` scheme).
//!
//! Each magnitude is Rician: y_i ~ Rice(ν_i, σ'²) with ν_i = A·|c_i(u, v)|,
//! c_i = w_iᴴ a_g(u, v) the beam coupling, A ≥ 0 the unknown amplitude (path
//! gain × UAV-side coupling) and σ'² = σ²/2 the per-quadrature noise. The
//! log-likelihood, up to constants, is
//!   ℓ(u, v, A) = Σ_i [ −ν_i²/(2σ'²) + ln I₀(y_i ν_i / σ'²) ],
//! maximised by Fisher scoring with step halving from the GP estimate. The
//! exact Rician form (not a Gaussian one) keeps low-SNR sidelobe beams from
//! biasing the fit.
use crate::array::{distinct_index, AxisBeam, Beam, Upa};
#[cfg(doc)]
use crate::array::{dirichlet_sum, dirichlet_sum_deriv};
use std::f64::consts::PI;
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
        // x + ln p − ½ ln x, with one logarithm.
        x + (p / x.sqrt()).ln()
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

/// |c| and ∇|c| from the 1-D factors c = c_x·c_y and their derivatives.
/// The one place the per-beam combination is written, so that the fast and
/// the reference path produce bitwise-identical values.
#[inline]
fn combine(cx: Complex64, dx: Complex64, cy: Complex64, dy: Complex64) -> (f64, [f64; 2]) {
    let c: Complex64 = cx * cy;
    // |c| ≤ 1 here, so the plain square root needs none of hypot's scaling.
    let m = c.norm_sqr().sqrt();
    if m < 1e-12 {
        return (m, [0.0, 0.0]);
    }
    let gu = (c.conj() * dx * cy).re / m;
    let gv = (c.conj() * cx * dy).re / m;
    (m, [gu, gv])
}

/// The 1-D factor of one axis and its derivative wrt u:
/// c = Σ_{k<N} e^{−jπk(u−ψ)}/√N, ∂c/∂u = Σ (−jπk) e^{−jπk(u−ψ)}/√N
/// ([`dirichlet_sum`] and [`dirichlet_sum_deriv`] over √N), summed directly
/// with a rotation recurrence: one sin/cos pair instead of N + 2, and no
/// removable singularity to special-case.
#[inline]
fn axis_factor(n: usize, psi: f64, u: f64) -> (Complex64, Complex64) {
    let step = Complex64::from_polar(1.0, -PI * (u - psi));
    let mut z = Complex64::new(1.0, 0.0);
    let (mut c, mut kz) = (Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0));
    for k in 0..n {
        c += z;
        kz += z * k as f64;
        z *= step;
    }
    let s = 1.0 / (n as f64).sqrt();
    // Σ (−jπk) z_k = −jπ Σ k z_k.
    (c * s, Complex64::new(PI * kz.im, -PI * kz.re) * s)
}

/// The 1-D factor without its derivative (magnitudes only).
#[inline]
fn axis_value(n: usize, psi: f64, u: f64) -> Complex64 {
    let step = Complex64::from_polar(1.0, -PI * (u - psi));
    let mut z = Complex64::new(1.0, 0.0);
    let mut c = Complex64::new(0.0, 0.0);
    for _ in 0..n {
        c += z;
        z *= step;
    }
    c * (1.0 / (n as f64).sqrt())
}

/// The 1-D factor of an axis with rounded phases, from its conjugated
/// weights q ([`AxisBeam::conj_weights`]): c = Σ q_k e^{−jπku},
/// ∂c/∂u = Σ (−jπk) q_k e^{−jπku}.
#[inline]
fn axis_factor_q(q: &[Complex64], u: f64) -> (Complex64, Complex64) {
    let step = Complex64::from_polar(1.0, -PI * u);
    let mut z = Complex64::new(1.0, 0.0);
    let (mut c, mut kz) = (Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0));
    for (k, qk) in q.iter().enumerate() {
        let t = qk * z;
        c += t;
        kz += t * k as f64;
        z *= step;
    }
    (c, Complex64::new(PI * kz.im, -PI * kz.re))
}

/// [`axis_factor_q`] without the derivative.
#[inline]
fn axis_value_q(q: &[Complex64], u: f64) -> Complex64 {
    let step = Complex64::from_polar(1.0, -PI * u);
    let mut z = Complex64::new(1.0, 0.0);
    let mut c = Complex64::new(0.0, 0.0);
    for qk in q {
        c += qk * z;
        z *= step;
    }
    c
}

/// One axis's factor at u: closed-form steering or rounded weights.
fn factor_of(n: usize, a: &AxisBeam, u: f64) -> (Complex64, Complex64) {
    match a.bits {
        None => axis_factor(n, a.psi, u),
        Some(_) => axis_factor_q(&a.conj_weights(n), u),
    }
}

/// |c| and its gradient wrt (u, v) for one beam, evaluated on its own (the
/// slow reference path: two 1-D factors per axis per beam, or the element
/// sums for a rounded off-lattice beam, which does not factorise).
pub fn coupling_mag_grad(upa: &Upa, b: &Beam, u: f64, v: f64) -> (f64, [f64; 2]) {
    if let Some([ax, ay]) = b.axes() {
        let (cx, dx) = factor_of(upa.nx, &ax, u);
        let (cy, dy) = factor_of(upa.ny, &ay, v);
        combine(cx, dx, cy, dy)
    } else {
        let (c, [du, dv]) = upa.coupling_grad(b, u, v);
        let m = c.norm();
        if m < 1e-12 {
            return (m, [0.0, 0.0]);
        }
        (m, [(c.conj() * du).re / m, (c.conj() * dv).re / m])
    }
}

/// Evaluates |c_i| (and optionally ∇|c_i|) of every beam at a trial (u, v).
trait PatternEval {
    /// Writes |c_i| into `mag` and, if `grad`, ∇|c_i| into `g` (otherwise `g`
    /// may be left stale). Magnitudes must not depend on `grad`.
    fn eval(&mut self, u: f64, v: f64, grad: bool, mag: &mut [f64], g: &mut [[f64; 2]]);
}

/// Reference: every beam on its own.
struct PerBeam<'a> {
    upa: &'a Upa,
    beams: &'a [Beam],
}

impl PatternEval for PerBeam<'_> {
    fn eval(&mut self, u: f64, v: f64, _grad: bool, mag: &mut [f64], g: &mut [[f64; 2]]) {
        for (i, b) in self.beams.iter().enumerate() {
            let (m, gr) = coupling_mag_grad(self.upa, b, u, v);
            mag[i] = m;
            g[i] = gr;
        }
    }
}

const NOT_SEPARABLE: u32 = u32::MAX;

/// Fast path: the grid beams of D_s share 17 distinct ψu and 17 distinct
/// ψv, so the 1-D factors are computed once per distinct axis beam (34
/// evaluations per trial point instead of 578) and combined per beam. Beams
/// that do not factorise (rounded off-lattice) fall back to the element
/// sums; off-grid *exact* beams (the hybrid iterates) simply add their own
/// distinct values; rounded axes keep their conjugated weights.
struct AxisCached<'a> {
    upa: &'a Upa,
    beams: &'a [Beam],
    /// Distinct axis beams per axis, and each beam's index into them.
    psi: [Vec<AxisBeam>; 2],
    /// Conjugated weights of the rounded distinct axis beams (empty: exact).
    q: [Vec<Vec<Complex64>>; 2],
    idx: [Vec<u32>; 2],
    /// Factors (c, ∂c) per distinct value at the current trial point.
    fac: [Vec<(Complex64, Complex64)>; 2],
}

impl<'a> AxisCached<'a> {
    fn new(upa: &'a Upa, beams: &'a [Beam]) -> Self {
        let mut psi: [Vec<AxisBeam>; 2] = [Vec::new(), Vec::new()];
        let mut idx: [Vec<u32>; 2] = [Vec::with_capacity(beams.len()), Vec::with_capacity(beams.len())];
        for b in beams {
            match b.axes() {
                Some(axes) => {
                    for (axis, a) in axes.into_iter().enumerate() {
                        idx[axis].push(distinct_index(&mut psi[axis], a));
                    }
                }
                None => {
                    idx[0].push(NOT_SEPARABLE);
                    idx[1].push(NOT_SEPARABLE);
                }
            }
        }
        let ns = [upa.nx, upa.ny];
        let q = [0, 1].map(|axis| {
            psi[axis].iter().map(|a| if a.bits.is_some() { a.conj_weights(ns[axis]) } else { Vec::new() }).collect()
        });
        let fac = [Vec::with_capacity(psi[0].len()), Vec::with_capacity(psi[1].len())];
        AxisCached { upa, beams, psi, q, idx, fac }
    }
}

impl PatternEval for AxisCached<'_> {
    fn eval(&mut self, u: f64, v: f64, grad: bool, mag: &mut [f64], g: &mut [[f64; 2]]) {
        let zero = Complex64::new(0.0, 0.0);
        for (axis, (n, x)) in [(self.upa.nx, u), (self.upa.ny, v)].into_iter().enumerate() {
            let fac = &mut self.fac[axis];
            fac.clear();
            for (a, q) in self.psi[axis].iter().zip(&self.q[axis]) {
                fac.push(match (a.bits, grad) {
                    (None, true) => axis_factor(n, a.psi, x),
                    // Magnitudes only: skip the derivative sums.
                    (None, false) => (axis_value(n, a.psi, x), zero),
                    (Some(_), true) => axis_factor_q(q, x),
                    (Some(_), false) => (axis_value_q(q, x), zero),
                });
            }
        }
        for (i, b) in self.beams.iter().enumerate() {
            let (iu, iv) = (self.idx[0][i], self.idx[1][i]);
            if iu == NOT_SEPARABLE || iv == NOT_SEPARABLE {
                let (m, gr) = coupling_mag_grad(self.upa, b, u, v);
                mag[i] = m;
                g[i] = gr;
                continue;
            }
            let (cx, dx) = self.fac[0][iu as usize];
            let (cy, dy) = self.fac[1][iv as usize];
            if grad {
                let (m, gr) = combine(cx, dx, cy, dy);
                mag[i] = m;
                g[i] = gr;
            } else {
                mag[i] = (cx * cy).norm_sqr().sqrt();
            }
        }
    }
}

/// Result of the ML fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MlFit {
    pub uv: [f64; 2],
    pub amplitude: f64,
    /// Inverse Fisher information at the solution: the (u, v) block is the
    /// CRB with the amplitude unknown. An axis the array does not resolve
    /// (one element) has +∞ variance and no correlation: not measured.
    pub cov_uv: [[f64; 2]; 2],
    pub iterations: usize,
}

/// Fit (u, v, A) to magnitudes `y` of `beams`, starting at `start`, with
/// noise variance σ² per element; the solution must stay inside `span`.
/// `None` if the problem is degenerate or the fit leaves the span.
///
/// Uses the per-axis cache (see the module's fast path); [`fit_pattern_reference`]
/// is the same algorithm evaluating every beam on its own, and gives the same
/// result (tests compare them).
pub fn fit_pattern(upa: &Upa, beams: &[Beam], y: &[f64], noise_var: f64, start: [f64; 2], span: [[f64; 2]; 2], max_iterations: usize) -> Option<MlFit> {
    if !fit_inputs_valid(upa, beams, y, noise_var) {
        return None;
    }
    fit_with(&mut AxisCached::new(upa, beams), upa.resolves(), y, noise_var, start, span, max_iterations)
}

/// [`fit_pattern`] with every beam's coupling evaluated on its own (slow
/// reference path).
pub fn fit_pattern_reference(upa: &Upa, beams: &[Beam], y: &[f64], noise_var: f64, start: [f64; 2], span: [[f64; 2]; 2], max_iterations: usize) -> Option<MlFit> {
    if !fit_inputs_valid(upa, beams, y, noise_var) {
        return None;
    }
    fit_with(&mut PerBeam { upa, beams }, upa.resolves(), y, noise_var, start, span, max_iterations)
}

/// A magnitude per beam, at least one per unknown (A and each axis the
/// array resolves: three on a UPA, two on a ULA), and a positive noise
/// variance: what both evaluation paths need to start.
fn fit_inputs_valid(upa: &Upa, beams: &[Beam], y: &[f64], noise_var: f64) -> bool {
    let unknowns = 1 + upa.resolves().iter().filter(|r| **r).count();
    beams.len() == y.len() && beams.len() >= unknowns && !noise_var.is_nan() && noise_var > 0.0
}

/// Leave an axis the array does not resolve out of the fit: its magnitudes'
/// derivatives are all zero (a flat pattern), so its Fisher row is zero and
/// the 3×3 matrix singular. An identity row and a zero score keep it where
/// it started while u (or v) and A are fitted as before.
fn pin_unresolved(resolves: [bool; 2], f: &mut [f64; 6], sc: &mut [f64; 3]) {
    // f = [uu, uv, uA, vv, vA, AA].
    if !resolves[0] {
        (f[0], f[1], f[2], sc[0]) = (1.0, 0.0, 0.0, 0.0);
    }
    if !resolves[1] {
        (f[1], f[3], f[4], sc[1]) = (0.0, 1.0, 0.0, 0.0);
    }
}

fn fit_with(pat: &mut dyn PatternEval, resolves: [bool; 2], y: &[f64], noise_var: f64, start: [f64; 2], span: [[f64; 2]; 2], max_iterations: usize) -> Option<MlFit> {
    if !(start[0].is_finite() && start[1].is_finite()) || y.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let n = y.len();
    let s2 = noise_var / 2.0;
    let inv_s2 = 1.0 / s2;
    let (mut lmag, mut lgrad) = (vec![0.0; n], vec![[0.0; 2]; n]);
    let mut loglik = |pat: &mut dyn PatternEval, u: f64, v: f64, a: f64| -> f64 {
        pat.eval(u, v, false, &mut lmag, &mut lgrad);
        lmag.iter()
            .zip(y)
            .map(|(&m, &yi)| {
                let nu = a * m;
                -nu * nu * (0.5 * inv_s2) + ln_bessel_i0(yi * nu * inv_s2)
            })
            .sum()
    };
    let mut mag = vec![0.0; n];
    let mut grad = vec![[0.0; 2]; n];
    // Amplitude start: least squares on the magnitudes.
    pat.eval(start[0], start[1], false, &mut mag, &mut grad);
    let (mut num, mut den) = (0.0, 0.0);
    for (&m, &yi) in mag.iter().zip(y) {
        num += yi * m;
        den += m * m;
    }
    if den <= 0.0 {
        return None;
    }
    let mut th = Vector3::new(start[0], start[1], num / den);
    let mut ll = loglik(pat, th[0], th[1], th[2]);
    let mut fim = Matrix3::zeros();
    let mut iterations = 0;
    for _ in 0..max_iterations {
        iterations += 1;
        pat.eval(th[0], th[1], true, &mut mag, &mut grad);
        // Score and Fisher information (symmetric: six sums), scaled by 1/σ'² at the end.
        let (mut sc, mut f) = ([0.0; 3], [0.0; 6]);
        let a = th[2];
        for ((&m, g), &yi) in mag.iter().zip(&grad).zip(y) {
            let nu = a * m;
            let d = [a * g[0], a * g[1], m];
            let dl = -nu + yi * bessel_ratio_i1_i0(yi * nu * inv_s2);
            for k in 0..3 {
                sc[k] += d[k] * dl;
            }
            f[0] += d[0] * d[0];
            f[1] += d[0] * d[1];
            f[2] += d[0] * d[2];
            f[3] += d[1] * d[1];
            f[4] += d[1] * d[2];
            f[5] += d[2] * d[2];
        }
        pin_unresolved(resolves, &mut f, &mut sc);
        let score = Vector3::new(sc[0], sc[1], sc[2]) * inv_s2;
        fim = Matrix3::new(f[0], f[1], f[2], f[1], f[3], f[4], f[2], f[4], f[5]) * inv_s2;
        let step = fim.try_inverse()? * score;
        let mut t = 1.0;
        let mut accepted = false;
        for _ in 0..12 {
            let cand = th + step * t;
            if cand[2] > 0.0 {
                let l = loglik(pat, cand[0], cand[1], cand[2]);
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
    let mut cov_uv = [[cov[(0, 0)], cov[(0, 1)]], [cov[(1, 0)], cov[(1, 1)]]];
    // An axis left out carries no information: infinite variance, no
    // correlation (the pinned row's 1/σ'² is not a variance of anything).
    for a in (0..2).filter(|&a| !resolves[a]) {
        cov_uv[a] = [0.0; 2];
        cov_uv[1 - a][a] = 0.0;
        cov_uv[a][a] = f64::INFINITY;
    }
    Some(MlFit { uv: [th[0], th[1]], amplitude: th[2], cov_uv, iterations })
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

    /// The beams gpr-ml fits: D_s (289 lattice beams, quantised but lossless)
    /// plus a few exact off-lattice iterates and, to exercise the element-sum
    /// path, one quantised off-lattice beam.
    fn mixed_beams(centre: [f64; 2]) -> Vec<Beam> {
        let cs = crate::array::CandidateSet::paper(&Upa::default(), centre[0], centre[1], 6);
        let mut b = cs.beams();
        for k in 0..8 {
            let t = k as f64;
            b.push(Beam::exact(centre[0] + 0.003 * t - 0.01, centre[1] - 0.002 * t + 0.007));
        }
        b.push(Beam::quantised(centre[0] + 0.0101, centre[1] - 0.0077, 6));
        b
    }

    #[test]
    fn axis_factor_matches_array_dirichlet() {
        use crate::array::{dirichlet_sum, dirichlet_sum_deriv};
        for n in [1usize, 2, 7, 8, 16] {
            let s = (n as f64).sqrt();
            for &d in &[0.0, 1e-12, 0.013, -0.25, 0.5, 1.0, 2.0, -2.0, 3.7, 4.0, -0.03125] {
                let (c, dc) = axis_factor(n, 0.1, 0.1 + d);
                assert!((c - dirichlet_sum(n, d) / s).norm() < 1e-12, "n={n} d={d}");
                assert!((dc - dirichlet_sum_deriv(n, d) / s).norm() < 1e-12 * n as f64, "n={n} d={d}");
                assert_eq!(axis_value(n, 0.1, 0.1 + d), c, "value path must equal the value of the full path");
            }
        }
    }

    #[test]
    fn axis_cache_matches_per_beam_bitwise() {
        let upa = Upa::default();
        let beams = mixed_beams([0.137, -0.201]);
        let n = beams.len();
        let mut fast = AxisCached::new(&upa, &beams);
        // 17 distinct lattice values + 8 iterates (+1 quantised, not separable).
        assert_eq!(fast.psi[0].len(), 17 + 8);
        assert_eq!(fast.psi[1].len(), 17 + 8);
        let mut slow = PerBeam { upa: &upa, beams: &beams };
        let (mut m1, mut g1, mut m2, mut g2) = (vec![0.0; n], vec![[0.0; 2]; n], vec![0.0; n], vec![[0.0; 2]; n]);
        for &(u, v) in &[(0.137, -0.201), (0.151, -0.19), (0.0, 0.0), (0.3, -0.45), (0.137 + 0.25, -0.201)] {
            for grad in [true, false] {
                fast.eval(u, v, grad, &mut m1, &mut g1);
                slow.eval(u, v, grad, &mut m2, &mut g2);
                for i in 0..n {
                    assert!((m1[i] - m2[i]).abs() <= 1e-12, "beam {i} at ({u},{v}): {} vs {}", m1[i], m2[i]);
                    if grad {
                        for d in 0..2 {
                            assert!((g1[i][d] - g2[i][d]).abs() <= 1e-12, "beam {i} grad {d}");
                        }
                    }
                }
            }
        }
        // The quantised off-lattice beam really is the element sum (not the
        // separable form of its steering direction).
        let q = beams[n - 1];
        let want = upa.coupling_reference(&q, 0.15, -0.2).norm();
        fast.eval(0.15, -0.2, true, &mut m1, &mut g1);
        assert!((m1[n - 1] - want).abs() < 1e-12);
        let sep = (crate::array::dirichlet_sum(8, 0.15 - q.u) * crate::array::dirichlet_sum(8, -0.2 - q.v)).norm() / 8.0;
        assert!((sep - want).abs() > 1e-6, "test beam must actually be affected by quantisation");
    }

    #[test]
    fn fast_fit_matches_reference_fit() {
        use crate::channel::{LosChannel, PilotBlock};
        use rand::SeedableRng;
        let upa = Upa::default();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for (k, &(u, v, snr)) in [(0.14, -0.2, 10.0), (0.1312, -0.1871, 0.0), (0.16, -0.22, 25.0)].iter().enumerate() {
            let centre = [0.137, -0.201];
            let beams = mixed_beams(centre);
            let ch = LosChannel { upa, nu: 8, u, v, u_a: 0.3 };
            let blk = PilotBlock::new(ch, 0.3, snr, &mut rng);
            let y = blk.measure(&beams, &mut rng);
            let span = [[centre[0] - 0.25, centre[1] - 0.25], [centre[0] + 0.25, centre[1] + 0.25]];
            let start = [u + 0.004, v - 0.003];
            let a = fit_pattern(&upa, &beams, &y, blk.noise_var, start, span, 20).expect("fast fit");
            let b = fit_pattern_reference(&upa, &beams, &y, blk.noise_var, start, span, 20).expect("reference fit");
            assert_eq!(a.iterations, b.iterations, "case {k}");
            let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * (1.0 + x.abs().max(y.abs()));
            assert!(close(a.uv[0], b.uv[0]) && close(a.uv[1], b.uv[1]), "case {k}: {:?} vs {:?}", a.uv, b.uv);
            assert!(close(a.amplitude, b.amplitude), "case {k}");
            for i in 0..2 {
                for j in 0..2 {
                    assert!(close(a.cov_uv[i][j], b.cov_uv[i][j]), "case {k} cov");
                }
            }
            // And the fit is a fit: near the truth at these SNRs.
            assert!((a.uv[0] - u).abs() < 0.01 && (a.uv[1] - v).abs() < 0.01, "case {k}: {:?}", a.uv);
        }
    }

    #[test]
    fn fit_rejects_bad_input_without_panicking() {
        let upa = Upa::default();
        let beams = mixed_beams([0.1, 0.1]);
        let y = vec![1.0; beams.len()];
        let span = [[-0.15, -0.15], [0.35, 0.35]];
        assert!(fit_pattern(&upa, &beams, &y[1..], 0.1, [0.1, 0.1], span, 20).is_none());
        assert!(fit_pattern(&upa, &beams, &y, f64::NAN, [0.1, 0.1], span, 20).is_none());
        assert!(fit_pattern(&upa, &beams, &y, 0.1, [f64::NAN, 0.1], span, 20).is_none());
        let mut yn = y.clone();
        yn[3] = f64::NAN;
        assert!(fit_pattern(&upa, &beams, &yn, 0.1, [0.1, 0.1], span, 20).is_none());
        let _ = fit_pattern(&upa, &beams, &vec![0.0; beams.len()], 0.1, [0.1, 0.1], span, 20);
    }
}
