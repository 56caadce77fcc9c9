//! Integrity of a block's pilot estimate: did the pilots carry a signal at all (blockage, low SNR), and does the estimate agree with the flight data (innovation test) — so that pilots without information never override good GPS.
//!
//! Every pilot scheme's estimate passes through these checks in the tracker,
//! so no scheme can steer the beam on pilots that say nothing, whatever its
//! own model does with them.
use super::estimate::Estimate;
use crate::schemes::flight::FlightPrior;
use serde::{Deserialize, Serialize};

/// Thresholds of the checks (config `[tracker]`: `integrity_false_alarm`,
/// `integrity_gate`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IntegrityParams {
    /// Probability that noise alone passes the detection test in a block.
    pub false_alarm: f64,
    /// Innovation gate: the estimate's Mahalanobis distance from the flight
    /// data's direction (2 degrees of freedom) may not exceed this.
    pub gate: f64,
}

impl Default for IntegrityParams {
    fn default() -> Self {
        // 6σ: an honest estimate fails it with probability e^{−18} ≈ 1.5e-8.
        IntegrityParams { false_alarm: 1e-6, gate: 6.0 }
    }
}

/// What the pilots showed (gathered by [`crate::frontend::CountingFrontEnd`]).
pub use crate::frontend::evidence::PilotEvidence;

/// |r|²/σ² that the strongest of `n` noise-only pilots exceeds with
/// probability `pfa`: each is exponential(1), so P(max > T) ≈ n·e^{−T}.
pub fn detection_threshold(n: usize, pfa: f64) -> f64 {
    (n.max(1) as f64 / pfa).ln()
}

/// Σ|r|²/σ² that `n` noise-only pilots exceed with probability at most
/// `pfa`: the sum is Gamma(n, 1), whose Chernoff bound
/// P(Σ > n·x) ≤ exp(−n(x − 1 − ln x)) is solved for x > 1 by Newton's
/// method. The energy of all the pilots detects a signal spread over many
/// beams (a flank cross at low SNR) that no single beam shows.
pub fn energy_threshold(n: usize, pfa: f64) -> f64 {
    let n = n.max(1) as f64;
    let target = (1.0 / pfa).ln() / n;
    // f(x) = x − 1 − ln x − target, increasing for x > 1.
    let mut x = 1.0 + target + (2.0 * target).sqrt();
    for _ in 0..50 {
        let f = x - 1.0 - x.ln() - target;
        let step = f / (1.0 - 1.0 / x);
        x -= step;
        if step.abs() < 1e-12 * x {
            break;
        }
    }
    n * x
}

/// Squared Mahalanobis distance of the estimate `uv` (per-axis σ `est_std`,
/// if the scheme says) from the flight data's direction carried `age_s`
/// past its fix.
pub fn innovation(uv: [f64; 2], est_std: Option<[f64; 2]>, flight: &FlightPrior, age_s: f64) -> f64 {
    (0..2)
        .map(|a| {
            let carry = (flight.rate_std[a].powi(2) + flight.wander_std[a].powi(2)) * age_s * age_s;
            let var = flight.std[a].powi(2) + carry + est_std.map_or(0.0, |s| s[a] * s[a]);
            let d = uv[a] - flight.uv[a];
            d * d / var.max(f64::MIN_POSITIVE)
        })
        .sum()
}

