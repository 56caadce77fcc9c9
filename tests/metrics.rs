//! Metrics (SPEC §6): gains, SE, the paper's p̂(δ) and SE-from-MAE, ErrorStats.
use std::f64::consts::PI;
use uavbeam_core::array::{Beam, Upa};
use uavbeam_core::channel::LosChannel;
use uavbeam_core::metrics::*;

/// The paper's formula, written literally (valid for 0 < |δ| ≤ 2/N).
fn paper_p_hat(delta: f64, nx: usize, ny: usize, nu: usize) -> f64 {
    let f = |n: usize| (PI * n as f64 * delta / 2.0).sin() / ((n as f64).sqrt() * (PI * delta / 2.0).sin());
    (nu as f64).sqrt() * f(nx) * f(ny)
}

#[test]
fn aligned_beam_has_unit_gain() {
    let upa = Upa::default();
    for (u, v) in [(0.0, 0.0), (0.3, -0.7), (-0.95, 0.1)] {
        assert!((beam_gain(&upa, &Beam::exact(u, v), u, v) - 1.0).abs() < 1e-12);
    }
    // on-lattice 6-bit beam: lossless
    assert!((beam_gain(&upa, &Beam::quantised(0.25, -0.125, 6), 0.25, -0.125) - 1.0).abs() < 1e-12);
    // off-lattice 3-bit beam: quantisation loss
    let g = beam_gain(&upa, &Beam::quantised(0.31, -0.17, 3), 0.31, -0.17);
    assert!(g < 0.999 && g > 0.5, "{g}");
    // one null away: zero
    assert!(beam_gain(&upa, &Beam::exact(0.25, 0.0), 0.0, 0.0) < 1e-24);
    // UAV side
    assert!((uav_gain(8, 0.4, 0.4) - 1.0).abs() < 1e-12);
    assert!(uav_gain(8, 0.4, 0.65) < 1e-24);
    let ch = LosChannel { upa, nu: 8, u: 0.0, v: 0.0, u_a: 0.4 };
    for uh in [0.35, 0.41, 0.5] {
        assert!((uav_gain(8, 0.4, uh) - ch.uav_gain(uh)).abs() < 1e-12);
    }
}

#[test]
fn spectral_efficiency_known_values() {
    // SNR·NxNy·Nu·G·G_a with 8·8·8 = 512
    assert!((spectral_efficiency(0.0, 8, 8, 8, 1.0, 1.0) - 513f64.log2()).abs() < 1e-12);
    assert!((spectral_efficiency(10.0, 8, 8, 8, 1.0, 1.0) - 5121f64.log2()).abs() < 1e-12);
    assert!((spectral_efficiency(20.0, 8, 8, 8, 0.5, 0.5) - 12801f64.log2()).abs() < 1e-12);
    assert!((spectral_efficiency(-30.0, 4, 4, 2, 1.0, 1.0) - (1.032f64).log2()).abs() < 1e-12);
    assert_eq!(spectral_efficiency(10.0, 8, 8, 8, 0.0, 1.0), 0.0);
    // DataBeamMetrics composes the three
    let ch = LosChannel { upa: Upa::default(), nu: 8, u: 0.2, v: -0.1, u_a: 0.3 };
    let m = DataBeamMetrics::evaluate(&ch, &Beam::exact(0.21, -0.12), 0.32, 15.0);
    assert!((m.gain - ch.upa.normalised_gain(&Beam::exact(0.21, -0.12), 0.2, -0.1)).abs() < 1e-15);
    assert!((m.uav_gain - ch.uav_gain(0.32)).abs() < 1e-15);
    let want = (1.0 + 10f64.powf(1.5) * 512.0 * m.gain * m.uav_gain).log2();
    assert!((m.se - want).abs() < 1e-12);
    assert!(m.gain < 1.0 && m.uav_gain < 1.0);
}

#[test]
fn p_hat_normalisation_and_paper_formula() {
    for &(nx, ny, nu) in &[(8usize, 8usize, 8usize), (4, 6, 2), (16, 16, 1)] {
        let p0 = p_hat(0.0, nx, ny, nu);
        assert!((p0 - ((nu * nx * ny) as f64).sqrt()).abs() < 1e-12, "p̂(0) = √(Nu Nx Ny)");
        assert!((p0 - paper_p_hat(1e-9, nx, ny, nu)).abs() < 1e-6);
        let n = nx.max(ny);
        for k in 1..=20 {
            let d = 2.0 / n as f64 * k as f64 / 20.0;
            let want = paper_p_hat(d, nx, ny, nu);
            assert!((p_hat(d, nx, ny, nu) - want).abs() < 1e-9, "δ={d}");
            assert!((p_hat(-d, nx, ny, nu) - want).abs() < 1e-9, "even in δ");
        }
    }
    // p̂² = Nu·NxNy·Ĝ
    let (du, dv) = (0.07, 0.11);
    assert!((p_hat_axes(du, dv, 8, 8, 8).powi(2) - 512.0 * predicted_gain(du, dv, 8, 8)).abs() < 1e-9);
}

