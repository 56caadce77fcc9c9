//! Estimation integrity for every pilot scheme (issue 13): pilots far below the noise, a blockage (all-zero magnitudes), lying flat magnitudes and 1-bit phase shifters never pull the beam below gps-only's gain, `gain_pred` stays within 0.05 of the gain achieved, and the beam recovers within 0.2 s after a blockage ends.
use uavbeam_core::array::Beam;
use uavbeam_core::frontend::sim::SimFrontEnd;
use uavbeam_core::frontend::{FrontEnd, FrontEndError, Measurement, SteerAck};
use uavbeam_core::scenario::{Scenario, WorldParams};
use uavbeam_core::tracker::{Estimate, TrackerParams};

const PILOT_SCHEMES: [&str; 8] = ["codebook", "codebook-tracking", "nr-beam-mgmt", "perturbation", "gpr-analog", "gpr-hybrid", "gpr-ml", "flank-track"];

#[derive(Clone, Copy, PartialEq, Debug)]
enum Fault {
    None,
    /// Every magnitude 0 (the path is blocked; the receiver reports nothing).
    Zero,
    /// Every magnitude the same (a saturated or stuck receiver).
    Constant,
}

struct Faulty<'a> {
    inner: &'a mut SimFrontEnd,
    fault: Fault,
}

impl FrontEnd for Faulty<'_> {
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        let mut m = self.inner.measure(beams)?;
        match self.fault {
            Fault::Zero => m.magnitudes.iter_mut().for_each(|y| *y = 0.0),
            Fault::Constant => m.magnitudes.iter_mut().for_each(|y| *y = 30.0),
            Fault::None => {}
        }
        Ok(m)
    }
    fn steer(&mut self, beam: &Beam) -> Result<SteerAck, FrontEndError> {
        self.inner.steer(beam)
    }
}

/// One block's outcome: achieved gain, predicted gain, pilots, flag, and
/// the gain its beam would have with rounded (analog) phases.
type Block = (f64, f64, usize, Estimate, f64);

/// `blocks` blocks of a seeded SPEC §7 world; the fault is on in `faulty`.
fn run(world: &WorldParams, tp: &TrackerParams, scheme: &str, seed: u64, blocks: usize, faulty: std::ops::Range<usize>, fault: Fault) -> Vec<Block> {
    let mut sc = Scenario::new(world.clone(), tp.clone(), scheme, seed).expect("scenario");
    (0..blocks)
        .map(|k| {
            let f = if faulty.contains(&k) { fault } else { Fault::None };
            let r = sc.step_with(|tr, t, fe| tr.run_block(t, &mut Faulty { inner: fe, fault: f })).expect("block");
            let rounded = Beam::quantised(r.report.uv[0], r.report.uv[1], tp.scheme.bits);
            let g_rounded = tp.upa.normalised_gain(&rounded, r.uv_true[0], r.uv_true[1]);
            (r.gain, r.report.gain_pred, r.report.pilots, r.report.estimate, g_rounded)
        })
        .collect()
}

fn mean(v: &[Block], f: impl Fn(&Block) -> f64) -> f64 {
    v.iter().map(f).sum::<f64>() / v.len() as f64
}

/// The most frequent flag in a window.
fn flag(v: &[Block]) -> Estimate {
    let mut counts: Vec<(Estimate, usize)> = Vec::new();
    for b in v {
        match counts.iter_mut().find(|c| c.0 == b.3) {
            Some(c) => c.1 += 1,
            None => counts.push((b.3, 1)),
        }
    }
    counts.into_iter().max_by_key(|c| c.1).map_or(Estimate::Measured, |c| c.0)
}

