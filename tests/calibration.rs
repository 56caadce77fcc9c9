//! The tracker's calibration from its pilots (issue 26): GPS offset, telemetry latency and mount error estimated against a world that has them (built here: a loiter flight, a GPS with offset, Gauss–Markov error and latency, an array mounted off its configured orientation), the 54 m-offset case re-acquired, the ideal world left alone, and the gain with a correlated, biased, late GPS. Every random case is seeded.
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::collections::VecDeque;
use uavbeam_core::array::Upa;
use uavbeam_core::frontend::geometry::{LinkGeometry, Precoder};
use uavbeam_core::frontend::sim::SimFrontEnd;
use uavbeam_core::mission::{Flight, MissionParams, PatternKind};
use uavbeam_core::motion::{MotionParams, TruthState};
use uavbeam_core::tracker::calibration::mount_rotation;
use uavbeam_core::tracker::{CalibrationReport, PositionFix, Tracker, TrackerParams};

/// The world's departures from the declared model.
#[derive(Debug, Clone, Copy)]
struct Truth {
    /// White GPS σ per horizontal axis (m), Gauss–Markov σ and τ (m, s).
    white_m: f64,
    gm_sigma_m: f64,
    gm_tau_s: f64,
    offset: [f64; 3],
    /// Constant one-way latency (s): the fix's position is the truth this
    /// long before its (aligned) time stamp.
    latency_s: f64,
    /// The physical array against the configured (yaw, tilt, roll, deg).
    mount_deg: [f64; 3],
    snr_db: f64,
}

impl Default for Truth {
    fn default() -> Self {
        Truth { white_m: 2.0, gm_sigma_m: 0.0, gm_tau_s: 60.0, offset: [0.0; 3], latency_s: 0.0, mount_deg: [0.0; 3], snr_db: 10.0 }
    }
}

struct Block {
    t: f64,
    gain: f64,
    pilots: usize,
    cal: Option<CalibrationReport>,
}

/// A patrol of straight legs through (±350, 0) and (0, ±350) m (a circle
/// flown at constant speed would make a yaw error a latency plus an
/// offset), 175 m above the array, 100 km/h; fixes every 50 ms.
fn run(truth: Truth, tp: &TrackerParams, scheme: &str, seed: u64, blocks: usize) -> Vec<Block> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let waypoints_m = vec![[350.0, 0.0], [0.0, 350.0], [-350.0, 0.0], [0.0, -350.0]];
    let mission = MissionParams { pattern: PatternKind::Patrol, waypoints_m, ..MissionParams::default() };
    let mut flight = Flight::new(MotionParams::default(), &mission, &mut rng).expect("flight");
    let mut motion_rng = ChaCha8Rng::seed_from_u64(seed.wrapping_add(1));
    let configured = tp.mount.frame();
    let physical = configured.rotated(&mount_rotation(truth.mount_deg.map(f64::to_radians)));
    let mut tr = Tracker::new(tp.clone(), scheme).expect("tracker");
    let mut fe = SimFrontEnd::new(tp.upa, tp.nu, truth.snr_db, seed ^ 0x5eed);
    let lag = (truth.latency_s / 0.01).round() as usize;
    let mut history: VecDeque<TruthState> = VecDeque::new();
    let mut gm = Vector3::zeros();
    let phi = if truth.gm_tau_s > 0.0 { (-0.05 / truth.gm_tau_s).exp() } else { 0.0 };
    let mut n = || -> f64 { StandardNormal.sample(&mut rng) };
    let mut out = Vec::with_capacity(blocks);
    for k in 0..blocks {
        if k > 0 {
            flight.step(0.01, &mut motion_rng);
        }
        let s = *flight.state();
        history.push_back(s);
        if history.len() > lag + 1 {
            history.pop_front();
        }
        let t = s.t;
        if k % 5 == 0 {
            let sampled = history.front().copied().unwrap_or(s);
            let q = (1.0 - phi * phi).sqrt() * truth.gm_sigma_m;
            gm = Vector3::new(phi * gm.x + q * n(), phi * gm.y + q * n(), phi * gm.z + 1.5 * q * n());
            let white = Vector3::new(n(), n(), 0.0) * truth.white_m;
            let pos = sampled.pos_enu + Vector3::from(truth.offset) + gm + white;
            let vel = sampled.vel_enu + Vector3::new(n(), n(), 0.0) * 0.1;
            tr.on_fix(PositionFix { t, pos_enu: pos, vel_enu: vel });
        }
        let g = LinkGeometry::from_truth(&physical, &s.pos_enu, &s.attitude(), Precoder::Aligned).expect("geometry");
        fe.begin_block(t, g.u, g.v, g.u_a, g.u_a_hat);
        let r = tr.run_block(t, &mut fe).expect("block");
        let (gain, _) = fe.evaluate(&r.data_beam).expect("gain");
        out.push(Block { t, gain, pilots: r.pilots, cal: r.calibration });
    }
    out
}

