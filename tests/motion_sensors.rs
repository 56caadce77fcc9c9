//! Truth motion (SPEC §3) and sensor models: seeded statistical and convention tests.
//!
//! Statistical checks use explicit 3σ bounds: for a sample std s of N iid normals,
//! s/σ − 1 has std ≈ 1/√(2(N−1)); for the mean of an AR(1) with correlation ρ the
//! variance is inflated by (1 + ρ)/(1 − ρ).
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::f64::consts::PI;
use uavbeam_core::frames::wrap_pi;
use uavbeam_core::motion::{interpolate, MotionParams, TruthMotion, TruthState, KMH};
use uavbeam_core::sensors::{EgiParams, EgiSensor, GpsParams, GpsSensor, Schedule};

fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

fn mean_std(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    let v = x.iter().map(|a| (a - m) * (a - m)).sum::<f64>() / (n - 1.0);
    (m, v.sqrt())
}

/// |s/σ − 1| within 3 standard errors of a sample std, and the mean within 3σ/√N.
fn assert_normal_stats(x: &[f64], sigma: f64, what: &str) {
    let n = x.len() as f64;
    let (m, s) = mean_std(x);
    let se_rel = 1.0 / (2.0 * (n - 1.0)).sqrt();
    assert!(
        (s / sigma - 1.0).abs() < 3.0 * se_rel,
        "{what}: std {s} vs σ {sigma} (3σ band ±{:.4}%)",
        300.0 * se_rel
    );
    assert!(
        m.abs() < 3.0 * sigma / n.sqrt(),
        "{what}: mean {m} (σ {sigma}, N {n})"
    );
}

// ---------------------------------------------------------------------------
// Motion
// ---------------------------------------------------------------------------

fn run(params: MotionParams, seed: u64, steps: usize, dt: f64) -> Vec<TruthState> {
    let mut r = rng(seed);
    let mut m = TruthMotion::new(params, &mut r).unwrap();
    let mut out = vec![*m.state()];
    for _ in 0..steps {
        m.step(dt, &mut r);
        out.push(*m.state());
    }
    out
}

#[test]
fn start_box_altitude_and_transition() {
    let p = MotionParams::default();
    assert_eq!(p.z_enu(), 175.0);
    for seed in 0..50 {
        let traj = run(p, seed, 200, 0.01);
        let s0 = traj[0];
        assert!((10.0..=100.0).contains(&s0.pos_enu.x) && (10.0..=100.0).contains(&s0.pos_enu.y));
        for w in traj.windows(2) {
            let (a, b) = (w[0], w[1]);
            assert_eq!(b.pos_enu.z, 175.0, "altitude must stay constant");
            assert_eq!(b.vel_enu.z, 0.0);
            // paper position transition p(k+1) = p(k) + T_p v(k)
            assert!((b.pos_enu - (a.pos_enu + 0.01 * a.vel_enu)).norm() < 1e-12);
            assert!((b.t - a.t - 0.01).abs() < 1e-12);
        }
    }
}

#[test]
fn speed_always_within_clamps() {
    // a wild σ_v so the clamps are exercised
    let p = MotionParams {
        sigma_speed_kmh: 60.0,
        ..MotionParams::default()
    };
    let traj = run(p, 7, 50_000, 0.01);
    let (lo, hi) = (40.0 * KMH, 160.0 * KMH);
    assert!(traj.iter().all(|s| (lo..=hi).contains(&s.speed)));
    assert!(traj.iter().any(|s| s.speed == lo) && traj.iter().any(|s| s.speed == hi));
    for s in &traj {
        assert!((s.vel_enu.norm() - s.speed).abs() < 1e-9);
    }
}

#[test]
fn stationary_speed_statistics() {
    let p = MotionParams::default();
    let n = 200_000;
    let traj = run(p, 42, n, 0.01);
    let v: Vec<f64> = traj.iter().map(|s| s.speed / KMH).collect();
    let (m, s) = mean_std(&v);
    let rho = p.rho;
    // AR(1): Var(mean) ≈ σ²/N · (1+ρ)/(1−ρ); Var(s²) ≈ 2σ⁴/N · (1+ρ²)/(1−ρ²)
    let se_mean = p.sigma_speed_kmh * ((1.0 + rho) / ((1.0 - rho) * n as f64)).sqrt();
    assert!(
        (m - p.mean_speed_kmh).abs() < 3.0 * se_mean,
        "mean {m} km/h ± {se_mean}"
    );
    let se_std_rel = 0.5 * (2.0 / n as f64 * (1.0 + rho * rho) / (1.0 - rho * rho)).sqrt();
    assert!(
        (s / p.sigma_speed_kmh - 1.0).abs() < 3.0 * se_std_rel,
        "std {s} km/h vs {} (±{:.2}%)",
        p.sigma_speed_kmh,
        300.0 * se_std_rel
    );
    // lag-1 autocorrelation ≈ ρ
    let c: f64 = v.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum::<f64>() / ((n as f64) * s * s);
    assert!((c - rho).abs() < 0.01, "lag-1 autocorrelation {c}");
}

