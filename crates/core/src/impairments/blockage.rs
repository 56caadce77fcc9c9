//! Blockage episodes (SPEC §9): a Poisson process of episodes at `blockage_per_min`, each `blockage_ms` long, attenuating the line of sight by `blockage_db` — a pure function of time given the seed.
//!
//! Time is cut into windows of [`WINDOW_S`]; the episode starts inside
//! window k are drawn (exponential gaps from the window's start, which is
//! exact for a Poisson process) from their own stream (seed, k) on demand,
//! so any time can be asked in any order, by any number of callers, with
//! the same answer and no state. An episode lasts at most 60 s (the key's
//! range), no longer than a window, so only windows k − 1 and k can cover
//! a time in window k. Overlapping episodes block once (the blocked
//! fraction of time is 1 − e^{−λD}, ≈ λD when rare).
use super::params::Impairments;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Exp};

/// Length of one window of pre-drawn episode starts (s): at least the
/// longest episode.
pub const WINDOW_S: f64 = 60.0;
const STREAM: u64 = 0xB10C_0000_0000_0003;

/// The blockage process of one world.
#[derive(Debug, Clone, PartialEq)]
pub struct Blockage {
    rate_per_s: f64,
    duration_s: f64,
    /// LoS amplitude factor while blocked, 10^(−depth/20).
    pub amplitude: f64,
    seed: u64,
}

impl Blockage {
    /// The process `imp` describes, `None` when it never blocks.
    pub fn from_impairments(imp: &Impairments) -> Option<Self> {
        let on = imp.blockage_per_min > 0.0 && imp.blockage_ms > 0.0 && imp.blockage_db > 0.0;
        on.then(|| Blockage {
            rate_per_s: imp.blockage_per_min / 60.0,
            duration_s: (imp.blockage_ms / 1000.0).min(WINDOW_S),
            amplitude: 10f64.powf(-imp.blockage_db / 20.0),
            seed: imp.seed ^ STREAM,
        })
    }

    /// Whether an episode covers time `t` (s).
    pub fn is_blocked(&self, t: f64) -> bool {
        if !t.is_finite() {
            return false;
        }
        let k = (t / WINDOW_S).floor() as i64;
        self.window_covers(k - 1, t) || self.window_covers(k, t)
    }

    /// The LoS amplitude factor at `t`: [`Blockage::amplitude`] inside an
    /// episode, 1 outside.
    pub fn los_amplitude(&self, t: f64) -> f64 {
        if self.is_blocked(t) {
            self.amplitude
        } else {
            1.0
        }
    }

    /// Whether an episode starting in window k covers `t`.
    fn window_covers(&self, k: i64, t: f64) -> bool {
        let Ok(gap) = Exp::new(self.rate_per_s) else { return false };
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(k as u64);
        let end = (k + 1) as f64 * WINDOW_S;
        let mut s = k as f64 * WINDOW_S;
        loop {
            s += gap.sample(&mut rng);
            if s >= end || s > t {
                return false;
            }
            if t < s + self.duration_s {
                return true;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blockage(per_min: f64, ms: f64, db: f64, seed: u64) -> Blockage {
        let imp = Impairments { blockage_per_min: per_min, blockage_ms: ms, blockage_db: db, seed, ..Default::default() };
        Blockage::from_impairments(&imp).expect("on")
    }

    /// The blocked fraction of a long run against 1 − e^{−λD} (6 per
    /// minute of 1 s: 0.0952; λD = 0.1 would be 5σ away), within 4σ of
    /// the fraction's spread (≈ D·√(λT)/T for rare, short episodes).
    #[test]
    fn blocked_fraction_matches_the_poisson_closed_form() {
        let b = blockage(6.0, 1000.0, 20.0, 11);
        let (t_end, dt) = (100_000.0, 0.02);
        let n = (t_end / dt) as usize;
        let blocked = (0..n).filter(|&i| b.is_blocked(i as f64 * dt)).count() as f64 / n as f64;
        let (lambda, d) = (0.1f64, 1.0);
        let want = 1.0 - (-lambda * d).exp();
        let sigma = d * (lambda * t_end).sqrt() / t_end;
        assert!((blocked - want).abs() < 4.0 * sigma, "{blocked} vs {want} (σ {sigma})");
        assert!((b.amplitude - 0.1).abs() < 1e-15, "20 dB is an amplitude of 0.1");
    }

    /// Episodes are contiguous runs of the stated length D (merged when
    /// they overlap: a busy period holds one episode with probability
    /// e^{−λD}, and there are λT·e^{−λD} of them), carry across window
    /// edges, and are the same for any query order.
    #[test]
    fn episodes_have_the_stated_length_and_are_pure() {
        let b = blockage(6.0, 2500.0, 10.0, 4);
        let (lambda, d, t_end, dt) = (0.1f64, 2.5, 3000.0, 0.001);
        let (mut runs, mut cur) = (Vec::new(), 0usize);
        for i in 0..(t_end / dt) as usize {
            if b.is_blocked(i as f64 * dt) {
                cur += 1;
            } else if cur > 0 {
                runs.push(cur as f64 * dt);
                cur = 0;
            }
        }
        let want = lambda * t_end * (-lambda * d).exp();
        assert!((runs.len() as f64 - want).abs() < 4.0 * want.sqrt(), "{} runs vs {want}", runs.len());
        assert!(runs.iter().all(|&r| r > d - 2.0 * dt), "{runs:?}");
        let single = runs.iter().filter(|&&r| (r - d).abs() < 2.0 * dt).count() as f64 / runs.len() as f64;
        assert!((single - (-lambda * d).exp()).abs() < 0.1, "{single}");
        // Blocked just after a window edge means an episode from the window
        // before carried over (a new one starting within 1 µs: ~never); 22 %
        // of time is blocked, so ~11 of 50 edges are.
        let edge = |k: usize, e: f64| b.is_blocked(k as f64 * WINDOW_S + e);
        let carried = (1..=50).filter(|&k| edge(k, 1e-6) && edge(k, -1e-6)).count();
        assert!(carried >= 3, "{carried}");
        let fwd: Vec<bool> = (0..2000).map(|i| b.is_blocked(i as f64 * 0.3)).collect();
        let back: Vec<bool> = (0..2000).rev().map(|i| b.is_blocked(i as f64 * 0.3)).collect();
        assert!(fwd.iter().eq(back.iter().rev()));
        assert!(Blockage::from_impairments(&Impairments::default()).is_none());
    }
}
