//! The estimators behind the schemes, each against an independent reference: codebook vs the nearest lattice point, the GP ascent vs a brute-force search of the posterior mean, and the perturbation gradient vs the analytic gradient of the noiseless magnitude pattern.
use nalgebra::Vector3;
use num_complex::Complex64;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use uavbeam_core::array::{Beam, CandidateSet, Upa};
use uavbeam_core::channel::{LosChannel, PilotBlock};
use uavbeam_core::frontend::sim::SimFrontEnd;
use uavbeam_core::gpr::{Bounds, DenseGp, Hyper, LatticeGp, MeanMode, OptimOptions, Posterior};
use uavbeam_core::schemes::gp::{ascend, AscentGp};
use uavbeam_core::schemes::perturbation::fd_gradient;
use uavbeam_core::tracker::{PositionFix, Tracker, TrackerParams};

const STEP: f64 = 1.0 / 32.0;

/// A tracker whose prediction is (ũ, ṽ) for the default mount, via a fix on
/// the ray through it at height 175 m. These tests put the truth anywhere
/// in the search region, up to 0.35 from the prediction: the GPS is told
/// 60 m, so the integrity check (6σ from the flight data) lets every
/// estimate through and the estimators themselves are tested.
fn tracker_towards(scheme: &str, pred: [f64; 2]) -> Tracker {
    let mut tr = Tracker::new(TrackerParams { gps_sigma_h: 60.0, ..TrackerParams::default() }, scheme).unwrap();
    let w = (1.0 - pred[0] * pred[0] - pred[1] * pred[1]).sqrt();
    let p = Vector3::new(pred[0], pred[1], w) * (175.0 / w);
    tr.on_fix(PositionFix { t: 0.0, pos_enu: p, vel_enu: Vector3::zeros() });
    tr
}

#[test]
fn codebook_error_is_at_most_half_a_lattice_step_at_high_snr() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let upa = Upa::default();
    let mut fe = SimFrontEnd::new(upa, 8, 40.0, 5);
    let mut near_mid = 0;
    for k in 0..300 {
        let pred = [rng.random_range(-0.4..0.4), rng.random_range(-0.4..0.4)];
        let mut tr = tracker_towards("codebook", pred);
        // Truth anywhere inside the span of D_s (±8 steps around the snapped prediction).
        let c = [(pred[0] / STEP).round() * STEP, (pred[1] / STEP).round() * STEP];
        let truth = [c[0] + rng.random_range(-0.25..0.25), c[1] + rng.random_range(-0.25..0.25)];
        fe.begin_block(0.0, truth[0], truth[1], 0.3, 0.3);
        let r = tr.run_block(0.0, &mut fe).unwrap();
        assert_eq!(r.pilots, 289);
        for (d, &td) in truth.iter().enumerate() {
            let err = (r.uv[d] - td).abs();
            // The chosen beam is a lattice point ...
            assert!(((r.uv[d] / STEP) - (r.uv[d] / STEP).round()).abs() < 1e-9);
            // ... the nearest one to the truth, unless the truth sits within
            // noise of a midpoint (then either neighbour is fine).
            let frac = (td / STEP).fract().abs();
            let to_mid = (frac - 0.5).abs() * STEP;
            if to_mid > 1e-3 {
                let nearest = (td / STEP).round() * STEP;
                assert!((r.uv[d] - nearest).abs() < 1e-12, "block {k} axis {d}: {} vs nearest {nearest}", r.uv[d]);
                assert!(err <= STEP / 2.0, "block {k} axis {d}: err {err}");
            } else {
                near_mid += 1;
                assert!(err <= STEP / 2.0 + 1e-3, "block {k} axis {d}: err {err}");
            }
        }
        // The data beam is the analog (quantised) beam of the estimate.
        assert_eq!(r.data_beam, Beam::quantised(r.uv[0], r.uv[1], 6));
    }
    assert!(near_mid < 60, "{near_mid}");
}

