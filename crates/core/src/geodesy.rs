//! WGS84 geodesy: geodetic ↔ ECEF ↔ local ENU about the site, and ENU ↔ NED.
//!
//! # Conventions
//! - [`Geodetic`]: latitude and longitude in **degrees** (north / east positive),
//!   altitude in **metres**.
//! - ECEF: metres, z through the north pole, x through (0°, 0°).
//! - The local frame *n* of SPEC §1 is **ENU** (x east, y north, z up) with its origin
//!   at the GS array's reference element ([`LocalFrame`]); z is along the ellipsoid
//!   normal at the site. NED is (north, east, down) about the same origin.
//!
//! # Exactness
//! The forward conversion is the closed form; the inverse is Vermeille's exact closed
//! form (H. Vermeille, "Direct transformation from geocentric coordinates to geodetic
//! coordinates", J. Geodesy 76 (2002) 451–454), valid everywhere outside a sphere of
//! ≈ 43 km about the earth's centre. Round trips are at the nanometre level; nothing
//! here is a flat-earth approximation.
//!
//! # Altitudes (MSL vs ellipsoid)
//! MAVLink's `GLOBAL_POSITION_INT.alt` is height above mean sea level (geoid), while
//! WGS84 wants height above the ellipsoid, `h = H_MSL + N` (N = geoid undulation,
//! |N| ≤ ~110 m). We feed the MSL altitude of **both** the site and the vehicle into the
//! ellipsoidal formulas, i.e. we drop the same N for both. Since N varies by
//! centimetres to decimetres over the ≤ 20 km of interest, this is a *common* offset:
//! both points move together along (almost) parallel normals and the relative ENU
//! vector is unchanged to first order. The residual is second order, ≈ N·r/R
//! (horizontal scale error plus normal-tilt), e.g. ≤ 0.16 m at r = 20 km and
//! ≤ 8 mm at r = 1 km for |N| = 50 m — below the GPS noise. Absolute ECEF coordinates
//! produced from MSL altitudes are offset by N, which nothing in the tracker uses.
use nalgebra::{Matrix3, RowVector3, Vector3};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// WGS84 semi-major axis a \[m\].
pub const WGS84_A: f64 = 6_378_137.0;
/// WGS84 flattening f.
pub const WGS84_F: f64 = 1.0 / 298.257_223_563;
/// WGS84 first eccentricity squared e² = f(2 − f).
pub const WGS84_E2: f64 = WGS84_F * (2.0 - WGS84_F);
/// WGS84 semi-minor axis b = a(1 − f) \[m\].
pub const WGS84_B: f64 = WGS84_A * (1.0 - WGS84_F);

/// Lowest accepted altitude \[m\]: far below any terrain, but keeps the exact inverse
/// in its domain and rejects garbage (e.g. a corrupted MAVLink field).
pub const ALT_MIN_M: f64 = -100_000.0;
/// Highest accepted altitude \[m\] (well beyond GEO; rejects garbage).
pub const ALT_MAX_M: f64 = 100_000_000.0;

/// Why a geodetic / geocentric input was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum GeodesyError {
    /// A coordinate was NaN or infinite.
    #[error("{field} is not finite ({value})")]
    NonFinite {
        /// Which coordinate.
        field: &'static str,
        /// The offending value.
        value: f64,
    },
    /// |latitude| > 90°.
    #[error("latitude {0}° is outside [-90, 90]")]
    LatitudeOutOfRange(f64),
    /// Altitude outside [`ALT_MIN_M`], [`ALT_MAX_M`].
    #[error("altitude {0} m is outside the accepted range [{ALT_MIN_M}, {ALT_MAX_M}] m")]
    AltitudeOutOfRange(f64),
    /// An ECEF point within ≈ 43 km of the earth's centre (geodetic latitude is not
    /// unique there; never a real vehicle).
    #[error("ECEF point is too close to the earth's centre for a unique geodetic position")]
    NearEarthCentre,
}

/// A WGS84 geodetic position: latitude / longitude in degrees, altitude in metres
/// (see the module docs for the MSL-vs-ellipsoid convention).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Geodetic {
    /// Latitude \[deg\], north positive, in [-90, 90].
    pub lat_deg: f64,
    /// Longitude \[deg\], east positive (any finite value; outputs are in (-180, 180]).
    pub lon_deg: f64,
    /// Altitude \[m\] (MAVLink MSL altitude, used as ellipsoidal height).
    pub alt_m: f64,
}

