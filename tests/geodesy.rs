//! WGS84 geodesy: published reference conversions, round trips, ENU/NED conventions.
use nalgebra::Vector3;
use proptest::prelude::*;
use uavbeam_core::geodesy::{
    ecef_to_geodetic, enu_to_ned, geodetic_to_ecef, mavlink_vel_ned_cms_to_enu, ned_to_enu,
    GeodesyError, Geodetic, LocalFrame, WGS84_A,
};

fn dms(d: f64, m: f64, s: f64) -> f64 {
    d + m / 60.0 + s / 3600.0
}

fn geo(lat: f64, lon: f64, alt: f64) -> Geodetic {
    Geodetic::new(lat, lon, alt).unwrap()
}

/// Distance-like error between two geodetic positions [m]: north, east, up components.
fn geo_err_m(a: &Geodetic, b: &Geodetic) -> f64 {
    let dlat = (a.lat_deg - b.lat_deg).to_radians() * WGS84_A;
    let mut dlon = (a.lon_deg - b.lon_deg).rem_euclid(360.0);
    if dlon > 180.0 {
        dlon -= 360.0;
    }
    let dlon = dlon.to_radians() * WGS84_A * a.lat_deg.to_radians().cos();
    let dalt = a.alt_m - b.alt_m;
    (dlat * dlat + dlon * dlon + dalt * dalt).sqrt()
}

// ---------------------------------------------------------------------------
// Published reference conversions
// ---------------------------------------------------------------------------

/// IOGP/EPSG Guidance Note 7-2 ("Coordinate Conversions and Transformations including
/// Formulas"), §4.1.1, worked example for EPSG method 9602 "Geographic/geocentric
/// conversions" on WGS 84: 53°48'33.820"N, 2°07'46.380"E, h = 73.000 m
/// → X = 3771793.968 m, Y = 140253.342 m, Z = 5124304.349 m (published to the mm).
#[test]
fn epsg_gn7_2_geographic_geocentric_9602() {
    let g = geo(dms(53.0, 48.0, 33.820), dms(2.0, 7.0, 46.380), 73.0);
    let x = geodetic_to_ecef(&g).unwrap();
    let want = Vector3::new(3771793.968, 140253.342, 5124304.349);
    assert!((x - want).abs().max() < 0.6e-3, "forward {x:?} vs {want:?}");
    // and back (the published reverse returns the same point)
    let back = ecef_to_geodetic(&want).unwrap();
    assert!(geo_err_m(&back, &g) < 1e-3, "reverse {back:?}");
}

/// IOGP/EPSG Guidance Note 7-2, §4.1.2, worked examples for EPSG methods 9836
/// "Geocentric/topocentric conversions" and 9837 "Geographic/topocentric conversions"
/// on WGS 84: topocentric origin 55°N, 5°E, h0 = 200 m, i.e. X0 = 3652755.3058,
/// Y0 = 319574.6799, Z0 = 5201547.3536 m; the point of the 9602 example
/// (53°48'33.820"N, 2°07'46.380"E, 73 m = X 3771793.968, Y 140253.342, Z 5124304.349)
/// has topocentric U (east) = −189013.869, V (north) = −128642.040, W (up) = −4220.171 m.
#[test]
fn epsg_gn7_2_topocentric_9836_9837() {
    let frame = LocalFrame::new(geo(55.0, 5.0, 200.0)).unwrap();
    let o = frame.origin_ecef();
    let want_o = Vector3::new(3652755.3058, 319574.6799, 5201547.3536);
    assert!((o - want_o).abs().max() < 0.6e-4, "origin {o:?}");

    let want_enu = Vector3::new(-189013.869, -128642.040, -4220.171);
    // 9837: geographic → topocentric
    let p = geo(dms(53.0, 48.0, 33.820), dms(2.0, 7.0, 46.380), 73.0);
    let enu = frame.to_enu(&p);
    assert!((enu - want_enu).abs().max() < 1e-3, "9837 {enu:?}");
    // 9836: geocentric → topocentric
    let enu = frame.ecef_to_enu(&Vector3::new(3771793.968, 140253.342, 5124304.349));
    assert!((enu - want_enu).abs().max() < 1e-3, "9836 {enu:?}");
    // reverse (topocentric → geographic)
    let back = frame.to_geodetic(&want_enu);
    assert!(geo_err_m(&back, &p) < 1e-3, "reverse {back:?}");
}

/// pymap3d test suite (src/pymap3d/tests/test_geodetic.py, `lla0`/`xyz0`):
/// (42°, −82°, 200 m) on WGS84 → (660675.2518247, −4700948.68316, 4245737.66222) m.
#[test]
fn pymap3d_geodetic2ecef_lla0() {
    let g = geo(42.0, -82.0, 200.0);
    let x = geodetic_to_ecef(&g).unwrap();
    let want = Vector3::new(660675.2518247, -4700948.68316, 4245737.66222);
    assert!((x - want).abs().max() < 1e-5, "forward {x:?}");
    let back = ecef_to_geodetic(&want).unwrap();
    assert!(geo_err_m(&back, &g) < 1e-5, "reverse {back:?}");
}

