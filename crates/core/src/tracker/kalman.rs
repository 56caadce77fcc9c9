//! Constant-velocity Kalman predictor in ENU (beyond the paper): fuses GPS fixes with the beam-derived positions, whose covariance comes from the scheme's angular accuracy, so the track keeps its velocity and coasts through GPS gaps on the beam alone.
//!
//! State x = [p; v] (6), covariance P. Process noise: white acceleration of
//! spectral density σ_a² per axis. Fixes older than the filter time (they
//! arrive with latency) are carried forward with their own velocity and an
//! inflated covariance rather than rewinding the filter.
use super::predictor::{BeamPosition, PositionFix, Prediction, Predictor};
use nalgebra::{Matrix3, Matrix6, SMatrix, Vector3, Vector6};
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct KalmanParams {
    /// Acceleration noise σ_a (m/s²) per axis.
    pub accel_sigma: f64,
    /// GPS horizontal position σ (m) the filter assumes.
    pub gps_sigma_h: f64,
    /// GPS vertical position σ (m).
    pub gps_sigma_v: f64,
    /// GPS velocity σ (m/s).
    pub gps_vel_sigma: f64,
    /// Floor on the beam-position σ (m) per axis (model mismatch).
    pub beam_sigma_floor: f64,
    /// χ² gate (3 dof) for beam positions; beyond it they are rejected.
    pub gate_chi2: f64,
}

impl Default for KalmanParams {
    fn default() -> Self {
        KalmanParams {
            accel_sigma: 3.0,
            gps_sigma_h: 5.0,
            gps_sigma_v: 5.0,
            gps_vel_sigma: 0.5,
            beam_sigma_floor: 0.05,
            gate_chi2: 16.27, // 99.9 % for 3 dof
        }
    }
}

#[derive(Debug, Clone)]
pub struct KalmanPredictor {
    pub params: KalmanParams,
    /// (time, state, covariance) once initialised.
    state: Option<(f64, Vector6<f64>, Matrix6<f64>)>,
    /// Beam positions rejected by the gate.
    pub gated: u64,
}

impl KalmanPredictor {
    pub fn new(params: KalmanParams) -> Self {
        KalmanPredictor { params, state: None, gated: 0 }
    }

    fn fix_cov(&self) -> Matrix6<f64> {
        let p = &self.params;
        let (h, v, w) = (p.gps_sigma_h.powi(2), p.gps_sigma_v.powi(2), p.gps_vel_sigma.powi(2));
        Matrix6::from_diagonal(&Vector6::new(h, h, v, w, w, w))
    }

    fn propagate(&self, x: &Vector6<f64>, pm: &Matrix6<f64>, dt: f64) -> (Vector6<f64>, Matrix6<f64>) {
        let mut f = Matrix6::identity();
        for i in 0..3 {
            f[(i, i + 3)] = dt;
        }
        let q = self.params.accel_sigma.powi(2);
        let dt = dt.abs();
        let mut qm = Matrix6::zeros();
        for i in 0..3 {
            qm[(i, i)] = q * dt.powi(3) / 3.0;
            qm[(i, i + 3)] = q * dt.powi(2) / 2.0;
            qm[(i + 3, i)] = q * dt.powi(2) / 2.0;
            qm[(i + 3, i + 3)] = q * dt;
        }
        (f * x, f * pm * f.transpose() + qm)
    }

    /// Linear update with z = H x + noise(R); returns the NIS, or None if the
    /// innovation covariance is singular.
    fn update_with<const M: usize>(
        x: &mut Vector6<f64>,
        pm: &mut Matrix6<f64>,
        h: &SMatrix<f64, M, 6>,
        z: &SMatrix<f64, M, 1>,
        r: &SMatrix<f64, M, M>,
        gate: Option<f64>,
    ) -> Option<f64> {
        let y = z - h * *x;
        let s = h * *pm * h.transpose() + r;
        let s_inv = s.try_inverse()?;
        let nis = (y.transpose() * s_inv * y)[(0, 0)];
        if let Some(g) = gate {
            if nis > g {
                return Some(nis);
            }
        }
        let k = *pm * h.transpose() * s_inv;
        *x += k * y;
        // Joseph form keeps P symmetric positive definite.
        let i_kh = Matrix6::identity() - k * h;
        *pm = i_kh * *pm * i_kh.transpose() + k * r * k.transpose();
        Some(nis)
    }
}

impl Predictor for KalmanPredictor {
    fn name(&self) -> &'static str {
        "kalman"
    }

    fn on_fix(&mut self, fix: &PositionFix) {
        let z = Vector6::new(fix.pos_enu.x, fix.pos_enu.y, fix.pos_enu.z, fix.vel_enu.x, fix.vel_enu.y, fix.vel_enu.z);
        let r = self.fix_cov();
        match self.state {
            None => self.state = Some((fix.t, z, r)),
            Some((t, mut x, mut pm)) => {
                let (mut z, mut r) = (z, r);
                if fix.t < t {
                    // Late fix: carry it to the filter time with its own velocity.
                    let dt = t - fix.t;
                    for i in 0..3 {
                        z[i] += fix.vel_enu[i] * dt;
                    }
                    let extra = (self.params.accel_sigma * dt * dt / 2.0).powi(2)
                        + (self.params.gps_vel_sigma * dt).powi(2);
                    for i in 0..3 {
                        r[(i, i)] += extra;
                    }
                } else {
                    let (x2, p2) = self.propagate(&x, &pm, fix.t - t);
                    x = x2;
                    pm = p2;
                }
                let h = Matrix6::identity();
                if Self::update_with(&mut x, &mut pm, &h, &z, &r, None).is_some() {
                    self.state = Some((t.max(fix.t), x, pm));
                }
            }
        }
    }

    fn predict(&mut self, t: f64) -> Option<Prediction> {
        let (t0, x, pm) = self.state?;
        let (x, pm) = self.propagate(&x, &pm, t - t0);
        self.state = Some((t, x, pm));
        Some(Prediction {
            pos: x.fixed_rows::<3>(0).into(),
            vel: x.fixed_rows::<3>(3).into(),
            cov: Some(pm.fixed_view::<3, 3>(0, 0).into()),
        })
    }

    fn update(&mut self, t: f64, measured: Option<&BeamPosition>) {
        let (Some(m), Some((t0, mut x, mut pm))) = (measured, self.state) else { return };
        if (t - t0).abs() > 1e-9 {
            let (x2, p2) = self.propagate(&x, &pm, t - t0);
            x = x2;
            pm = p2;
        }
        let floor = self.params.beam_sigma_floor.powi(2);
        let r = m.cov.unwrap_or_else(|| Matrix3::identity() * 1e6) + Matrix3::identity() * floor;
        let mut h = SMatrix::<f64, 3, 6>::zeros();
        for i in 0..3 {
            h[(i, i)] = 1.0;
        }
        let z: Vector3<f64> = m.pos;
        match Self::update_with(&mut x, &mut pm, &h, &z, &r, Some(self.params.gate_chi2)) {
            Some(nis) if nis > self.params.gate_chi2 => self.gated += 1,
            _ => {}
        }
        self.state = Some((t, x, pm));
    }

    fn reset(&mut self) {
        self.state = None;
    }
}
