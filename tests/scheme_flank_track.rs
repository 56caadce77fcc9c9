//! `flank-track` (issue 12): its choice of beams and budget on cases with known answers, its accuracy against the CRB of the beams it chose, and the integrity cases (no signal, pilots far below the noise, lying magnitudes) against gps-only. Every random case is seeded.
use uavbeam_core::array::{Beam, Upa};
use uavbeam_core::frontend::sim::SimFrontEnd;
use uavbeam_core::frontend::{CountingFrontEnd, FrontEnd, FrontEndError, Measurement, SteerAck};
use uavbeam_core::scenario::{Scenario, WorldParams};
use uavbeam_core::schemes::flank_track::design::{flank_offset, Design};
use uavbeam_core::schemes::flank_track::FlankTrack;
use uavbeam_core::schemes::{BlockContext, FlightPrior, Scheme, SchemeParams};
use uavbeam_core::tracker::TrackerParams;
use uavbeam_tools::experiments::runners::run_one_block;
use uavbeam_tools::experiments::setup::{Sensing, Variant};
use uavbeam_tools::experiments::Options;

fn prior(uv: [f64; 2], std: f64, rate: [f64; 2]) -> FlightPrior {
    FlightPrior {
        fix_t: 0.0,
        uv,
        std: [std, std],
        rate,
        rate_std: [0.0, 0.0],
        wander_std: [0.0, 0.0],
        wander_tau_s: 0.2,
        range_m: 200.0,
    }
}

/// An exact flight prior (no position, velocity or wander uncertainty) is
/// worth no pilot, in the first block or any later one, and the beam moves
/// with the flight rate.
#[test]
fn an_exact_prior_spends_no_pilot() {
    let params = SchemeParams::default();
    let upa = Upa::default();
    let mut s = FlankTrack::default();
    let mut sim = SimFrontEnd::new(upa, 8, 10.0, 1);
    let rate = [0.05, -0.02];
    for k in 0..30u64 {
        let t = k as f64 * 0.01;
        let uv = [0.1 + rate[0] * t, 0.2 + rate[1] * t];
        sim.begin_block(t, uv[0], uv[1], 0.2, 0.2);
        let ctx = BlockContext { flight: Some(prior([0.1 + rate[0] * t, 0.2 + rate[1] * t], 0.0, rate)), ..BlockContext::new(k + 1, t, uv, upa, &params, 1.0) };
        let mut fe = CountingFrontEnd::new(&mut sim);
        let out = s.estimate(&ctx, &mut fe).expect("block");
        assert_eq!(fe.pilots, 0, "block {k}");
        assert!((out.uv[0] - uv[0]).abs() < 1e-12 && (out.uv[1] - uv[1]).abs() < 1e-12, "block {k}: {:?} vs {uv:?}", out.uv);
    }
}

/// A GPS prior well inside the main lobe (8×8, 5 m at 200 m) buys one
/// cross of four flank pilots; on 32×32 the same prior is wider than the
/// flanks can straddle, and the first block measures a grid covering ±3σ
/// spaced by the flank offset instead.
#[test]
fn the_first_block_measures_a_cross_or_a_grid_by_the_beamwidth() {
    let params = SchemeParams::default();
    for (n, want) in [(8usize, Design::Cross { repeats: 1 }), (32, Design::Grid { half: [2, 2] })] {
        let upa = Upa::new(n, n);
        let mut s = FlankTrack::default();
        let mut sim = SimFrontEnd::new(upa, 8, 10.0, 2);
        let truth = [0.21, 0.18];
        sim.begin_block(0.0, truth[0], truth[1], 0.2, 0.2);
        let ctx = BlockContext { flight: Some(prior([0.2, 0.2], 0.025, [0.0, 0.0])), ..BlockContext::new(1, 0.0, [0.2, 0.2], upa, &params, 1.0) };
        let mut fe = CountingFrontEnd::new(&mut sim);
        let out = s.estimate(&ctx, &mut fe).expect("block");
        let last = s.last.expect("last block");
        assert_eq!(last.design, want, "{n}x{n}");
        assert_eq!(fe.pilots, want.pilots(), "{n}x{n}");
        assert_eq!(fe.batches, 1, "{n}x{n}: one round");
        assert!(last.fused, "{n}x{n}");
        // The fit lands within a small fraction of the beamwidth.
        let err = (out.uv[0] - truth[0]).hypot(out.uv[1] - truth[1]);
        assert!(err < 0.05 * flank_offset(n), "{n}x{n}: error {err}");
    }
}