/// pymap3d test suite (tests/test_aer.py / test_enu: `lla0`, `aer0`, `lla1`): from
/// (42°, −82°, 200 m), azimuth 33°, elevation 70°, slant range 1000 m reaches
/// (42.002582°, −81.997752°, 1139.7018 m). Published to 1e-6° (≈ 0.1 m) in lat/lon.
#[test]
fn pymap3d_aer_to_geodetic_lla1() {
    let frame = LocalFrame::new(geo(42.0, -82.0, 200.0)).unwrap();
    let (az, el, r) = (33f64.to_radians(), 70f64.to_radians(), 1000.0);
    let enu = Vector3::new(
        r * el.cos() * az.sin(),
        r * el.cos() * az.cos(),
        r * el.sin(),
    );
    let g = frame.to_geodetic(&enu);
    assert!((g.lat_deg - 42.002582).abs() < 0.6e-6, "{g:?}");
    assert!((g.lon_deg - -81.997752).abs() < 0.6e-6, "{g:?}");
    assert!((g.alt_m - 1139.7018).abs() < 1e-4, "{g:?}");
}

// ---------------------------------------------------------------------------
// Round trips within 20 km of assorted sites
// ---------------------------------------------------------------------------

const SITES: [(f64, f64, f64); 7] = [
    (0.0, 0.0, 0.0),              // equator / Greenwich
    (47.397742, 8.545594, 488.0), // mid-latitude (PX4 SITL home)
    (89.95, 30.0, 100.0),         // near the north pole
    (-89.9, -120.0, 2800.0),      // near the south pole
    (-33.45, -70.66, 520.0),      // southern, negative longitude
    (27.988, 86.925, 8848.0),     // high altitude (Everest)
    (12.0, 179.99, 20000.0),      // antimeridian, stratospheric
];

fn check_roundtrips(site: Geodetic, enu: Vector3<f64>) {
    let frame = LocalFrame::new(site).unwrap();
    // geodetic → ENU → geodetic, and ENU → geodetic → ENU
    let g = frame.to_geodetic(&enu);
    let enu2 = frame.to_enu(&g);
    assert!(
        (enu2 - enu).norm() < 1e-3,
        "ENU round trip {enu:?} → {g:?} → {enu2:?}"
    );
    let g2 = frame.to_geodetic(&enu2);
    assert!(
        geo_err_m(&g, &g2) < 1e-3,
        "geodetic→ENU→geodetic {g:?} vs {g2:?}"
    );
    // geodetic → ECEF → geodetic
    let x = geodetic_to_ecef(&g).unwrap();
    let g3 = ecef_to_geodetic(&x).unwrap();
    assert!(
        geo_err_m(&g, &g3) < 1e-3,
        "geodetic→ECEF→geodetic {g:?} vs {g3:?}"
    );
    let x3 = g3.to_ecef();
    assert!((x3 - x).norm() < 1e-3, "ECEF→geodetic→ECEF");
}

