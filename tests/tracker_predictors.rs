//! Predictors: the paper's formula exactly, and the Kalman predictor's fusion, coasting and gating.
use nalgebra::{Matrix3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use uavbeam_core::tracker::{BeamPosition, KalmanParams, KalmanPredictor, PaperPredictor, PositionFix, Predictor};

fn fix(t: f64, p: Vector3<f64>, v: Vector3<f64>) -> PositionFix {
    PositionFix { t, pos_enu: p, vel_enu: v }
}

#[test]
fn paper_predictor_is_the_paper_formula() {
    let mut pp = PaperPredictor::default();
    assert!(pp.predict(0.0).is_none(), "nothing before the first fix");
    let (p0, v) = (Vector3::new(10.0, 20.0, 175.0), Vector3::new(12.0, -5.0, 0.5));
    pp.on_fix(&fix(1.0, p0, v));
    // At a fix: p̂⁻ = p̃, carried to the block time with the fix velocity.
    assert_eq!(pp.predict(1.0).unwrap().pos, p0);
    let beam = Vector3::new(10.3, 19.6, 175.0);
    pp.update(1.0, Some(&BeamPosition { t: 1.0, pos: beam, cov: None }));
    // Between fixes: p̂⁻(k) = p̂(k−1) + Δt·ṽ from the *updated* position; Δt from timestamps.
    let p = pp.predict(1.013).unwrap();
    assert_eq!(p.pos, beam + v * (1.013 - 1.0));
    assert_eq!(p.vel, v);
    // No estimate this block: the prediction stands as p̂(k).
    pp.update(1.013, None);
    let q = pp.predict(1.03).unwrap().pos;
    assert_eq!(q, p.pos + v * (1.03 - 1.013));
    pp.update(1.03, None);
    // A new fix restarts from the fix (with its own timestamp, even if late).
    let (p1, v1) = (Vector3::new(11.0, 19.0, 175.2), Vector3::new(11.0, -4.0, 0.0));
    pp.on_fix(&fix(1.02, p1, v1));
    assert_eq!(pp.predict(1.04).unwrap().pos, p1 + v1 * (1.04 - 1.02));
    pp.reset();
    assert!(pp.predict(2.0).is_none());
}

/// Trace of the position covariance of a prediction.
fn pos_trace(k: &mut KalmanPredictor, t: f64) -> f64 {
    k.predict(t).unwrap().cov.unwrap().trace()
}

#[test]
fn kalman_fuses_fixes_so_the_covariance_shrinks() {
    let mut kf = KalmanPredictor::new(KalmanParams::default());
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let n = Normal::new(0.0, 5.0).unwrap();
    let v = Vector3::new(20.0, 5.0, 0.0);
    let p0 = Vector3::new(50.0, 60.0, 175.0);
    let mut traces = Vec::new();
    let mut errs = Vec::new();
    for i in 0..60 {
        let t = i as f64 * 0.05;
        let truth = p0 + v * t;
        let z = truth + Vector3::new(n.sample(&mut rng), n.sample(&mut rng), n.sample(&mut rng));
        kf.on_fix(&fix(t, z, v));
        traces.push(pos_trace(&mut kf, t));
        errs.push((kf.predict(t).unwrap().pos - truth).norm());
    }
    // One fix: the fix covariance (3 × 25 m²); many: far less than one fix.
    assert!((traces[0] - 75.0).abs() < 1e-9, "{}", traces[0]);
    assert!(traces[59] < 0.3 * traces[0], "{} vs {}", traces[59], traces[0]);
    assert!(traces.windows(2).take(10).all(|w| w[1] < w[0]), "{:?}", &traces[..10]);
    let late: f64 = errs[40..].iter().sum::<f64>() / 20.0;
    eprintln!("trace {:.2} → {:.2}; late error {late:.2} m", traces[0], traces[59]);
    assert!(late < 4.0, "fused error {late} m should be below one fix's ~8 m");
}

#[test]
fn kalman_coasts_through_a_gps_gap_on_beam_positions() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let nf = Normal::new(0.0, 2.0).unwrap();
    let nb = Normal::new(0.0, 0.3).unwrap();
    let nv = Normal::new(0.0, 0.5).unwrap();
    let v = Vector3::new(25.0, -10.0, 0.0);
    let p0 = Vector3::new(40.0, 80.0, 175.0);
    let run = |with_beams: bool, rng: &mut ChaCha8Rng| -> (f64, f64) {
        let mut kf = KalmanPredictor::new(KalmanParams { gps_sigma_h: 2.0, gps_sigma_v: 2.0, ..KalmanParams::default() });
        let (mut worst_gap, mut end_err) = (0.0f64, 0.0);
        for k in 0..500 {
            let t = k as f64 * 0.01;
            let truth = p0 + v * t;
            // GPS for the first second, then a 4 s gap.
            if k % 5 == 0 && t < 1.0 {
                let z = truth + Vector3::new(nf.sample(rng), nf.sample(rng), nf.sample(rng));
                let vz = v + Vector3::new(nv.sample(rng), nv.sample(rng), 0.0);
                kf.on_fix(&fix(t, z, vz));
            }
            let pred = kf.predict(t).unwrap();
            let err = (pred.pos - truth).norm();
            if t >= 1.0 {
                worst_gap = worst_gap.max(err);
            }
            end_err = err;
            let m = with_beams.then(|| BeamPosition {
                t,
                pos: truth + Vector3::new(nb.sample(rng), nb.sample(rng), nb.sample(rng)),
                cov: Some(Matrix3::identity() * 0.09),
            });
            kf.update(t, m.as_ref());
        }
        (worst_gap, end_err)
    };
    let (worst, end) = run(true, &mut rng);
    let (worst_coast, end_coast) = run(false, &mut rng);
    eprintln!("gap: worst {worst:.3} m, end {end:.3} m; pure coast worst {worst_coast:.3} m, end {end_coast:.3} m");
    assert!(worst < 1.5, "with beam positions the track stays locked: worst {worst} m");
    assert!(end < 0.35, "and converges onto the beam positions (σ 0.3 m per axis): {end} m");
    // Without them it coasts on the last velocity estimate: bounded, but the
    // error is of the order of the GPS-derived track, not the beam accuracy.
    assert!(worst_coast < 5.0, "pure coast over 4 s drifts boundedly: {worst_coast} m");
    assert!(end_coast > 2.0 * end, "beam positions must help: {end_coast} vs {end}");
}