/// Noisy normalised magnitudes of D_s around `centre` for a UAV at `truth`.
fn grid_data(centre: [f64; 2], truth: [f64; 2], snr_db: f64, seed: u64) -> (CandidateSet, Vec<f64>) {
    let upa = Upa::default();
    let cs = CandidateSet::paper(&upa, centre[0], centre[1], 6);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let blk = PilotBlock::new(LosChannel { upa, nu: 8, u: truth[0], v: truth[1], u_a: 0.2 }, 0.2, snr_db, &mut rng);
    let m = blk.measure(&cs.beams(), &mut rng);
    let top = m.iter().cloned().fold(0.0, f64::max);
    (cs, m.iter().map(|v| v / top).collect())
}

/// Argmax of the posterior mean over the span by brute force: a 201×201
/// grid, then a 1e-4 grid around the best cell, then 1e-5.
fn brute_argmax(gp: &dyn Posterior, cs: &CandidateSet) -> [f64; 2] {
    let (u0, u1, v0, v1) = (cs.us[0], cs.us[16], cs.vs[0], cs.vs[16]);
    let mut best = ([u0, v0], f64::NEG_INFINITY);
    let search = |lo: [f64; 2], hi: [f64; 2], n: usize, best: &mut ([f64; 2], f64)| {
        for i in 0..=n {
            for j in 0..=n {
                let x = [lo[0] + (hi[0] - lo[0]) * i as f64 / n as f64, lo[1] + (hi[1] - lo[1]) * j as f64 / n as f64];
                let f = gp.mean(x);
                if f > best.1 {
                    *best = (x, f);
                }
            }
        }
    };
    search([u0, v0], [u1, v1], 200, &mut best);
    for h in [0.0025, 1e-4] {
        let c = best.0;
        let lo = [(c[0] - h).max(u0), (c[1] - h).max(v0)];
        let hi = [(c[0] + h).min(u1), (c[1] + h).min(v1)];
        search(lo, hi, 50, &mut best);
    }
    best.0
}

#[test]
fn gp_ascent_converges_to_the_posterior_mean_argmax() {
    let bounds = Bounds::beam_default();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for case in 0..6 {
        let centre = [rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3)];
        let truth = [centre[0] + rng.random_range(-0.12..0.12), centre[1] + rng.random_range(-0.12..0.12)];
        let (cs, y) = grid_data(centre, truth, 10.0, 100 + case);
        let (mut gp, _) =
            LatticeGp::optimise(&cs.us, &cs.vs, &y, MeanMode::SampleMean, Hyper::beam_default(), &bounds, &OptimOptions::default()).unwrap();
        let best = (0..y.len()).max_by(|&a, &b| y[a].total_cmp(&y[b])).unwrap();
        let x0 = cs.point(best);
        let want = brute_argmax(&gp, &cs);
        // Run to convergence: the fixed point is the argmax (to the brute-force resolution).
        let a = ascend(&mut gp, x0, &cs, [0.01; 2], 1e-14, 5000, None).unwrap();
        let d = ((a.x[0] - want[0]).powi(2) + (a.x[1] - want[1]).powi(2)).sqrt();
        assert!(d < 2e-5, "case {case}: ascent {:?} vs brute force {want:?} ({d:e})", a.x);
        assert!((a.f - gp.mean(want)).abs() < 1e-8);
        // The paper's settings (η = 0.01, ε = 1e-4) stop early but close:
        // |Δf| < ε with f ≈ f* − ½ H d², g = H d, H ≈ 50 ⇒ d ≲ 2e-3.
        let b = ascend(&mut gp, x0, &cs, [0.01; 2], 1e-4, 30, None).unwrap();
        let d = ((b.x[0] - want[0]).powi(2) + (b.x[1] - want[1]).powi(2)).sqrt();
        assert!(d < 3e-3, "case {case}: paper-settings ascent {:?} vs {want:?} ({d:e})", b.x);
        assert!(b.f >= gp.mean(x0), "the ascent must not go downhill");

        // The dense GP with the same hyperparameters is the same posterior:
        // same ascent.
        let pts: Vec<[f64; 2]> = cs.points().collect();
        let mut dense = DenseGp::fit(&pts, &y, gp.hyper(), MeanMode::SampleMean).unwrap();
        let c = ascend(&mut dense as &mut dyn AscentGp, x0, &cs, [0.01; 2], 1e-14, 5000, None).unwrap();
        assert!((c.x[0] - a.x[0]).abs() < 1e-7 && (c.x[1] - a.x[1]).abs() < 1e-7, "{:?} vs {:?}", c.x, a.x);
    }
}