#[test]
fn step_size_does_not_change_the_speed_law() {
    // ρ_dt = ρ^(dt/T_ref): 50 ms steps have the same stationary mean and std
    let p = MotionParams::default();
    let n = 100_000;
    let traj = run(p, 3, n, 0.05);
    let v: Vec<f64> = traj.iter().map(|s| s.speed / KMH).collect();
    let (m, s) = mean_std(&v);
    let rho = p.rho.powf(5.0);
    let se_mean = p.sigma_speed_kmh * ((1.0 + rho) / ((1.0 - rho) * n as f64)).sqrt();
    assert!((m - p.mean_speed_kmh).abs() < 3.0 * se_mean, "mean {m}");
    let se_std_rel = 0.5 * (2.0 / n as f64 * (1.0 + rho * rho) / (1.0 - rho * rho)).sqrt();
    assert!(
        (s / p.sigma_speed_kmh - 1.0).abs() < 3.0 * se_std_rel,
        "std {s}"
    );
}

#[test]
fn heading_increments_follow_spec() {
    let p = MotionParams::default();
    let traj = run(p, 11, 50_000, 0.01);
    let d: Vec<f64> = traj
        .windows(2)
        .map(|w| w[1].heading - w[0].heading)
        .collect();
    let sigma = p.sigma_heading_deg.to_radians() * (1.0 - p.rho * p.rho).sqrt();
    assert_normal_stats(&d, sigma, "heading increment");
}

#[test]
fn roll_matches_turn_direction() {
    let p = MotionParams {
        sigma_heading_deg: 1.0,
        ..MotionParams::default()
    };
    let traj = run(p, 5, 20_000, 0.01);
    let (mut left, mut right) = (0, 0);
    for w in traj.windows(2) {
        let (a, b) = (w[0], w[1]);
        let dyaw = wrap_pi(b.yaw - a.yaw);
        // coordinated turn: |roll| = atan(v |ψ̇| / g)
        let want = (b.speed * (dyaw / 0.01) / p.gravity_mps2).atan();
        assert!((b.roll - want).abs() < 1e-9, "roll {} vs {}", b.roll, want);
        if dyaw > 1e-6 {
            // yaw increasing = turning right (clockwise from above) = right wing down
            assert!(b.roll > 0.0 && b.heading_rate < 0.0);
            right += 1;
        } else if dyaw < -1e-6 {
            assert!(b.roll < 0.0 && b.heading_rate > 0.0);
            left += 1;
        }
        assert_eq!(b.pitch, 0.0);
    }
    assert!(left > 1000 && right > 1000);
    // the turn is real: the ENU cross product of successive velocities has the sign
    // of the heading rate (positive z = CCW = left)
    for w in traj.windows(2) {
        let z = w[0].vel_enu.cross(&w[1].vel_enu).z;
        if w[1].heading_rate.abs() > 1e-3 {
            assert_eq!(z > 0.0, w[1].heading_rate > 0.0);
        }
    }
}

#[test]
fn default_roll_is_moderate() {
    let traj = run(MotionParams::default(), 9, 20_000, 0.01);
    let r: Vec<f64> = traj.iter().map(|s| s.roll.to_degrees()).collect();
    let (_, s) = mean_std(&r);
    assert!((5.0..15.0).contains(&s), "roll rms {s}°");
}

#[test]
fn yaw_is_consistent_with_velocity() {
    for seed in 0..20 {
        for s in run(MotionParams::default(), seed, 500, 0.01) {
            // NED yaw = atan2(v_east, v_north)
            let want = s.vel_enu.x.atan2(s.vel_enu.y);
            assert!(
                wrap_pi(s.yaw - want).abs() < 1e-9,
                "yaw {} vs {}",
                s.yaw,
                want
            );
            assert!(s.yaw > -PI && s.yaw <= PI);
            let nose = s.attitude().dcm().transpose() * Vector3::x(); // NED
            let v_ned = Vector3::new(s.vel_enu.y, s.vel_enu.x, 0.0) / s.speed;
            assert!((nose - v_ned).norm() < 1e-9);
        }
    }
}

