//! The model check: the windowed mean normalised innovation squared (per degree of freedom) of the pilot fits against the GPS-carried prediction, and the scale of the GPS σ it calls for.
//!
//! Under a right model the NIS per degree of freedom averages 1. A filter
//! that averages many fixes of a GPS error it believes white while the
//! error is biased or correlated is overconfident, and its NIS is far above
//! one. The GPS σ the tracker uses is then scaled up, multiplicatively per
//! fit, until the innovations are consistent again, and scaled back down
//! (never below the declared σ) once they are below 1: the white-equivalent
//! σ of the error the pilots actually see, so the filter and the measurement
//! budget see it too. A mean within its noise of 1 changes nothing.

/// The largest factor on the declared noise: beyond it the flight data is
/// worth nothing between pilots anyway.
const MAX_SCALE: f64 = 30.0;

/// The running check.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelCheck {
    window: usize,
    mean: f64,
    n: u64,
    /// ln of the factor on the declared GPS σ (≥ 0).
    log_scale: f64,
}

impl ModelCheck {
    pub fn new(window: usize) -> Self {
        ModelCheck { window: window.max(1), mean: 1.0, n: 0, log_scale: 0.0 }
    }

    /// A fit's NIS with `dof` degrees of freedom (capped: one wild fit must
    /// not dominate the window). The σ scale moves by half the log of the
    /// windowed mean per fit while the mean is above `from` or below 1.
    pub fn push(&mut self, nis: f64, dof: f64, from: f64) {
        if !nis.is_finite() || dof <= 0.0 {
            return;
        }
        let x = (nis / dof).min(50.0);
        self.n += 1;
        // An average over the first fits, then exponential over the window.
        let w = 1.0 / (self.n.min(self.window as u64)) as f64;
        self.mean += w * (x - self.mean);
        let m = self.mean.max(1e-3);
        if m > from.max(1.0) || m < 1.0 {
            self.log_scale = (self.log_scale + 0.25 * m.ln()).clamp(0.0, MAX_SCALE.ln());
        }
    }

    /// Mean NIS per degree of freedom (1 before any fit).
    pub fn mean(&self) -> f64 {
        self.mean
    }

    pub fn count(&self) -> u64 {
        self.n
    }

    /// The factor on the declared σ (≥ 1).
    pub fn scale(&self) -> f64 {
        self.log_scale.exp()
    }

    /// The GPS σ in use.
    pub fn gps_sigma(&self, declared: f64) -> f64 {
        declared * self.scale()
    }

    /// The declared model is wrong: the innovations are beyond their bound,
    /// or it took more than twice the declared σ to make them consistent.
    pub fn mismatch(&self, threshold: f64) -> bool {
        (self.n >= 3 && self.mean > threshold) || self.scale() > 2.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    /// χ²(2) innovations of the declared size average 1 per dof and leave
    /// the σ at the declared one; innovations of a σ 3× the one the scale
    /// is told about (the NIS falls as σ grows: χ² · 9/scale²) drive the
    /// scale to ≈ 3, where they are consistent again.
    #[test]
    fn the_scale_settles_where_the_innovations_are_consistent() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for (truth, want) in [(1.0f64, 1.0f64), (3.0, 3.0)] {
            let mut c = ModelCheck::new(30);
            let mut scales = Vec::new();
            for i in 0..4000 {
                let a: f64 = StandardNormal.sample(&mut rng);
                let b: f64 = StandardNormal.sample(&mut rng);
                let s = c.scale();
                c.push((truth / s).powi(2) * (a * a + b * b), 2.0, 1.5);
                if i >= 2000 {
                    scales.push(c.scale());
                }
            }
            let mean = scales.iter().sum::<f64>() / scales.len() as f64;
            assert!(mean >= 1.0 && (mean - want).abs() < 0.25 * want, "truth {truth}: scale {mean}");
            assert_eq!(c.mismatch(2.0), truth > 1.0, "truth {truth}");
        }
    }
}