#[test]
fn p_hat_is_the_exact_product_gain_at_an_error_of_delta() {
    let upa = Upa::default();
    for &(u, v) in &[(0.1, -0.3), (-0.6, 0.45)] {
        for k in 0..=24 {
            let d = 0.25 * k as f64 / 24.0;
            for (su, sv) in [(1.0, 1.0), (-1.0, 1.0), (1.0, -1.0)] {
                let beam = Beam::exact(u + su * d, v + sv * d);
                let exact = 8f64.sqrt() * upa.coupling(&beam, u, v).norm();
                assert!((p_hat(d, 8, 8, 8) - exact).abs() < 1e-9, "δ={d}: {} vs {exact}", p_hat(d, 8, 8, 8));
                let g = upa.normalised_gain(&beam, u, v);
                assert!((predicted_gain(d, d, 8, 8) - g).abs() < 1e-12);
            }
            // different errors per axis
            let beam = Beam::exact(u + d, v - 0.5 * d);
            let exact = 8f64.sqrt() * upa.coupling(&beam, u, v).norm();
            assert!((p_hat_axes(d, 0.5 * d, 8, 8, 8) - exact).abs() < 1e-9);
        }
    }
}

#[test]
fn p_hat_outside_the_main_lobe_is_clamped_to_the_null() {
    assert!(in_main_lobe(0.25, 8) && !in_main_lobe(0.2500001, 8) && in_main_lobe(-0.1, 8));
    assert!(p_hat(0.25, 8, 8, 8).abs() < 1e-12);
    for d in [0.26, 0.3, 0.37, 1.0, 5.0] {
        // the raw formula has a side lobe here (e.g. δ = 0.37: |p| ≈ 0.2·√512)
        assert_eq!(p_hat(d, 8, 8, 8), 0.0, "δ={d}");
        assert_eq!(se_from_mae(d, 0.01, 20.0, 8, 8, 8), 0.0);
    }
    assert!(paper_p_hat(0.37, 8, 8, 8).abs() > 1.0);
    assert!(p_hat(f64::NAN, 8, 8, 8).is_nan());
    // monotone on the main lobe
    let mut prev = f64::INFINITY;
    for k in 0..=100 {
        let p = p_hat(0.25 * k as f64 / 100.0, 8, 8, 8);
        assert!(p <= prev && p >= 0.0);
        prev = p;
    }
}

#[test]
fn se_from_mae_matches_the_simulated_se_at_that_error() {
    // The prediction is the simulated SE (G_a = 1) of a data beam that is off
    // by exactly (δ_u, δ_v): the mapping E_s p̂²/(σ²‖w‖²) = SNR·p̂².
    let upa = Upa::default();
    let (u, v) = (0.2, -0.15);
    for snr_db in [0.0, 10.0, 30.0] {
        assert!((se_from_mae(0.0, 0.0, snr_db, 8, 8, 8) - spectral_efficiency(snr_db, 8, 8, 8, 1.0, 1.0)).abs() < 1e-12);
        for (du, dv) in [(0.01, 0.01), (0.03, 0.005), (0.1, 0.2)] {
            let g = upa.normalised_gain(&Beam::exact(u + du, v - dv), u, v);
            let sim = spectral_efficiency(snr_db, 8, 8, 8, g, 1.0);
            assert!((se_from_mae(du, dv, snr_db, 8, 8, 8) - sim).abs() < 1e-9, "SNR {snr_db} δ=({du},{dv})");
            if du == dv {
                let paper = (1.0 + 10f64.powf(snr_db / 10.0) * paper_p_hat(du, 8, 8, 8).powi(2)).log2();
                assert!((se_from_mae(du, dv, snr_db, 8, 8, 8) - paper).abs() < 1e-9, "paper's single-δ form");
            }
        }
    }
    // AngleErrors feeds its MAEs in
    let mut e = AngleErrors::new();
    e.push(0.0, 0.0, 0.02, -0.01);
    e.push(0.0, 0.0, -0.02, 0.03);
    assert!((e.predicted_se(10.0, 8, 8, 8) - se_from_mae(0.02, 0.02, 10.0, 8, 8, 8)).abs() < 1e-12);
}