/// The first block's estimate is efficient: over seeded trials its MSE is
/// the CRB of the four beams it actually measured (the GPS prior adds
/// ≈ 0.3 % of information on 8×8 at 10 dB: negligible).
#[test]
fn the_first_block_reaches_the_crb_of_its_beams() {
    let opts = Options { trials: 400, ..Options::default() };
    let sensing = Sensing { sigma_g: 5.0, sigma_g_ins: 5.0, sigma_i_deg: 0.05, snr_db: 10.0 };
    let v = Variant::plain("flank-track");
    let (mut mse, mut crb) = ([0.0; 2], [0.0; 2]);
    let n = opts.trials;
    for i in 0..n {
        let b = run_one_block(&sensing, &opts, &v, 1000 + i as u64).expect("block");
        assert_eq!(b.block.pilots, 4, "trial {i}");
        let c = b.crb.expect("crb of the beams measured");
        for a in 0..2 {
            mse[a] += b.err[a] * b.err[a] / n as f64;
            crb[a] += c[a] / n as f64;
        }
    }
    for a in 0..2 {
        let ratio = mse[a] / crb[a];
        eprintln!("axis {a}: MSE {:.3e}, CRB {:.3e}, ratio {ratio:.3}", mse[a], crb[a]);
        // 400 trials: the MSE's own relative σ is √(2/400) ≈ 7 %.
        assert!(ratio > 0.8 && ratio < 1.25, "axis {a}: MSE {:.3e} vs CRB {:.3e} (×{ratio:.3})", mse[a], crb[a]);
    }
}

/// Front ends that lie or see nothing, for a few blocks of a scenario.
#[derive(Clone, Copy, PartialEq, Debug)]
enum Fault {
    Zero,
    Constant,
}

struct Faulty<'a> {
    inner: &'a mut SimFrontEnd,
    fault: Option<Fault>,
}

impl FrontEnd for Faulty<'_> {
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        let mut m = self.inner.measure(beams)?;
        match self.fault {
            Some(Fault::Zero) => m.magnitudes.iter_mut().for_each(|y| *y = 0.0),
            Some(Fault::Constant) => m.magnitudes.iter_mut().for_each(|y| *y = 30.0),
            None => {}
        }
        Ok(m)
    }
    fn steer(&mut self, beam: &Beam) -> Result<SteerAck, FrontEndError> {
        self.inner.steer(beam)
    }
}

/// Run `blocks` blocks of one seeded world with `scheme`, faulting the
/// front end in blocks `faulty`; per block: (gain, pilots, design).
fn run(world: &WorldParams, tp: &TrackerParams, scheme: &str, seed: u64, blocks: usize, faulty: std::ops::Range<usize>, fault: Fault) -> Vec<(f64, usize)> {
    let mut sc = Scenario::new(world.clone(), tp.clone(), scheme, seed).expect("scenario");
    (0..blocks)
        .map(|k| {
            let f = faulty.contains(&k).then_some(fault);
            let r = sc.step_with(|tr, t, fe| tr.run_block(t, &mut Faulty { inner: fe, fault: f })).expect("block");
            (r.gain, r.report.pilots)
        })
        .collect()
}

fn mean(x: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = x.collect();
    v.iter().sum::<f64>() / v.len() as f64
}

/// Blocked or lying pilots never make the beam worse than gps-only's by
/// more than 0.01 of gain, in the blocks they last and after; retries into
/// a blockage cost air time in proportion to the loss they could recover,
/// and the track is re-acquired after it.
#[test]
fn faulty_pilots_are_never_worse_than_gps_only() {
    let tp32 = TrackerParams { upa: Upa::new(32, 32), ..TrackerParams::default() };
    for (tp, name) in [(TrackerParams::default(), "8x8"), (tp32, "32x32")] {
        for fault in [Fault::Zero, Fault::Constant] {
            for seed in 1..=6u64 {
                let world = WorldParams::default();
                // From the second block: the fault hits the blocks that measure.
                let (blocks, faulty) = (80, 1..50);
                let ours = run(&world, &tp, "flank-track", seed, blocks, faulty.clone(), fault);
                let gps = run(&world, &tp, "gps-only", seed, blocks, faulty.clone(), fault);
                let window = |v: &[(f64, usize)], r: std::ops::Range<usize>| mean(v[r].iter().map(|x| x.0));
                for r in [faulty.clone(), 50..80] {
                    let (a, b) = (window(&ours, r.clone()), window(&gps, r.clone()));
                    assert!(a >= b - 0.01, "{name} {fault:?} seed {seed} blocks {r:?}: flank-track {a:.4} vs gps-only {b:.4}");
                }
                let spent: usize = ours[faulty.clone()].iter().map(|x| x.1).sum();
                eprintln!(
                    "{name} {fault:?} seed {seed}: during {:.4} vs {:.4}, after {:.4} vs {:.4}; {spent} pilots in the fault",
                    window(&ours, faulty.clone()),
                    window(&gps, faulty.clone()),
                    window(&ours, 50..80),
                    window(&gps, 50..80)
                );
                if fault == Fault::Zero {
                    // Retries cost air time in proportion to what the flight
                    // data alone loses: little on 8×8 (≈ 1 % of gain),
                    // a few % on 32×32 (≈ 20 %).
                    let overhead = spent as f64 * (125e-6 / 14.0) / 0.010 / faulty.len() as f64;
                    let cap = if name == "8x8" { 0.005 } else { 0.03 };
                    assert!(overhead <= cap, "{name} seed {seed}: {spent} pilots into a blockage (overhead {overhead:.4})");
                    // Re-acquired: the last 20 blocks are back at full gain.
                    let after = window(&ours, 60..80);
                    assert!(after > 0.999, "{name} seed {seed}: gain {after:.5} after the blockage");
                }
            }
        }
    }
}

