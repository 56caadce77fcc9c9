//! Independent review tests of `array` and `channel` (SPEC §1, §2, §5): references are written from the SPEC formulas here, not taken from the library.
#[path = "support/reference_weights.rs"]
mod reference_weights;
use num_complex::Complex64;
use proptest::prelude::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use uavbeam_core::array::{ula_coupling, Beam, CandidateSet, Lattice, Phases, Upa};
use uavbeam_core::channel::{db_to_linear, LosChannel, PilotBlock};

// ---------- references ----------

/// |sin(πNd/2)/(√N sin(πd/2))|, with the limit √N at d ∈ 2ℤ.
fn dirichlet_mag(n: usize, d: f64) -> f64 {
    let x = 0.5 * PI * d;
    let nf = n as f64;
    if x.sin().abs() < 1e-12 {
        nf.sqrt()
    } else {
        ((nf * x).sin() / (nf.sqrt() * x.sin())).abs()
    }
}

fn my_response(nx: usize, ny: usize, u: f64, v: f64) -> Vec<Complex64> {
    let mut a = Vec::new();
    for ix in 0..nx {
        for iy in 0..ny {
            a.push(Complex64::from_polar(1.0, -PI * (ix as f64 * u + iy as f64 * v)));
        }
    }
    a
}

fn my_weights(nx: usize, ny: usize, b: &Beam) -> Vec<Complex64> {
    reference_weights::reference_weights(nx, ny, b)
}

fn my_coupling(nx: usize, ny: usize, b: &Beam, u: f64, v: f64) -> Complex64 {
    my_weights(nx, ny, b).iter().zip(my_response(nx, ny, u, v)).map(|(w, a)| w.conj() * a).sum()
}

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

// ---------- couplings ----------

#[test]
fn coupling_magnitude_is_the_dirichlet_product() {
    let mut r = rng(1);
    for &(nx, ny) in &[(8usize, 8usize), (4, 6), (16, 2), (1, 5)] {
        let upa = Upa::new(nx, ny);
        for i in 0..500 {
            let (u, v) = (r.random_range(-1.0..1.0), r.random_range(-1.0..1.0));
            let (pu, pv) = (r.random_range(-1.0..1.0), r.random_range(-1.0..1.0));
            let beam = if i % 2 == 0 {
                Beam::exact(pu, pv)
            } else {
                Beam::quantised((pu * 32.0).round() / 32.0, (pv * 32.0).round() / 32.0, 6)
            };
            let want = dirichlet_mag(nx, u - beam.u) * dirichlet_mag(ny, v - beam.v);
            let got = upa.coupling(&beam, u, v).norm();
            assert!((got - want).abs() < 1e-9, "{nx}x{ny} {beam:?} at ({u},{v}): {got} vs {want}");
            let g = upa.normalised_gain(&beam, u, v);
            assert!((g - want * want / (nx * ny) as f64).abs() < 1e-12 && (0.0..=1.0 + 1e-12).contains(&g));
        }
    }
}

#[test]
fn fast_coupling_matches_element_sums() {
    let mut r = rng(2);
    let upa = Upa::default();
    for i in 0..600 {
        let (u, v) = (r.random_range(-1.0..1.0), r.random_range(-1.0..1.0));
        let (pu, pv) = (u + r.random_range(-0.3..0.3), v + r.random_range(-0.3..0.3));
        let beam = match i % 3 {
            0 => Beam::exact(pu, pv),
            1 => Beam::quantised((pu * 32.0).round() / 32.0, (pv * 32.0).round() / 32.0, 6), // on lattice
            _ => Beam::quantised(pu, pv, (i % 7 + 2) as u8), // off lattice, 2..8 bits
        };
        let fast = upa.coupling(&beam, u, v);
        let slow = upa.coupling_reference(&beam, u, v);
        let mine = my_coupling(8, 8, &beam, u, v);
        assert!((fast - slow).norm() < 1e-9, "{beam:?}: fast {fast} vs reference {slow}");
        assert!((fast - mine).norm() < 1e-9, "{beam:?}: {fast} vs independent {mine}");
    }
    // and the 1-D building block
    for _ in 0..100 {
        let (p, u) = (r.random_range(-1.0..1.0), r.random_range(-1.0..1.0));
        let want: Complex64 = (0..8).map(|n| Complex64::from_polar(1.0, PI * n as f64 * p) * Complex64::from_polar(1.0, -PI * n as f64 * u)).sum::<Complex64>() / 8f64.sqrt();
        assert!((ula_coupling(8, p, u) - want).norm() < 1e-12);
    }
}

