//! Frames and angles: the GS array frame, spatial angles (u, v), azimuth/elevation, the UAV attitude DCM and the UAV departure cosine u_a.
//!
//! # Conventions
//! - Site frame *n*: ENU (x east, y north, z up), origin at the array reference
//!   element (see [`crate::geodesy`]). NED is (north, east, down) about the same origin.
//! - **Array frame** *g*: the UPA lies in its xy-plane, boresight = +z. Its orientation
//!   is an [`ArrayMount`]: first `yaw` about Up (x-axis measured from East toward
//!   North), then `tilt` about the (yawed) array x-axis so that the boresight leans from
//!   zenith toward the array's +y. Default 0/0: boresight up, x east, y north.
//! - **Spatial angles**: for a line of sight d (array → UAV) expressed in the array
//!   frame, (u, v) = (d_x, d_y)/‖d‖ (SPEC §1, paper (uv_n)); w = d_z/‖d‖ ≥ 0 in front
//!   of the array.
//! - **Azimuth / elevation** (beam commands): compass azimuth from North, clockwise,
//!   in [0, 360); elevation above the local horizon, in [−90, 90]; degrees.
//! - **Attitude**: MAVLink `ATTITUDE` roll φ, pitch θ, yaw ψ \[rad\], aeronautical ZYX in
//!   the vehicle's NED frame: yaw from North clockwise (nose east = +90°), pitch nose-up
//!   positive, roll right-wing-down positive. The nav→body DCM is the paper's
//!   C = T3(roll)·T2(pitch)·T1(yaw).
//! - **ENU heading vs NED yaw**: the motion model's heading φ_v is the ENU course angle
//!   from East counter-clockwise; yaw = π/2 − φ_v ([`yaw_from_enu_heading`]).
//! - **Departure cosine**: b = C·(p_G − p_U) in NED (body-frame direction to the GS),
//!   u_a = b_x/‖b‖: full 3-D, nothing dropped. Roll is a rotation about the body x-axis,
//!   which is the ULA axis, so u_a is exactly independent of roll; pitch and yaw matter.
use crate::geodesy::{enu_to_ned, LocalFrame};
use nalgebra::{Matrix3, RowVector3, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Wrap an angle \[rad\] to (−π, π].
pub fn wrap_pi(a: f64) -> f64 {
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w <= -PI {
        w + TAU
    } else {
        w
    }
}

/// Wrap an angle \[deg\] to [0, 360).
pub fn wrap_360(a: f64) -> f64 {
    let w = a.rem_euclid(360.0);
    if w >= 360.0 {
        0.0
    } else {
        w
    }
}

/// NED yaw \[rad\] (from North, clockwise) of a course with ENU heading φ_v \[rad\]
/// (from East, counter-clockwise): ψ = π/2 − φ_v, wrapped to (−π, π].
pub fn yaw_from_enu_heading(heading: f64) -> f64 {
    wrap_pi(FRAC_PI_2 - heading)
}

/// ENU heading \[rad\] (from East, counter-clockwise) of a NED yaw ψ \[rad\]:
/// φ_v = π/2 − ψ, wrapped to (−π, π].
pub fn enu_heading_from_yaw(yaw: f64) -> f64 {
    wrap_pi(FRAC_PI_2 - yaw)
}

// ---------------------------------------------------------------------------
// Array frame
// ---------------------------------------------------------------------------

/// Orientation of the GS array relative to the site ENU frame (config).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ArrayMount {
    /// Yaw of the array x-axis about Up, from East toward North \[deg\].
    pub yaw_deg: f64,
    /// Tilt of the boresight from zenith \[deg\], a rotation about the array x-axis that
    /// leans the boresight toward the array's +y. 0 = boresight straight up.
    pub tilt_deg: f64,
}

impl Default for ArrayMount {
    fn default() -> Self {
        ArrayMount {
            yaw_deg: 0.0,
            tilt_deg: 0.0,
        }
    }
}