/// Pilots 30 dB below the noise (per element) carry no usable information:
/// with exact GPS the beam stays with the flight data, within 0.01 of
/// gps-only's gain, instead of chasing the noise, and few pilots are spent.
#[test]
fn pilots_far_below_the_noise_do_not_mislead() {
    let mut world = WorldParams { snr_db: -30.0, ..WorldParams::default() };
    world.gps.sigma_h_m = 0.0;
    world.gps.vel_sigma_h_mps = 0.0;
    let tp = TrackerParams { nominal_snr_db: -30.0, ..TrackerParams::default() };
    for seed in 1..=6u64 {
        let ours = run(&world, &tp, "flank-track", seed, 60, 0..0, Fault::Zero);
        let gps = run(&world, &tp, "gps-only", seed, 60, 0..0, Fault::Zero);
        let (a, b) = (mean(ours.iter().map(|x| x.0)), mean(gps.iter().map(|x| x.0)));
        let spent: usize = ours.iter().map(|x| x.1).sum();
        eprintln!("seed {seed}: flank-track {a:.5} ({spent} pilots in 60 blocks) vs gps-only {b:.5}");
        assert!(a >= b - 0.01, "seed {seed}: flank-track {a:.4} vs gps-only {b:.4}");
        // Undetectable pilots are not worth air time: a probing cross now
        // and then, not the budget's low-SNR maximum every block.
        assert!(spent <= 16, "seed {seed}: {spent} pilots at −30 dB");
    }
}

/// A strong signal far from where the flight data puts the UAV (0.31 off
/// on 8×8, beyond the first null, 54 m at 175 m). With the GPS said to be
/// good to 5 m that is 11σ: without the calibration (issue 13's behaviour,
/// `calibration.enabled = false`) the pilots contradict the flight data, so
/// the tracker flags the blocks and keeps the beam on the prediction. Told
/// that the GPS may be 25 m off, the same signal is within 2.2σ: a grid
/// sweeps both and locks on. With the calibration (issue 26, the default)
/// the consistent pilots win over the GPS at 5 m too: its model check finds
/// the declared σ far too small.
#[test]
fn a_uav_far_from_its_fix_is_reacquired_only_when_the_gps_allows_it() {
    use nalgebra::Vector3;
    use uavbeam_core::tracker::{Estimate, PositionFix, Tracker};
    let run_with = |gps_sigma_h: f64, calibrated: bool| {
        let mut tp = TrackerParams { gps_sigma_h, ..TrackerParams::default() };
        tp.calibration.enabled = calibrated;
        let mut tr = Tracker::new(tp, "flank-track").expect("tracker");
        let pred = [0.1f64, 0.1];
        let w = (1.0 - pred[0] * pred[0] - pred[1] * pred[1]).sqrt();
        tr.on_fix(PositionFix { t: 0.0, pos_enu: Vector3::new(pred[0], pred[1], w) * (175.0 / w), vel_enu: Vector3::zeros() });
        let mut fe = SimFrontEnd::new(TrackerParams::default().upa, 8, 20.0, 3);
        let mut seen = Vec::new();
        for k in 0..4 {
            let t = k as f64 * 0.01;
            fe.begin_block(t, 0.41, 0.1, 0.2, 0.2);
            let r = tr.run_block(t, &mut fe).expect("block");
            let achieved = r.ack.and_then(|a| a.gain_achieved).expect("gain");
            eprintln!("σ {gps_sigma_h} m, block {k}: {:?}, {} pilots, gain_pred {:.4}, achieved {achieved:.4}", r.estimate, r.pilots, r.gain_pred);
            seen.push((r.estimate, r.pilots, achieved, r.gain_pred));
        }
        seen
    };
    let run = |gps_sigma_h: f64| run_with(gps_sigma_h, false);
    let trusted = run(5.0);
    assert!(trusted.iter().all(|b| !matches!(b.0, Estimate::Measured | Estimate::Carried)), "{trusted:?}");
    assert!(trusted.iter().any(|b| b.0 == Estimate::Inconsistent), "{trusted:?}");
    let loose = run(25.0);
    assert!(loose[0].1 > 4, "a prior this wide is swept by a grid: {loose:?}");
    assert!(loose.iter().skip(1).all(|b| b.2 > 0.99), "{loose:?}");
    assert!(loose.iter().any(|b| b.0 == Estimate::Measured), "{loose:?}");
    let calibrated = run_with(5.0, true);
    assert!(calibrated.iter().skip(1).all(|b| b.2 > 0.99), "{calibrated:?}");
    assert!(calibrated.iter().any(|b| b.0 == Estimate::Measured), "{calibrated:?}");
}
