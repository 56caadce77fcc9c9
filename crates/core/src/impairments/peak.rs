//! The best steering beam a perfect pointer could form toward a physical response h: the local maximum of |a_g(u, v)ᴴh|²/(NxNy) near the true line of sight, by coordinate ascent with golden-section line searches.
//!
//! Along one axis with the other fixed the power is a 1-D problem over a
//! projection of h (O(N) per evaluation after an O(NxNy) projection), so a
//! round costs two projections and ~2×45 short sums. Each line search
//! spans ±1/N about the current point, inside the main lobe (first nulls
//! at ±2/N), where an ideal pattern is unimodal; the rounds repeat until
//! a round gains nothing (relative 1e-13). The search never returns less than its start.
use crate::array::Upa;
use num_complex::Complex64;
use std::f64::consts::PI;

const MAX_ROUNDS: usize = 40;
const GOLDEN: f64 = 0.618_033_988_749_894_8;
/// Line-search resolution: the power's flat top hides the argmax below
/// ~1e-8, where the relative power error is ~(πNδ)² ≈ 1e-13.
const TOL: f64 = 1e-9;

/// |a_g(u, v)ᴴh|²/(NxNy): the power a unit-norm steering beam toward (u, v)
/// collects from h (flat ix·Ny + iy).
pub fn steering_power(upa: &Upa, h: &[Complex64], u: f64, v: f64) -> f64 {
    let mut s = vec![Complex64::new(0.0, 0.0); upa.nx];
    project_v(upa, h, v, &mut s);
    axis_power(&s, u) / upa.len() as f64
}

/// The peak (u, v, power) of [`steering_power`] found from (u0, v0).
pub fn peak_steering(upa: &Upa, h: &[Complex64], u0: f64, v0: f64) -> (f64, f64, f64) {
    let n = upa.len() as f64;
    let (mut u, mut v) = (u0, v0);
    let mut sx = vec![Complex64::new(0.0, 0.0); upa.nx];
    let mut sy = vec![Complex64::new(0.0, 0.0); upa.ny];
    project_v(upa, h, v, &mut sx);
    let mut best = axis_power(&sx, u);
    for _ in 0..MAX_ROUNDS {
        project_v(upa, h, v, &mut sx);
        let (nu, _) = line_max(|x| axis_power(&sx, x), u, 1.0 / upa.nx as f64);
        project_u(upa, h, nu, &mut sy);
        let (nv, p) = line_max(|y| axis_power(&sy, y), v, 1.0 / upa.ny as f64);
        (u, v) = (nu, nv);
        let gained = p - best;
        best = best.max(p);
        // A round that no longer gains: the ascent has converged.
        if gained <= 1e-13 * best {
            break;
        }
    }
    (u, v, best / n)
}

/// s[ix] = Σ_iy e^{jπ iy v} h[ix·Ny + iy].
fn project_v(upa: &Upa, h: &[Complex64], v: f64, s: &mut [Complex64]) {
    let step = Complex64::from_polar(1.0, PI * v);
    for (ix, out) in s.iter_mut().enumerate() {
        let mut z = Complex64::new(1.0, 0.0);
        let mut acc = Complex64::new(0.0, 0.0);
        for x in &h[ix * upa.ny..(ix + 1) * upa.ny] {
            acc += z * x;
            z *= step;
        }
        *out = acc;
    }
}

/// s[iy] = Σ_ix e^{jπ ix u} h[ix·Ny + iy].
fn project_u(upa: &Upa, h: &[Complex64], u: f64, s: &mut [Complex64]) {
    let step = Complex64::from_polar(1.0, PI * u);
    let mut z = Complex64::new(1.0, 0.0);
    s.iter_mut().for_each(|x| *x = Complex64::new(0.0, 0.0));
    for row in h.chunks_exact(upa.ny) {
        for (out, x) in s.iter_mut().zip(row) {
            *out += z * x;
        }
        z *= step;
    }
}

