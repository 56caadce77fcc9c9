//! Position update (SPEC §5, paper (pos_est) corrected): it must invert the angle map for any mount, and every rejection reason must fire.
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavbeam_core::array::Beam;
use uavbeam_core::frames::{ArrayFrame, ArrayMount};
use uavbeam_core::frontend::{FrontEnd, FrontEndError, Measurement, SteerAck};
use uavbeam_core::tracker::position_update::{position_from_uv, update_position};
use uavbeam_core::tracker::{PositionFix, Rejection, Tracker, TrackerParams};

fn mounts() -> Vec<ArrayMount> {
    vec![
        ArrayMount::default(),
        ArrayMount { yaw_deg: 37.0, tilt_deg: 0.0 },
        ArrayMount { yaw_deg: 0.0, tilt_deg: 30.0 },
        ArrayMount { yaw_deg: -120.0, tilt_deg: 55.0 },
        ArrayMount::from_boresight(135.0, 40.0),
        ArrayMount::from_boresight(300.0, 15.0),
    ]
}

/// (u, v) of an ENU position from the mount's axes (SPEC §1: d rotated into
/// the array frame, u = d_x/‖d‖, v = d_y/‖d‖), written out here.
fn uv(mount: &ArrayMount, p: &Vector3<f64>) -> [f64; 2] {
    let r = mount.rot_array_to_enu();
    let (x, y) = (r.column(0), r.column(1));
    [p.dot(&x) / p.norm(), p.dot(&y) / p.norm()]
}

#[test]
fn position_update_inverts_the_angle_map() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    for m in mounts() {
        let frame = m.frame();
        // Its rotation really is a rotation (the expectation below relies on it).
        let r = m.rot_array_to_enu();
        assert!((r.transpose() * r - nalgebra::Matrix3::identity()).norm() < 1e-12);
        let bs = frame.boresight_enu();
        let mut done = 0;
        while done < 200 {
            let p = Vector3::new(rng.random_range(-400.0..400.0), rng.random_range(-400.0..400.0), rng.random_range(20.0..300.0));
            // In front of the array and ≥ 6° above the horizon.
            if p.dot(&bs) <= 0.05 * p.norm() || p.z / p.norm() < 6f64.to_radians().sin() {
                continue;
            }
            let a = uv(&m, &p);
            let b = frame.uv(&p).unwrap();
            assert!((a[0] - b.0).abs() < 1e-12 && (a[1] - b.1).abs() < 1e-12);
            let back = position_from_uv(a, &frame, p.z, 5f64.to_radians()).unwrap();
            assert!((back - p).norm() < 1e-8 * p.norm(), "mount {m:?}: {p} → {a:?} → {back}");
            let span = Some([[a[0] - 0.01, a[1] - 0.01], [a[0] + 0.01, a[1] + 0.01]]);
            assert_eq!(update_position(a, span, &frame, p.z, 5f64.to_radians()).unwrap(), back);
            done += 1;
        }
    }
}

#[test]
fn every_rejection_reason_fires() {
    let up = ArrayFrame::default();
    let el = 5f64.to_radians();
    // û² + v̂² ≥ 1.
    assert_eq!(position_from_uv([0.8, 0.7], &up, 100.0, el), Err(Rejection::NotPhysical));
    assert_eq!(position_from_uv([f64::NAN, 0.0], &up, 100.0, el), Err(Rejection::NotPhysical));
    // Real direction 2.6° above the horizon (boresight up: elevation = asin ŵ).
    assert_eq!(position_from_uv([0.999, 0.0], &up, 100.0, el), Err(Rejection::BelowHorizon));
    // A tilted array sees below the horizon: ENU direction with z < 0.
    let tilted = ArrayMount::from_boresight(0.0, 10.0).frame();
    let below = Vector3::new(0.0, 1.0, -0.3);
    let (u, v) = tilted.uv(&below).unwrap();
    assert!(tilted.direction_cosines(&below).unwrap().z > 0.0, "in front of the array");
    assert_eq!(position_from_uv([u, v], &tilted, 100.0, el), Err(Rejection::BelowHorizon));
    // Outside the candidate span (each side).
    let span = Some([[0.0, 0.0], [0.1, 0.1]]);
    for uv in [[0.2, 0.05], [-0.01, 0.05], [0.05, 0.11], [0.05, -0.2]] {
        assert_eq!(update_position(uv, span, &up, 100.0, el), Err(Rejection::OutsideSpan), "{uv:?}");
    }
    assert!(update_position([0.05, 0.05], span, &up, 100.0, el).is_ok());
    // No height difference to scale by.
    assert_eq!(position_from_uv([0.1, 0.1], &up, 0.0, el), Err(Rejection::NoHeight));
    assert_eq!(position_from_uv([0.1, 0.1], &up, -20.0, el), Err(Rejection::NoHeight));
    for r in [Rejection::NotPhysical, Rejection::BelowHorizon, Rejection::OutsideSpan, Rejection::NoHeight] {
        assert!(!r.as_str().is_empty());
    }
}