#[test]
fn roundtrip_grid_around_sites() {
    for &(lat, lon, alt) in &SITES {
        let site = geo(lat, lon, alt);
        for &e in &[-20e3, -7e3, 0.0, 150.0, 14e3] {
            for &n in &[-14e3, -1.0, 0.0, 10e3] {
                for &u in &[-500.0, 0.0, 175.0, 3000.0] {
                    check_roundtrips(site, Vector3::new(e, n, u));
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, .. ProptestConfig::default() })]

    #[test]
    fn prop_roundtrip_within_20km(
        site_idx in 0usize..SITES.len(),
        az in 0.0f64..std::f64::consts::TAU,
        range in 0.0f64..20e3,
        up in -1000.0f64..5000.0,
    ) {
        let (lat, lon, alt) = SITES[site_idx];
        let enu = Vector3::new(range * az.sin(), range * az.cos(), up);
        check_roundtrips(geo(lat, lon, alt), enu);
    }

    #[test]
    fn prop_roundtrip_random_sites(
        lat in -90.0f64..=90.0,
        lon in -180.0f64..180.0,
        alt in -500.0f64..30_000.0,
        e in -20e3f64..20e3,
        n in -20e3f64..20e3,
        u in -500.0f64..3000.0,
    ) {
        check_roundtrips(geo(lat, lon, alt), Vector3::new(e, n, u));
    }

    #[test]
    fn prop_geodetic_ecef_geodetic(
        lat in -90.0f64..=90.0,
        lon in -180.0f64..180.0,
        alt in -10000.0f64..1.0e7,
    ) {
        let g = geo(lat, lon, alt);
        let g2 = ecef_to_geodetic(&g.to_ecef()).unwrap();
        // mm is the requirement; the closed form does far better even at 10 000 km
        prop_assert!(geo_err_m(&g, &g2) < 1e-3, "{:?} vs {:?}", g, g2);
    }
}

// ---------------------------------------------------------------------------
// Frame conventions
// ---------------------------------------------------------------------------

#[test]
fn point_straight_above_site_is_0_0_h() {
    for &(lat, lon, alt) in &SITES {
        let frame = LocalFrame::new(geo(lat, lon, alt)).unwrap();
        for h in [1.0, 175.0, 10000.0] {
            let enu = frame.to_enu(&geo(lat, lon, alt + h));
            assert!(
                (enu - Vector3::new(0.0, 0.0, h)).norm() < 1e-6,
                "{lat},{lon}: {enu:?}"
            );
        }
        // the site itself is the origin
        assert!(frame.to_enu(&frame.site()).norm() < 1e-6);
    }
}

#[test]
fn enu_axes_point_east_north() {
    let frame = LocalFrame::new(geo(47.0, 8.0, 400.0)).unwrap();
    let east = frame.to_enu(&geo(47.0, 8.001, 400.0));
    assert!(east.x > 70.0 && east.y.abs() < 0.01 * east.x, "{east:?}");
    let north = frame.to_enu(&geo(47.001, 8.0, 400.0));
    assert!(north.y > 100.0 && north.x.abs() < 1e-6, "{north:?}");
    // curvature: a point 10 km away at the same altitude lies below the tangent plane
    let far = frame.to_enu(&geo(47.0 + 10e3 / 111200.0, 8.0, 400.0));
    let drop = far.y * far.y / (2.0 * 6.37e6);
    assert!(
        (far.z + drop).abs() < 0.05 * drop,
        "{far:?}, expected z ≈ −{drop}"
    );
}

#[test]
fn enu_ned_swap() {
    let v = Vector3::new(1.0, 2.0, 3.0);
    assert_eq!(enu_to_ned(&v), Vector3::new(2.0, 1.0, -3.0));
    assert_eq!(ned_to_enu(&Vector3::new(2.0, 1.0, -3.0)), v);
    assert_eq!(ned_to_enu(&enu_to_ned(&v)), v);
    // MAVLink GLOBAL_POSITION_INT: vx north, vy east, vz down, cm/s
    let vel = mavlink_vel_ned_cms_to_enu(1000, -250, 50);
    assert!((vel - Vector3::new(-2.5, 10.0, -0.5)).norm() < 1e-12);
}

#[test]
fn local_to_site_rotation_matches_normal_tilt() {
    let frame = LocalFrame::new(geo(45.0, 10.0, 0.0)).unwrap();
    // 20 km north: the local "up" there tilts north by ≈ 20 km / R ≈ 0.18°
    let at = frame.to_enu(&geo(45.0 + 20e3 / 111130.0, 10.0, 0.0));
    let r = frame.local_to_site_rotation(&at);
    let up_there = r * Vector3::z();
    let tilt = up_there.y.atan2(up_there.z).to_degrees();
    assert!((tilt - 0.18).abs() < 0.005, "tilt {tilt}°");
    assert!((r.determinant() - 1.0).abs() < 1e-12);
    assert!((r * r.transpose() - nalgebra::Matrix3::identity()).norm() < 1e-12);
    // at the site it is the identity
    let r0 = frame.local_to_site_rotation(&Vector3::zeros());
    assert!((r0 - nalgebra::Matrix3::identity()).norm() < 1e-12);
}

#[test]
fn invalid_inputs_are_errors_not_panics() {
    assert!(matches!(
        Geodetic::new(-91.0, 0.0, 0.0),
        Err(GeodesyError::LatitudeOutOfRange(_))
    ));
    assert!(matches!(
        Geodetic::new(0.0, f64::INFINITY, 0.0),
        Err(GeodesyError::NonFinite {
            field: "longitude",
            ..
        })
    ));
    let bad = Geodetic {
        lat_deg: 95.0,
        lon_deg: 0.0,
        alt_m: 0.0,
    };
    assert!(geodetic_to_ecef(&bad).is_err());
    assert!(LocalFrame::new(bad).is_err());
    let frame = LocalFrame::new(geo(0.0, 0.0, 0.0)).unwrap();
    assert!(frame.try_to_enu(&bad).is_err());
    assert!(frame
        .try_to_geodetic(&Vector3::new(f64::NAN, 0.0, 0.0))
        .is_err());
    assert!(frame
        .to_geodetic(&Vector3::new(f64::NAN, 0.0, 0.0))
        .lat_deg
        .is_nan());
    assert!(ecef_to_geodetic(&Vector3::new(0.0, 0.0, 0.0)).is_err());
}