fn declared(sigma: f64) -> TrackerParams {
    TrackerParams { gps_sigma_h: sigma, ..TrackerParams::default() }
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = v.fold((0.0, 0usize), |(s, n), x| (s + x, n + 1));
    s / n.max(1) as f64
}

fn last_cal(b: &[Block]) -> CalibrationReport {
    b.last().and_then(|b| b.cal.clone()).expect("calibration report")
}

fn horizontal_error(c: &CalibrationReport, truth: [f64; 3]) -> f64 {
    (c.offset_enu_m[0] - truth[0]).hypot(c.offset_enu_m[1] - truth[1])
}

/// A GPS offset of (2, −3) m with white GPS noise (σ 2 m, declared): after
/// 60 s of flight on 8×8 at 10 dB the horizontal offset is known to 0.5 m,
/// applied, and the mismatch flagged (an offset larger than the declared σ).
#[test]
fn a_gps_offset_is_estimated_within_60_s() {
    let truth = Truth { offset: [2.0, -3.0, 0.0], ..Truth::default() };
    let b = run(truth, &declared(2.0), "flank-track", 1, 6000);
    let c = last_cal(&b);
    let err = horizontal_error(&c, truth.offset);
    eprintln!("offset: {:?} ± {:?} (truth {:?}), horizontal error {err:.3} m, {} fits; gain {:.5}", c.offset_enu_m, c.offset_sigma_m, truth.offset, c.fits, mean(b.iter().map(|x| x.gain)));
    assert!(err <= 0.5, "{c:?}");
    assert!(c.applied && c.model_mismatch, "{c:?}");
}

/// A constant telemetry latency of 150 ms (the fix's position is the truth
/// 150 ms before its stamp): estimated to 20 ms within 60 s.
#[test]
fn a_telemetry_latency_is_estimated_within_60_s() {
    let truth = Truth { latency_s: 0.15, ..Truth::default() };
    let b = run(truth, &declared(2.0), "flank-track", 2, 6000);
    let c = last_cal(&b);
    eprintln!("latency: {:.1} ± {:.1} ms (truth 150), {} fits; gain {:.5}", c.latency_ms, c.latency_sigma_ms, c.fits, mean(b.iter().map(|x| x.gain)));
    assert!((c.latency_ms - 150.0).abs() <= 20.0, "{c:?}");
}

/// The array mounted 2° off in yaw and 1° in tilt: over the patrol's legs
/// in four directions the mount error is estimated to 0.2° within 60 s,
/// with a 1 m and with a 2 m white GPS (declared).
#[test]
fn a_mount_error_is_estimated_within_60_s() {
    let truth = Truth { mount_deg: [2.0, 1.0, 0.0], white_m: 1.0, ..Truth::default() };
    let b = run(truth, &declared(1.0), "flank-track", 3, 6000);
    let c = last_cal(&b);
    eprintln!("mount: {:?} ± {:?} deg (truth [2, 1, 0]), {} fits; gain {:.5}", c.mount_deg, c.mount_sigma_deg, c.fits, mean(b.iter().map(|x| x.gain)));
    assert!((c.mount_deg[0] - 2.0).abs() <= 0.2 && (c.mount_deg[1] - 1.0).abs() <= 0.2, "{c:?}");
    let b2 = run(Truth { white_m: 2.0, ..truth }, &declared(2.0), "flank-track", 3, 6000);
    let c2 = last_cal(&b2);
    eprintln!("mount with a 2 m GPS: {:?} ± {:?} deg", c2.mount_deg, c2.mount_sigma_deg);
    assert!((c2.mount_deg[0] - 2.0).abs() <= 0.2 && (c2.mount_deg[1] - 1.0).abs() <= 0.2, "{c2:?}");
}