/// `LAT,LON,ALT_M` as the command line takes it (`--site`): degrees to 6
/// decimals (≈ 0.1 m), metres to 1.
impl std::fmt::Display for Geodetic {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:.6},{:.6},{:.1}", self.lat_deg, self.lon_deg, self.alt_m)
    }
}

impl Geodetic {
    /// A validated geodetic position.
    pub fn new(lat_deg: f64, lon_deg: f64, alt_m: f64) -> Result<Self, GeodesyError> {
        let g = Geodetic {
            lat_deg,
            lon_deg,
            alt_m,
        };
        g.validate()?;
        Ok(g)
    }

    /// From MAVLink `GLOBAL_POSITION_INT` fields: `lat`/`lon` in degE7, `alt` in mm MSL.
    pub fn from_mavlink(lat_e7: i32, lon_e7: i32, alt_mm: i32) -> Result<Self, GeodesyError> {
        Self::new(
            f64::from(lat_e7) * 1e-7,
            f64::from(lon_e7) * 1e-7,
            f64::from(alt_mm) * 1e-3,
        )
    }

    /// Check finiteness, |lat| ≤ 90° and the altitude sanity range.
    pub fn validate(&self) -> Result<(), GeodesyError> {
        for (field, value) in [
            ("latitude", self.lat_deg),
            ("longitude", self.lon_deg),
            ("altitude", self.alt_m),
        ] {
            if !value.is_finite() {
                return Err(GeodesyError::NonFinite { field, value });
            }
        }
        if self.lat_deg.abs() > 90.0 {
            return Err(GeodesyError::LatitudeOutOfRange(self.lat_deg));
        }
        if !(ALT_MIN_M..=ALT_MAX_M).contains(&self.alt_m) {
            return Err(GeodesyError::AltitudeOutOfRange(self.alt_m));
        }
        Ok(())
    }

    /// ECEF position \[m\] (no validation; see [`geodetic_to_ecef`]).
    pub fn to_ecef(&self) -> Vector3<f64> {
        let (phi, lam) = (self.lat_deg.to_radians(), self.lon_deg.to_radians());
        let (sp, cp) = phi.sin_cos();
        let (sl, cl) = lam.sin_cos();
        let n = WGS84_A / (1.0 - WGS84_E2 * sp * sp).sqrt();
        Vector3::new(
            (n + self.alt_m) * cp * cl,
            (n + self.alt_m) * cp * sl,
            (n * (1.0 - WGS84_E2) + self.alt_m) * sp,
        )
    }
}

/// Geodetic → ECEF \[m\], validating the input.
pub fn geodetic_to_ecef(g: &Geodetic) -> Result<Vector3<f64>, GeodesyError> {
    g.validate()?;
    Ok(g.to_ecef())
}

/// ECEF \[m\] → geodetic (exact closed form, Vermeille 2002). Longitude in (-180, 180].
pub fn ecef_to_geodetic(ecef: &Vector3<f64>) -> Result<Geodetic, GeodesyError> {
    for (field, value) in [("ECEF x", ecef.x), ("ECEF y", ecef.y), ("ECEF z", ecef.z)] {
        if !value.is_finite() {
            return Err(GeodesyError::NonFinite { field, value });
        }
    }
    let (x, y, z) = (ecef.x, ecef.y, ecef.z);
    let a2 = WGS84_A * WGS84_A;
    let e2 = WGS84_E2;
    let e4 = e2 * e2;
    let rho = x.hypot(y);
    let p = rho * rho / a2;
    let q = (1.0 - e2) * z * z / a2;
    let r = (p + q - e4) / 6.0;
    if r <= 0.0 {
        // Inside the evolute's neighbourhood (≈ 43 km of the centre).
        return Err(GeodesyError::NearEarthCentre);
    }
    let s = e4 * p * q / (4.0 * r * r * r);
    let t = (1.0 + s + (s * (2.0 + s)).sqrt()).cbrt();
    let u = r * (1.0 + t + 1.0 / t);
    let v = (u * u + e4 * q).sqrt();
    let w = e2 * (u + v - q) / (2.0 * v);
    let k = (u + v + w * w).sqrt() - w;
    let d = k * rho / (k + e2);
    let dz = d.hypot(z);
    let lat = 2.0 * z.atan2(d + dz);
    let lon = y.atan2(x);
    let h = (k + e2 - 1.0) / k * dz;
    let lon_deg = lon.to_degrees();
    // atan2 gives [-π, π]; fold −180 to +180 so the range is (-180, 180].
    let lon_deg = if lon_deg <= -180.0 {
        lon_deg + 360.0
    } else {
        lon_deg
    };
    Ok(Geodetic {
        lat_deg: lat.to_degrees(),
        lon_deg,
        alt_m: h,
    })
}

