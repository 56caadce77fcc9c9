//! Array frame, spatial angles, az/el, attitude DCM and the UAV departure cosine.
use approx::assert_abs_diff_eq;
use nalgebra::{Matrix3, Vector3};
use proptest::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};
use uavbeam_core::frames::{
    array_dir_from_uv, az_el_deg, dcm_nav_to_body, departure_cosine_enu, departure_cosine_geo,
    enu_dir_from_az_el_deg, enu_heading_from_yaw, spatial_angles, yaw_from_enu_heading, ArrayFrame,
    ArrayMount, Attitude,
};
use uavbeam_core::geodesy::{Geodetic, LocalFrame};

const EPS: f64 = 1e-12;

fn v3(x: f64, y: f64, z: f64) -> Vector3<f64> {
    Vector3::new(x, y, z)
}

// ---------------------------------------------------------------------------
// DCM
// ---------------------------------------------------------------------------

proptest! {
    #[test]
    fn prop_dcm_is_a_rotation(roll in -PI..PI, pitch in -FRAC_PI_2..FRAC_PI_2, yaw in -PI..PI) {
        let c = dcm_nav_to_body(roll, pitch, yaw);
        prop_assert!((c * c.transpose() - Matrix3::identity()).norm() < 1e-12);
        prop_assert!((c.determinant() - 1.0).abs() < 1e-12);
    }

    /// The first row of C is the nose direction in NED:
    /// (cos θ cos ψ, cos θ sin ψ, −sin θ) — the textbook ZYX result, independent of roll.
    #[test]
    fn prop_dcm_nose_and_wing(roll in -PI..PI, pitch in -1.5f64..1.5, yaw in -PI..PI) {
        let c = dcm_nav_to_body(roll, pitch, yaw);
        let nose = c.transpose() * Vector3::x();
        let want = v3(pitch.cos() * yaw.cos(), pitch.cos() * yaw.sin(), -pitch.sin());
        prop_assert!((nose - want).norm() < 1e-12);
        // right wing: horizontal-right rotated down by roll
        let wing = c.transpose() * Vector3::y();
        let right = v3(-yaw.sin(), yaw.cos(), 0.0);
        prop_assert!((wing.dot(&right) - roll.cos()).abs() < 1e-12);
        prop_assert!((wing.z - roll.sin() * pitch.cos()).abs() < 1e-12);
    }
}

#[test]
fn dcm_pure_yaw_90() {
    // nose east: North is on the left wing (−y body), East is forward (+x body)
    let c = Attitude::new(0.0, 0.0, FRAC_PI_2).dcm();
    assert_abs_diff_eq!(c * v3(1.0, 0.0, 0.0), v3(0.0, -1.0, 0.0), epsilon = EPS);
    assert_abs_diff_eq!(c * v3(0.0, 1.0, 0.0), v3(1.0, 0.0, 0.0), epsilon = EPS);
    assert_abs_diff_eq!(c * v3(0.0, 0.0, 1.0), v3(0.0, 0.0, 1.0), epsilon = EPS);
}

#[test]
fn dcm_pure_roll_90() {
    // right wing down: Down is along +y body; East is along −z body (belly faces west)
    let c = Attitude::new(FRAC_PI_2, 0.0, 0.0).dcm();
    assert_abs_diff_eq!(c * v3(0.0, 0.0, 1.0), v3(0.0, 1.0, 0.0), epsilon = EPS);
    assert_abs_diff_eq!(c * v3(0.0, 1.0, 0.0), v3(0.0, 0.0, -1.0), epsilon = EPS);
    assert_abs_diff_eq!(c * v3(1.0, 0.0, 0.0), v3(1.0, 0.0, 0.0), epsilon = EPS);
}

#[test]
fn dcm_pure_pitch_90() {
    // nose up: Up is forward; North (the old forward) is along +z body (belly)
    let c = Attitude::new(0.0, FRAC_PI_2, 0.0).dcm();
    assert_abs_diff_eq!(c * v3(0.0, 0.0, -1.0), v3(1.0, 0.0, 0.0), epsilon = EPS);
    assert_abs_diff_eq!(c * v3(1.0, 0.0, 0.0), v3(0.0, 0.0, 1.0), epsilon = EPS);
    assert_abs_diff_eq!(c * v3(0.0, 1.0, 0.0), v3(0.0, 1.0, 0.0), epsilon = EPS);
}