#[test]
fn quantisation_is_not_silently_skipped_off_lattice() {
    // A 2-bit beam halfway between lattice points must differ from the exact beam.
    let upa = Upa::default();
    let b = Beam::quantised(0.2, -0.1, 2);
    let e = Beam::exact(0.2, -0.1);
    assert!((upa.coupling(&b, 0.2, -0.1) - upa.coupling(&e, 0.2, -0.1)).norm() > 1e-3);
    assert!(upa.normalised_gain(&b, 0.2, -0.1) < 1.0 - 1e-3);
}

#[test]
fn fine_phase_shifters_approach_the_exact_beam() {
    // Regression: l > 32 used to truncate the u32 phase codes inside
    // `weights` (gain toward its own direction ≈ 0.001), l ≥ 64 panicked.
    let upa = Upa::default();
    for bits in [12u8, 20, 32, 33, 40, 52, 64, 100] {
        let b = Beam::quantised(0.3, -0.2, bits);
        let g = upa.normalised_gain(&b, 0.3, -0.2);
        assert!((g - 1.0).abs() < 1e-6, "{bits} bits: gain {g}");
        assert!((upa.coupling(&b, 0.1, 0.05) - my_coupling(8, 8, &b, 0.1, 0.05)).norm() < 1e-9);
    }
    assert_eq!(upa.phase_codes(0.3, -0.2, 32).len(), 64);
}

#[test]
fn coupling_grad_matches_finite_differences() {
    let mut r = rng(3);
    for &(nx, ny) in &[(8usize, 8usize), (3, 7)] {
        let upa = Upa::new(nx, ny);
        for i in 0..200 {
            let (u, v) = (r.random_range(-1.0..1.0), r.random_range(-1.0..1.0));
            let beam = if i % 2 == 0 { Beam::exact(u + 0.1, v - 0.05) } else { Beam::quantised(u - 0.07, v + 0.2, 5) };
            let (g, [du, dv]) = upa.coupling_grad(&beam, u, v);
            assert!((g - my_coupling(nx, ny, &beam, u, v)).norm() < 1e-9);
            let h = 1e-6;
            let fu = (my_coupling(nx, ny, &beam, u + h, v) - my_coupling(nx, ny, &beam, u - h, v)) / (2.0 * h);
            let fv = (my_coupling(nx, ny, &beam, u, v + h) - my_coupling(nx, ny, &beam, u, v - h)) / (2.0 * h);
            assert!((du - fu).norm() < 1e-6 && (dv - fv).norm() < 1e-6, "{beam:?}: {du} {dv} vs {fu} {fv}");
        }
    }
}

#[test]
fn response_is_kronecker_x_major() {
    let upa = Upa::new(3, 4);
    let a = upa.response(0.3, -0.7);
    assert_eq!(a.len(), 12);
    for ix in 0..3 {
        for iy in 0..4 {
            let want = Complex64::from_polar(1.0, -PI * (ix as f64 * 0.3 - iy as f64 * 0.7));
            assert!((a[ix * 4 + iy] - want).norm() < 1e-12);
        }
    }
}

