//! Synthetic beam-space data for the GP tests and benchmarks: the magnitude of an 8×8 array's main lobe on a lattice, plus noise.
//!
//! `y = |D8(u − u0) · D8(v − v0)| + noise` on a lattice, with the normalised Dirichlet
//! kernel of an 8-element half-wavelength array `D8(d) = sin(4πd) / (8 sin(πd/2))`
//! (peak 1, first nulls at |d| = 0.25), and i.i.d. Gaussian noise.

use rand::Rng;
use rand_distr::{Distribution, Normal};

/// Normalised array factor of an `n`-element λ/2 ULA at spatial-angle offset `d`:
/// `sin(nπd/2) / (n sin(πd/2))`, 1 at d = 0.
pub fn dirichlet(n: usize, d: f64) -> f64 {
    let half = std::f64::consts::FRAC_PI_2 * d;
    let den = n as f64 * half.sin();
    if den.abs() < 1e-12 {
        // Limit (sign of the periodic extension ignored: |d| < 2 here).
        return 1.0;
    }
    (n as f64 * half).sin() / den
}

/// A lattice `us × vs` of `n × n` points with `step`, centred at `centre`.
pub fn lattice(centre: [f64; 2], n: usize, step: f64) -> (Vec<f64>, Vec<f64>) {
    let h = (n as f64 - 1.0) / 2.0;
    let us = (0..n).map(|i| centre[0] + (i as f64 - h) * step).collect();
    let vs = (0..n).map(|j| centre[1] + (j as f64 - h) * step).collect();
    (us, vs)
}

/// Noise-free beam magnitude at `x` for a UAV at `peak` (8×8 array).
pub fn beam_magnitude(x: [f64; 2], peak: [f64; 2]) -> f64 {
    (dirichlet(8, x[0] - peak[0]) * dirichlet(8, x[1] - peak[1])).abs()
}

/// Noisy magnitudes on the lattice `us × vs` (row-major), noise std `noise_std`
/// (non-finite or negative: no noise).
pub fn beam_lattice<R: Rng + ?Sized>(
    us: &[f64],
    vs: &[f64],
    peak: [f64; 2],
    noise_std: f64,
    rng: &mut R,
) -> Vec<f64> {
    // A non-finite or negative std means no noise (this is a test-data helper).
    let std = if noise_std.is_finite() && noise_std > 0.0 {
        noise_std
    } else {
        0.0
    };
    let normal = Normal::new(0.0, std).ok();
    let mut y = Vec::with_capacity(us.len() * vs.len());
    for &u in us {
        for &v in vs {
            let e = normal.as_ref().map_or(0.0, |n| n.sample(rng));
            y.push(beam_magnitude([u, v], peak) + e);
        }
    }
    y
}

/// The standard test/bench problem: `n × n` lattice with step 2/64 around `centre`,
/// UAV at `peak`, noise std `noise_std`.
pub fn beam_problem<R: Rng + ?Sized>(
    centre: [f64; 2],
    peak: [f64; 2],
    n: usize,
    noise_std: f64,
    rng: &mut R,
) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (us, vs) = lattice(centre, n, 2.0 / 64.0);
    let y = beam_lattice(&us, &vs, peak, noise_std, rng);
    (us, vs, y)
}
