//! The array's field of view and element pattern: which directions the array can serve, and the element gain cosᵠθ (zero behind the array plane) that the emulator applies and the tracker predicts with.
//!
//! A planar array's steering phases depend only on (u, v), so a direction
//! behind the plane, (u, v, −w), looks exactly like its mirror image in
//! front: the pilots cannot tell them apart and a beam "toward" it points
//! at the mirror. The elements themselves (patches over a ground plane)
//! radiate little toward the horizon of the plane and nothing behind it;
//! `cosᵠθ` of the off-boresight angle θ is the usual model (q = 0: an
//! isotropic element in front of a ground plane).
use serde::{Deserialize, Serialize};

/// The array's field of view (config `[tracker] fov_deg`, `element_exponent`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FieldOfView {
    /// Largest off-boresight angle the array serves (deg, 0 < · ≤ 90).
    pub max_off_boresight_deg: f64,
    /// Element power pattern exponent q in cosᵠθ (0 = isotropic in front).
    pub element_exponent: f64,
}

impl Default for FieldOfView {
    /// 85° off boresight: the 5° minimum elevation of a zenith-facing array.
    fn default() -> Self {
        FieldOfView { max_off_boresight_deg: 85.0, element_exponent: 0.0 }
    }
}

/// Where a direction lies relative to the field of view.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Coverage {
    Inside,
    /// In front of the array plane but further off boresight than the limit.
    BeyondScan,
    /// Behind the array plane (or in it): the mirror-image side.
    Behind,
}

/// cos θ off boresight of an array-frame direction, `None` behind the
/// plane (or in it, or no direction at all).
fn cos_off_boresight(dir_array: &nalgebra::Vector3<f64>) -> Option<f64> {
    let r = dir_array.norm();
    (r > 0.0 && dir_array.z > 0.0).then(|| dir_array.z / r)
}

impl FieldOfView {
    /// Coverage of a direction given in the array frame (any length > 0).
    pub fn coverage(&self, dir_array: &nalgebra::Vector3<f64>) -> Coverage {
        match cos_off_boresight(dir_array) {
            None => Coverage::Behind,
            Some(c) if c < self.max_off_boresight_deg.to_radians().cos() => Coverage::BeyondScan,
            Some(_) => Coverage::Inside,
        }
    }

    /// Element power gain toward an array-frame direction, relative to
    /// boresight: cosᵠθ in front, 0 behind the plane.
    pub fn element_gain(&self, dir_array: &nalgebra::Vector3<f64>) -> f64 {
        match cos_off_boresight(dir_array) {
            None => 0.0,
            Some(_) if self.element_exponent == 0.0 => 1.0,
            Some(c) => c.powf(self.element_exponent),
        }
    }

    /// The nearest direction (u, v) inside the field of view along the same
    /// azimuth: (u, v) scaled down to sin(limit) when it lies beyond it.
    pub fn clamp_uv(&self, uv: [f64; 2]) -> [f64; 2] {
        let s = uv[0].hypot(uv[1]);
        let lim = self.max_off_boresight_deg.to_radians().sin();
        if s > lim && s > 0.0 {
            [uv[0] * lim / s, uv[1] * lim / s]
        } else {
            uv
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn coverage_and_element_gain_follow_the_off_boresight_angle() {
        let f = FieldOfView { max_off_boresight_deg: 60.0, element_exponent: 1.5 };
        let at = |deg: f64| Vector3::new(deg.to_radians().sin(), 0.0, deg.to_radians().cos());
        assert_eq!(f.coverage(&at(10.0)), Coverage::Inside);
        assert_eq!(f.coverage(&at(59.9)), Coverage::Inside);
        assert_eq!(f.coverage(&at(60.1)), Coverage::BeyondScan);
        assert_eq!(f.coverage(&at(99.5)), Coverage::Behind);
        assert!((f.element_gain(&at(60.0)) - 0.5f64.powf(1.5)).abs() < 1e-12);
        assert_eq!(f.element_gain(&at(99.5)), 0.0);
        assert_eq!(FieldOfView::default().element_gain(&at(80.0)), 1.0);
        // Clamped onto the limit's circle, same azimuth.
        let c = f.clamp_uv([0.9, 0.3]);
        assert!((c[0].hypot(c[1]) - 60f64.to_radians().sin()).abs() < 1e-12);
        assert!((c[1] / c[0] - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(f.clamp_uv([0.1, 0.2]), [0.1, 0.2]);
    }
}
