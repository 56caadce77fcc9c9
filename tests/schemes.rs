//! Every scheme through the tracker against a fake front end: pilots are counted right (what the front end saw, and the SPEC §5 formula), and a failing or lying front end gives an error, never a panic, and never a poisoned tracker.
use nalgebra::Vector3;
use std::panic::{catch_unwind, AssertUnwindSafe};
use uavbeam_core::array::Upa;
use uavbeam_core::frontend::sim::SimFrontEnd;
use uavbeam_core::frontend::fake::{Fault, Recorder};
use uavbeam_core::schemes;
use uavbeam_core::tracker::{BlockReport, PositionFix, Tracker, TrackerError, TrackerParams};

/// The simulator, with independent pilot counting and an optional fault
/// injected into the n-th measurement call of the armed block.
type Fake = Recorder<SimFrontEnd>;

fn fake(snr_db: f64, seed: u64) -> Fake {
    Recorder::new(SimFrontEnd::new(Upa::default(), 8, snr_db, seed))
}

/// A straight, level pass at 175 m over the array; fixes every 5 blocks.
struct Pass {
    tracker: Tracker,
    fe: Fake,
    k: usize,
}

impl Pass {
    fn new(scheme: &str, snr_db: f64) -> Self {
        Pass { tracker: Tracker::new(TrackerParams::default(), scheme).unwrap(), fe: fake(snr_db, 77), k: 0 }
    }

    fn truth(&self, t: f64) -> Vector3<f64> {
        Vector3::new(40.0 + 30.0 * t, 70.0 - 10.0 * t, 175.0)
    }

    fn block(&mut self) -> Result<BlockReport, TrackerError> {
        let t = self.k as f64 * 0.01;
        let p = self.truth(t);
        if self.k.is_multiple_of(5) {
            // GPS with a fixed 4 m error, so every scheme has something to correct.
            let e = Vector3::new(3.0, -2.6, 0.0);
            self.tracker.on_fix(PositionFix { t, pos_enu: p + e, vel_enu: Vector3::new(30.0, -10.0, 0.0) });
        }
        self.k += 1;
        let r = p.norm();
        self.fe.begin_block(t, p.x / r, p.y / r, 0.4, 0.4);
        self.tracker.run_block(t, &mut self.fe)
    }
}

#[test]
fn every_scheme_counts_its_pilots() {
    for name in schemes::names() {
        let mut pass = Pass::new(name, 10.0);
        let mut total = 0;
        for k in 0..25 {
            let before = pass.fe.pilots();
            let r = pass.block().unwrap();
            let seen = pass.fe.pilots() - before;
            total += r.pilots;
            assert_eq!(r.pilots, seen, "{name} block {k}: report says {}, front end saw {seen}", r.pilots);
            let want = match name {
                "gps-only" => 0,
                "codebook" | "gpr-analog" => 289,
                "codebook-tracking" => {
                    if k == 0 {
                        289
                    } else {
                        25
                    }
                }
                // P1 (5 × 5 over ±B_s, at most 7 × 7 when widened) then P3
                // (3 × 3) on acquisition and recovery blocks, P3 alone otherwise.
                "nr-beam-mgmt" => {
                    let m = (2.0 * r.widen).round().min(3.0) as usize;
                    let p1 = (2 * m + 1) * (2 * m + 1);
                    if k == 0 {
                        assert_eq!(r.rounds, 2, "{name}: the first block acquires");
                    }
                    if r.rounds == 2 {
                        p1 + 9
                    } else {
                        9
                    }
                }
                // One pilot at the start, then 4 perturbed + 1 re-measured per iteration.
                "perturbation" => 1 + 5 * r.iterations,
                // G_s, then one measured iterate per ascent iteration.
                "gpr-hybrid" | "gpr-ml" => 289 + r.iterations,
                // None, 1…max crosses of four flank beams, or an
                // acquisition grid (2h_u+1)(2h_v+1).
                "flank-track" => {
                    let grid = (0..=8).any(|hu: usize| (0..=8).any(|hv: usize| (2 * hu + 1) * (2 * hv + 1) == r.pilots && r.pilots > 1));
                    if (r.pilots.is_multiple_of(4) && r.pilots <= 16) || grid {
                        r.pilots
                    } else {
                        usize::MAX
                    }
                }
                other => panic!("no pilot formula for new scheme {other}: add one"),
            };
            assert_eq!(r.pilots, want, "{name} block {k} ({} iterations)", r.iterations);
            if name.starts_with("gpr-") && name != "flank-track" {
                assert!(r.iterations >= 1, "{name} block {k}: the GP fit fell back");
            }
        }
        assert_eq!(pass.fe.pilots_total as usize, total, "{name}");
    }
}

