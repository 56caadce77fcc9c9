//! Cramér–Rao bound: ∇μ and J against finite differences, the fully digital closed form against an independent complex-data Fisher information, and the relation between the magnitude-only bound and the digital one.
//!
//! Derivation checked here (see `src/crb.rs`): the closed form
//! 6/(π² SNR_tot (N²−1)) is the CRB of a complex snapshot y = c e^{jφ} a(θ) + n
//! with the phase φ UNKNOWN (a nuisance parameter; the amplitude decouples).
//! With φ known and the phase referenced at element 0 (SPEC's a[0] = 1) the
//! bound is smaller, 3/(π² SNR_tot (N−1)(2N−1)) for a ULA; with φ known but
//! referenced at the array centroid it coincides with the closed form.
//! Magnitudes are blind to φ, so for the high-SNR magnitude model
//! J_mag ≼ λ_max(Σ w_i w_iᴴ) · J_digital (data processing + Loewner
//! monotonicity of the Schur complement), with EQUALITY for a unitary (full
//! DFT) set of steering beams: every steering-beam coupling has the same
//! phase rate −π(N−1)/2, so the tangential (phase) part of ∂s is entirely
//! absorbed by the unknown common phase and magnitudes lose nothing else.
#[path = "support/reference_weights.rs"]
mod reference_weights;
use nalgebra::{DMatrix, Matrix2, Matrix3};
use num_complex::Complex64;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use uavbeam_core::array::{Beam, CandidateSet, Upa};
use uavbeam_core::crb::{crb_from_fisher, digital_crb_axis, CrbError, MagnitudeModel};

// ---------- independent references (SPEC §1 formulas, written from scratch) ----------

fn response(nx: usize, ny: usize, u: f64, v: f64) -> Vec<Complex64> {
    let mut a = Vec::with_capacity(nx * ny);
    for ix in 0..nx {
        for iy in 0..ny {
            a.push(Complex64::from_polar(1.0, -PI * (ix as f64 * u + iy as f64 * v)));
        }
    }
    a
}

fn weights(nx: usize, ny: usize, b: &Beam) -> Vec<Complex64> {
    reference_weights::reference_weights(nx, ny, b)
}

fn inner(w: &[Complex64], a: &[Complex64]) -> Complex64 {
    w.iter().zip(a).map(|(x, y)| x.conj() * y).sum()
}

fn mu_ref(upa: &Upa, amp: f64, w: &[Complex64], u: f64, v: f64) -> f64 {
    amp * inner(w, &response(upa.nx, upa.ny, u, v)).norm()
}

/// Fisher information of the magnitudes from a central-difference Jacobian
/// of μ(θ): Jacᵀ Jac / (σ²/2).
fn fisher_fd(upa: &Upa, amp: f64, beams: &[Beam], u: f64, v: f64, noise_var: f64) -> Matrix2<f64> {
    let h = 1e-6;
    let mut j = Matrix2::zeros();
    for b in beams {
        let w = weights(upa.nx, upa.ny, b);
        let gu = (mu_ref(upa, amp, &w, u + h, v) - mu_ref(upa, amp, &w, u - h, v)) / (2.0 * h);
        let gv = (mu_ref(upa, amp, &w, u, v + h) - mu_ref(upa, amp, &w, u, v - h)) / (2.0 * h);
        let g = nalgebra::Vector2::new(gu, gv);
        j += g * g.transpose();
    }
    j * (2.0 / noise_var)
}

/// Fisher information of complex data s(p) + CN(0, σ²I), p = (u, v, φ), from
/// five-point central differences: J = (2/σ²) Re{∂sᴴ ∂s}.
fn complex_fisher(s: impl Fn(f64, f64, f64) -> Vec<Complex64>, u: f64, v: f64, noise_var: f64) -> Matrix3<f64> {
    let h = 1e-4;
    let p0 = [u, v, 0.0];
    let at = |k: usize, t: f64| {
        let mut p = p0;
        p[k] += t;
        s(p[0], p[1], p[2])
    };
    let deriv = |k: usize| {
        let (p2, p1, m1, m2) = (at(k, 2.0 * h), at(k, h), at(k, -h), at(k, -2.0 * h));
        (0..p1.len()).map(|i| (-p2[i] + 8.0 * p1[i] - 8.0 * m1[i] + m2[i]) / (12.0 * h)).collect::<Vec<_>>()
    };
    let d: Vec<Vec<Complex64>> = (0..3).map(deriv).collect();
    Matrix3::from_fn(|r, c| 2.0 / noise_var * inner(&d[r], &d[c]).re)
}

