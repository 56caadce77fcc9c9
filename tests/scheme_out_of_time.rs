//! Every scheme against a front end that runs out of slot time after n measurement rounds: later rounds end the measuring (best estimate so far), a first round out of time is a prediction block, never a failed block.
use nalgebra::Vector3;
use uavbeam_core::array::{Beam, Upa};
use uavbeam_core::frontend::sim::SimFrontEnd;
use uavbeam_core::frontend::{FrontEnd, FrontEndError, Measurement, SteerAck};
use uavbeam_core::schemes;
use uavbeam_core::tracker::{Estimate, PositionFix, Tracker, TrackerParams};

/// The simulator, answering `rounds` measurement calls per block and then
/// `OutOfTime` (as the station's slot front end does before sending), with
/// the beams of every answered call recorded.
struct Slotted {
    sim: SimFrontEnd,
    rounds: usize,
    calls: usize,
    refused: usize,
    measured: Vec<(Beam, f64)>,
}

impl FrontEnd for Slotted {
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        if self.calls >= self.rounds {
            self.refused += 1;
            return Err(FrontEndError::OutOfTime);
        }
        self.calls += 1;
        let m = self.sim.measure(beams)?;
        self.measured.extend(beams.iter().copied().zip(m.magnitudes.iter().copied()));
        Ok(m)
    }
    fn steer(&mut self, beam: &Beam) -> Result<SteerAck, FrontEndError> {
        self.sim.steer(beam)
    }
}

const BLOCKS: usize = 25;

/// One block: its report, the (beam, magnitude) pairs measured, the rounds
/// refused as out of time and the data beam's achieved gain.
type Block = (uavbeam_core::tracker::BlockReport, Vec<(Beam, f64)>, usize, f64);

/// A straight, level pass at 175 m (GPS 4 m off, fixes every 5 blocks).
fn pass(scheme: &str, rounds: usize) -> Vec<Block> {
    let mut tracker = Tracker::new(TrackerParams::default(), scheme).unwrap();
    let mut fe = Slotted { sim: SimFrontEnd::new(Upa::default(), 8, 10.0, 77), rounds, calls: 0, refused: 0, measured: Vec::new() };
    let mut out = Vec::new();
    for k in 0..BLOCKS {
        let t = k as f64 * 0.01;
        let p = Vector3::new(40.0 + 30.0 * t, 70.0 - 10.0 * t, 175.0);
        if k % 5 == 0 {
            tracker.on_fix(PositionFix { t, pos_enu: p + Vector3::new(3.0, -2.6, 0.0), vel_enu: Vector3::new(30.0, -10.0, 0.0) });
        }
        let r = p.norm();
        fe.sim.begin_block(t, p.x / r, p.y / r, 0.4, 0.4);
        (fe.calls, fe.refused) = (0, 0);
        fe.measured.clear();
        let rep = tracker.run_block(t, &mut fe).unwrap_or_else(|e| panic!("{scheme}, {rounds} rounds, block {k}: {e}"));
        let g = fe.sim.evaluate(&rep.data_beam).map_or(f64::NAN, |(g, _)| g);
        out.push((rep, fe.measured.clone(), fe.refused, g));
    }
    out
}

#[test]
fn a_later_round_out_of_time_keeps_the_best_estimate_so_far() {
    let max_iterations = TrackerParams::default().scheme.max_iterations;
    let mut cut = Vec::new();
    for name in schemes::names() {
        for rounds in 0..=4 {
            let blocks = pass(name, rounds);
            let mut gains = Vec::new();
            for (k, (r, measured, refused, g)) in blocks.iter().enumerate() {
                let ctx = format!("{name}, {rounds} rounds, block {k}");
                assert!(r.uv.iter().all(|x| x.is_finite()) && g.is_finite(), "{ctx}: {:?}", r.uv);
                assert!(r.rounds <= rounds, "{ctx}: {} rounds measured", r.rounds);
                assert!(r.iterations <= max_iterations.max(r.rounds) + 20, "{ctx}: {} iterations", r.iterations);
                if r.rounds == 0 && *refused > 0 {
                    // Not even one round: the tracker's prediction block.
                    assert_eq!(r.estimate, Estimate::OutOfTime, "{ctx}");
                    assert_eq!(r.uv, r.pred_uv, "{ctx}");
                    continue;
                }
                // A round measured and a later one out of time: the block
                // is a measured one, not a prediction.
                assert_ne!(r.estimate, Estimate::OutOfTime, "{ctx}: {} rounds measured, then out of time", r.rounds);
                if *refused > 0 {
                    cut.push(name);
                    match name {
                        // The ascent stops at its last measured iterate
                        // (the strongest grid beam when none was measured).
                        "gpr-hybrid" if r.rounds >= 2 => {
                            let last = measured.last().unwrap().0;
                            assert!((r.uv[0] - last.u).abs() < 1e-12 && (r.uv[1] - last.v).abs() < 1e-12, "{ctx}: {:?} vs {last:?}", r.uv);
                        }
                        // The beam is a point the scheme measured.
                        "perturbation" => {
                            assert!(measured.iter().any(|(b, _)| (b.u - r.uv[0]).abs() < 1e-9 && (b.v - r.uv[1]).abs() < 1e-9) || r.rejection.is_some(), "{ctx}");
                        }
                        _ => {}
                    }
                }
                gains.push(*g);
            }
            if rounds >= 1 && name != "gps-only" {
                let mean = gains.iter().sum::<f64>() / gains.len().max(1) as f64;
                assert!(mean > 0.9, "{name}, {rounds} rounds: mean gain {mean:.4} over {} measured blocks", gains.len());
            }
        }
    }
    // The multi-round schemes were really cut short.
    for name in ["gpr-hybrid", "gpr-ml", "perturbation", "nr-beam-mgmt"] {
        assert!(cut.contains(&name), "{name} never ran out of time after a first round");
    }
}