struct Quiet;
impl FrontEnd for Quiet {
    fn measure(&mut self, _: &[Beam]) -> Result<Measurement, FrontEndError> {
        Err(FrontEndError::Refused("no pilots".into()))
    }
    fn steer(&mut self, _: &Beam) -> Result<SteerAck, FrontEndError> {
        Ok(SteerAck::default())
    }
}

#[test]
fn tracker_reports_rejections_and_keeps_the_prediction() {
    // The latest fix is at the array's height (Δh ≈ 0) but the prediction,
    // carried by a steep climb, points well above the horizon: nothing to
    // scale the direction by. (A fix exactly at Δh = 0 is a horizontal
    // direction, which is caught earlier as not physical / below horizon.)
    let mut tr = Tracker::new(TrackerParams::default(), "gps-only").unwrap();
    let p = Vector3::new(100.0, 50.0, 0.0005);
    tr.on_fix(PositionFix { t: 0.0, pos_enu: p, vel_enu: Vector3::new(1.0, 0.0, 100.0) });
    let r = tr.run_block(0.5, &mut Quiet).unwrap();
    assert_eq!(r.rejection, Some(Rejection::NoHeight));
    let pred = p + Vector3::new(0.5, 0.0, 50.0);
    assert_eq!(r.pos_enu, [pred.x, pred.y, pred.z]);
    assert_eq!(r.uv, r.pred_uv);
    // Consecutive rejections widen the search.
    let r2 = tr.run_block(0.51, &mut Quiet).unwrap();
    assert_eq!(r2.rejection, Some(Rejection::NoHeight));
    assert!(r2.widen > r.widen, "{} vs {}", r2.widen, r.widen);
    // Far away and low (1.4° elevation). A zenith-facing array does not
    // serve it (85° off boresight at most): outside its field of view, no
    // rejection, no widening.
    let fix = PositionFix { t: 0.0, pos_enu: Vector3::new(2000.0, 0.0, 50.0), vel_enu: Vector3::zeros() };
    let mut tr = Tracker::new(TrackerParams::default(), "gps-only").unwrap();
    tr.on_fix(fix);
    let r1 = tr.run_block(0.0, &mut Quiet).unwrap();
    assert_eq!((r1.rejection, r1.estimate), (None, uavbeam_core::tracker::Estimate::OutsideFov));
    // An array facing it (boresight east, 2° up) serves it, but the
    // position update is below the 5° minimum elevation: rejected, counted,
    // and — the UAV really is that low — not widened (issue 13: a low UAV
    // searched at the maximum width every block).
    let facing = TrackerParams { mount: uavbeam_core::frames::ArrayMount::from_boresight(90.0, 2.0), ..TrackerParams::default() };
    let mut tr = Tracker::new(facing, "gps-only").unwrap();
    tr.on_fix(fix);
    let r1 = tr.run_block(0.0, &mut Quiet).unwrap();
    let r2 = tr.run_block(0.01, &mut Quiet).unwrap();
    assert_eq!(r1.rejection, Some(Rejection::BelowHorizon));
    assert_eq!(tr.rejections.get("below-horizon"), Some(&2));
    assert_eq!((r1.widen, r2.widen), (1.0, 1.0));
}