#[test]
fn a_failing_or_lying_front_end_is_an_error_not_a_panic() {
    let mut failures = Vec::new();
    for name in schemes::names() {
        for fault in Fault::ALL {
            // Fault each of the first measurement calls of a block in turn
            // (the grid, the first iterates / probe batches), on a warm tracker.
            for call in [0usize, 1, 2, 3, 7] {
                let outcome = catch_unwind(AssertUnwindSafe(|| {
                    let mut pass = Pass::new(name, 10.0);
                    for _ in 0..3 {
                        pass.block().expect("clean blocks");
                    }
                    pass.fe.arm(call, fault);
                    let faulted = pass.block();
                    let fired = pass.fe.fired;
                    pass.fe.disarm();
                    // The tracker must stay usable after whatever happened.
                    let after: Vec<_> = (0..3).map(|_| pass.block()).collect();
                    (faulted, fired, after)
                }));
                let (faulted, fired, after) = match outcome {
                    Ok(x) => x,
                    Err(e) => {
                        let msg = e.downcast_ref::<String>().cloned().or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()));
                        failures.push(format!("{name} {fault:?} at call {call}: PANIC {msg:?}"));
                        continue;
                    }
                };
                match (&faulted, fired && fault.invalid()) {
                    (Ok(_), true) => failures.push(format!("{name} {fault:?} at call {call}: accepted invalid measurements")),
                    (Err(e), false) => failures.push(format!("{name} {fault:?} at call {call}: unexpected error {e}")),
                    (Err(TrackerError::FrontEnd(_)), true) => {}
                    (Err(e), true) => failures.push(format!("{name} {fault:?} at call {call}: wrong error {e}")),
                    (Ok(r), false) => {
                        let finite = r.uv.iter().chain(&r.pos_enu).all(|x| x.is_finite())
                            && r.data_beam.u.is_finite()
                            && r.data_beam.v.is_finite();
                        if !finite {
                            failures.push(format!("{name} {fault:?} at call {call}: non-finite output {:?} {:?}", r.uv, r.pos_enu));
                        }
                    }
                }
                for (i, a) in after.iter().enumerate() {
                    match a {
                        Ok(r) if r.uv.iter().chain(&r.pos_enu).all(|x| x.is_finite()) => {}
                        Ok(r) => failures.push(format!("{name} {fault:?} at call {call}: block +{i} after: non-finite {:?}", r.uv)),
                        Err(e) => failures.push(format!("{name} {fault:?} at call {call}: block +{i} after: {e}")),
                    }
                }
            }
        }
    }
    assert!(failures.is_empty(), "{} problems:\n{}", failures.len(), failures.join("\n"));
}

#[test]
fn no_fix_yet_is_an_error() {
    for name in schemes::names() {
        let mut tr = Tracker::new(TrackerParams::default(), name).unwrap();
        let mut fe = fake(10.0, 1);
        fe.begin_block(0.0, 0.1, 0.1, 0.0, 0.0);
        assert!(matches!(tr.run_block(0.0, &mut fe), Err(TrackerError::NoFix)), "{name}");
        assert_eq!(fe.pilots(), 0);
    }
    assert!(Tracker::new(TrackerParams::default(), "no-such-scheme").is_err());
}