/// The (u, v) block after eliminating the nuisance phase (Schur complement).
fn schur_phase(j: &Matrix3<f64>) -> Matrix2<f64> {
    Matrix2::from_fn(|r, c| j[(r, c)] - j[(r, 2)] * j[(2, c)] / j[(2, 2)])
}

fn known_phase(j: &Matrix3<f64>) -> Matrix2<f64> {
    Matrix2::from_fn(|r, c| j[(r, c)])
}

fn inv2(m: &Matrix2<f64>) -> Matrix2<f64> {
    m.try_inverse().expect("invertible")
}

/// Smallest eigenvalue of a symmetric 2×2 matrix.
fn min_eig(m: &Matrix2<f64>) -> f64 {
    let (a, b, d) = (m[(0, 0)], 0.5 * (m[(0, 1)] + m[(1, 0)]), m[(1, 1)]);
    0.5 * (a + d) - (0.25 * (a - d).powi(2) + b * b).sqrt()
}

fn assert_psd(m: &Matrix2<f64>, scale: f64, what: &str) {
    assert!(min_eig(m) >= -1e-9 * scale, "{what}: not PSD, min eig {} (scale {scale}): {m}", min_eig(m));
}

fn rel_close(a: &Matrix2<f64>, b: &Matrix2<f64>, tol: f64) -> bool {
    (a - b).norm() <= tol * b.norm().max(a.norm())
}

fn digital_signal(nx: usize, ny: usize, amp: f64) -> impl Fn(f64, f64, f64) -> Vec<Complex64> {
    move |u, v, phi| {
        let c = Complex64::from_polar(amp, phi);
        response(nx, ny, u, v).into_iter().map(|a| c * a).collect()
    }
}

fn beamspace_signal(upa: Upa, amp: f64, beams: &[Beam]) -> impl Fn(f64, f64, f64) -> Vec<Complex64> {
    let ws: Vec<Vec<Complex64>> = beams.iter().map(|b| weights(upa.nx, upa.ny, b)).collect();
    move |u, v, phi| {
        let a = response(upa.nx, upa.ny, u, v);
        let c = Complex64::from_polar(amp, phi);
        ws.iter().map(|w| c * inner(w, &a)).collect()
    }
}

/// λ_max(Σ w_i w_iᴴ).
fn lambda_max(upa: &Upa, beams: &[Beam]) -> f64 {
    let n = upa.len();
    let mut s = DMatrix::<Complex64>::zeros(n, n);
    for b in beams {
        let w = nalgebra::DVector::from_vec(weights(upa.nx, upa.ny, b));
        s += &w * w.adjoint();
    }
    s.symmetric_eigenvalues().iter().cloned().fold(f64::NEG_INFINITY, f64::max)
}

/// The full 2-D DFT set: ψ = 2k/N − 1, k = 0…N−1 on each axis (unitary).
fn dft_set(upa: &Upa, bits: Option<u8>) -> Vec<Beam> {
    let mut out = Vec::new();
    for kx in 0..upa.nx {
        for ky in 0..upa.ny {
            let u = 2.0 * kx as f64 / upa.nx as f64 - 1.0;
            let v = 2.0 * ky as f64 / upa.ny as f64 - 1.0;
            out.push(match bits { None => Beam::exact(u, v), Some(l) => Beam::quantised(u, v, l) });
        }
    }
    out
}

fn random_beams(rng: &mut ChaCha8Rng, n: usize, centre: (f64, f64), spread: f64) -> Vec<Beam> {
    (0..n)
        .map(|i| {
            let u = centre.0 + rng.random_range(-spread..spread);
            let v = centre.1 + rng.random_range(-spread..spread);
            match i % 4 {
                0 => Beam::exact(u, v),
                1 => Beam::quantised((u * 32.0).round() / 32.0, (v * 32.0).round() / 32.0, 6), // on lattice
                2 => Beam::quantised(u, v, 4),                                                 // off lattice
                _ => Beam::per_axis(u, v, 4),                                                  // per axis, off lattice
            }
        })
        .collect()
}

// ---------- ∇μ and J ----------

