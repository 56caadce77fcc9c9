//! The replay's truth: the recorded trajectory, smoothly interpolated.
//!
//! Positions: cubic Hermite between consecutive fixes, using the fixes' own
//! velocities as end tangents (C¹, exact at the fixes, and the velocity it
//! implies is the Hermite derivative). Attitude: spherical linear
//! interpolation of the attitude quaternions (so yaw wraps through ±180°
//! the short way and roll/pitch/yaw stay consistent), held at the ends.
//! Inside a gap longer than `max_gap` there is no truth (the caller skips
//! those blocks and counts them): a 6 s radio dropout is not interpolated.
use uavbeam_core::frames::Attitude;
use nalgebra::{UnitQuaternion, Vector3};

/// A position sample with its velocity (ENU, m and m/s).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Knot {
    pub t: f64,
    pub pos: Vector3<f64>,
    pub vel: Vector3<f64>,
}

/// Position and velocity of the truth at a time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthPoint {
    pub t: f64,
    pub pos: Vector3<f64>,
    pub vel: Vector3<f64>,
}

/// Why there is no truth at a time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoTruth {
    /// Before the first or after the last fix.
    OutsideLog,
    /// Between two fixes further apart than `max_gap`.
    Gap,
}

/// The interpolated trajectory.
#[derive(Debug, Clone)]
pub struct Trajectory {
    knots: Vec<Knot>,
    att: Vec<(f64, UnitQuaternion<f64>)>,
    /// Longest interval between fixes that is interpolated (s).
    pub max_gap: f64,
}

/// Samples closer in time than this are the same instant (the later wins).
const SAME_T: f64 = 1e-4;

impl Trajectory {
    /// Build from fixes and attitude samples (any order; sorted by time,
    /// near-duplicate times merged, non-finite samples dropped).
    pub fn new(mut knots: Vec<Knot>, attitudes: Vec<(f64, [f64; 3])>, max_gap: f64) -> Self {
        knots.retain(|k| k.t.is_finite() && k.pos.iter().chain(k.vel.iter()).all(|x| x.is_finite()));
        knots.sort_by(|a, b| a.t.total_cmp(&b.t));
        let mut merged: Vec<Knot> = Vec::with_capacity(knots.len());
        for k in knots {
            match merged.last_mut() {
                Some(last) if k.t - last.t < SAME_T => *last = k,
                _ => merged.push(k),
            }
        }
        let mut att: Vec<(f64, UnitQuaternion<f64>)> = attitudes
            .into_iter()
            .filter(|(t, a)| t.is_finite() && a.iter().all(|x| x.is_finite()))
            .map(|(t, [r, p, y])| (t, UnitQuaternion::from_euler_angles(r, p, y)))
            .collect();
        att.sort_by(|a, b| a.0.total_cmp(&b.0));
        att.dedup_by(|b, a| b.0 - a.0 < SAME_T);
        Trajectory { knots: merged, att, max_gap }
    }

    pub fn knots(&self) -> &[Knot] {
        &self.knots
    }

    /// First and last fix time.
    pub fn span(&self) -> Option<(f64, f64)> {
        Some((self.knots.first()?.t, self.knots.last()?.t))
    }

    /// Position and velocity at `t`.
    pub fn at(&self, t: f64) -> Result<TruthPoint, NoTruth> {
        let (first, last) = match (self.knots.first(), self.knots.last()) {
            (Some(a), Some(b)) => (a, b),
            _ => return Err(NoTruth::OutsideLog),
        };
        // (A nanosecond of slack for block times computed as t0 + k·T_p.)
        if !(t >= first.t - 1e-9 && t <= last.t + 1e-9) {
            return Err(NoTruth::OutsideLog);
        }
        let t = t.clamp(first.t, last.t);
        // Index of the first knot after t (≥ 1 since t ≥ first.t).
        let i = self.knots.partition_point(|k| k.t <= t);
        if i >= self.knots.len() {
            return Ok(TruthPoint { t, pos: last.pos, vel: last.vel });
        }
        let (a, b) = (&self.knots[i - 1], &self.knots[i]);
        let h = b.t - a.t;
        if h > self.max_gap {
            return Err(NoTruth::Gap);
        }
        let (pos, vel) = hermite(a, b, t);
        Ok(TruthPoint { t, pos, vel })
    }

    /// Attitude at `t`: slerp between the bracketing samples, held beyond
    /// the ends; `None` when there is no sample within `max_gap`.
    pub fn attitude(&self, t: f64) -> Option<Attitude> {
        let q = self.attitude_quat(t)?;
        let (roll, pitch, yaw) = q.euler_angles();
        Some(Attitude::new(roll, pitch, yaw))
    }

    fn attitude_quat(&self, t: f64) -> Option<UnitQuaternion<f64>> {
        let i = self.att.partition_point(|(ta, _)| *ta <= t);
        match (i.checked_sub(1).and_then(|j| self.att.get(j)), self.att.get(i)) {
            (Some(&(ta, qa)), Some(&(tb, qb))) => {
                if tb - ta > self.max_gap {
                    // Inside a dropout: the nearer sample if it is close enough.
                    let (dt, q) = if t - ta <= tb - t { (t - ta, qa) } else { (tb - t, qb) };
                    return (dt <= self.max_gap / 2.0).then_some(q);
                }
                let s = if tb > ta { ((t - ta) / (tb - ta)).clamp(0.0, 1.0) } else { 1.0 };
                Some(qa.try_slerp(&qb, s, 1e-9).unwrap_or(if s < 0.5 { qa } else { qb }))
            }
            (Some(&(ta, qa)), None) => (t - ta <= self.max_gap).then_some(qa),
            (None, Some(&(tb, qb))) => (tb - t <= self.max_gap).then_some(qb),
            (None, None) => None,
        }
    }
}