#[test]
fn dcm_order_is_yaw_then_pitch_then_roll() {
    // yaw 90° then pitch 30°: the nose points east and 30° up
    let c = dcm_nav_to_body(0.0, 30f64.to_radians(), FRAC_PI_2);
    let nose = c.transpose() * Vector3::x();
    let (s, co) = 30f64.to_radians().sin_cos();
    assert_abs_diff_eq!(nose, v3(0.0, co, -s), epsilon = EPS);
    // pitch-then-yaw in the other order would give a different matrix
    let other = uavbeam_core::frames::t1(FRAC_PI_2) * uavbeam_core::frames::t2(30f64.to_radians());
    assert!((other - c).norm() > 0.1);
}

#[test]
fn heading_yaw_conversion() {
    for (heading_deg, yaw_deg) in [
        (0.0, 90.0),
        (90.0, 0.0),
        (180.0, -90.0),
        (-90.0, 180.0),
        (45.0, 45.0),
    ] {
        let y = yaw_from_enu_heading(f64::to_radians(heading_deg));
        let d = (y - f64::to_radians(yaw_deg)).rem_euclid(2.0 * PI);
        assert!(
            d < 1e-12 || (2.0 * PI - d) < 1e-12,
            "{heading_deg} → {}",
            y.to_degrees()
        );
        let h = enu_heading_from_yaw(y);
        let d = (h - f64::to_radians(heading_deg)).rem_euclid(2.0 * PI);
        assert!(d < 1e-12 || (2.0 * PI - d) < 1e-12);
    }
}

// ---------------------------------------------------------------------------
// Departure cosine u_a
// ---------------------------------------------------------------------------

const GS: Vector3<f64> = Vector3::new(0.0, 0.0, 0.0);

#[test]
fn ua_level_toward_and_away() {
    // UAV 300 m south of the GS, 175 m above, flying north (yaw 0) toward it
    let uav = v3(0.0, -300.0, 175.0);
    let cos_dep = 300.0 / (300.0f64.powi(2) + 175.0f64.powi(2)).sqrt();
    let ua = departure_cosine_enu(&GS, &uav, &Attitude::new(0.0, 0.0, 0.0)).unwrap();
    assert!((ua - cos_dep).abs() < EPS, "{ua} vs {cos_dep}");
    // flying away (yaw 180°)
    let ua = departure_cosine_enu(&GS, &uav, &Attitude::new(0.0, 0.0, PI)).unwrap();
    assert!((ua + cos_dep).abs() < EPS, "{ua}");
    // pitched nose-down by the depression angle: pointing straight at the GS
    let dep = (175.0f64).atan2(300.0);
    let ua = departure_cosine_enu(&GS, &uav, &Attitude::new(0.0, -dep, 0.0)).unwrap();
    assert!((ua - 1.0).abs() < EPS, "{ua}");
    // nose-up by the same amount: u_a = cos(2·dep) — pitch is not dropped
    let ua = departure_cosine_enu(&GS, &uav, &Attitude::new(0.0, dep, 0.0)).unwrap();
    assert!((ua - (2.0 * dep).cos()).abs() < EPS, "{ua}");
}