impl ArrayMount {
    /// The mount whose boresight points at compass azimuth `az_deg` (from North,
    /// clockwise) and elevation `el_deg` above the horizon: tilt = 90° − el, yaw = −az
    /// (wrapped to (−180, 180]). The boresight leans toward the array's +y, which is
    /// horizontal at compass `az_deg`; the array x-axis is horizontal at compass
    /// `az_deg + 90°` (to the right when facing the boresight). For el = 90° the
    /// boresight is up and the x-axis is still yawed by −az.
    pub fn from_boresight(az_deg: f64, el_deg: f64) -> Self {
        let yaw = wrap_pi((-az_deg).to_radians()).to_degrees();
        ArrayMount {
            yaw_deg: yaw,
            tilt_deg: 90.0 - el_deg,
        }
    }

    /// Rotation taking array-frame components to ENU components (columns: the array
    /// x, y, z axes expressed in ENU).
    pub fn rot_array_to_enu(&self) -> Matrix3<f64> {
        let (sy, cy) = self.yaw_deg.to_radians().sin_cos();
        let (st, ct) = self.tilt_deg.to_radians().sin_cos();
        let x = Vector3::new(cy, sy, 0.0);
        let y = Vector3::new(-ct * sy, ct * cy, -st);
        let z = Vector3::new(-st * sy, st * cy, ct);
        Matrix3::from_columns(&[x, y, z])
    }

    /// Rotation taking ENU components to array-frame components.
    pub fn rot_enu_to_array(&self) -> Matrix3<f64> {
        self.rot_array_to_enu().transpose()
    }

    /// The array frame with its rotation precomputed.
    pub fn frame(&self) -> ArrayFrame {
        ArrayFrame::new(*self)
    }
}

/// The GS array frame: an [`ArrayMount`] with its rotation cached.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArrayFrame {
    mount: ArrayMount,
    r_a2e: Matrix3<f64>,
}

impl Default for ArrayFrame {
    fn default() -> Self {
        ArrayFrame::new(ArrayMount::default())
    }
}

impl ArrayFrame {
    /// Cache the rotation of a mount.
    pub fn new(mount: ArrayMount) -> Self {
        ArrayFrame {
            mount,
            r_a2e: mount.rot_array_to_enu(),
        }
    }

    /// This frame with the physical array rotated by `r` in its own axes
    /// (array-frame components of the rotated array → this frame's): a
    /// mount error (or its estimate) on top of the configured mount.
    pub fn rotated(&self, r: &Matrix3<f64>) -> ArrayFrame {
        ArrayFrame { mount: self.mount, r_a2e: self.r_a2e * r }
    }

    /// The mount this frame was built from.
    pub fn mount(&self) -> ArrayMount {
        self.mount
    }

    /// Array → ENU rotation.
    pub fn rot_array_to_enu(&self) -> Matrix3<f64> {
        self.r_a2e
    }

    /// ENU vector → array-frame vector.
    pub fn enu_to_array(&self, v_enu: &Vector3<f64>) -> Vector3<f64> {
        self.r_a2e.transpose() * v_enu
    }

    /// Array-frame vector → ENU vector.
    pub fn array_to_enu(&self, v_array: &Vector3<f64>) -> Vector3<f64> {
        self.r_a2e * v_array
    }

    /// Boresight (array +z) in ENU.
    pub fn boresight_enu(&self) -> Vector3<f64> {
        self.r_a2e.column(2).into_owned()
    }

    /// Direction cosines (u, v, w) in the array frame of an ENU line of sight
    /// d = p_U − p_G. `None` for a zero or non-finite vector. w < 0 means behind the
    /// array plane.
    pub fn direction_cosines(&self, los_enu: &Vector3<f64>) -> Option<Vector3<f64>> {
        unit(&self.enu_to_array(los_enu))
    }

    /// Spatial angles (u, v) = (d_x, d_y)/‖d‖ of an ENU line of sight d = p_U − p_G
    /// (SPEC §1). `None` for a zero or non-finite vector. Does not reject directions
    /// behind the array; check [`ArrayFrame::direction_cosines`]`.z` if that matters.
    pub fn uv(&self, los_enu: &Vector3<f64>) -> Option<(f64, f64)> {
        self.direction_cosines(los_enu).map(|d| (d.x, d.y))
    }

    /// Unit ENU direction of spatial angles (u, v), taking the front hemisphere
    /// w = +√(1 − u² − v²). `None` if u² + v² > 1 (tolerating 1e-12 of round-off) or
    /// the input is not finite.
    pub fn enu_dir_from_uv(&self, u: f64, v: f64) -> Option<Vector3<f64>> {
        array_dir_from_uv(u, v).map(|d| self.r_a2e * d)
    }
}