#[test]
fn gp_ascent_stays_inside_the_span() {
    // Truth outside D_s: the posterior mean climbs toward the edge and the
    // iterate must be clamped onto the span, not leave it.
    let (cs, y) = grid_data([0.1, 0.1], [0.1 + 0.32, 0.1], 20.0, 9);
    let (mut gp, _) = LatticeGp::optimise(
        &cs.us,
        &cs.vs,
        &y,
        MeanMode::SampleMean,
        Hyper::beam_default(),
        &Bounds::beam_default(),
        &OptimOptions::tracking(),
    )
    .unwrap();
    let a = ascend(&mut gp, cs.point(16 * 17 + 8), &cs, [0.05; 2], 1e-12, 500, None).unwrap();
    assert!(cs.contains(a.x[0], a.x[1]), "{:?}", a.x);
    assert!((a.x[0] - cs.us[16]).abs() < 1e-12, "should end on the +u edge: {:?}", a.x);
}

/// |c| with c = wᴴ a_g for an exact beam toward `x` and the truth `t`, and
/// its gradient wrt the beam direction x — from the element sums of
/// `Upa::coupling_grad` (∂/∂truth), using c(x, t) = f(t − x) for an exact
/// beam: ∂|c|/∂x = −∂|c|/∂t = −Re(c* ∂c/∂t)/|c|.
fn mag_and_beam_grad(upa: &Upa, x: [f64; 2], t: [f64; 2]) -> (f64, [f64; 2]) {
    let (c, [du, dv]) = upa.coupling_grad(&Beam::exact(x[0], x[1]), t[0], t[1]);
    let m = c.norm();
    (m, [-(c.conj() * du).re / m, -(c.conj() * dv).re / m])
}

#[test]
fn perturbation_gradient_matches_analytic_pattern_gradient() {
    let upa = Upa::default();
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    for case in 0..20 {
        let t = [rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5)];
        // Beam positions across the main lobe (not at the peak, where the gradient vanishes).
        let x = [t[0] + rng.random_range(-0.2..0.2), t[1] + rng.random_range(-0.2..0.2)];
        let (m0, g) = mag_and_beam_grad(&upa, x, t);
        assert!(m0 > 0.1);
        // Independent check of the element-sum gradient itself: brute-force sum.
        let direct = |x: [f64; 2]| -> f64 {
            let mut s = Complex64::new(0.0, 0.0);
            for ix in 0..8 {
                for iy in 0..8 {
                    let ph = PI * (ix as f64 * (x[0] - t[0]) + iy as f64 * (x[1] - t[1]));
                    s += Complex64::from_polar(1.0 / 8.0, ph);
                }
            }
            s.norm()
        };
        assert!((direct(x) - m0).abs() < 1e-12);
        let mut errs = Vec::new();
        for delta in [1e-2, 1e-3, 1e-4] {
            let y = [
                direct([x[0] + delta, x[1]]),
                direct([x[0] - delta, x[1]]),
                direct([x[0], x[1] + delta]),
                direct([x[0], x[1] - delta]),
            ];
            let fd = fd_gradient(&y, [delta; 2]);
            errs.push(((fd[0] - g[0]).powi(2) + (fd[1] - g[1]).powi(2)).sqrt());
        }
        let gn = (g[0] * g[0] + g[1] * g[1]).sqrt();
        assert!(errs[2] < 1e-6 * gn.max(1.0), "case {case}: fd error {:?} (|g| {gn})", errs);
        // Central differences: error ∝ δ² (each decade of δ gains ~100×)
        // until rounding; a one-sided or mis-scaled difference would not.
        assert!(errs[1] < errs[0] / 30.0 + 1e-9, "case {case}: {:?}", errs);
        // Uphill: the gradient points toward the truth.
        let toward = [t[0] - x[0], t[1] - x[1]];
        assert!(g[0] * toward[0] + g[1] * toward[1] > 0.0, "case {case}");
    }
    // The scheme's own δ = 0.02 on the simulator's noiseless magnitudes
    // (SimFrontEnd at 300 dB): close to the analytic gradient.
    let mut fe = SimFrontEnd::new(upa, 8, 300.0, 1);
    let t = [0.21, -0.13];
    fe.begin_block(0.0, t[0], t[1], 0.0, 0.0);
    use uavbeam_core::frontend::FrontEnd;
    let x = [0.25, -0.1];
    let d = 0.02;
    let probe = [Beam::exact(x[0] + d, x[1]), Beam::exact(x[0] - d, x[1]), Beam::exact(x[0], x[1] + d), Beam::exact(x[0], x[1] - d)];
    let m = fe.measure(&probe).unwrap().magnitudes;
    let fd = fd_gradient(&[m[0], m[1], m[2], m[3]], [d; 2]);
    // The simulator includes the UAV-side coupling √Nu (aligned precoder).
    let (_, g) = mag_and_beam_grad(&upa, x, t);
    let g = [g[0] * 8f64.sqrt(), g[1] * 8f64.sqrt()];
    for k in 0..2 {
        assert!((fd[k] - g[k]).abs() < 0.02 * (g[0].abs() + g[1].abs()), "{fd:?} vs {g:?}");
    }
}

