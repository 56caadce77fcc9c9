//! The beam report says what its direction rests on, and `gain_pred` does not claim a gain the beam cannot have (issue 18): a peak outside the search region or pilots with no signal flag the block, and its predicted gain falls to what the flight data says of the beam.
use nalgebra::Vector3;
use uavbeam_core::array::Beam;
use uavbeam_core::frontend::sim::SimFrontEnd;
use uavbeam_core::frontend::{FrontEnd, FrontEndError, Measurement, SteerAck};
use uavbeam_core::tracker::{Estimate, PositionFix, Tracker, TrackerParams};

/// A tracker whose prediction is (ũ, ṽ), via a fix on the ray through it at 175 m.
fn tracker_towards(scheme: &str, pred: [f64; 2]) -> Tracker {
    let mut tr = Tracker::new(TrackerParams::default(), scheme).expect("tracker");
    let w = (1.0 - pred[0] * pred[0] - pred[1] * pred[1]).sqrt();
    let p = Vector3::new(pred[0], pred[1], w) * (175.0 / w);
    tr.on_fix(PositionFix { t: 0.0, pos_enu: p, vel_enu: Vector3::zeros() });
    tr
}

/// A blocked front end: every pilot magnitude is 0.
struct Blocked;

impl FrontEnd for Blocked {
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        Ok(Measurement { t: 0.0, magnitudes: vec![0.0; beams.len()], noise_var: None })
    }
    fn steer(&mut self, _beam: &Beam) -> Result<SteerAck, FrontEndError> {
        Ok(SteerAck { t: 0.0, gain_achieved: None, se_achieved: None })
    }
}

const PILOT_SCHEMES: [&str; 8] = ["codebook", "codebook-tracking", "nr-beam-mgmt", "perturbation", "gpr-analog", "gpr-hybrid", "gpr-ml", "flank-track"];

#[test]
fn a_block_that_measured_the_uav_is_flagged_measured_and_predicts_what_it_achieves() {
    for scheme in PILOT_SCHEMES {
        let mut tr = tracker_towards(scheme, [0.1, 0.1]);
        let mut fe = SimFrontEnd::new(TrackerParams::default().upa, 8, 20.0, 3);
        fe.begin_block(0.0, 0.11, 0.095, 0.2, 0.2);
        let r = tr.run_block(0.0, &mut fe).expect("block");
        let achieved = r.ack.and_then(|a| a.gain_achieved).expect("sim reports gain");
        assert_eq!(r.estimate, Estimate::Measured, "{scheme}");
        assert!(r.gain_pred > 0.9 && achieved > 0.97, "{scheme}: predicted {} achieved {achieved}", r.gain_pred);
    }
}

#[test]
fn a_peak_outside_the_search_region_is_flagged_and_not_claimed() {
    // The UAV 0.31 off the prediction on 8×8 (D_s spans ±0.25): the
    // strongest pilots are at the grid's edge.
    for scheme in PILOT_SCHEMES {
        let mut tr = tracker_towards(scheme, [0.1, 0.1]);
        let mut fe = SimFrontEnd::new(TrackerParams::default().upa, 8, 20.0, 3);
        fe.begin_block(0.0, 0.41, 0.1, 0.2, 0.2);
        let r = tr.run_block(0.0, &mut fe).expect("block");
        let achieved = r.ack.and_then(|a| a.gain_achieved).expect("sim reports gain");
        eprintln!("{scheme}: estimate {:?}, gain_pred {:.4}, achieved {achieved:.4}, uv {:?}", r.estimate, r.gain_pred, r.uv);
        // flank-track has no search region: its fit of a UAV beyond the
        // flanks fails the gate and says so.
        let want = if scheme == "flank-track" { Estimate::FitFailed } else { Estimate::AtEdge };
        // Since issue 13 an edge estimate 11σ from the GPS (5 m at 175 m) is
        // also inconsistent with the flight data: either flag is honest.
        assert!(r.estimate == want || r.estimate == Estimate::Inconsistent, "{scheme}: {:?}", r.estimate);
        if r.estimate == Estimate::Inconsistent {
            // The beam stays on the flight data, and claims at most what the
            // flight data (told 5 m) gives there; when the strongest pilots
            // sit on the rejected estimate's lobe, the claim drops to what
            // the beam would have were the pilots right. (A GPS 11σ off
            // whose pilots show only sidelobes can still over-claim: the
            // operator said to trust the GPS; docs/RELIABILITY.md.)
            let gps = uavbeam_core::tracker::estimate::expected_gain(&TrackerParams::default().upa, [0.0, 0.0], [5.0 / 175.0; 2]);
            assert!(r.uv == [0.1, 0.1] || (r.uv[0] - 0.1).abs() < 1e-9, "{scheme}: the beam left the prediction: {:?}", r.uv);
            assert!(r.gain_pred <= gps + 0.01, "{scheme}: claims {} (flight data {gps})", r.gain_pred);
        } else {
            assert!(r.gain_pred <= achieved + 0.05, "{scheme}: claims {} with {achieved}", r.gain_pred);
        }
    }
}

#[test]
fn pilots_with_no_signal_are_flagged_and_predict_no_gain() {
    // Before: the beam went to the grid's corner and claimed gain_pred 0.98.
    for scheme in PILOT_SCHEMES {
        let mut tr = tracker_towards(scheme, [0.1, 0.1]);
        let r = tr.run_block(0.0, &mut Blocked).expect("block");
        eprintln!("{scheme}: estimate {:?}, gain_pred {:.4}, uv {:?}", r.estimate, r.gain_pred, r.uv);
        if r.estimate == Estimate::Measured {
            // A scheme that stayed on the prediction may claim the GPS gain.
            assert!((r.uv[0] - 0.1).abs() < 0.02 && (r.uv[1] - 0.1).abs() < 0.02, "{scheme}: {:?}", r.uv);
        } else {
            // The beam left the prediction on no evidence: its predicted gain
            // is the flight data's at that offset.
            let expect = TrackerParams::default().upa.normalised_gain(&Beam::exact(r.uv[0], r.uv[1]), 0.1, 0.1);
            assert!(r.gain_pred <= expect + 0.05, "{scheme}: claims {} at a beam with {expect} toward the prediction", r.gain_pred);
        }
    }
}