#[test]
fn seeded_runs_are_reproducible() {
    let a = run(MotionParams::default(), 1234, 1000, 0.01);
    let b = run(MotionParams::default(), 1234, 1000, 0.01);
    let c = run(MotionParams::default(), 1235, 1000, 0.01);
    assert_eq!(a, b);
    assert_ne!(a, c);
}

#[test]
fn sampling_between_steps() {
    let p = MotionParams::default();
    let mut r = rng(77);
    let mut m = TruthMotion::new(p, &mut r).unwrap();
    assert_eq!(m.sample_at(0.0), Some(*m.state()));
    m.step(0.01, &mut r);
    m.step(0.01, &mut r);
    let (a, b) = (*m.previous(), *m.state());
    assert_eq!(m.sample_at(a.t).unwrap().pos_enu, a.pos_enu);
    assert!((m.sample_at(b.t).unwrap().pos_enu - b.pos_enu).norm() < 1e-12);
    let t = a.t + 0.0037;
    let s = m.sample_at(t).unwrap();
    assert_eq!(s.t, t);
    // position between steps moves with the velocity flown over the step
    assert!((s.pos_enu - (a.pos_enu + 0.0037 * a.vel_enu)).norm() < 1e-9);
    assert!(m.sample_at(a.t - 0.001).is_none() && m.sample_at(b.t + 0.001).is_none());

    // advance_to then sample at a precise time
    m.advance_to(1.2345, &mut r);
    let s = m.sample_at(1.2345).unwrap();
    assert!((s.t - 1.2345).abs() < 1e-15 && s.pos_enu.z == 175.0);

    // yaw interpolates along the short arc across ±180°
    let mk = |t: f64, yaw: f64| TruthState {
        yaw,
        ..TruthState::level(t, Vector3::zeros(), 20.0, 0.0)
    };
    let mid = interpolate(
        &mk(0.0, 179f64.to_radians()),
        &mk(1.0, -179f64.to_radians()),
        0.5,
    );
    assert!(
        (mid.yaw.abs() - PI).abs() < 1e-12,
        "{}",
        mid.yaw.to_degrees()
    );
    let q = interpolate(
        &mk(0.0, 179f64.to_radians()),
        &mk(1.0, -179f64.to_radians()),
        0.75,
    );
    assert!(
        (q.yaw.to_degrees() + 179.5).abs() < 1e-9,
        "{}",
        q.yaw.to_degrees()
    );
}

#[test]
fn explicit_start_state() {
    let p = MotionParams {
        initial_heading_deg: Some(90.0),
        initial_speed_kmh: Some(72.0),
        ..Default::default()
    };
    let m = TruthMotion::new(p, &mut rng(1)).unwrap();
    let s = m.state();
    assert!((s.speed - 20.0).abs() < 1e-12);
    assert!(s.vel_enu.x.abs() < 1e-12 && (s.vel_enu.y - 20.0).abs() < 1e-12); // due north
    assert!(s.yaw.abs() < 1e-12);
    // from_state clamps speed
    let st = TruthState::level(0.0, Vector3::new(1.0, 2.0, 3.0), 100.0, 0.0);
    let m = TruthMotion::from_state(MotionParams::default(), st).unwrap();
    assert!((m.state().speed - 160.0 * KMH).abs() < 1e-12);
}