/// The verdict on a block that measured pilots: `None` if its estimate may
/// be used, else the flag of the fallback to the prediction.
pub fn check(
    evidence: &PilotEvidence,
    uv: [f64; 2],
    est_std: Option<[f64; 2]>,
    flight: Option<&FlightPrior>,
    age_s: f64,
    p: &IntegrityParams,
) -> Option<Estimate> {
    // A filter carrying its estimate without pilots must still agree with
    // the flight data; the bare prediction (no pilots, no σ) is the flight data.
    if evidence.pilots == 0 {
        let inconsistent = est_std.is_some() && flight.is_some_and(|f| innovation(uv, est_std, f, age_s) > p.gate * p.gate);
        return inconsistent.then_some(Estimate::Inconsistent);
    }
    // Nothing, or the same magnitude on every beam: no receiver noise is
    // that quiet, so the front end is blocked or saturated, not measuring.
    let flat = evidence.max - evidence.min <= 1e-12 * evidence.max;
    if evidence.max.is_nan() || evidence.max <= 0.0 || (evidence.pilots > 1 && flat) {
        return Some(Estimate::Blockage);
    }
    if let Some(nv) = evidence.noise_var.filter(|nv| *nv > 0.0) {
        let strongest = evidence.max * evidence.max / nv >= detection_threshold(evidence.pilots, p.false_alarm);
        let energy = evidence.energy / nv >= energy_threshold(evidence.pilots, p.false_alarm);
        if !strongest && !energy {
            return Some(Estimate::LowSnr);
        }
    }
    if let Some(f) = flight {
        if innovation(uv, est_std, f, age_s) > p.gate * p.gate {
            return Some(Estimate::Inconsistent);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    #[test]
    fn the_detection_threshold_has_its_false_alarm_rate_on_noise() {
        // 20 000 blocks of 16 noise-only pilots at pfa 1e-2: about 200 pass.
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let (n, pfa, blocks) = (16, 1e-2, 20_000);
        let t = detection_threshold(n, pfa);
        let mut pass = 0;
        for _ in 0..blocks {
            let max = (0..n)
                .map(|_| {
                    let (re, im): (f64, f64) = (StandardNormal.sample(&mut rng), StandardNormal.sample(&mut rng));
                    (re * re + im * im) / 2.0
                })
                .fold(0.0, f64::max);
            pass += (max > t) as u32;
        }
        let rate = pass as f64 / blocks as f64;
        assert!((rate - pfa).abs() < 0.3 * pfa, "false-alarm rate {rate}");
    }

    /// P(Gamma(n, 1) > t) = e^{−t} Σ_{k<n} t^k/k!, summed in logs (the
    /// closed form the Chernoff bound must stay above).
    fn gamma_tail(n: usize, t: f64) -> f64 {
        let mut log_term = -t; // k = 0
        let mut sum = log_term.exp();
        for k in 1..n {
            log_term += t.ln() - (k as f64).ln();
            sum += log_term.exp();
        }
        sum
    }

    #[test]
    fn the_energy_threshold_bounds_its_false_alarm_rate_on_noise() {
        // The bound is conservative: the exact tail at the threshold is at
        // most pfa (and within 20× of it); noise-only blocks pass at the
        // exact tail's rate.
        let mut rng = ChaCha8Rng::seed_from_u64(8);
        let (pfa, blocks) = (0.05, 40_000);
        for n in [4usize, 64] {
            let t = energy_threshold(n, pfa);
            let exact = gamma_tail(n, t);
            assert!(exact <= pfa && exact >= pfa / 20.0, "n = {n}: exact tail {exact} at {t}");
            let mut pass = 0;
            for _ in 0..blocks {
                let e: f64 = (0..n)
                    .map(|_| {
                        let (re, im): (f64, f64) = (StandardNormal.sample(&mut rng), StandardNormal.sample(&mut rng));
                        (re * re + im * im) / 2.0
                    })
                    .sum();
                pass += (e > t) as u32;
            }
            let rate = pass as f64 / blocks as f64;
            let sd = (exact * (1.0 - exact) / blocks as f64).sqrt();
            assert!((rate - exact).abs() <= 4.0 * sd, "n = {n}: rate {rate} vs exact {exact}");
        }
        // The solved x satisfies the bound's equation.
        let (n, pfa) = (16usize, 1e-6);
        let x = energy_threshold(n, pfa) / n as f64;
        assert!((n as f64 * (x - 1.0 - x.ln()) - (1.0 / pfa).ln()).abs() < 1e-9);
    }

    #[test]
    fn zero_flat_weak_and_inconsistent_pilots_are_each_named() {
        let p = IntegrityParams::default();
        let ev = |mags: &[f64], nv| {
            let mut e = PilotEvidence::default();
            e.observe(mags.iter().map(|_| [0.0, 0.0]), mags, nv);
            e
        };
        let flight = FlightPrior {
            fix_t: 0.0,
            uv: [0.1, 0.1],
            std: [0.01, 0.01],
            rate: [0.0, 0.0],
            rate_std: [0.0, 0.0],
            wander_std: [0.0, 0.0],
            wander_tau_s: 0.2,
            range_m: 200.0,
        };
        let ok = check(&ev(&[5.0, 9.0, 6.0], Some(0.1)), [0.12, 0.1], None, Some(&flight), 0.0, &p);
        assert_eq!(ok, None);
        assert_eq!(check(&ev(&[0.0; 4], None), [0.1, 0.1], None, None, 0.0, &p), Some(Estimate::Blockage));
        assert_eq!(check(&ev(&[3.0; 4], Some(0.1)), [0.1, 0.1], None, None, 0.0, &p), Some(Estimate::Blockage));
        // |r|²/σ² = 10 < ln(3e6) ≈ 14.9.
        assert_eq!(check(&ev(&[1.0, 0.5, 0.7], Some(0.1)), [0.1, 0.1], None, None, 0.0, &p), Some(Estimate::LowSnr));
        // 0.07 off with σ 0.01: 7σ.
        assert_eq!(check(&ev(&[5.0, 9.0], Some(0.1)), [0.17, 0.1], None, Some(&flight), 0.0, &p), Some(Estimate::Inconsistent));
        // The scheme's own σ widens the gate.
        assert_eq!(check(&ev(&[5.0, 9.0], Some(0.1)), [0.17, 0.1], Some([0.02, 0.02]), Some(&flight), 0.0, &p), None);
    }
}
