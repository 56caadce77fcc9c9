//! The physical installation of the GS array (SPEC §9 site and mount errors): where the array truly stands and how it is truly oriented, against the configured site and [`ArrayMount`].
//!
//! # Conventions
//! - Positions are in the **configured** site's ENU (the origin is the
//!   configured array element, the frame every fix and truth sample uses).
//!   The true array element sits at `site_error_enu_m` in that frame, so a
//!   UAV at p is seen along p − site_error.
//! - The physical frame is the configured one turned by the mount error in
//!   the array's own axes ([`mount_rotation`], the convention the tracker's
//!   calibration reports in): yaw about the boresight, tilt about x (leaning
//!   the boresight toward +y, as `ArrayMount::tilt_deg`), roll about y;
//!   R_phys = R_mount · M(yaw, tilt, roll). On the default zenith mount yaw is
//!   the compass error, tilt and roll the two tilts.
//! - The UAV's EGI precoder still aims at the configured site (it knows no
//!   better); its true departure cosine u_a is toward the true array.
use super::params::Impairments;
use crate::frames::{mount_rotation, spatial_angles, ArrayMount, Attitude};
use crate::frontend::geometry::{LinkGeometry, Precoder};
use nalgebra::{Matrix3, Vector3};

/// The true array origin and orientation (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Installation {
    /// The true array element in the configured site's ENU (m).
    pub site_error_enu: Vector3<f64>,
    /// Physical array frame → ENU (columns: the physical x, y, boresight).
    r_a2e: Matrix3<f64>,
}

impl Installation {
    /// The configured mount and site, exactly.
    pub fn ideal(configured: ArrayMount) -> Self {
        Installation { site_error_enu: Vector3::zeros(), r_a2e: configured.rot_array_to_enu() }
    }

    /// The installation `imp` describes around the configured mount.
    pub fn new(configured: ArrayMount, imp: &Impairments) -> Self {
        let m = mount_rotation(imp.mount_error_deg.map(f64::to_radians));
        Installation { site_error_enu: Vector3::from(imp.site_error_enu_m), r_a2e: configured.rot_array_to_enu() * m }
    }

    /// Physical array frame → ENU rotation.
    pub fn rot_array_to_enu(&self) -> Matrix3<f64> {
        self.r_a2e
    }

    /// The vector from the true array to `pos_enu` (configured-site ENU),
    /// in the physical array frame.
    pub fn to_array(&self, pos_enu: &Vector3<f64>) -> Vector3<f64> {
        self.r_a2e.transpose() * (pos_enu - self.site_error_enu)
    }

    /// The true link geometry of a UAV at `pos_enu` (configured-site ENU):
    /// (u, v) of its direction from the true array in the physical frame,
    /// u_a toward the true array, û_a per `precoder` (module docs). `None`
    /// when the UAV is at the array.
    pub fn geometry(&self, pos_enu: &Vector3<f64>, attitude: &Attitude, precoder: Precoder) -> Option<LinkGeometry> {
        let (u, v) = spatial_angles(&self.to_array(pos_enu))?;
        LinkGeometry::with_arrival(u, v, &self.site_error_enu, pos_enu, attitude, precoder)
    }
}


#[cfg(test)]
mod tests {
    use super::*;
    use crate::frontend::geometry::LinkGeometry;

    fn mount_err(e: [f64; 3]) -> Impairments {
        Impairments { mount_error_deg: e, ..Default::default() }
    }

    /// Rodrigues: `x` rotated by `a` about the unit axis `k`.
    fn rodrigues(x: &Vector3<f64>, k: &Vector3<f64>, a: f64) -> Vector3<f64> {
        x * a.cos() + k.cross(x) * a.sin() + k * k.dot(x) * (1.0 - a.cos())
    }

    const P: [f64; 3] = [180.0, -75.0, 90.0];