/// Spatial angles (u, v) = (d_x, d_y)/‖d‖ of a vector already in the array frame.
pub fn spatial_angles(d_array: &Vector3<f64>) -> Option<(f64, f64)> {
    unit(d_array).map(|d| (d.x, d.y))
}

/// Unit array-frame direction (u, v, +√(1 − u² − v²)); `None` if u² + v² > 1
/// (beyond 1e-12 round-off) or non-finite input.
pub fn array_dir_from_uv(u: f64, v: f64) -> Option<Vector3<f64>> {
    if !(u.is_finite() && v.is_finite()) {
        return None;
    }
    let s = u * u + v * v;
    if s > 1.0 + 1e-12 {
        return None;
    }
    Some(Vector3::new(u, v, (1.0 - s).max(0.0).sqrt()))
}

fn unit(v: &Vector3<f64>) -> Option<Vector3<f64>> {
    let n = v.norm();
    (n.is_finite() && n > 0.0).then(|| v / n)
}

/// Compass azimuth [deg, from North clockwise, in [0, 360)] and elevation [deg above
/// the horizon] of an ENU direction. `None` for a zero or non-finite vector. The
/// azimuth of a vertical vector is reported as 0.
pub fn az_el_deg(d_enu: &Vector3<f64>) -> Option<(f64, f64)> {
    let d = unit(d_enu)?;
    let horiz = d.x.hypot(d.y);
    let az = if horiz > 0.0 {
        wrap_360(d.x.atan2(d.y).to_degrees())
    } else {
        0.0
    };
    Some((az, d.z.atan2(horiz).to_degrees()))
}

/// Azimuth and elevation \[deg\] of the array-frame direction with spatial
/// frequencies (u, v): azimuth from the array x-axis towards y, in [0, 360)
/// (0 at boresight), elevation above the array plane = 90° − the angle off
/// boresight = acos(√(u² + v²)) (|(u, v)| > 1, not a direction, clamps to 0°).
pub fn array_az_el_deg(u: f64, v: f64) -> (f64, f64) {
    let az = if u == 0.0 && v == 0.0 { 0.0 } else { wrap_360(v.atan2(u).to_degrees()) };
    (az, u.hypot(v).min(1.0).acos().to_degrees())
}

/// Unit ENU direction of a compass azimuth / elevation \[deg\].
pub fn enu_dir_from_az_el_deg(az_deg: f64, el_deg: f64) -> Vector3<f64> {
    let (sa, ca) = az_deg.to_radians().sin_cos();
    let (se, ce) = el_deg.to_radians().sin_cos();
    Vector3::new(sa * ce, ca * ce, se)
}

// ---------------------------------------------------------------------------
// UAV attitude and departure cosine
// ---------------------------------------------------------------------------

/// Vehicle attitude, MAVLink `ATTITUDE` convention: NED, aeronautical ZYX, radians.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Attitude {
    /// Roll φ \[rad\], right wing down positive.
    pub roll: f64,
    /// Pitch θ \[rad\], nose up positive.
    pub pitch: f64,
    /// Yaw ψ \[rad\], from North clockwise (nose east = +π/2).
    pub yaw: f64,
}

impl Attitude {
    /// An attitude from roll, pitch, yaw \[rad\].
    pub fn new(roll: f64, pitch: f64, yaw: f64) -> Self {
        Attitude { roll, pitch, yaw }
    }

    /// The nav(NED)→body DCM C = T3(roll)·T2(pitch)·T1(yaw).
    pub fn dcm(&self) -> Matrix3<f64> {
        dcm_nav_to_body(self.roll, self.pitch, self.yaw)
    }
}

/// Paper T1(α): frame rotation by yaw α about z.
pub fn t1(yaw: f64) -> Matrix3<f64> {
    let (s, c) = yaw.sin_cos();
    Matrix3::new(c, s, 0.0, -s, c, 0.0, 0.0, 0.0, 1.0)
}