#[test]
fn kalman_gates_outlier_beam_positions() {
    let mut kf = KalmanPredictor::new(KalmanParams::default());
    let mut twin = KalmanPredictor::new(KalmanParams::default());
    let (p, v) = (Vector3::new(50.0, 50.0, 175.0), Vector3::new(10.0, 0.0, 0.0));
    for k in [&mut kf, &mut twin] {
        k.on_fix(&fix(0.0, p, v));
        k.predict(0.01);
    }
    let outlier = BeamPosition { t: 0.01, pos: p + Vector3::new(150.0, 0.0, 0.0), cov: Some(Matrix3::identity() * 0.01) };
    kf.update(0.01, Some(&outlier));
    twin.update(0.01, None);
    assert_eq!(kf.gated, 1);
    let (a, b) = (kf.predict(0.02).unwrap(), twin.predict(0.02).unwrap());
    assert!((a.pos - b.pos).norm() < 1e-9, "a gated position must not move the state");
    // A plausible one is accepted and pulls the state.
    let good = BeamPosition { t: 0.02, pos: a.pos + Vector3::new(1.0, 0.0, 0.0), cov: Some(Matrix3::identity() * 0.01) };
    kf.update(0.02, Some(&good));
    assert_eq!(kf.gated, 1);
    assert!((kf.predict(0.02).unwrap().pos - a.pos).norm() > 0.5);
}

/// Through the tracker: with the Kalman predictor, a scheme's beam positions
/// must sharpen the next prediction well beyond GPS alone. (Caught the GP
/// schemes reporting no angular accuracy, which made the filter ignore them.)
#[test]
fn kalman_tracker_uses_every_pilot_schemes_positions() {
    use uavbeam_core::scenario::{Scenario, WorldParams};
    use uavbeam_core::tracker::{PredictorKind, TrackerParams};
    let mut world = WorldParams::default();
    world.gps.sigma_h_m = 5.0;
    let tp = TrackerParams { predictor: PredictorKind::Kalman, ..TrackerParams::default() };
    let pred_rmse = |scheme: &str| -> f64 {
        let (mut e2, mut n) = (0.0, 0.0);
        for seed in 0..4 {
            let mut sc = Scenario::new(world.clone(), tp.clone(), scheme, seed).unwrap();
            for k in 0..60 {
                let r = sc.step().unwrap();
                if k >= 20 {
                    let e = [r.report.pred_uv[0] - r.uv_true[0], r.report.pred_uv[1] - r.uv_true[1]];
                    e2 += e[0] * e[0] + e[1] * e[1];
                    n += 2.0;
                }
            }
        }
        (e2 / n).sqrt()
    };
    let gps = pred_rmse("gps-only");
    for scheme in ["codebook", "gpr-analog", "gpr-hybrid", "gpr-ml"] {
        let r = pred_rmse(scheme);
        eprintln!("kalman prediction rmse: {scheme} {r:.2e} vs gps-only {gps:.2e}");
        assert!(r < 0.5 * gps, "{scheme}: prediction rmse {r} vs gps-only {gps}");
    }
}
