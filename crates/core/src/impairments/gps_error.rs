//! The GPS the world really has (SPEC §9): a first-order Gauss–Markov error per axis with correlation time τ (white when τ = 0), a constant offset and its own vertical σ, around the fix a [`GpsParams`] sensor would give.
use super::params::Impairments;
use crate::motion::TruthState;
use crate::sensors::{GpsFix, GpsParams};
use nalgebra::Vector3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Sub-stream of the impairment seed the GPS error draws from.
const STREAM: u64 = 0x6770_735f_6572_7231;

/// The error process of one receiver: state e(t) and its law.
#[derive(Debug, Clone)]
pub struct GpsError {
    /// Stationary σ per axis: east, north, up (m).
    sigma: [f64; 3],
    tau_s: f64,
    offset: Vector3<f64>,
    last: Option<(f64, Vector3<f64>)>,
    rng: ChaCha8Rng,
}

impl GpsError {
    /// The error of a receiver whose nominal (declared-by-the-world) law is
    /// `gps`, changed by `imp`; `stream` separates vehicles sharing a seed.
    pub fn new(gps: &GpsParams, imp: &Impairments, stream: u64) -> Self {
        let h = imp.gps_sigma_m.unwrap_or(gps.sigma_h_m);
        let z = imp.gps_vertical_sigma_m.unwrap_or(gps.sigma_vert_m);
        GpsError {
            sigma: [h, h, z],
            tau_s: imp.gps_tau_s,
            offset: Vector3::from(imp.gps_offset_enu_m),
            last: None,
            rng: imp.rng(STREAM, stream),
        }
    }

    /// The position error at time `t` (s; non-decreasing between calls):
    /// e(t) = φ e(t₀) + σ √(1−φ²) ε with φ = exp(−(t−t₀)/τ), stationary
    /// from the first call; plus the offset.
    pub fn at(&mut self, t: f64) -> Vector3<f64> {
        let draw = |rng: &mut ChaCha8Rng, s: f64| -> f64 {
            let e: f64 = StandardNormal.sample(rng);
            s * e
        };
        let phi = match self.last {
            Some((t0, _)) if self.tau_s > 0.0 => (-(t - t0).max(0.0) / self.tau_s).exp(),
            _ => 0.0,
        };
        let prev = self.last.map_or(Vector3::zeros(), |l| l.1);
        let q = (1.0 - phi * phi).max(0.0).sqrt();
        let e = Vector3::new(
            phi * prev.x + draw(&mut self.rng, self.sigma[0] * q),
            phi * prev.y + draw(&mut self.rng, self.sigma[1] * q),
            phi * prev.z + draw(&mut self.rng, self.sigma[2] * q),
        );
        self.last = Some((t, e));
        e + self.offset
    }
}

/// A GPS receiver with the world's errors: the velocity noise of `gps`,
/// the position error of [`GpsError`].
#[derive(Debug, Clone)]
pub struct ImpairedGps {
    gps: GpsParams,
    error: GpsError,
}

impl ImpairedGps {
    pub fn new(gps: GpsParams, imp: &Impairments, stream: u64) -> Self {
        ImpairedGps { error: GpsError::new(&gps, imp, stream), gps }
    }

    /// The fix of `truth` (stamped with its sample time `truth.t`); the
    /// velocity noise comes from `rng` as the ideal sensor's does.
    pub fn measure<R: Rng + ?Sized>(&mut self, truth: &TruthState, rng: &mut R) -> GpsFix {
        use crate::sensors::SensorModel;
        let exact = GpsParams { sigma_h_m: 0.0, sigma_vert_m: 0.0, ..self.gps };
        let fix = exact.sample(truth, rng);
        GpsFix { pos_enu: fix.pos_enu + self.error.at(truth.t), ..fix }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn imp(sigma: f64, tau: f64) -> Impairments {
        Impairments { gps_sigma_m: Some(sigma), gps_tau_s: tau, gps_vertical_sigma_m: Some(1.5 * sigma), seed: 3, ..Default::default() }
    }

    /// The Gauss–Markov law: stationary σ per axis (σ_z = 1.5σ here) and
    /// the lag-one autocorrelation exp(−T/τ), from a long seeded series.
    #[test]
    fn gauss_markov_sigma_and_correlation() {
        let (sigma, tau, dt) = (3.0, 2.0, 0.05);
        let mut e = GpsError::new(&GpsParams::default(), &imp(sigma, tau), 0);
        let xs: Vec<Vector3<f64>> = (0..200_000).map(|k| e.at(k as f64 * dt)).collect();
        let n = xs.len() as f64;
        let var = |a: usize| xs.iter().map(|x| x[a] * x[a]).sum::<f64>() / n;
        let lag1 = xs.windows(2).map(|w| w[0].x * w[1].x).sum::<f64>() / (n - 1.0) / var(0);
        // 200k samples with τ/T = 40: ≈ 2500 independent ones, σ within ~3 %.
        assert!((var(0).sqrt() / sigma - 1.0).abs() < 0.06, "{}", var(0).sqrt());
        assert!((var(2).sqrt() / (1.5 * sigma) - 1.0).abs() < 0.06, "{}", var(2).sqrt());
        assert!((lag1 - (-dt / tau).exp()).abs() < 0.01, "{lag1}");
    }

    /// τ = 0 is white: no lag-one correlation. The offset is added as is.
    #[test]
    fn white_and_offset() {
        let i = Impairments { gps_offset_enu_m: [2.0, -3.0, 1.0], ..imp(2.0, 0.0) };
        let mut e = GpsError::new(&GpsParams::default(), &i, 1);
        let xs: Vec<Vector3<f64>> = (0..50_000).map(|k| e.at(k as f64 * 0.05)).collect();
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<Vector3<f64>>() / n;
        assert!((mean - Vector3::new(2.0, -3.0, 1.0)).norm() < 0.06, "{mean}");
        let c = xs.windows(2).map(|w| (w[0].x - 2.0) * (w[1].x - 2.0)).sum::<f64>() / (n - 1.0) / 4.0;
        assert!(c.abs() < 0.02, "{c}");
    }

    /// Without impairment keys the receiver has the world's own σ.
    #[test]
    fn defaults_to_the_worlds_sigma() {
        let gps = GpsParams { sigma_h_m: 5.0, ..GpsParams::default() };
        let mut e = GpsError::new(&gps, &Impairments::default(), 0);
        let n = 40_000;
        let v = (0..n).map(|k| e.at(k as f64 * 0.05).y.powi(2)).sum::<f64>() / n as f64;
        assert!((v.sqrt() / 5.0 - 1.0).abs() < 0.03, "{}", v.sqrt());
    }
}