/// |Σ_k e^{jπ k x} s_k|².
fn axis_power(s: &[Complex64], x: f64) -> f64 {
    let step = Complex64::from_polar(1.0, PI * x);
    let mut z = Complex64::new(1.0, 0.0);
    let mut acc = Complex64::new(0.0, 0.0);
    for c in s {
        acc += z * c;
        z *= step;
    }
    acc.norm_sqr()
}

/// Golden-section maximum of `f` on [x0 − w, x0 + w], never below f(x0).
fn line_max(f: impl Fn(f64) -> f64, x0: f64, w: f64) -> (f64, f64) {
    let (mut a, mut b) = (x0 - w, x0 + w);
    let mut c = b - GOLDEN * (b - a);
    let mut d = a + GOLDEN * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    while b - a > TOL {
        if fc >= fd {
            (b, d, fd) = (d, c, fc);
            c = b - GOLDEN * (b - a);
            fc = f(c);
        } else {
            (a, c, fc) = (c, d, fd);
            d = a + GOLDEN * (b - a);
            fd = f(d);
        }
    }
    let (x, fx) = if fc >= fd { (c, fc) } else { (d, fd) };
    let f0 = f(x0);
    if fx >= f0 {
        (x, fx)
    } else {
        (x0, f0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    /// The maximum of a fine grid, refined twice around its best point
    /// (each level 201 × 201 over ±2 steps of the previous): a brute-force
    /// reference that assumes nothing about separability.
    fn brute_force(upa: &Upa, h: &[Complex64], u0: f64, v0: f64) -> f64 {
        let (mut cu, mut cv, mut half) = (u0, v0, 1.0 / upa.nx.min(upa.ny) as f64);
        let mut best = 0.0;
        for _ in 0..3 {
            let step = 2.0 * half / 200.0;
            let (mut bu, mut bv) = (cu, cv);
            for i in 0..=200 {
                for j in 0..=200 {
                    let (u, v) = (cu - half + i as f64 * step, cv - half + j as f64 * step);
                    let p = steering_power(upa, h, u, v);
                    if p > best {
                        (best, bu, bv) = (p, u, v);
                    }
                }
            }
            (cu, cv, half) = (bu, bv, 2.0 * step);
        }
        best
    }

    /// An ideal response peaks at its own direction with power NxNy; a
    /// perturbed one (phase errors, a second weaker ray, white diffuse)
    /// is found within 1e-6 of the brute-force maximum and never below it
    /// by more than that.
    #[test]
    fn peak_search_matches_a_brute_force_grid() {
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        for (nx, ny) in [(8, 8), (6, 10)] {
            let upa = Upa::new(nx, ny);
            let (u, v) = (0.23, -0.41);
            let a = upa.response(u, v);
            let (pu, pv, p) = peak_steering(&upa, &a, u + 0.03, v - 0.02);
            assert!((p - upa.len() as f64).abs() < 1e-9 && (pu - u).abs() < 1e-6 && (pv - v).abs() < 1e-6, "{pu} {pv} {p}");
            for trial in 0..4 {
                let b = upa.response(u + 0.5, v - 0.7);
                let h: Vec<Complex64> = a
                    .iter()
                    .zip(&b)
                    .map(|(x, y)| {
                        let ph: f64 = StandardNormal.sample(&mut rng);
                        let (re, im): (f64, f64) = (StandardNormal.sample(&mut rng), StandardNormal.sample(&mut rng));
                        x * Complex64::from_polar(1.0, 0.3 * ph) + y * 0.3 + Complex64::new(re, im) * 0.1
                    })
                    .collect();
                let (_, _, p) = peak_steering(&upa, &h, u, v);
                let want = brute_force(&upa, &h, u, v);
                assert!((p - want).abs() <= 1e-6 * want, "{nx}x{ny} trial {trial}: {p} vs {want}");
                assert!(p >= steering_power(&upa, &h, u, v));
            }
        }
    }
}