#[test]
fn mu_and_grad_match_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for &(nx, ny) in &[(8usize, 8usize), (4, 6), (5, 1)] {
        let upa = Upa::new(nx, ny);
        for trial in 0..300 {
            let amp = if trial % 2 == 0 { 8f64.sqrt() } else { rng.random_range(0.1..2.8) };
            let model = MagnitudeModel::with_uav_amplitude(upa, amp);
            let (u, v) = (rng.random_range(-0.9..0.9), rng.random_range(-0.9..0.9));
            let beam = random_beams(&mut rng, 4, (u, v), 0.4)[trial % 4];
            let w = weights(nx, ny, &beam);
            let mu = mu_ref(&upa, amp, &w, u, v);
            let got = model.mu_grad(&beam, u, v);
            assert!((got.mu - mu).abs() < 1e-9 * (1.0 + mu), "μ {beam:?}: {} vs {mu}", got.mu);
            if mu < 1e-3 {
                continue; // |g| has a cusp at a null: finite differences straddle it
            }
            let h = 1e-6;
            let fu = (mu_ref(&upa, amp, &w, u + h, v) - mu_ref(&upa, amp, &w, u - h, v)) / (2.0 * h);
            let fv = (mu_ref(&upa, amp, &w, u, v + h) - mu_ref(&upa, amp, &w, u, v - h)) / (2.0 * h);
            let scale = amp * (nx * ny) as f64;
            for (g, f) in got.grad.iter().zip([fu, fv]) {
                assert!((g - f).abs() < 1e-6 * scale, "∇μ {beam:?} at ({u},{v}): {:?} vs ({fu},{fv})", got.grad);
            }
            // fast path and the SPEC's element-sum formula agree
            let r = model.mu_grad_reference(&beam, u, v);
            assert!((r.mu - got.mu).abs() < 1e-9 * (1.0 + mu));
            for k in 0..2 {
                assert!((r.grad[k] - got.grad[k]).abs() < 1e-9 * scale, "{beam:?}: {r:?} vs {got:?}");
            }
        }
    }
}

#[test]
fn batch_matches_single() {
    let upa = Upa::default();
    let model = MagnitudeModel::aligned(upa, 8);
    let beams = CandidateSet::paper(&upa, 0.21, -0.33, 6).beams();
    let mut out = Vec::new();
    model.mu_grad_batch(&beams, 0.2, -0.31, &mut out);
    assert_eq!(out.len(), beams.len());
    for (b, m) in beams.iter().zip(&out) {
        assert_eq!(*m, model.mu_grad(b, 0.2, -0.31));
    }
}

#[test]
fn null_of_separable_beam_has_continuous_fisher_term() {
    // Beam exactly one null (2/Nx) away in u: g = 0, but the Fisher term is
    // the limit of ∇μ∇μᵀ from either side, not 0/0.
    let upa = Upa::default();
    let model = MagnitudeModel::aligned(upa, 8);
    let (u, v) = (0.125, -0.0625);
    let beam = Beam::quantised(u + 0.25, v + 3.0 / 32.0, 6);
    let at = model.fisher(&[beam], u, v, 1.0);
    for s in [-1.0, 1.0] {
        let near = model.fisher(&[beam], u + s * 1e-7, v, 1.0);
        assert!(rel_close(&at, &near, 1e-5), "{at} vs {near}");
    }
    assert!(at[(0, 0)] > 0.0 && at[(1, 1)].abs() < 1e-9 * at[(0, 0)]);
}

#[test]
fn fisher_matches_numerical_jacobian() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let upa = Upa::default();
    for trial in 0..20 {
        let (u, v) = (rng.random_range(-0.6..0.6), rng.random_range(-0.6..0.6));
        let (up, vp) = (u + rng.random_range(-0.05..0.05), v + rng.random_range(-0.05..0.05));
        let beams = if trial % 2 == 0 {
            CandidateSet::paper(&upa, up, vp, 6).beams()
        } else {
            random_beams(&mut rng, 40, (up, vp), 0.3)
        };
        let amp = if trial % 4 < 2 { 8f64.sqrt() } else { rng.random_range(0.5..2.8) };
        let nv = rng.random_range(0.001..1.0);
        let model = MagnitudeModel::with_uav_amplitude(upa, amp);
        let j = model.fisher(&beams, u, v, nv);
        let jf = fisher_fd(&upa, amp, &beams, u, v, nv);
        assert!(rel_close(&j, &jf, 1e-6), "trial {trial}: {j} vs {jf}");
        let crb = model.crb(&beams, u, v, nv).unwrap();
        assert!(rel_close(&crb.matrix, &inv2(&jf), 1e-5));
        assert!((crb.u() - crb.matrix[(0, 0)]).abs() == 0.0 && crb.per_axis() == [crb.u(), crb.v()]);
        assert!(rel_close(&(crb.matrix * crb.fisher), &Matrix2::identity(), 1e-9));
    }
}