#[test]
fn ua_sideways_and_rolled() {
    // UAV east of the GS flying north: the GS is abeam (to the left) → u_a = 0
    let uav = v3(400.0, 0.0, 175.0);
    for roll in [0.0, 0.5, FRAC_PI_2, -FRAC_PI_2, PI] {
        let ua = departure_cosine_enu(&GS, &uav, &Attitude::new(roll, 0.0, 0.0)).unwrap();
        assert!(ua.abs() < EPS, "roll {roll}: {ua}");
    }
    // rolled 90° and flying west toward the GS: roll does not change u_a
    let cos_dep = 400.0 / (400.0f64.powi(2) + 175.0f64.powi(2)).sqrt();
    let ua = departure_cosine_enu(&GS, &uav, &Attitude::new(FRAC_PI_2, 0.0, -FRAC_PI_2)).unwrap();
    assert!((ua - cos_dep).abs() < EPS, "{ua}");
    // rolled 90° and pitched 90° nose-down over the GS: u_a = +1 (body x points down)
    let above = v3(0.0, 0.0, 175.0);
    let ua = departure_cosine_enu(&GS, &above, &Attitude::new(FRAC_PI_2, -FRAC_PI_2, 0.3)).unwrap();
    assert!((ua - 1.0).abs() < EPS, "{ua}");
    // level over the GS: the GS is straight down, perpendicular to the ULA
    let ua = departure_cosine_enu(&GS, &above, &Attitude::new(FRAC_PI_2, 0.0, 0.3)).unwrap();
    assert!(ua.abs() < EPS, "{ua}");
    // coincident points: no direction
    assert!(departure_cosine_enu(&GS, &GS, &Attitude::default()).is_none());
}

proptest! {
    /// u_a = nose · unit(p_G − p_U) in NED, with the nose from pitch and yaw; roll drops out.
    #[test]
    fn prop_ua_matches_nose_dot_los(
        x in -2000.0f64..2000.0, y in -2000.0f64..2000.0, z in 10.0f64..500.0,
        roll in -PI..PI, pitch in -1.5f64..1.5, yaw in -PI..PI,
    ) {
        let uav = v3(x, y, z);
        let ua = departure_cosine_enu(&GS, &uav, &Attitude::new(roll, pitch, yaw)).unwrap();
        let d = GS - uav;
        let los_ned = v3(d.y, d.x, -d.z).normalize();
        let nose = v3(pitch.cos() * yaw.cos(), pitch.cos() * yaw.sin(), -pitch.sin());
        prop_assert!((ua - nose.dot(&los_ned)).abs() < 1e-12);
        let ua0 = departure_cosine_enu(&GS, &uav, &Attitude::new(0.0, pitch, yaw)).unwrap();
        prop_assert!((ua - ua0).abs() < 1e-12, "roll changed u_a");
        prop_assert!(ua.abs() <= 1.0 + 1e-15);
    }
}

#[test]
fn ua_geo_matches_flat_at_short_range_and_corrects_long_range() {
    let frame = LocalFrame::new(Geodetic::new(37.5, 127.0, 30.0).unwrap()).unwrap();
    let att = Attitude::new(0.2, 0.05, 2.0);
    let near = v3(60.0, 80.0, 175.0);
    let a = departure_cosine_enu(&GS, &near, &att).unwrap();
    let b = departure_cosine_geo(&frame, &GS, &near, &att).unwrap();
    assert!((a - b).abs() < 1e-4, "{a} vs {b}");
    // 20 km north, flying south toward the GS: the local vertical at the UAV is tilted
    // 0.18° north, so the local horizontal toward the GS rises 0.18° and the true
    // depression is 0.18° larger than the flat one
    let far = v3(0.0, 20e3, 175.0);
    let level_south = Attitude::new(0.0, 0.0, PI);
    let flat = departure_cosine_enu(&GS, &far, &level_south).unwrap();
    let exact = departure_cosine_geo(&frame, &GS, &far, &level_south).unwrap();
    let dep_flat = flat.acos().to_degrees();
    let dep_exact = exact.acos().to_degrees();
    assert!(
        (dep_exact - dep_flat - 0.18).abs() < 0.01,
        "{dep_flat} vs {dep_exact}"
    );
}

// ---------------------------------------------------------------------------
// Array frame and spatial angles
// ---------------------------------------------------------------------------

