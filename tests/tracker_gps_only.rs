//! gps-only: the beam goes exactly where the GPS fix says, so its angle error is the GPS error seen through the SPEC §1 angle map.
//! Expectations are computed here from the SPEC formulas (own rotation, own Jacobian),
//! not with the crate's frame code.
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use uavbeam_core::array::Beam;
use uavbeam_core::frames::ArrayMount;
use uavbeam_core::frontend::{FrontEnd, FrontEndError, Measurement, SteerAck};
use uavbeam_core::motion::TruthState;
use uavbeam_core::sensors::{GpsParams, GpsSensor};
use uavbeam_core::tracker::{PositionFix, Tracker, TrackerParams};

/// A front end that refuses pilots (gps-only must not ask) and acks steers.
struct NoPilots {
    measured: usize,
}

impl FrontEnd for NoPilots {
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        self.measured += beams.len();
        Err(FrontEndError::Refused("gps-only must not measure".into()))
    }
    fn steer(&mut self, _beam: &Beam) -> Result<SteerAck, FrontEndError> {
        Ok(SteerAck::default())
    }
}

/// Array axes in ENU from SPEC §1 / the mount docs: x-axis yawed from East
/// toward North, then the boresight tilted from zenith toward the array's +y.
fn axes(yaw_deg: f64, tilt_deg: f64) -> [Vector3<f64>; 3] {
    let (y, t) = (yaw_deg.to_radians(), tilt_deg.to_radians());
    let x = Vector3::new(y.cos(), y.sin(), 0.0);
    let y0 = Vector3::new(-y.sin(), y.cos(), 0.0);
    let z0 = Vector3::new(0.0, 0.0, 1.0);
    let z = z0 * t.cos() + y0 * t.sin();
    let yv = y0 * t.cos() - z0 * t.sin();
    [x, yv, z]
}

/// (u, v) = (d·x̂, d·ŷ)/‖d‖.
fn uv_of(d: &Vector3<f64>, ax: &[Vector3<f64>; 3]) -> [f64; 2] {
    let r = d.norm();
    [d.dot(&ax[0]) / r, d.dot(&ax[1]) / r]
}

fn fix(t: f64, p: Vector3<f64>) -> PositionFix {
    PositionFix { t, pos_enu: p, vel_enu: Vector3::zeros() }
}

#[test]
fn one_fix_with_known_offset_gives_the_offset_direction() {
    for &(yaw, tilt) in &[(0.0, 0.0), (30.0, 0.0), (-75.0, 25.0), (140.0, 50.0)] {
        let tp = TrackerParams { mount: ArrayMount { yaw_deg: yaw, tilt_deg: tilt }, ..TrackerParams::default() };
        let ax = axes(yaw, tilt);
        let mut tr = Tracker::new(tp, "gps-only").unwrap();
        let truth = Vector3::new(60.0, 40.0, 175.0);
        let offset = Vector3::new(3.0, -4.0, 0.0);
        tr.on_fix(fix(1.25, truth + offset));
        let mut fe = NoPilots { measured: 0 };
        let r = tr.run_block(1.25, &mut fe).unwrap();
        let want = uv_of(&(truth + offset), &ax);
        for d in 0..2 {
            assert!((r.uv[d] - want[d]).abs() < 1e-12, "mount {yaw}/{tilt}: {:?} vs {want:?}", r.uv);
            assert_eq!(r.uv[d], r.pred_uv[d]);
        }
        // The error is the offset's geometry, and it is not small.
        let truth_uv = uv_of(&truth, &ax);
        assert!((r.uv[0] - truth_uv[0]).abs() + (r.uv[1] - truth_uv[1]).abs() > 5e-3);
        assert_eq!(r.pilots, 0);
        assert_eq!(fe.measured, 0);
        assert_eq!(r.rejection, None);
        // The estimate maps back to the fix (height difference of the fix).
        for d in 0..3 {
            assert!((r.pos_enu[d] - (truth + offset)[d]).abs() < 1e-6, "mount {yaw}/{tilt}: {:?}", r.pos_enu);
        }
    }
}

#[test]
fn angle_error_statistics_match_projected_gps_noise() {
    let sigma = 5.0;
    let gps = GpsSensor::new(GpsParams { sigma_h_m: sigma, ..GpsParams::default() }).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(2024);
    for &(yaw, tilt, p) in &[(0.0, 0.0, Vector3::new(70.0, 30.0, 175.0)), (20.0, 35.0, Vector3::new(-40.0, 120.0, 175.0))] {
        let tp = TrackerParams { mount: ArrayMount { yaw_deg: yaw, tilt_deg: tilt }, ..TrackerParams::default() };
        let ax = axes(yaw, tilt);
        let mut tr = Tracker::new(tp, "gps-only").unwrap();
        let mut fe = NoPilots { measured: 0 };
        let truth_uv = uv_of(&p, &ax);
        let n = 6000;
        let (mut s, mut s2, mut suv) = ([0.0; 2], [0.0; 2], 0.0);
        for k in 0..n {
            let t = k as f64 * 0.05;
            let st = TruthState::level(t, p, 0.0, 0.0);
            tr.on_fix(gps.measure(&st, &mut rng));
            let r = tr.run_block(t, &mut fe).unwrap();
            let e = [r.uv[0] - truth_uv[0], r.uv[1] - truth_uv[1]];
            for d in 0..2 {
                s[d] += e[d];
                s2[d] += e[d] * e[d];
            }
            suv += e[0] * e[1];
        }
        let nf = n as f64;
        // Linearised prediction: ∂u/∂d = (x̂ − u d̂)/r, horizontal noise only.
        let r = p.norm();
        let dh = p / r;
        let j = |a: &Vector3<f64>, c: f64| Vector3::new(a.x - c * dh.x, a.y - c * dh.y, 0.0) / r;
        let (ju, jv) = (j(&ax[0], truth_uv[0]), j(&ax[1], truth_uv[1]));
        let var = [sigma * sigma * ju.norm_squared(), sigma * sigma * jv.norm_squared()];
        let cov = sigma * sigma * ju.dot(&jv);
        for d in 0..2 {
            let mean = s[d] / nf;
            let sd = (s2[d] / nf - mean * mean).sqrt();
            let want = var[d].sqrt();
            assert!(mean.abs() < 4.0 * want / nf.sqrt(), "axis {d}: mean {mean} (σ {want})");
            assert!((sd / want - 1.0).abs() < 0.04, "mount {yaw}/{tilt} axis {d}: std {sd} vs projected {want}");
        }
        let c = suv / nf - s[0] * s[1] / (nf * nf);
        let scale = (var[0] * var[1]).sqrt();
        assert!((c - cov).abs() < 0.06 * scale, "cov {c} vs {cov} (scale {scale})");
    }
}