// ---------- quantisation (property tests) ----------

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, rng_seed: proptest::test_runner::RngSeed::Fixed(7), ..ProptestConfig::default() })]

    #[test]
    fn quantised_phases_are_on_the_lattice(psi_u in -1.0f64..1.0, psi_v in -1.0f64..1.0, bits in 1u8..=12) {
        let upa = Upa::default();
        let step = 2.0 * PI / 2f64.powi(bits as i32);
        let w = upa.weights(&Beam::quantised(psi_u, psi_v, bits));
        let codes = upa.phase_codes(psi_u, psi_v, bits);
        prop_assert_eq!(w.len(), 64);
        prop_assert_eq!(codes.len(), 64);
        for (i, (wi, &c)) in w.iter().zip(&codes).enumerate() {
            prop_assert!((c as u64) < (1u64 << bits), "code {} out of range", c);
            prop_assert!((wi.norm() - 0.125).abs() < 1e-12);
            let k = wi.arg() / step;
            prop_assert!((k - k.round()).abs() < 1e-9, "phase {} not on 2π/2^{} lattice", wi.arg(), bits);
            // the code is that phase, mod 2π
            prop_assert!((*wi - Complex64::from_polar(0.125, c as f64 * step)).norm() < 1e-12);
            // and it is the nearest level to the exact phase
            let (ix, iy) = ((i / 8) as f64, (i % 8) as f64);
            let exact = -PI * (ix * psi_u + iy * psi_v);
            let err = (wi.arg() - exact).rem_euclid(2.0 * PI);
            let err = err.min(2.0 * PI - err);
            prop_assert!(err <= 0.5 * step + 1e-9, "quantisation error {} > half step", err);
        }
    }

    #[test]
    fn beams_are_unit_norm(psi_u in -1.5f64..1.5, psi_v in -1.5f64..1.5, bits in 1u8..=16, nx in 1usize..10, ny in 1usize..10) {
        let upa = Upa::new(nx, ny);
        for b in [Beam::exact(psi_u, psi_v), Beam::quantised(psi_u, psi_v, bits)] {
            let n2: f64 = upa.weights(&b).iter().map(|w| w.norm_sqr()).sum();
            prop_assert!((n2 - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn lattice_beams_quantise_losslessly(mu in -32i32..=32, mv in -32i32..=32, bits in 3u8..=10) {
        let upa = Upa::default();
        let lat = Lattice::new(bits);
        let (u, v) = (mu as f64 * lat.step, mv as f64 * lat.step);
        prop_assert!(lat.is_on_lattice(u) && lat.is_on_lattice(v));
        prop_assert!((lat.step - 2.0 / 2f64.powi(bits as i32)).abs() < 1e-18);
        let q = upa.weights(&Beam::quantised(u, v, bits));
        let e = upa.weights(&Beam::exact(u, v));
        for (a, b) in q.iter().zip(&e) {
            prop_assert!((a - b).norm() < 1e-12);
        }
        prop_assert!((upa.normalised_gain(&Beam::quantised(u, v, bits), u, v) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn snap_is_nearest_lattice_point(x in -1.0f64..1.0, bits in 1u8..=10) {
        let lat = Lattice::new(bits);
        let s = lat.snap(x);
        prop_assert!(lat.is_on_lattice(s));
        prop_assert!((s - x).abs() <= 0.5 * lat.step + 1e-15);
    }
}

// ---------- candidate set ----------

#[test]
fn candidate_set_is_17_by_17_on_the_snapped_prediction() {
    let mut r = rng(4);
    let upa = Upa::default();
    let step = 2.0 / 64.0;
    for _ in 0..200 {
        let (up, vp) = (r.random_range(-0.9..0.9), r.random_range(-0.9..0.9));
        let cs = CandidateSet::paper(&upa, up, vp, 6);
        assert_eq!((cs.us.len(), cs.vs.len(), cs.len()), (17, 17, 289));
        for (axis, pred) in [(&cs.us, up), (&cs.vs, vp)] {
            let centre = (pred / step).round() * step;
            assert!((axis[8] - centre).abs() < 1e-12, "centre {} vs snapped {centre}", axis[8]);
            assert!((axis[8] - pred).abs() <= 0.5 * step + 1e-12);
            for (k, x) in axis.iter().enumerate() {
                assert!((x - (centre + (k as f64 - 8.0) * step)).abs() < 1e-12);
                let m = x / step;
                assert!((m - m.round()).abs() < 1e-9, "{x} off the 2/64 lattice");
            }
            // spans ±B_s = ±2/N around the centre
            assert!((axis[16] - axis[0] - 2.0 * 2.0 / 8.0).abs() < 1e-12);
        }
        let beams = cs.beams();
        assert_eq!(beams.len(), 289);
        for (i, b) in beams.iter().enumerate() {
            assert_eq!(b.phases, Phases::PerAxis(6));
            assert_eq!([b.u, b.v], cs.point(i));
            assert_eq!([b.u, b.v], [cs.us[i / 17], cs.vs[i % 17]], "u-major layout");
        }
        assert!(cs.contains(cs.us[8], cs.vs[8]) && !cs.contains(cs.us[16] + 1e-9, cs.vs[8]));
        assert_eq!(cs.clamp(10.0, -10.0), [cs.us[16], cs.vs[0]]);
    }
}

// ---------- channel ----------

fn channel(u: f64, v: f64, u_a: f64) -> LosChannel {
    LosChannel { upa: Upa::default(), nu: 8, u, v, u_a }
}

#[test]
fn uav_coupling_is_sqrt_nu_when_aligned() {
    let mut r = rng(5);
    for _ in 0..50 {
        let ua = r.random_range(-1.0..1.0);
        let ch = channel(0.1, 0.2, ua);
        assert!((ch.uav_coupling(ua) - Complex64::new(8f64.sqrt(), 0.0)).norm() < 1e-12);
        assert!((ch.uav_gain(ua) - 1.0).abs() < 1e-12);
        let uh = ua + r.random_range(-0.3..0.3);
        // a_uᴴ(u_a) f with f = a_u(û_a)/√Nu, written out
        let want: Complex64 = (0..8)
            .map(|n| Complex64::from_polar(1.0, -PI * n as f64 * ua).conj() * Complex64::from_polar(1.0, -PI * n as f64 * uh))
            .sum::<Complex64>()
            / 8f64.sqrt();
        assert!((ch.uav_coupling(uh) - want).norm() < 1e-12, "{} vs {want}", ch.uav_coupling(uh));
        let b = Beam::exact(0.12, 0.18);
        assert!((ch.coupling(&b, uh) - Upa::default().coupling(&b, 0.1, 0.2) * want).norm() < 1e-12);
    }
}

/// Sample mean of f over k draws, and its standard error.
fn mean_se(xs: &[f64]) -> (f64, f64) {
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    let var = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0);
    (m, (var / n).sqrt())
}

#[test]
fn received_power_is_signal_plus_noise() {
    let mut r = rng(6);
    let ch = channel(0.13, -0.21, 0.3);
    let aligned = Beam::exact(0.13, -0.21);
    let off = Beam::quantised(0.25, -0.125, 6);
    let null = Beam::exact(0.13 + 0.25, -0.21); // one null away along u: zero gain
    for snr_db in [-10.0, 0.0, 10.0, 20.0] {
        let blk = PilotBlock::new(ch, 0.28, snr_db, &mut r);
        assert!((blk.mu.norm() - 1.0).abs() < 1e-12);
        assert!((blk.noise_var - 1.0 / db_to_linear(snr_db)).abs() < 1e-15);
        assert!(blk.clean(&null).norm() < 1e-12);
        for b in [aligned, off, null] {
            let clean = blk.clean(&b).norm_sqr();
            let p: Vec<f64> = (0..40_000).map(|_| blk.measure_complex(&b, &mut r).norm_sqr()).collect();
            let (m, se) = mean_se(&p);
            let want = clean + blk.noise_var;
            assert!((m - want).abs() < 3.0 * se, "SNR {snr_db} {b:?}: E|r|² {m} vs {want} ± {se}");
            // theoretical spread of |r|²: var = σ⁴ + 2|c|²σ²
            let sd_theory = (blk.noise_var.powi(2) + 2.0 * clean * blk.noise_var).sqrt();
            assert!((se * 200.0 / sd_theory - 1.0).abs() < 0.05, "spread of |r|²");
        }
    }
}

#[test]
fn measure_returns_magnitudes_of_fresh_draws() {
    let ch = channel(0.1, 0.1, 0.0);
    let mut r = rng(7);
    let blk = PilotBlock::new(ch, 0.0, 5.0, &mut r);
    let beams: Vec<Beam> = CandidateSet::paper(&Upa::default(), 0.1, 0.1, 6).beams();
    let mut r1 = rng(8);
    let mut r2 = rng(8);
    let y = blk.measure(&beams, &mut r1);
    assert_eq!(y.len(), 289);
    // The batch path memoises per-axis couplings: the same noise draws, and
    // the same values up to the rounding of a reordered product.
    for (b, yi) in beams.iter().zip(&y) {
        let want = blk.measure_complex(b, &mut r2).norm();
        assert!((*yi - want).abs() <= 1e-12 * want.max(1e-3), "{b:?}: {yi} vs {want}");
    }
    // Off-lattice quantised beams take the element-sum path, also matched.
    let odd: Vec<Beam> = (0..20).map(|k| Beam::quantised(0.1 + 0.0037 * k as f64, 0.09 - 0.0021 * k as f64, 6)).collect();
    let y = blk.measure(&odd, &mut r1);
    for (b, yi) in odd.iter().zip(&y) {
        let want = blk.measure_complex(b, &mut r2).norm();
        assert!((*yi - want).abs() <= 1e-12 * want.max(1e-3), "{b:?}: {yi} vs {want}");
    }
    // two measurements of the same beam draw different noise
    let again = blk.measure(&beams[..2], &mut r1);
    assert_ne!(again[0], y[0]);
}

#[test]
fn scalar_noise_fast_path_matches_element_by_element_reference() {
    let mut r = rng(9);
    let ch = channel(-0.31, 0.42, 0.1);
    let blk = PilotBlock::new(ch, 0.05, 3.0, &mut r);
    for b in [Beam::exact(-0.3, 0.4), Beam::quantised(-0.25, 0.5, 6), Beam::quantised(-0.33, 0.37, 3)] {
        let n = 20_000;
        let fast: Vec<Complex64> = (0..n).map(|_| blk.measure_complex(&b, &mut r)).collect();
        let slow: Vec<Complex64> = (0..n).map(|_| blk.measure_reference(&b, &mut r)).collect();
        let c = blk.clean(&b);
        let stats = |xs: &[Complex64]| {
            let re: Vec<f64> = xs.iter().map(|z| z.re).collect();
            let im: Vec<f64> = xs.iter().map(|z| z.im).collect();
            let pw: Vec<f64> = xs.iter().map(|z| (z - c).norm_sqr()).collect();
            let pseudo_re: Vec<f64> = xs.iter().map(|z| ((z - c) * (z - c)).re).collect();
            [mean_se(&re), mean_se(&im), mean_se(&pw), mean_se(&pseudo_re)]
        };
        let (sf, ss) = (stats(&fast), stats(&slow));
        let want = [c.re, c.im, blk.noise_var, 0.0];
        for k in 0..4 {
            let ((mf, ef), (ms, es)) = (sf[k], ss[k]);
            assert!((mf - want[k]).abs() < 3.0 * ef, "{b:?} moment {k}: fast {mf} vs {} ± {ef}", want[k]);
            assert!((ms - want[k]).abs() < 3.0 * es, "{b:?} moment {k}: reference {ms} vs {} ± {es}", want[k]);
            assert!((mf - ms).abs() < 3.0 * (ef * ef + es * es).sqrt(), "{b:?} moment {k}: {mf} vs {ms}");
        }
    }
}

#[test]
fn block_phase_is_uniform() {
    // μ = e^{jϕ}, ϕ ~ U[0, 2π): E[μ] = 0, E[μ²] = 0.
    let mut r = rng(10);
    let n = 20_000;
    let mus: Vec<Complex64> = (0..n).map(|_| PilotBlock::new(channel(0.0, 0.0, 0.0), 0.0, 10.0, &mut r).mu).collect();
    let m: Complex64 = mus.iter().sum::<Complex64>() / n as f64;
    let m2: Complex64 = mus.iter().map(|z| z * z).sum::<Complex64>() / n as f64;
    let se = (0.5 / n as f64).sqrt();
    assert!(m.re.abs() < 3.0 * se && m.im.abs() < 3.0 * se, "{m}");
    assert!(m2.re.abs() < 3.0 * se && m2.im.abs() < 3.0 * se, "{m2}");
}