/// Rotation taking ECEF vector components to ENU components at (lat, lon) \[deg\].
/// Rows are the east, north and up unit vectors expressed in ECEF.
pub fn rot_ecef_to_enu(lat_deg: f64, lon_deg: f64) -> Matrix3<f64> {
    let (sp, cp) = lat_deg.to_radians().sin_cos();
    let (sl, cl) = lon_deg.to_radians().sin_cos();
    let east = RowVector3::new(-sl, cl, 0.0);
    let north = RowVector3::new(-sp * cl, -sp * sl, cp);
    let up = RowVector3::new(cp * cl, cp * sl, sp);
    Matrix3::from_rows(&[east, north, up])
}

/// ENU → NED for a position or a velocity: (e, n, u) ↦ (n, e, −u).
pub fn enu_to_ned(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// NED → ENU for a position or a velocity: (n, e, d) ↦ (e, n, −d).
pub fn ned_to_enu(v: &Vector3<f64>) -> Vector3<f64> {
    Vector3::new(v.y, v.x, -v.z)
}

/// MAVLink `GLOBAL_POSITION_INT` velocity (vx, vy, vz in cm/s **north, east, down**)
/// → ENU velocity [m/s] (in the vehicle's local level frame; see
/// [`LocalFrame::local_to_site_rotation`] for the exact rotation into the site frame).
pub fn mavlink_vel_ned_cms_to_enu(vx: i16, vy: i16, vz: i16) -> Vector3<f64> {
    ned_to_enu(&Vector3::new(
        f64::from(vx) * 0.01,
        f64::from(vy) * 0.01,
        f64::from(vz) * 0.01,
    ))
}

/// The site's local ENU frame (SPEC §1 frame *n*), origin at the array reference element.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalFrame {
    site: Geodetic,
    origin_ecef: Vector3<f64>,
    /// ECEF → ENU rotation at the site.
    r_ecef_to_enu: Matrix3<f64>,
}

impl LocalFrame {
    /// A local frame about a validated site.
    pub fn new(site: Geodetic) -> Result<Self, GeodesyError> {
        let origin_ecef = geodetic_to_ecef(&site)?;
        Ok(LocalFrame {
            site,
            origin_ecef,
            r_ecef_to_enu: rot_ecef_to_enu(site.lat_deg, site.lon_deg),
        })
    }

    /// The site (origin) as given.
    pub fn site(&self) -> Geodetic {
        self.site
    }

    /// The origin in ECEF \[m\].
    pub fn origin_ecef(&self) -> Vector3<f64> {
        self.origin_ecef
    }

    /// ECEF → ENU rotation at the site (rows: east, north, up in ECEF).
    pub fn rot_ecef_to_enu(&self) -> Matrix3<f64> {
        self.r_ecef_to_enu
    }

    /// ECEF point → site ENU \[m\].
    pub fn ecef_to_enu(&self, ecef: &Vector3<f64>) -> Vector3<f64> {
        self.r_ecef_to_enu * (ecef - self.origin_ecef)
    }

    /// Site ENU \[m\] → ECEF point.
    pub fn enu_to_ecef(&self, enu: &Vector3<f64>) -> Vector3<f64> {
        self.origin_ecef + self.r_ecef_to_enu.transpose() * enu
    }

    /// Geodetic → site ENU \[m\]. Expects a validated [`Geodetic`] (non-finite input
    /// propagates as NaN); use [`LocalFrame::try_to_enu`] for untrusted input.
    pub fn to_enu(&self, g: &Geodetic) -> Vector3<f64> {
        self.ecef_to_enu(&g.to_ecef())
    }