/// Cubic Hermite position and its derivative between two knots.
pub fn hermite(a: &Knot, b: &Knot, t: f64) -> (Vector3<f64>, Vector3<f64>) {
    let h = b.t - a.t;
    if h <= 0.0 {
        return (b.pos, b.vel);
    }
    let s = ((t - a.t) / h).clamp(0.0, 1.0);
    let (s2, s3) = (s * s, s * s * s);
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    let pos = a.pos * h00 + a.vel * (h * h10) + b.pos * h01 + b.vel * (h * h11);
    let d00 = 6.0 * s2 - 6.0 * s;
    let d10 = 3.0 * s2 - 4.0 * s + 1.0;
    let d01 = -6.0 * s2 + 6.0 * s;
    let d11 = 3.0 * s2 - 2.0 * s;
    let vel = (a.pos * d00 + b.pos * d01) / h + a.vel * d10 + b.vel * d11;
    (pos, vel)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn knot(t: f64, p: [f64; 3], v: [f64; 3]) -> Knot {
        Knot { t, pos: Vector3::from(p), vel: Vector3::from(v) }
    }

    #[test]
    fn hermite_reproduces_a_cubic_and_its_ends() {
        // p(t) = t³ − 2t on x: p(0)=0, v(0)=−2; p(2)=4, v(2)=10.
        let a = knot(0.0, [0.0, 1.0, 2.0], [-2.0, 0.0, 0.0]);
        let b = knot(2.0, [4.0, 1.0, 2.0], [10.0, 0.0, 0.0]);
        for &t in &[0.0, 0.3, 1.0, 1.7, 2.0] {
            let (p, v) = hermite(&a, &b, t);
            assert!((p.x - (t * t * t - 2.0 * t)).abs() < 1e-12, "{t}");
            assert!((v.x - (3.0 * t * t - 2.0)).abs() < 1e-12, "{t}");
            assert!((p.y - 1.0).abs() < 1e-12 && (p.z - 2.0).abs() < 1e-12);
        }
    }

    #[test]
    fn gaps_ends_and_duplicates() {
        let tr = Trajectory::new(
            vec![
                knot(1.0, [0.0; 3], [1.0, 0.0, 0.0]),
                knot(0.0, [-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
                knot(1.00001, [0.0; 3], [1.0, 0.0, 0.0]),
                knot(10.0, [9.0, 0.0, 0.0], [1.0, 0.0, 0.0]),
            ],
            vec![],
            2.0,
        );
        assert_eq!(tr.knots().len(), 3);
        assert_eq!(tr.span(), Some((0.0, 10.0)));
        let p = tr.at(0.5).expect("inside");
        // (The near-duplicate at 1.00001 s replaced the knot at 1 s.)
        assert!((p.pos.x + 0.5).abs() < 1e-4 && (p.vel.x - 1.0).abs() < 1e-4, "{p:?}");
        assert_eq!(tr.at(5.0), Err(NoTruth::Gap));
        assert_eq!(tr.at(-0.1), Err(NoTruth::OutsideLog));
        assert_eq!(tr.at(10.1), Err(NoTruth::OutsideLog));
        assert!(tr.at(10.0).is_ok());
        assert_eq!(tr.attitude(0.0), None);
    }

    #[test]
    fn attitude_slerps_the_short_way_through_180() {
        let d = f64::to_radians;
        let tr = Trajectory::new(
            vec![knot(0.0, [0.0; 3], [0.0; 3]), knot(1.0, [0.0; 3], [0.0; 3])],
            vec![(0.0, [0.0, 0.0, d(170.0)]), (1.0, [0.0, 0.0, d(-170.0)])],
            2.0,
        );
        let mid = tr.attitude(0.5).expect("attitude");
        assert!((mid.yaw.abs() - d(180.0)).abs() < 1e-9, "{}", mid.yaw.to_degrees());
        let q = tr.attitude(0.25).expect("attitude");
        assert!((q.yaw - d(175.0)).abs() < 1e-9, "{}", q.yaw.to_degrees());
        // Roll and pitch interpolate too (on the rotation, so not exactly
        // linearly in the Euler angles).
        let tr = Trajectory::new(vec![], vec![(0.0, [0.0, 0.0, 0.0]), (1.0, [d(40.0), d(-10.0), d(30.0)])], 2.0);
        let a = tr.attitude(0.5).expect("attitude");
        assert!((a.roll - d(20.0)).abs() < d(3.5) && (a.pitch - d(-5.0)).abs() < d(3.5) && (a.yaw - d(15.0)).abs() < d(3.5), "{a:?}");
        // Held beyond the ends (within max_gap), absent far away.
        assert!((tr.attitude(1.5).expect("held").roll - d(40.0)).abs() < 1e-9);
        assert_eq!(tr.attitude(5.0), None);
    }
}