/// Why the GP schemes fit powers by default (`gpr.target = "power"`): on
/// *noiseless* pilots the posterior-mean argmax should be the truth. With
/// |y|² (smooth everywhere) it is, to a small fraction of a lattice step;
/// with the paper's |y| — which has a cusp at the first null, where D_s
/// ends — the stationary SE kernel's peak is biased by ~1e-4 (a few hundred times more).
#[test]
fn power_target_puts_the_noiseless_posterior_peak_on_the_truth() {
    let bounds = Bounds::beam_default();
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (mut worst_pow, mut worst_mag, mut sum_pow, mut sum_mag) = (0.0f64, 0.0f64, 0.0, 0.0);
    let cases = 12;
    for case in 0..cases {
        let centre = [rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3)];
        // A GPS-sized prediction error (≈ 0.02), anywhere within a lattice cell.
        let truth = [centre[0] + rng.random_range(-0.03..0.03), centre[1] + rng.random_range(-0.03..0.03)];
        let (cs, y) = grid_data(centre, truth, 300.0, 500 + case);
        let err = |t: &[f64]| {
            let (mut gp, _) =
                LatticeGp::optimise(&cs.us, &cs.vs, t, MeanMode::SampleMean, Hyper::beam_default(), &bounds, &OptimOptions::default()).unwrap();
            let best = (0..t.len()).max_by(|&a, &b| t[a].total_cmp(&t[b])).unwrap();
            let a = ascend(&mut gp, cs.point(best), &cs, [0.01; 2], 1e-14, 5000, None).unwrap();
            ((a.x[0] - truth[0]).powi(2) + (a.x[1] - truth[1]).powi(2)).sqrt()
        };
        let power: Vec<f64> = y.iter().map(|v| v * v).collect();
        let (ep, em) = (err(&power), err(&y));
        worst_pow = worst_pow.max(ep);
        worst_mag = worst_mag.max(em);
        sum_pow += ep;
        sum_mag += em;
    }
    eprintln!("peak error: power worst {worst_pow:e} mean {:e}; magnitude worst {worst_mag:e} mean {:e}", sum_pow / cases as f64, sum_mag / cases as f64);
    // Measured: power ≤ 2e-7, magnitude ≈ 7e-5 mean. 1e-5 is 1/3000 of a
    // lattice step, below the 30 dB CRB (≈ 2e-5 per axis).
    assert!(worst_pow < 1e-5, "power target: worst peak error {worst_pow:e}");
    assert!(sum_mag > 30.0 * sum_pow, "magnitude target should be clearly biased: mean {:e} vs power {:e}", sum_mag / cases as f64, sum_pow / cases as f64);
}