    #[test]
    fn ideal_installation_is_the_configured_frame() {
        let m = ArrayMount { yaw_deg: 30.0, tilt_deg: 50.0 };
        let p = Vector3::from(P);
        let att = Attitude::new(0.1, -0.05, 1.2);
        let a = Installation::ideal(m).geometry(&p, &att, Precoder::Aligned).expect("geometry");
        let b = LinkGeometry::from_truth(&m.frame(), &p, &att, Precoder::Aligned).expect("geometry");
        assert_eq!(a, b);
        assert_eq!(Installation::new(m, &Impairments::default()), Installation::ideal(m));
    }

    /// The mount error turns the configured frame in its own axes, by
    /// Rodrigues' formula one rotation after the other: yaw δy about the
    /// boresight, then tilt δt about the new x (−δt: the boresight leans
    /// toward +y), then roll δr about the newest y; (u, v) are the UAV's
    /// direction on the turned x and y axes.
    #[test]
    fn mount_error_turns_the_frame_in_its_own_axes() {
        let p = Vector3::from(P);
        let d = p.normalize();
        for mount in [ArrayMount::default(), ArrayMount { yaw_deg: -25.0, tilt_deg: 70.0 }] {
            for err in [[2.5f64, 0.0, 0.0], [0.0, 1.5, 0.0], [0.0, 0.0, -3.0], [2.0, 1.0, 0.5]] {
                let r = mount.rot_array_to_enu();
                let mut axes = [0, 1, 2].map(|k| r.column(k).into_owned());
                for (axis, angle) in [(2usize, err[0]), (0, -err[1]), (1, err[2])] {
                    let k = axes[axis];
                    axes = axes.map(|w| rodrigues(&w, &k, angle.to_radians()));
                }
                let g = Installation::new(mount, &mount_err(err)).geometry(&p, &Attitude::default(), Precoder::Aligned).expect("g");
                let g0 = Installation::ideal(mount).geometry(&p, &Attitude::default(), Precoder::Aligned).expect("g");
                assert!((g.u - d.dot(&axes[0])).abs() < 1e-12 && (g.v - d.dot(&axes[1])).abs() < 1e-12, "{mount:?} {err:?}: {g:?}");
                assert_eq!(g.u_a, g0.u_a, "the UAV side does not see the mount");
            }
        }
        // On the zenith mount a yaw error is the compass error: the same as
        // configuring the array yawed by it.
        let yawed = ArrayMount { yaw_deg: 2.5, tilt_deg: 0.0 };
        let g = Installation::new(ArrayMount::default(), &mount_err([2.5, 0.0, 0.0])).geometry(&p, &Attitude::default(), Precoder::Aligned).expect("g");
        let want = Installation::ideal(yawed).geometry(&p, &Attitude::default(), Precoder::Aligned).expect("g");
        assert!((g.u - want.u).abs() < 1e-12 && (g.v - want.v).abs() < 1e-12);
    }

    /// The direction is the one from the shifted origin: a UAV placed at
    /// site_error + r·(known array-frame direction) shows that direction;
    /// u_a is toward the true array, the EGI precoder aims at the origin.
    #[test]
    fn site_error_shifts_the_origin() {
        let mount = ArrayMount { yaw_deg: 10.0, tilt_deg: 30.0 };
        let s = [1.5, -2.0, 0.7];
        let inst = Installation::new(mount, &Impairments { site_error_enu_m: s, ..Default::default() });
        let (u, v) = (0.21, -0.33);
        let w = (1.0f64 - u * u - v * v).sqrt();
        let p = Vector3::from(s) + mount.rot_array_to_enu() * Vector3::new(u, v, w) * 250.0;
        let att = Attitude::new(0.0, 0.1, -0.4);
        let pre = Precoder::Egi { pos_enu: p, attitude: att };
        let g = inst.geometry(&p, &att, pre).expect("g");
        assert!((g.u - u).abs() < 1e-12 && (g.v - v).abs() < 1e-12, "{g:?}");
        let ua_true = crate::frames::departure_cosine_enu(&Vector3::from(s), &p, &att).expect("u_a");
        let ua_conf = crate::frames::departure_cosine_enu(&Vector3::zeros(), &p, &att).expect("u_a");
        assert_eq!((g.u_a, g.u_a_hat), (ua_true, ua_conf));
        assert!((ua_true - ua_conf).abs() > 1e-4, "the test must separate the two");
    }
}
