//! What the raw flight data says about the UAV's direction at block time: the newest fix carried forward, its uncertainty, and the angular rate its velocity implies.
//!
//! The tracker builds this from the newest GPS fix itself, not from its
//! predictor's output, so a scheme that fuses it into its own filter does not
//! count its own beam estimates twice (the predictors feed them back).
use crate::frames::ArrayFrame;
use crate::tracker::PositionFix;
use nalgebra::Vector3;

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
        let uv_of = |p: &Vector3<f64>| {
            let d = frame.enu_to_array(p);
            let r = d.norm();
            (r > 0.0).then(|| [d.x / r, d.y / r])
        };
        let uv = uv_of(&pos)?;
        let range_m = pos.norm();
        // Jacobian of (u, v) wrt the horizontal ENU position, by central
        // differences (smooth map, 10 cm steps at ≥ metres of range).
        let h = 0.1_f64.min(range_m * 1e-3).max(1e-6);
        let mut jac = [[0.0; 2]; 2];
        for (axis, e) in [Vector3::x(), Vector3::y()].iter().enumerate() {
            let (a, b) = (uv_of(&(pos + e * h))?, uv_of(&(pos - e * h))?);
            for k in 0..2 {
                jac[k][axis] = (a[k] - b[k]) / (2.0 * h);
            }
        }
        // The vertical velocity moves the direction too (climbs, descents).
        let dz = {
            let e = Vector3::z();
            let (a, b) = (uv_of(&(pos + e * h))?, uv_of(&(pos - e * h))?);
            [(a[0] - b[0]) / (2.0 * h), (a[1] - b[1]) / (2.0 * h)]
        };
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