#[test]
fn error_stats_hand_computed() {
    let mut s = ErrorStats::with_samples(4);
    for x in [1.0, -2.0, 3.0, -4.0] {
        s.push(x);
    }
    assert_eq!(s.count(), 4);
    assert_eq!(s.mean(), -0.5);
    assert_eq!(s.mse(), 7.5); // (1 + 4 + 9 + 16)/4
    assert_eq!(s.mae(), 2.5); // (1 + 2 + 3 + 4)/4
    assert_eq!(s.variance(), 7.25);
    assert!((s.rmse() - 7.5f64.sqrt()).abs() < 1e-15);
    assert_eq!((s.min(), s.max()), (-4.0, 3.0));
    // sorted [-4, -2, 1, 3]; rank (n−1)p/100
    assert_eq!(s.percentile(0.0), Some(-4.0));
    assert!((s.percentile(5.0).unwrap() - -3.7).abs() < 1e-12); // −4 + 0.15·2
    assert_eq!(s.percentile(50.0), Some(-0.5)); // −2 + 0.5·3
    assert!((s.percentile(90.0).unwrap() - 2.4).abs() < 1e-12); // 1 + 0.7·2
    assert_eq!(s.percentile(100.0), Some(3.0));
    assert_eq!(s.percentile(101.0), None);
    assert_eq!(s.samples(), Some(&[1.0, -2.0, 3.0, -4.0][..]), "percentile leaves the samples alone");
    // non-finite samples are counted, not folded in
    s.push(f64::NAN);
    s.push(f64::INFINITY);
    assert_eq!((s.count(), s.nonfinite()), (4, 2));
    assert_eq!(s.mse(), 7.5);
}

#[test]
fn error_stats_empty_merge_and_no_samples() {
    let e = ErrorStats::new();
    assert!(e.mean().is_nan() && e.mse().is_nan() && e.mae().is_nan() && e.min().is_nan());
    assert_eq!(e.percentile(5.0), None);
    assert_eq!(ErrorStats::default(), ErrorStats::new());
    let mut m = ErrorStats::new();
    m.push(2.0);
    assert_eq!(m.percentile(50.0), None, "samples not kept");
    assert_eq!(ErrorStats::with_samples(0).percentile(50.0), None);

    // merge of halves == whole
    let xs: Vec<f64> = (0..101).map(|i| ((i * 37) % 101) as f64 / 10.0 - 5.0).collect();
    let mut whole = ErrorStats::with_samples(xs.len());
    let (mut a, mut b) = (ErrorStats::with_samples(60), ErrorStats::with_samples(60));
    for (i, &x) in xs.iter().enumerate() {
        whole.push(x);
        if i < 50 { a.push(x) } else { b.push(x) }
    }
    a.merge(&b);
    assert_eq!(a.count(), whole.count());
    for (p, q) in [(a.mean(), whole.mean()), (a.mse(), whole.mse()), (a.mae(), whole.mae()), (a.min(), whole.min()), (a.max(), whole.max())] {
        assert!((p - q).abs() < 1e-12);
    }
    // the values are −5.0, −4.9, …, 5.0: p5 at rank 5 is −4.5
    assert!((a.percentile(5.0).unwrap() - -4.5).abs() < 1e-12);
    assert_eq!(a.percentile(5.0), whole.percentile(5.0));
    // merging with a moments-only accumulator drops the samples
    a.merge(&m);
    assert_eq!(a.samples(), None);
    assert_eq!(a.count(), 102);
}

#[test]
fn angle_errors_sign_and_axes() {
    let mut e = AngleErrors::new();
    e.push(0.1, 0.2, 0.13, 0.18);
    e.push(0.1, 0.2, 0.09, 0.2);
    assert!((e.u.mean() - 0.01).abs() < 1e-15); // (0.03 − 0.01)/2, û − u
    assert!((e.v.mean() - -0.01).abs() < 1e-15);
    assert!((e.u.mse() - (0.03f64.powi(2) + 0.01f64.powi(2)) / 2.0).abs() < 1e-15);
    assert!((e.v.mae() - 0.01).abs() < 1e-15);
    let mut f = AngleErrors::new();
    f.push(0.0, 0.0, 1.0, 1.0);
    e.merge(&f);
    assert_eq!(e.u.count(), 3);
}

/// `bounded` keeps memory fixed and its reservoir stays a fair sample:
/// exact moments, percentiles close to the exact ones of all samples.
#[test]
fn bounded_stats_keep_a_fair_reservoir() {
    let mut b = ErrorStats::bounded(1000);
    let mut exact = ErrorStats::with_samples(100_000);
    for i in 0..100_000u64 {
        // A deterministic, non-monotone sequence in [0, 1).
        let x = ((i.wrapping_mul(2654435761) % 100_003) as f64) / 100_003.0;
        b.push(x);
        exact.push(x);
    }
    assert_eq!(b.samples().unwrap().len(), 1000);
    assert_eq!(b.count(), exact.count());
    assert!((b.mean() - exact.mean()).abs() < 1e-12);
    for p in [5.0, 50.0, 95.0] {
        let (e, a) = (exact.percentile(p).unwrap(), b.percentile(p).unwrap());
        // Binomial sampling error of a 1000-sample quantile: ~0.016 (3σ ≈ 0.05).
        assert!((e - a).abs() < 0.05, "p{p}: exact {e} vs reservoir {a}");
    }
}
