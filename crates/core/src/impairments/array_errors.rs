//! Per-element calibration residue of the physical array (SPEC §9 element errors): complex gains g_n = (1 + δa_n) e^{jδφ_n}, failed elements g_n = 0, drawn once from the impairment seed.
//!
//! δφ_n ~ N(0, σ_φ²) and 20·log10(1 + δa_n) ~ N(0, σ_a²), independent
//! across elements; `failed_elements` distinct elements, chosen uniformly,
//! have g_n = 0. They are a property of the installed hardware, so they
//! are drawn once (not per block). With g = A e^{jφ}, A = e^{cX},
//! c = ln10/20, X ~ N(0, σ_a²): E g = e^{c²σ_a²/2 − σ_φ²/2},
//! E|g|² = e^{2c²σ_a²}, which the tests use as the reference.
use super::params::Impairments;
use num_complex::Complex64;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// The sub-stream of the element errors (seed ^ this).
const STREAM: u64 = 0xE1E3_0000_A11A_0001;

/// The element gains g_n, flat index ix·Ny + iy (as `Upa::response`).
#[derive(Debug, Clone, PartialEq)]
pub struct ElementErrors {
    pub gains: Vec<Complex64>,
}

impl ElementErrors {
    /// Every gain 1 (a calibrated, healthy array).
    pub fn unity(elements: usize) -> Self {
        ElementErrors { gains: vec![Complex64::new(1.0, 0.0); elements] }
    }

    /// The gains of `elements` elements: phase rms `phase_rms_deg`, gain rms
    /// `gain_rms_db`, `failed` dead elements (at most all), seeded.
    pub fn draw(elements: usize, phase_rms_deg: f64, gain_rms_db: f64, failed: usize, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ STREAM);
        let sp = phase_rms_deg.to_radians();
        let mut gains: Vec<Complex64> = (0..elements)
            .map(|_| {
                let x: f64 = StandardNormal.sample(&mut rng);
                let p: f64 = StandardNormal.sample(&mut rng);
                Complex64::from_polar(10f64.powf(gain_rms_db * x / 20.0), sp * p)
            })
            .collect();
        for i in rand::seq::index::sample(&mut rng, elements, failed.min(elements)) {
            gains[i] = Complex64::new(0.0, 0.0);
        }
        ElementErrors { gains }
    }

    /// The errors `imp` describes for an array of `elements` elements.
    pub fn from_impairments(elements: usize, imp: &Impairments) -> Self {
        if imp.element_phase_rms_deg == 0.0 && imp.element_gain_rms_db == 0.0 && imp.failed_elements == 0 {
            return Self::unity(elements);
        }
        Self::draw(elements, imp.element_phase_rms_deg, imp.element_gain_rms_db, imp.failed_elements, imp.seed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_elements_are_distinct_zeros_and_the_rest_is_healthy() {
        let e = ElementErrors::draw(64, 0.0, 0.0, 5, 9);
        assert_eq!(e.gains.iter().filter(|g| g.norm() == 0.0).count(), 5);
        assert!(e.gains.iter().filter(|g| g.norm() > 0.0).all(|g| (g - Complex64::new(1.0, 0.0)).norm() < 1e-15));
        assert_ne!(ElementErrors::draw(64, 0.0, 0.0, 5, 10), e, "the seed picks the elements");
        assert_eq!(ElementErrors::from_impairments(16, &Impairments::default()), ElementErrors::unity(16));
    }

    /// The sample moments of many gains against the lognormal/normal closed
    /// forms (module docs), within 5 standard errors.
    #[test]
    fn gains_have_the_stated_distribution() {
        let (sp, sa) = (12.0f64, 0.8f64);
        let e = ElementErrors::draw(200_000, sp, sa, 0, 3);
        let n = e.gains.len() as f64;
        let c = 10f64.ln() / 20.0;
        let mean: Complex64 = e.gains.iter().sum::<Complex64>() / n;
        let want = (c * c * sa * sa / 2.0 - sp.to_radians().powi(2) / 2.0).exp();
        assert!((mean.re - want).abs() < 5.0 / n.sqrt() && mean.im.abs() < 5.0 / n.sqrt(), "{mean} vs {want}");
        let db: Vec<f64> = e.gains.iter().map(|g| 20.0 * g.norm().log10()).collect();
        let var_db = db.iter().map(|x| x * x).sum::<f64>() / n;
        assert!((var_db.sqrt() - sa).abs() < 5.0 * sa / (2.0 * n).sqrt(), "{}", var_db.sqrt());
        let var_ph = e.gains.iter().map(|g| g.arg().powi(2)).sum::<f64>() / n;
        assert!((var_ph.sqrt() - sp.to_radians()).abs() < 5.0 * sp.to_radians() / (2.0 * n).sqrt());
    }
}
