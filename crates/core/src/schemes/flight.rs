//! What the raw flight data says about the UAV's direction at block time: the newest fix carried forward, its uncertainty, and the angular rate its velocity implies.
//!
//! The tracker builds this from the newest GPS fix itself, not from its
//! predictor's output, so a scheme that fuses it into its own filter does not
//! count its own beam estimates twice (the predictors feed them back).
use crate::frames::ArrayFrame;
use crate::sensors::GpsFix as PositionFix;
use nalgebra::Matrix3;

/// How much the tracker trusts the flight data (per horizontal axis, ENU).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightNoise {
    /// GPS position σ (m).
    pub pos_m: f64,
    /// GPS velocity σ (m/s).
    pub vel_mps: f64,
    /// How far the true velocity wanders from a held one (m/s, stationary
    /// σ) and how long a departure lasts (s): the manoeuvres between fixes.
    pub wander_mps: f64,
    pub wander_tau_s: f64,
}

/// The flight data's direction at a block, in the array frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightPrior {
    /// Time of the newest fix (s): it changes when a new fix arrived.
    pub fix_t: f64,
    /// The fix's direction, carried to the block time with its velocity.
    pub uv: [f64; 2],
    /// Per-axis σ of that direction from the fix's position noise.
    pub std: [f64; 2],
    /// d(u, v)/dt implied by the fix's velocity (per s), its σ from the
    /// velocity noise, and the σ of the true rate's wander about it.
    pub rate: [f64; 2],
    pub rate_std: [f64; 2],
    pub wander_std: [f64; 2],
    /// Correlation time of the wander (s).
    pub wander_tau_s: f64,
    /// Range to the carried fix (m).
    pub range_m: f64,
}

impl FlightPrior {
    /// From the newest fix at block time `t`; `None` when the fix is at the
    /// array (no direction).
    pub fn from_fix(frame: &ArrayFrame, fix: &PositionFix, t: f64, noise: FlightNoise) -> Option<Self> {
        let pos = fix.pos_enu + fix.vel_enu * (t - fix.t);
        let d = frame.enu_to_array(&pos);
        let range_m = d.norm();
        if !(range_m > 0.0 && range_m.is_finite()) {
            return None;
        }
        let dir = d / range_m;
        let uv = [dir.x, dir.y];
        // Jacobian of the unit direction wrt the ENU position:
        // ∂r̂/∂p = (I − r̂r̂ᵀ)·R_enu→array / r; rows 0 and 1 are u and v.
        let j = (Matrix3::identity() - dir * dir.transpose()) * frame.rot_array_to_enu().transpose() / range_m;
        let jac = [[j[(0, 0)], j[(0, 1)]], [j[(1, 0)], j[(1, 1)]]];
        // The vertical velocity moves the direction too (climbs, descents).
        let dz = [j[(0, 2)], j[(1, 2)]];
        let horiz = |k: usize, s: f64| s * jac[k][0].hypot(jac[k][1]);
        let rate = [0, 1].map(|k| jac[k][0] * fix.vel_enu.x + jac[k][1] * fix.vel_enu.y + dz[k] * fix.vel_enu.z);
        Some(FlightPrior {
            fix_t: fix.t,
            uv,
            std: [0, 1].map(|k| horiz(k, noise.pos_m)),
            rate,
            rate_std: [0, 1].map(|k| horiz(k, noise.vel_mps)),
            wander_std: [0, 1].map(|k| horiz(k, noise.wander_mps)),
            wander_tau_s: noise.wander_tau_s,
            range_m,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::ArrayMount;
    use nalgebra::Vector3;

    /// The analytic rate is the time derivative of the carried direction
    /// (central differences), on a tilted, yawed array with a climbing UAV;
    /// σ scales like the rate's Jacobian (one metre moves the direction by
    /// the σ for 1 m).
    #[test]
    fn rate_and_sigma_match_finite_differences() {
        let frame = ArrayMount { yaw_deg: 30.0, tilt_deg: 20.0 }.frame();
        let vel = Vector3::new(12.0, -7.0, 1.5);
        let fix = PositionFix { t: 0.0, pos_enu: Vector3::new(80.0, 40.0, 150.0), vel_enu: vel };
        let noise = FlightNoise { pos_m: 1.0, vel_mps: 0.1, wander_mps: 2.0, wander_tau_s: 0.2 };
        let at = |t: f64| FlightPrior::from_fix(&frame, &fix, t, noise).expect("direction");
        let (h, p) = (1e-4, at(0.3));
        for k in 0..2 {
            let fd = (at(0.3 + h).uv[k] - at(0.3 - h).uv[k]) / (2.0 * h);
            assert!((p.rate[k] - fd).abs() < 1e-8, "axis {k}: {} vs {fd}", p.rate[k]);
        }
        // σ for 1 m horizontally: the norm of the horizontal Jacobian row.
        let dir = |q: Vector3<f64>| {
            let d = frame.enu_to_array(&q);
            [d.x / d.norm(), d.y / d.norm()]
        };
        let q = fix.pos_enu + vel * 0.3;
        for k in 0..2 {
            let gx = (dir(q + Vector3::x() * h)[k] - dir(q - Vector3::x() * h)[k]) / (2.0 * h);
            let gy = (dir(q + Vector3::y() * h)[k] - dir(q - Vector3::y() * h)[k]) / (2.0 * h);
            assert!((p.std[k] - gx.hypot(gy)).abs() < 1e-8, "axis {k}: {} vs {}", p.std[k], gx.hypot(gy));
        }
    }

    /// A fix straight above a zenith-facing array moving east: u grows at
    /// v_e/r, v stays, and a 5 m position σ is 5/r in both cosines.
    #[test]
    fn overhead_fix_closed_form() {
        let frame = ArrayMount::default().frame();
        let fix = PositionFix { t: 0.0, pos_enu: Vector3::new(0.0, 0.0, 200.0), vel_enu: Vector3::new(10.0, 0.0, 0.0) };
        let noise = FlightNoise { pos_m: 5.0, vel_mps: 0.1, wander_mps: 2.0, wander_tau_s: 0.2 };
        let f = FlightPrior::from_fix(&frame, &fix, 0.0, noise).expect("direction");
        let d = frame.enu_to_array(&Vector3::new(1.0, 0.0, 0.0));
        // The array's x axis may be rotated from east: compare magnitudes.
        assert!((f.rate[0].hypot(f.rate[1]) - 10.0 / 200.0).abs() < 1e-6, "{:?}", f.rate);
        assert!((f.std[0] - 5.0 / 200.0).abs() < 1e-6 && (f.std[1] - 5.0 / 200.0).abs() < 1e-6, "{:?}", f.std);
        assert!((f.rate[0] - d.x * 10.0 / 200.0).abs() < 1e-6, "{:?} {d:?}", f.rate);
        assert!((f.range_m - 200.0).abs() < 1e-9);
    }
}