    /// Geodetic → site ENU \[m\], validating the input.
    pub fn try_to_enu(&self, g: &Geodetic) -> Result<Vector3<f64>, GeodesyError> {
        Ok(self.ecef_to_enu(&geodetic_to_ecef(g)?))
    }

    /// Site ENU \[m\] → geodetic. A non-finite input yields a NaN-filled result; use
    /// [`LocalFrame::try_to_geodetic`] for untrusted input.
    pub fn to_geodetic(&self, enu: &Vector3<f64>) -> Geodetic {
        self.try_to_geodetic(enu).unwrap_or(Geodetic {
            lat_deg: f64::NAN,
            lon_deg: f64::NAN,
            alt_m: f64::NAN,
        })
    }

    /// Site ENU \[m\] → geodetic, with an error for non-finite input.
    pub fn try_to_geodetic(&self, enu: &Vector3<f64>) -> Result<Geodetic, GeodesyError> {
        ecef_to_geodetic(&self.enu_to_ecef(enu))
    }

    /// ENU → NED about the same origin (positions or velocities).
    pub fn enu_to_ned(&self, v: &Vector3<f64>) -> Vector3<f64> {
        enu_to_ned(v)
    }

    /// NED → ENU about the same origin (positions or velocities).
    pub fn ned_to_enu(&self, v: &Vector3<f64>) -> Vector3<f64> {
        ned_to_enu(v)
    }

    /// Rotation taking a vector expressed in the local-level ENU frame **at the point
    /// `at_enu`** (e.g. a vehicle's velocity or attitude reference, which MAVLink gives
    /// in the vehicle's own NED) into the site ENU frame. The two frames differ by the
    /// angle between the ellipsoid normals, ≈ r/R (0.009° per km of range); this is
    /// the exact correction. Returns the identity for non-finite input.
    pub fn local_to_site_rotation(&self, at_enu: &Vector3<f64>) -> Matrix3<f64> {
        match self.try_to_geodetic(at_enu) {
            Ok(g) => self.r_ecef_to_enu * rot_ecef_to_enu(g.lat_deg, g.lon_deg).transpose(),
            Err(_) => Matrix3::identity(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equator_and_pole_axes() {
        let e = Geodetic::new(0.0, 0.0, 0.0).unwrap().to_ecef();
        assert!((e - Vector3::new(WGS84_A, 0.0, 0.0)).norm() < 1e-9);
        let p = Geodetic::new(90.0, 0.0, 0.0).unwrap().to_ecef();
        assert!((p.z - WGS84_B).abs() < 1e-8 && p.x.abs() < 1e-6);
        let g = ecef_to_geodetic(&Vector3::new(0.0, 0.0, -WGS84_B - 10.0)).unwrap();
        assert!((g.lat_deg + 90.0).abs() < 1e-12 && (g.alt_m - 10.0).abs() < 1e-8);
        let g = ecef_to_geodetic(&Vector3::new(-WGS84_A - 5.0, 0.0, 0.0)).unwrap();
        assert!((g.lon_deg - 180.0).abs() < 1e-12 && (g.alt_m - 5.0).abs() < 1e-8);
    }

    #[test]
    fn validation() {
        assert!(matches!(
            Geodetic::new(90.5, 0.0, 0.0),
            Err(GeodesyError::LatitudeOutOfRange(_))
        ));
        assert!(matches!(
            Geodetic::new(f64::NAN, 0.0, 0.0),
            Err(GeodesyError::NonFinite { .. })
        ));
        assert!(matches!(
            Geodetic::new(0.0, 0.0, -2.0e6),
            Err(GeodesyError::AltitudeOutOfRange(_))
        ));
        assert!(matches!(
            ecef_to_geodetic(&Vector3::new(1000.0, 0.0, 0.0)),
            Err(GeodesyError::NearEarthCentre)
        ));
        let g = Geodetic::from_mavlink(473_977_420, 85_455_940, 488_000).unwrap();
        assert!((g.lat_deg - 47.397742).abs() < 1e-12 && (g.alt_m - 488.0).abs() < 1e-12);
    }
}