#[test]
fn default_mount_is_boresight_up_x_east() {
    let f = ArrayFrame::default();
    assert_abs_diff_eq!(f.rot_array_to_enu(), Matrix3::identity(), epsilon = EPS);
    // boresight → (0, 0)
    let (u, v) = f.uv(&v3(0.0, 0.0, 175.0)).unwrap();
    assert!(u.abs() < EPS && v.abs() < EPS);
    // due east at elevation θ → u = cos θ, v = 0; due north → v = cos θ
    for el in [0.0f64, 10.0, 45.0, 80.0] {
        let t = el.to_radians();
        let (u, v) = f.uv(&(250.0 * v3(t.cos(), 0.0, t.sin()))).unwrap();
        assert!(
            (u - t.cos()).abs() < EPS && v.abs() < EPS,
            "east el {el}: {u},{v}"
        );
        let (u, v) = f.uv(&v3(0.0, t.cos(), t.sin())).unwrap();
        assert!(u.abs() < EPS && (v - t.cos()).abs() < EPS, "north el {el}");
    }
    // the paper's (uv_n): GS at (0,0,h), UAV at (x, y, h_u)
    let (x, y, dh) = (37.0, 81.0, 175.0);
    let (u, v) = f.uv(&v3(x, y, dh)).unwrap();
    let r = (x * x + y * y + dh * dh).sqrt();
    assert!((u - x / r).abs() < EPS && (v - y / r).abs() < EPS);
    assert!(f.uv(&Vector3::zeros()).is_none());
}

#[test]
fn yawed_and_tilted_mounts() {
    // yaw 90°: array x points north, y points west
    let f = ArrayMount {
        yaw_deg: 90.0,
        tilt_deg: 0.0,
    }
    .frame();
    let (u, v) = f.uv(&v3(1.0, 0.0, 1.0)).unwrap(); // east, 45° up
    let c = 45f64.to_radians().cos();
    assert!(u.abs() < EPS && (v + c).abs() < EPS, "{u},{v}");
    // tilt 30° (yaw 0): boresight leans north, 60° elevation
    let f = ArrayMount {
        yaw_deg: 0.0,
        tilt_deg: 30.0,
    }
    .frame();
    assert_abs_diff_eq!(
        f.boresight_enu(),
        enu_dir_from_az_el_deg(0.0, 60.0),
        epsilon = EPS
    );
    let (u, v) = f.uv(&enu_dir_from_az_el_deg(0.0, 60.0)).unwrap();
    assert!(u.abs() < EPS && v.abs() < EPS);
    // zenith is now at −30° on the array y axis: v = −sin 30°
    let (u, v) = f.uv(&v3(0.0, 0.0, 1.0)).unwrap();
    assert!(u.abs() < EPS && (v + 0.5).abs() < EPS, "{u},{v}");
    // tilt 90°: boresight horizontal north, array y points down
    let f = ArrayMount {
        yaw_deg: 0.0,
        tilt_deg: 90.0,
    }
    .frame();
    assert_abs_diff_eq!(f.boresight_enu(), v3(0.0, 1.0, 0.0), epsilon = EPS);
    assert_abs_diff_eq!(
        f.array_to_enu(&Vector3::y()),
        v3(0.0, 0.0, -1.0),
        epsilon = EPS
    );
}

#[test]
fn from_boresight_points_where_asked() {
    for (az, el) in [
        (0.0, 90.0),
        (90.0, 30.0),
        (225.0, 10.0),
        (359.0, 45.0),
        (180.0, 0.0),
    ] {
        let f = ArrayMount::from_boresight(az, el).frame();
        assert_abs_diff_eq!(
            f.boresight_enu(),
            enu_dir_from_az_el_deg(az, el),
            epsilon = 1e-12
        );
        let (u, v) = f.uv(&(1234.0 * enu_dir_from_az_el_deg(az, el))).unwrap();
        assert!(u.abs() < 1e-12 && v.abs() < 1e-12);
        // x-axis is horizontal, 90° clockwise from the boresight azimuth
        let x = f.array_to_enu(&Vector3::x());
        assert_abs_diff_eq!(x, enu_dir_from_az_el_deg(az + 90.0, 0.0), epsilon = 1e-12);
    }
}