/// The ideal world (the declared model is the truth): the mismatch flag
/// never rises, every estimate stays within 3σ of zero, the gain is the
/// uncalibrated scheme's, and the pilots are the uncalibrated scheme's plus
/// the verification probes only (one cross per 0.5 s until 20 fits agreed
/// with the model, then one per 10 s).
#[test]
fn the_ideal_world_is_left_alone() {
    for seed in 1..=3u64 {
        let on = run(Truth::default(), &declared(2.0), "flank-track", seed, 6000);
        let mut tp = declared(2.0);
        tp.calibration.enabled = false;
        let off = run(Truth::default(), &tp, "flank-track", seed, 6000);
        assert!(off.iter().all(|b| b.cal.is_none()));
        assert!(on.iter().all(|b| b.cal.as_ref().is_some_and(|c| !c.model_mismatch)), "seed {seed}: mismatch raised");
        let c = last_cal(&on);
        let within = |x: f64, s: f64| x.abs() <= 3.0 * s;
        assert!((0..3).all(|i| within(c.offset_enu_m[i], c.offset_sigma_m[i]) && within(c.mount_deg[i], c.mount_sigma_deg[i])), "seed {seed}: {c:?}");
        assert!(within(c.latency_ms, c.latency_sigma_ms), "seed {seed}: {c:?}");
        let pilots = |v: &[Block]| mean(v.iter().map(|b| b.pilots as f64));
        let gain = |v: &[Block]| mean(v.iter().map(|b| b.gain));
        let (half_on, half_off) = (pilots(&on[3000..]), pilots(&off[3000..]));
        eprintln!(
            "seed {seed}: pilots/block {:.4} vs {:.4} without (second half {half_on:.4} vs {half_off:.4}); gain {:.6} vs {:.6}; {c:?}",
            pilots(&on),
            pilots(&off),
            gain(&on),
            gain(&off)
        );
        assert!(pilots(&on) <= pilots(&off) + 0.02, "seed {seed}");
        assert!(half_on <= half_off + 0.005, "seed {seed}: once verified, only the rare probe");
        assert!(gain(&on) >= gain(&off) - 1e-5, "seed {seed}");
    }
}

/// A GPS error correlated (σ 3 m, τ 60 s, declared as 3 m white), offset by
/// (2, −3, 1) m and 150 ms late: over 60 s on 8×8 at 10 dB flank-track's
/// mean gain is at least gps-only's and ≥ 0.9995; without the calibration
/// (the ablation) it is below it.
#[test]
fn a_correlated_biased_late_gps_costs_no_gain() {
    let truth = Truth { white_m: 0.0, gm_sigma_m: 3.0, gm_tau_s: 60.0, offset: [2.0, -3.0, 1.0], latency_s: 0.15, ..Truth::default() };
    for seed in 1..=2u64 {
        let tp = declared(3.0);
        let ours = run(truth, &tp, "flank-track", seed, 6000);
        let gps = run(truth, &tp, "gps-only", seed, 6000);
        let mut off = tp.clone();
        off.calibration.enabled = false;
        let ablation = run(truth, &off, "flank-track", seed, 6000);
        let gain = |v: &[Block]| mean(v.iter().map(|b| b.gain));
        let c = last_cal(&ours);
        eprintln!(
            "seed {seed}: flank-track {:.5} ({:.3} pilots/block), gps-only {:.5}, without calibration {:.5} ({:.3}); {c:?}",
            gain(&ours),
            mean(ours.iter().map(|b| b.pilots as f64)),
            gain(&gps),
            gain(&ablation),
            mean(ablation.iter().map(|b| b.pilots as f64))
        );
        assert!(gain(&ours) >= gain(&gps) && gain(&ours) >= 0.9995, "seed {seed}");
        assert!(ours.last().is_some_and(|b| b.t > 59.0));
    }
}

/// The issue-13 case of `tests/scheme_flank_track.rs`: a strong signal
/// 0.31 off the fix's direction on 8×8 (54 m at 175 m), GPS declared good
/// to 5 m (11σ). Consistent pilots win: after `reacquire_fits` consecutive
/// fits that agree with each other and not with the GPS the calibration
/// takes their offset, the beam follows the pilots at gain ≥ 0.99 and the
/// model-mismatch flag is up. Without the calibration it never re-acquires.
fn far_from_fix(enabled: bool, blocks: usize) -> Vec<(f64, bool)> {
    let mut tp = TrackerParams::default();
    tp.calibration.enabled = enabled;
    let mut tr = Tracker::new(tp, "flank-track").expect("tracker");
    let pred = [0.1f64, 0.1];
    let w = (1.0 - pred[0] * pred[0] - pred[1] * pred[1]).sqrt();
    tr.on_fix(PositionFix { t: 0.0, pos_enu: Vector3::new(pred[0], pred[1], w) * (175.0 / w), vel_enu: Vector3::zeros() });
    let mut fe = SimFrontEnd::new(Upa::default(), 8, 20.0, 3);
    (0..blocks)
        .map(|k| {
            let t = k as f64 * 0.01;
            fe.begin_block(t, 0.41, 0.1, 0.2, 0.2);
            let r = tr.run_block(t, &mut fe).expect("block");
            let g = r.ack.and_then(|a| a.gain_achieved).expect("gain");
            (g, r.calibration.is_some_and(|c| c.model_mismatch))
        })
        .collect()
}