#[test]
fn from_channel_uses_uav_coupling_magnitude() {
    use uavbeam_core::channel::LosChannel;
    let ch = LosChannel { upa: Upa::default(), nu: 8, u: 0.1, v: 0.2, u_a: -0.3 };
    assert!((MagnitudeModel::from_channel(&ch, -0.3).uav_amp - 8f64.sqrt()).abs() < 1e-12);
    let m = MagnitudeModel::from_channel(&ch, -0.25);
    // |Σ_n e^{−jπ n 0.05}|/√8 written out
    let d: Complex64 = (0..8).map(|n| Complex64::from_polar(1.0, -PI * n as f64 * 0.05)).sum();
    assert!((m.uav_amp - d.norm() / 8f64.sqrt()).abs() < 1e-12);
}

// ---------- the fully digital closed form ----------

#[test]
fn digital_closed_form_is_the_unknown_phase_bound() {
    let mut rng = ChaCha8Rng::seed_from_u64(13);
    for &(nx, ny) in &[(8usize, 8usize), (4, 6), (16, 3)] {
        for _ in 0..5 {
            let (u, v) = (rng.random_range(-0.9..0.9), rng.random_range(-0.9..0.9));
            let amp = rng.random_range(0.3..3.0);
            let nv = rng.random_range(0.01..2.0);
            let snr_tot = (nx * ny) as f64 * amp * amp / nv;
            let j = complex_fisher(digital_signal(nx, ny, amp), u, v, nv);
            let crb = inv2(&schur_phase(&j));
            let closed = |n: usize| 6.0 / (PI * PI * snr_tot * ((n * n) as f64 - 1.0));
            assert!((crb[(0, 0)] / closed(nx) - 1.0).abs() < 1e-6, "{nx}x{ny}: {} vs {}", crb[(0, 0)], closed(nx));
            assert!((crb[(1, 1)] / closed(ny) - 1.0).abs() < 1e-6);
            assert!(crb[(0, 1)].abs() < 1e-6 * crb[(0, 0)], "full grid: axes decouple");
            // the library's closed form
            let model = MagnitudeModel::with_uav_amplitude(Upa::new(nx, ny), amp);
            let lib = model.digital_crb(nv);
            assert!((lib[0] / closed(nx) - 1.0).abs() < 1e-12 && (lib[1] / closed(ny) - 1.0).abs() < 1e-12);
            assert!((digital_crb_axis(nx, snr_tot) / closed(nx) - 1.0).abs() < 1e-12);
            // the known-phase bound is strictly tighter (phase referenced at element 0)
            let known = inv2(&known_phase(&j));
            assert!(known[(0, 0)] < 0.99 * crb[(0, 0)] && known[(1, 1)] < 0.99 * crb[(1, 1)]);
        }
    }
}

#[test]
fn known_phase_bounds_for_a_ula() {
    // ULA (ny = 1): known phase at element 0 gives 3/(π² SNR_tot (N−1)(2N−1));
    // known phase at the centroid gives the closed form 6/(π² SNR_tot (N²−1)).
    for n in [2usize, 5, 8, 16] {
        let (amp, nv, u) = (1.3, 0.4, 0.137);
        let snr_tot = n as f64 * amp * amp / nv;
        let nf = n as f64;
        let j = complex_fisher(digital_signal(n, 1, amp), u, 0.0, nv);
        let k0 = 1.0 / j[(0, 0)];
        assert!((k0 / (3.0 / (PI * PI * snr_tot * (nf - 1.0) * (2.0 * nf - 1.0))) - 1.0).abs() < 1e-6);
        let c = 0.5 * (nf - 1.0);
        let centred = move |u: f64, v: f64, phi: f64| {
            let g = Complex64::from_polar(amp, phi + PI * c * u);
            response(n, 1, u, v).into_iter().map(|a| g * a).collect::<Vec<_>>()
        };
        let jc = complex_fisher(centred, u, 0.0, nv);
        assert!((1.0 / jc[(0, 0)] / digital_crb_axis(n, snr_tot) - 1.0).abs() < 1e-6, "n={n}");
        assert!(jc[(0, 2)].abs() < 1e-6 * jc[(0, 0)], "centroid reference decouples phase and angle");
    }
}