/// Paper T2(β): frame rotation by pitch β about y.
pub fn t2(pitch: f64) -> Matrix3<f64> {
    let (s, c) = pitch.sin_cos();
    Matrix3::new(c, 0.0, -s, 0.0, 1.0, 0.0, s, 0.0, c)
}

/// Paper T3(γ): frame rotation by roll γ about x.
pub fn t3(roll: f64) -> Matrix3<f64> {
    let (s, c) = roll.sin_cos();
    Matrix3::from_rows(&[
        RowVector3::new(1.0, 0.0, 0.0),
        RowVector3::new(0.0, c, s),
        RowVector3::new(0.0, -s, c),
    ])
}

/// nav(NED)→body DCM C = T3(roll)·T2(pitch)·T1(yaw) \[rad\] (paper (coord_trans),
/// aeronautical ZYX): `C * v_ned` gives the body components (x forward, y right wing,
/// z down) of a NED vector.
pub fn dcm_nav_to_body(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
    t3(roll) * t2(pitch) * t1(yaw)
}

/// Departure cosine u_a = b_x/‖b‖, b = C·d_ned, for the NED vector `gs_minus_uav_ned`
/// = p_G − p_U (UAV → GS). `None` for a zero or non-finite vector.
pub fn departure_cosine(
    c_nav_to_body: &Matrix3<f64>,
    gs_minus_uav_ned: &Vector3<f64>,
) -> Option<f64> {
    unit(&(c_nav_to_body * gs_minus_uav_ned)).map(|b| b.x)
}

/// Departure cosine u_a from ENU positions of the GS and the UAV in the **same** site
/// frame plus the UAV attitude (NED). Treats the UAV's local NED as parallel to the
/// site's (error ≈ range/R_earth rad in the vertical, 0.009°/km); use
/// [`departure_cosine_geo`] for the exact version at long range.
pub fn departure_cosine_enu(
    gs_enu: &Vector3<f64>,
    uav_enu: &Vector3<f64>,
    att: &Attitude,
) -> Option<f64> {
    departure_cosine(&att.dcm(), &enu_to_ned(&(gs_enu - uav_enu)))
}

/// Exact departure cosine: as [`departure_cosine_enu`] but the line of sight is first
/// rotated into the local level frame at the UAV (whose NED the attitude refers to).
pub fn departure_cosine_geo(
    frame: &LocalFrame,
    gs_enu: &Vector3<f64>,
    uav_enu: &Vector3<f64>,
    att: &Attitude,
) -> Option<f64> {
    let r_local_to_site = frame.local_to_site_rotation(uav_enu);
    let d_local_enu = r_local_to_site.transpose() * (gs_enu - uav_enu);
    departure_cosine(&att.dcm(), &enu_to_ned(&d_local_enu))
}

/// The rotation of the physical array against the configured one, in the
/// array's own axes (array-frame components of the physical array → the
/// configured array's): yaw about the boresight (z), then tilt about x
/// (leaning the boresight toward +y, as `ArrayMount::tilt_deg`), then roll
/// about y; radians. On the default mount (boresight up) a yaw/tilt error is
/// exactly `ArrayMount { yaw_deg: +yaw, tilt_deg: +tilt }`.
pub fn mount_rotation(ypr: [f64; 3]) -> Matrix3<f64> {
    let z = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), ypr[0]);
    let x = nalgebra::Rotation3::from_axis_angle(&Vector3::x_axis(), -ypr[1]);
    let y = nalgebra::Rotation3::from_axis_angle(&Vector3::y_axis(), ypr[2]);
    (z * x * y).into_inner()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wraps() {
        assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(-PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(0.1) - 0.1).abs() < 1e-15);
        assert_eq!(wrap_360(-90.0), 270.0);
        assert_eq!(wrap_360(360.0), 0.0);
        // nose east: ENU heading 0 ↔ yaw +90°
        assert!((yaw_from_enu_heading(0.0) - FRAC_PI_2).abs() < 1e-15);
        assert!((enu_heading_from_yaw(FRAC_PI_2)).abs() < 1e-15);
        // heading north (π/2 ENU) ↔ yaw 0; heading west ↔ yaw −90°
        assert!(yaw_from_enu_heading(FRAC_PI_2).abs() < 1e-15);
        assert!((yaw_from_enu_heading(PI) + FRAC_PI_2).abs() < 1e-15);
    }
}