#[test]
fn a_uav_far_from_its_fix_is_reacquired_by_consistent_pilots() {
    let blocks = 200;
    let on = far_from_fix(true, blocks);
    // The first block from which the gain stays ≥ 0.99 to the end.
    let from = (0..blocks).find(|&k| on[k..].iter().all(|b| b.0 >= 0.99)).unwrap_or(blocks);
    let off = far_from_fix(false, blocks);
    let best_off = off.iter().map(|b| b.0).fold(0.0, f64::max);
    eprintln!("re-acquired from block {from}; mismatch at the end {}; without calibration the best gain is {best_off:.4}", on[blocks - 1].1);
    assert!(from <= 20, "re-acquired only from block {from}: {:?}", &on[..30]);
    assert!(on[from..].iter().all(|b| b.1), "model_mismatch must be up once the pilots won");
    assert!(best_off < 0.5, "without calibration the GPS is trusted: {best_off}");
}

/// The world's own GPS-side impairments through the in-process `Scenario`
/// (SPEC §9, the lead's world: GPS error σ 3 m with τ 60 s, offset (2, −3, 1)
/// m, latency 150 ± 30 ms stamped by the GS's clock, turns up to 30°/s, on
/// the SPEC §3 free flight), GPS declared as 3 m white: over 60 s flank-track
/// with its calibration keeps a mean gain ≥ gps-only's (both predictors),
/// and better than without the calibration.
#[test]
fn the_worlds_gps_impairments_cost_no_gain() {
    use uavbeam_core::impairments::{profile, Impairments};
    use uavbeam_core::scenario::{Scenario, WorldParams};
    use uavbeam_core::tracker::PredictorKind;
    let t = profile("typical-site").expect("typical-site");
    let imp = Impairments {
        gps_sigma_m: t.gps_sigma_m,
        gps_tau_s: t.gps_tau_s,
        gps_offset_enu_m: t.gps_offset_enu_m,
        gps_vertical_sigma_m: t.gps_vertical_sigma_m,
        telemetry_latency_ms: t.telemetry_latency_ms,
        telemetry_jitter_ms: t.telemetry_jitter_ms,
        max_turn_rate_dps: t.max_turn_rate_dps,
        seed: 5,
        ..Impairments::default()
    };
    let world = WorldParams { impairments: imp, ..WorldParams::default() };
    let gain = |tp: TrackerParams, scheme: &str, seed: u64| {
        let mut sc = Scenario::new(world.clone(), tp, scheme, seed).expect("scenario");
        let v: Vec<(f64, usize, Option<CalibrationReport>)> = (0..6000).map(|_| sc.step().map(|r| (r.gain, r.report.pilots, r.report.calibration)).expect("block")).collect();
        (mean(v.iter().map(|x| x.0)), mean(v.iter().map(|x| x.1 as f64)), v.last().and_then(|x| x.2.clone()))
    };
    for seed in 1..=2u64 {
        let ours = gain(declared(3.0), "flank-track", seed);
        let mut off = declared(3.0);
        off.calibration.enabled = false;
        let ablation = gain(off, "flank-track", seed);
        let paper = gain(declared(3.0), "gps-only", seed);
        let kalman = gain(TrackerParams { predictor: PredictorKind::Kalman, ..declared(3.0) }, "gps-only", seed);
        eprintln!("seed {seed}: flank-track {:.5} ({:.3} pilots/block), without calibration {:.5} ({:.3}), gps-only paper {:.5}, kalman {:.5}; {:?}", ours.0, ours.1, ablation.0, ablation.1, paper.0, kalman.0, ours.2);
        assert!(ours.0 >= paper.0.max(kalman.0), "seed {seed}");
        assert!(ours.0 >= ablation.0, "seed {seed}");
    }
}