#[test]
fn full_dft_magnitudes_attain_the_digital_bound() {
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    for &(nx, ny, bits) in &[(8usize, 8usize, Some(6u8)), (8, 8, None), (4, 6, None)] {
        let upa = Upa::new(nx, ny);
        let beams = dft_set(&upa, bits);
        assert!((lambda_max(&upa, &beams) - 1.0).abs() < 1e-9, "DFT set is unitary");
        for _ in 0..10 {
            let (u, v) = (rng.random_range(-0.9..0.9), rng.random_range(-0.9..0.9));
            let amp = rng.random_range(0.5..3.0);
            let nv = rng.random_range(0.01..1.0);
            let model = MagnitudeModel::with_uav_amplitude(upa, amp);
            let crb = model.crb(&beams, u, v, nv).unwrap();
            let dig = model.digital_crb(nv);
            assert!((crb.u() / dig[0] - 1.0).abs() < 1e-9, "{nx}x{ny} {bits:?}: {} vs {}", crb.u(), dig[0]);
            assert!((crb.v() / dig[1] - 1.0).abs() < 1e-9);
            assert!(crb.matrix[(0, 1)].abs() < 1e-9 * crb.u());
            // and the numerical (independent) digital bound
            let jd = schur_phase(&complex_fisher(digital_signal(nx, ny, amp), u, v, nv));
            assert!(rel_close(&crb.fisher, &jd, 1e-6));
        }
    }
}

#[test]
fn magnitudes_never_beat_the_digital_bound() {
    // J_mag ≼ J_beamspace,unknown-phase ≼ λ_max(Σ w wᴴ) · J_digital, with the
    // first an equality for exact (or losslessly quantised) steering beams.
    let mut rng = ChaCha8Rng::seed_from_u64(15);
    let upa = Upa::default();
    for trial in 0..12 {
        let (u, v) = (rng.random_range(-0.6..0.6), rng.random_range(-0.6..0.6));
        let beams = match trial % 3 {
            0 => CandidateSet::paper(&upa, u + 0.02, v - 0.03, 6).beams(),
            1 => random_beams(&mut rng, 30, (u, v), 0.3),
            _ => (0..25).map(|_| Beam::quantised(u + rng.random_range(-0.2..0.2), v + rng.random_range(-0.2..0.2), 3)).collect(),
        };
        let (amp, nv) = (8f64.sqrt(), 0.1);
        let model = MagnitudeModel::with_uav_amplitude(upa, amp);
        let jm = model.fisher(&beams, u, v, nv);
        let jb = schur_phase(&complex_fisher(beamspace_signal(upa, amp, &beams), u, v, nv));
        let jd = schur_phase(&complex_fisher(digital_signal(8, 8, amp), u, v, nv));
        let lam = lambda_max(&upa, &beams);
        let scale = jb.norm();
        assert_psd(&(jb - jm), scale, "beamspace − magnitude");
        assert_psd(&(jd * lam - jb), scale, "λ·digital − beamspace");
        if trial % 3 == 0 {
            assert!(rel_close(&jm, &jb, 1e-6), "steering beams lose only the phase: {jm} vs {jb}");
        }
        if trial % 3 == 2 {
            // off-lattice 3-bit beams: the per-beam phase rates differ, magnitudes lose more
            assert!(jm.trace() < (1.0 - 1e-4) * jb.trace(), "{jm} vs {jb}");
        }
        // in CRB terms
        let crb = model.crb(&beams, u, v, nv).unwrap();
        let dig = inv2(&jd) / lam;
        assert_psd(&(crb.matrix - dig), crb.matrix.norm(), "CRB_mag − CRB_dig/λ");
    }
}

// ---------- scaling, monotonicity, singular cases, speed ----------