#[test]
fn params_validation_and_serde_defaults() {
    let p: MotionParams = serde_json::from_str(r#"{"rho": 0.9, "mean_speed_kmh": 80}"#).unwrap();
    assert_eq!(p.rho, 0.9);
    assert_eq!(p.mean_speed_kmh, 80.0);
    assert_eq!(p.min_speed_kmh, 40.0);
    assert!(p.validate().is_ok());
    for bad in [
        MotionParams {
            rho: 1.0,
            ..Default::default()
        },
        MotionParams {
            mean_speed_kmh: 200.0,
            ..Default::default()
        },
        MotionParams {
            sigma_speed_kmh: -1.0,
            ..Default::default()
        },
        MotionParams {
            ref_step_s: 0.0,
            ..Default::default()
        },
        MotionParams {
            start_xy_min_m: f64::NAN,
            ..Default::default()
        },
    ] {
        assert!(bad.validate().is_err(), "{bad:?}");
        assert!(TruthMotion::new(bad, &mut rng(0)).is_err());
    }
}

// ---------------------------------------------------------------------------
// Sensors
// ---------------------------------------------------------------------------

fn truth_at(t: f64) -> TruthState {
    TruthState {
        roll: 0.3,
        pitch: -0.05,
        ..TruthState::level(t, Vector3::new(50.0, 60.0, 175.0), 27.0, 0.4)
    }
}

#[test]
fn gps_error_std_per_axis() {
    for (seed, sigma) in [(1u64, 2.0), (2, 4.0), (3, 5.0)] {
        let gps = GpsSensor::new(GpsParams {
            sigma_h_m: sigma,
            ..Default::default()
        })
        .unwrap();
        let mut r = rng(seed);
        let truth = truth_at(0.0);
        let fixes: Vec<_> = (0..20_000).map(|_| gps.measure(&truth, &mut r)).collect();
        let ex: Vec<f64> = fixes
            .iter()
            .map(|f| f.pos_enu.x - truth.pos_enu.x)
            .collect();
        let ey: Vec<f64> = fixes
            .iter()
            .map(|f| f.pos_enu.y - truth.pos_enu.y)
            .collect();
        assert_normal_stats(&ex, sigma, "GPS east");
        assert_normal_stats(&ey, sigma, "GPS north");
        // default: no vertical error
        assert!(fixes.iter().all(|f| f.pos_enu.z == truth.pos_enu.z));
        // east and north errors are independent
        let c =
            ex.iter().zip(&ey).map(|(a, b)| a * b).sum::<f64>() / (ex.len() as f64 * sigma * sigma);
        assert!(c.abs() < 3.0 / (ex.len() as f64).sqrt(), "corr {c}");
        // velocity noise has its own σ (default 0.1 m/s)
        let evx: Vec<f64> = fixes
            .iter()
            .map(|f| f.vel_enu.x - truth.vel_enu.x)
            .collect();
        assert_normal_stats(&evx, 0.1, "GPS vel east");
    }
    // vertical noise when configured
    let gps = GpsSensor::new(GpsParams {
        sigma_vert_m: 3.0,
        ..Default::default()
    })
    .unwrap();
    let mut r = rng(9);
    let ez: Vec<f64> = (0..20_000)
        .map(|_| gps.measure(&truth_at(0.0), &mut r).pos_enu.z - 175.0)
        .collect();
    assert_normal_stats(&ez, 3.0, "GPS up");
}

#[test]
fn egi_noise_std() {
    for (seed, sa, sp) in [(4u64, 0.01, 0.0), (5, 0.05, 1.0), (6, 0.05, 5.0)] {
        let egi = EgiSensor::new(EgiParams {
            sigma_att_deg: sa,
            sigma_pos_h_m: sp,
            ..Default::default()
        })
        .unwrap();
        let mut r = rng(seed);
        let truth = truth_at(0.0);
        let s: Vec<_> = (0..20_000).map(|_| egi.measure(&truth, &mut r)).collect();
        let sig = f64::to_radians(sa);
        let roll: Vec<f64> = s.iter().map(|e| e.roll - truth.roll).collect();
        let pitch: Vec<f64> = s.iter().map(|e| e.pitch - truth.pitch).collect();
        let yaw: Vec<f64> = s.iter().map(|e| wrap_pi(e.yaw - truth.yaw)).collect();
        assert_normal_stats(&roll, sig, "EGI roll");
        assert_normal_stats(&pitch, sig, "EGI pitch");
        assert_normal_stats(&yaw, sig, "EGI yaw");
        let ex: Vec<f64> = s.iter().map(|e| e.pos_enu.x - truth.pos_enu.x).collect();
        if sp > 0.0 {
            assert_normal_stats(&ex, sp, "EGI east");
        } else {
            assert!(ex.iter().all(|&e| e == 0.0));
        }
    }
    // yaw noise wraps near ±180°
    let egi = EgiSensor::new(EgiParams {
        sigma_att_deg: 1.0,
        ..Default::default()
    })
    .unwrap();
    let truth = TruthState {
        yaw: PI,
        ..truth_at(0.0)
    };
    let mut r = rng(8);
    for _ in 0..1000 {
        let y = egi.measure(&truth, &mut r).yaw;
        assert!(y > -PI && y <= PI && wrap_pi(y - PI).abs() < 0.1);
    }
}

#[test]
fn due_times_follow_period_and_phase() {
    let gps = GpsSensor::new(GpsParams::default()).unwrap();
    let egi = EgiSensor::new(EgiParams::default()).unwrap();
    // a 10 ms block clock built by repeated addition (as a simulator would)
    let mut t = 0.0f64;
    let (mut n_gps, mut n_egi) = (0, 0);
    let mut gps_times = vec![];
    for k in 1..=1000 {
        let t0 = t;
        t += 0.01;
        assert_eq!(gps.schedule().is_due(t), k % 5 == 0, "k={k} t={t}");
        assert_eq!(egi.schedule().is_due(t), k % 2 == 0, "k={k}");
        let g: Vec<f64> = gps.schedule().due_in(t0, t).collect();
        n_gps += g.len();
        n_egi += egi.schedule().due_in(t0, t).count();
        gps_times.extend(g);
    }
    assert_eq!((n_gps, n_egi), (200, 500));
    for (i, w) in gps_times.windows(2).enumerate() {
        assert!((w[1] - w[0] - 0.05).abs() < 1e-12, "gap at {i}");
    }
    assert!((gps_times[0] - 0.05).abs() < 1e-15);
    assert!(gps.schedule().is_due(0.0) && !gps.schedule().is_due(0.03));

    // a phase offset, and intervals of odd length, still yield every instant once
    let s = Schedule::new(0.05, 0.013).unwrap();
    let all: Vec<f64> = [0.0, 0.0131, 0.02, 0.063, 0.2, 0.2004, 0.5]
        .windows(2)
        .flat_map(|w| s.due_in(w[0], w[1]).collect::<Vec<_>>())
        .collect();
    let want: Vec<f64> = (0..10).map(|n| 0.013 + 0.05 * n as f64).collect();
    assert_eq!(all.len(), want.len(), "{all:?}");
    for (a, b) in all.iter().zip(&want) {
        assert!((a - b).abs() < 1e-12);
    }
    assert!((s.next_after(0.013) - 0.063).abs() < 1e-12);
    assert!(Schedule::new(0.0, 0.0).is_err() && Schedule::new(0.05, f64::NAN).is_err());
}

#[test]
fn sensors_sample_truth_at_the_due_instant() {
    let mut r = rng(21);
    let mut m = TruthMotion::new(MotionParams::default(), &mut r).unwrap();
    let gps = GpsSensor::new(GpsParams {
        sigma_h_m: 0.0,
        vel_sigma_h_mps: 0.0,
        ..Default::default()
    })
    .unwrap();
    let egi = EgiSensor::new(EgiParams {
        sigma_att_deg: 0.0,
        phase_s: 0.005,
        ..Default::default()
    })
    .unwrap();
    let (mut fixes, mut egis) = (vec![], vec![]);
    for _ in 0..30 {
        let t0 = m.state().t;
        m.step(0.01, &mut r);
        let t1 = m.state().t;
        let f = gps.measure_between(t0, t1, |t| m.sample_at(t), &mut r);
        let e = egi.measure_between(t0, t1, |t| m.sample_at(t), &mut r);
        // noiseless sensors return the truth interpolated at their own instants
        for x in &f {
            let s = m.sample_at(x.t).unwrap();
            assert!(
                (x.pos_enu - s.pos_enu).norm() < 1e-12 && (x.vel_enu - s.vel_enu).norm() < 1e-12
            );
        }
        for x in &e {
            let s = m.sample_at(x.t).unwrap();
            assert!((x.pos_enu - s.pos_enu).norm() < 1e-12 && (x.roll - s.roll).abs() < 1e-15);
            assert!(x.t > t0 && x.t <= t1);
        }
        fixes.extend(f);
        egis.extend(e);
    }
    assert_eq!(fixes.len(), 6);
    assert_eq!(egis.len(), 15);
    // EGI at 5 ms phase lies mid-block: noiseless sample = interpolated truth
    let e = egis[0];
    assert!((e.t - 0.005).abs() < 1e-12);
    assert_eq!(e.attitude().roll, e.roll);
    for f in &fixes {
        assert!(gps.schedule().is_due(f.t));
    }
    let bad = GpsSensor::new(GpsParams {
        sigma_h_m: -1.0,
        ..Default::default()
    });
    assert!(bad.is_err());
    let p: GpsParams = serde_json::from_str(r#"{"sigma_h_m": 5}"#).unwrap();
    assert_eq!((p.sigma_h_m, p.period_s), (5.0, 0.05));
    let p: EgiParams = serde_json::from_str("{}").unwrap();
    assert_eq!((p.sigma_att_deg, p.period_s), (0.01, 0.02));
}