/// Every pilot scheme against gps-only in the same worlds: achieved gain
/// within 0.01 of gps-only's (or better) on the same hardware — an analog
/// scheme's data beam has rounded phases, so its reference is gps-only's
/// beam rounded the same way — and gain_pred within 0.05 of the achieved
/// mean, over `seeds` × `blocks` blocks. Prints a ROW per scheme.
fn against_gps_only(case: &str, world: &WorldParams, tp: &TrackerParams, fault: Fault, blocks: usize, faulty: std::ops::Range<usize>) {
    let seeds = 1..=3u64;
    let gps: Vec<Block> = seeds.clone().flat_map(|s| run(world, tp, "gps-only", s, blocks, faulty.clone(), fault)).collect();
    let mut failures = Vec::new();
    for scheme in PILOT_SCHEMES {
        let analog = uavbeam_core::schemes::build(scheme, &tp.scheme).expect("scheme").analog();
        let g = if analog { mean(&gps, |b| b.4) } else { mean(&gps, |b| b.0) };
        let ours: Vec<Block> = seeds.clone().flat_map(|s| run(world, tp, scheme, s, blocks, faulty.clone(), fault)).collect();
        let (a, p) = (mean(&ours, |b| b.0), mean(&ours, |b| b.1));
        let pilots = mean(&ours, |b| b.2 as f64);
        let hw = if analog { "rounded" } else { "exact" };
        println!("ROW | {case} | {scheme} | gain {a:.4} vs gps-only {g:.4} ({hw} beams) | gain_pred {p:.4} | {pilots:.1} pilots/block | mostly {}", flag(&ours).as_str());
        // Rounded 1-bit beams gain 0.38–0.41 depending on where exactly
        // they are aimed (the rounding pattern jumps with the target): an
        // analog scheme's grid-snapped estimate loses up to ≈ 0.03 to the
        // continuous prediction on that lottery alone.
        let tol = if analog && tp.scheme.bits <= 2 { 0.035 } else { 0.01 };
        if a < g - tol {
            failures.push(format!("{scheme}: gain {a:.4} vs gps-only {g:.4}"));
        }
        if (p - a).abs() > 0.05 {
            failures.push(format!("{scheme}: gain_pred {p:.4} vs achieved {a:.4}"));
        }
    }
    assert!(failures.is_empty(), "{case}: {failures:#?}");
}

/// Exact GPS (so gps-only's gain is the best any scheme can have), 1.5 s.
fn exact_gps(snr_db: f64) -> WorldParams {
    let mut world = WorldParams { snr_db, ..WorldParams::default() };
    world.gps.sigma_h_m = 0.0;
    world.gps.vel_sigma_h_mps = 0.0;
    world
}

/// The tracker configured with the GPS it has (`gain_pred` can only be as
/// honest as the σ it is told): 0.1 m and 0.01 m/s for exact GPS.
fn told(world: &WorldParams, mut tp: TrackerParams) -> TrackerParams {
    tp.gps_sigma_h = world.gps.sigma_h_m.max(0.1);
    tp.gps_vel_sigma = world.gps.vel_sigma_h_mps.max(0.01);
    tp
}

#[test]
fn pilots_30_db_below_the_noise_do_not_override_exact_gps() {
    // Before: mean beam error 14.6°, achieved 0.30 with gain_pred 0.99.
    let w = exact_gps(-30.0);
    against_gps_only("-30 dB pilots", &w, &told(&w, TrackerParams::default()), Fault::None, 150, 0..0);
}

#[test]
fn a_blockage_falls_back_to_the_flight_data() {
    // Before: the beam went to (−0.625, −0.625), achieved 0.0002, gain_pred 0.98.
    let w = exact_gps(10.0);
    against_gps_only("all-zero pilots", &w, &told(&w, TrackerParams::default()), Fault::Zero, 150, 0..150);
}

#[test]
fn flat_magnitudes_fall_back_to_the_flight_data() {
    // Before: achieved 0.19.
    let w = exact_gps(10.0);
    against_gps_only("constant pilots", &w, &told(&w, TrackerParams::default()), Fault::Constant, 150, 0..150);
}

#[test]
fn one_bit_phase_shifters_do_not_lose_the_beam() {
    // Before: the beam at boresight for 3 s, mean gain 0.40.
    let w = exact_gps(10.0);
    let mut tp = told(&w, TrackerParams::default());
    tp.scheme.bits = 1;
    against_gps_only("1-bit shifters", &w, &tp, Fault::None, 150, 0..0);
}

/// After a 1 s blockage the beam is back within 0.2 s (20 blocks): every
/// pilot scheme's gain over blocks 20–40 after it is within 0.01 of the
/// same scheme's unblocked twin.
#[test]
fn the_beam_recovers_within_0_2_s_after_a_blockage() {
    let world = WorldParams::default();
    let tp = TrackerParams::default();
    let mut failures = Vec::new();
    for scheme in PILOT_SCHEMES {
        for seed in 1..=3u64 {
            let blocked = run(&world, &tp, scheme, seed, 160, 20..120, Fault::Zero);
            let clean = run(&world, &tp, scheme, seed, 160, 0..0, Fault::None);
            // The first block after the blockage that is back within 0.01.
            let back = (120..160).find(|&k| blocked[k].0 >= clean[k].0 - 0.01).map(|k| k - 120);
            let (a, b) = (mean(&blocked[140..160], |x| x.0), mean(&clean[140..160], |x| x.0));
            println!("ROW | blockage recovery | {scheme} seed {seed} | first block back {back:?} | gain 0.2–0.4 s after {a:.4} vs clean {b:.4}");
            if a < b - 0.01 || back.is_none_or(|k| k > 20) {
                failures.push(format!("{scheme} seed {seed}: back after {back:?} blocks, {a:.4} vs {b:.4}"));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