#[test]
fn crb_scales_inversely_with_snr_and_amplitude() {
    let upa = Upa::default();
    let beams = CandidateSet::paper(&upa, 0.3, 0.1, 6).beams();
    let m = MagnitudeModel::aligned(upa, 8);
    let base = m.crb(&beams, 0.31, 0.09, 0.1).unwrap();
    for k in [0.01, 0.5, 3.0, 1000.0] {
        let c = m.crb(&beams, 0.31, 0.09, 0.1 * k).unwrap();
        assert!(rel_close(&c.matrix, &(base.matrix * k), 1e-12), "σ² × {k}");
    }
    let half = MagnitudeModel::with_uav_amplitude(upa, 8f64.sqrt() / 2.0);
    let c = half.crb(&beams, 0.31, 0.09, 0.1).unwrap();
    assert!(rel_close(&c.matrix, &(base.matrix * 4.0), 1e-12), "CRB ∝ 1/|c|²");
}

#[test]
fn more_beams_never_increase_the_crb() {
    let mut rng = ChaCha8Rng::seed_from_u64(16);
    let upa = Upa::default();
    let model = MagnitudeModel::aligned(upa, 8);
    for _ in 0..10 {
        let (u, v) = (rng.random_range(-0.6..0.6), rng.random_range(-0.6..0.6));
        let mut beams = CandidateSet::paper(&upa, u, v, 6).beams();
        beams.extend(random_beams(&mut rng, 30, (u, v), 0.3));
        // random order, then add one at a time
        for i in (1..beams.len()).rev() {
            let j = rng.random_range(0..=i);
            beams.swap(i, j);
        }
        let mut prev: Option<Matrix2<f64>> = None;
        for k in 1..=beams.len() {
            match model.crb(&beams[..k], u, v, 0.05) {
                Ok(c) => {
                    if let Some(p) = prev {
                        assert_psd(&(p - c.matrix), p.norm(), "CRB grew when a beam was added");
                        assert!(c.u() <= p[(0, 0)] * (1.0 + 1e-9) && c.v() <= p[(1, 1)] * (1.0 + 1e-9));
                    }
                    prev = Some(c.matrix);
                }
                Err(CrbError::Singular { .. }) => assert!(prev.is_none(), "became singular after being regular"),
                Err(e) => panic!("{e}"),
            }
        }
        assert!(prev.is_some());
    }
}

#[test]
fn singular_and_invalid_inputs_are_errors_not_panics() {
    let upa = Upa::default();
    let m = MagnitudeModel::aligned(upa, 8);
    let (u, v) = (0.1, -0.2);
    let one = [Beam::exact(0.15, -0.1)];
    let at_peak = [Beam::exact(u, v); 5];
    for beams in [&[][..], &one[..], &at_peak[..]] {
        assert!(matches!(m.crb(beams, u, v, 0.1), Err(CrbError::Singular { .. })), "{beams:?}");
        assert_eq!(m.crb_per_axis(beams, u, v, 0.1), [f64::INFINITY; 2]);
    }
    // beams all on one line through the truth along u: v unobservable
    let line: Vec<Beam> = (0..9).map(|i| Beam::exact(u + 0.03 * (i as f64 - 4.0), v)).collect();
    assert!(matches!(m.crb(&line, u, v, 0.1), Err(CrbError::Singular { .. })));
    let beams = CandidateSet::paper(&upa, u, v, 6).beams();
    for nv in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(m.crb(&beams, u, v, nv), Err(CrbError::InvalidInput(_))), "σ² = {nv}");
    }
    assert!(m.crb(&beams, f64::NAN, v, 0.1).is_err());
    assert!(MagnitudeModel::with_uav_amplitude(upa, 0.0).crb(&beams, u, v, 0.1).is_err());
    assert!(crb_from_fisher(Matrix2::new(f64::NAN, 0.0, 0.0, 1.0)).is_err());
    assert!(crb_from_fisher(Matrix2::new(1.0, 1.0, 1.0, 1.0)).is_err());
    assert!(crb_from_fisher(Matrix2::new(2.0, 1.0, 1.0, 1.0)).is_ok());
}

#[test]
fn crb_for_289_beams_is_fast() {
    let upa = Upa::default();
    let m = MagnitudeModel::aligned(upa, 8);
    let beams = CandidateSet::paper(&upa, 0.2, 0.3, 6).beams();
    let n = 500;
    let t = std::time::Instant::now();
    let mut acc = 0.0;
    for i in 0..n {
        acc += m.crb(&beams, 0.2 + 1e-5 * i as f64, 0.29, 0.1).unwrap().u();
    }
    let per = t.elapsed().as_secs_f64() / n as f64;
    eprintln!("CRB over 289 beams: {:.1} µs per call", per * 1e6);
    assert!(acc.is_finite());
    assert!(per < 1e-3, "{per} s per CRB");
}