#[test]
fn az_el_of_directions() {
    let cases = [
        (v3(1.0, 0.0, 0.0), 90.0, 0.0),
        (v3(0.0, 1.0, 1.0), 0.0, 45.0),
        (v3(-1.0, 0.0, -1.0), 270.0, -45.0),
        (v3(1.0, -1.0, 0.0), 135.0, 0.0),
        (v3(-1.0, 1.0, 0.0), 315.0, 0.0),
        (v3(0.0, 0.0, 5.0), 0.0, 90.0),
    ];
    for (d, az, el) in cases {
        let (a, e) = az_el_deg(&d).unwrap();
        assert!(
            (a - az).abs() < 1e-12 && (e - el).abs() < 1e-12,
            "{d:?}: {a},{e}"
        );
    }
    assert!(az_el_deg(&Vector3::zeros()).is_none());
}

#[test]
fn uv_inverse_edge_cases() {
    assert_abs_diff_eq!(
        array_dir_from_uv(0.0, 0.0).unwrap(),
        Vector3::z(),
        epsilon = EPS
    );
    assert_abs_diff_eq!(
        array_dir_from_uv(1.0, 0.0).unwrap(),
        Vector3::x(),
        epsilon = EPS
    );
    assert!(array_dir_from_uv(0.8, 0.7).is_none());
    assert!(array_dir_from_uv(f64::NAN, 0.0).is_none());
    let (u, v) = spatial_angles(&v3(3.0, 4.0, 12.0)).unwrap();
    assert!((u - 3.0 / 13.0).abs() < EPS && (v - 4.0 / 13.0).abs() < EPS);
}

proptest! {
    #[test]
    fn prop_mount_roundtrips(
        yaw in -180.0f64..180.0, tilt in 0.0f64..90.0,
        x in -1e3f64..1e3, y in -1e3f64..1e3, z in -1e3f64..1e3,
    ) {
        let m = ArrayMount { yaw_deg: yaw, tilt_deg: tilt };
        let f = m.frame();
        let r = f.rot_array_to_enu();
        prop_assert!((r * r.transpose() - Matrix3::identity()).norm() < 1e-12);
        prop_assert!((r.determinant() - 1.0).abs() < 1e-12);
        prop_assert!((m.rot_enu_to_array() * r - Matrix3::identity()).norm() < 1e-12);
        let p = v3(x, y, z);
        prop_assert!((f.array_to_enu(&f.enu_to_array(&p)) - p).norm() < 1e-9);
        prop_assert!((f.enu_to_array(&f.array_to_enu(&p)) - p).norm() < 1e-9);
        // boresight elevation is 90° − tilt
        let (_, el) = az_el_deg(&f.boresight_enu()).unwrap();
        prop_assert!((el - (90.0 - tilt)).abs() < 1e-9);
    }

    /// (u, v) → direction → (u, v), and the SPEC §5 position update
    /// p̂ = Δh · r̂ / r̂_z recovers a UAV in front of the array.
    #[test]
    fn prop_uv_roundtrip_and_position_update(
        az in 0.0f64..360.0, el in 20.0f64..90.0,
        x in -300.0f64..300.0, y in -300.0f64..300.0, dh in 50.0f64..400.0,
    ) {
        let f = ArrayMount::from_boresight(az, el).frame();
        let p = v3(x, y, dh);
        let w = f.direction_cosines(&p).unwrap();
        prop_assume!(w.z > 0.05);
        let (u, v) = f.uv(&p).unwrap();
        let dir = f.enu_dir_from_uv(u, v).unwrap();
        prop_assert!((dir - p.normalize()).norm() < 1e-9);
        let p_hat = dh * dir / dir.z;
        prop_assert!((p_hat - p).norm() < 1e-6);
        // az/el round trip
        let (a, e) = az_el_deg(&dir).unwrap();
        prop_assert!((enu_dir_from_az_el_deg(a, e) - dir).norm() < 1e-9);
    }

    #[test]
    fn prop_from_boresight(az in 0.0f64..360.0, el in -10.0f64..90.0) {
        let f = ArrayMount::from_boresight(az, el).frame();
        prop_assert!((f.boresight_enu() - enu_dir_from_az_el_deg(az, el)).norm() < 1e-12);
    }
}
