//! Manoeuvres (SPEC §9): turns up to `max_turn_rate_dps` and speed changes, as episodes on top of the world's own motion, seeded and a pure function of time.
use super::params::Impairments;
use crate::motion::MotionParams;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;

const STREAM: u64 = 0x6d61_6e6f_6575_7672;

/// Mean pause between manoeuvres (s), and the range of a turn's duration (s).
const MEAN_GAP_S: f64 = 8.0;
const TURN_S: (f64, f64) = (2.0, 6.0);

/// One episode: from `start` to `end`, a turn at `rate` (rad/s) toward a
/// new mean speed `speed_mps`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Episode {
    start: f64,
    end: f64,
    rate: f64,
    speed_frac: f64,
}

/// The manoeuvre schedule of one vehicle.
#[derive(Debug, Clone, PartialEq)]
pub struct Manoeuvres {
    max_rate: f64,
    current: Option<Episode>,
    rng: ChaCha8Rng,
}

/// What the motion is commanded to do at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Command {
    /// Commanded heading rate (rad/s; positive = counter-clockwise in ENU).
    pub turn_rate: f64,
    /// Commanded speed as a fraction of the speed range [min, max] (0..1).
    pub speed_frac: Option<f64>,
}

impl Manoeuvres {
    /// `None` when the impairment is off.
    pub fn new(imp: &Impairments, stream: u64) -> Option<Self> {
        let r = imp.max_turn_rate_dps.filter(|r| *r > 0.0)?;
        Some(Manoeuvres {
            max_rate: r.to_radians(),
            current: None,
            rng: imp.rng(STREAM, stream),
        })
    }

    fn next_episode(&mut self, after: f64) -> Episode {
        let gap = -MEAN_GAP_S * (1.0 - self.rng.random::<f64>()).ln();
        let start = after + gap;
        let end = start + self.rng.random_range(TURN_S.0..TURN_S.1);
        let sign = if self.rng.random::<bool>() { 1.0 } else { -1.0 };
        let rate = sign * self.max_rate * self.rng.random_range(0.5..=1.0);
        Episode { start, end, rate, speed_frac: self.rng.random::<f64>() }
    }

    /// The command at time `t` (non-decreasing between calls).
    pub fn at(&mut self, t: f64) -> Command {
        let mut ep = match self.current {
            Some(e) => e,
            None => self.next_episode(t),
        };
        while t >= ep.end {
            ep = self.next_episode(ep.end);
        }
        self.current = Some(ep);
        if t >= ep.start {
            Command { turn_rate: ep.rate, speed_frac: Some(ep.speed_frac) }
        } else {
            Command { turn_rate: 0.0, speed_frac: Some(ep.speed_frac) }
        }
    }
}

impl Manoeuvres {
    /// The one steering rule of every flight with manoeuvres: at `t`, the
    /// heading rate is the guidance's `guide_rate` (0 for the free flight)
    /// plus the manoeuvre's turn, limited to the larger of the two limits;
    /// the speed reverts to the manoeuvre's within the speed range, else to
    /// `speed_mps`. Returns (heading rate rad/s, mean speed m/s).
    pub fn steer(&mut self, t: f64, guide_rate: f64, guide_limit: f64, speed_mps: f64, p: &MotionParams) -> (f64, f64) {
        let c = self.at(t);
        let limit = guide_limit.max(self.max_rate);
        let rate = (guide_rate + c.turn_rate).clamp(-limit, limit);
        let (lo, hi) = (p.min_speed_kmh / 3.6, p.max_speed_kmh / 3.6);
        (rate, c.speed_frac.map_or(speed_mps, |f| lo + f * (hi - lo)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Turn rates never pass the limit and reach at least half of it; the
    /// fraction of time spent turning matches the episode law
    /// E[turn] / (E[gap] + E[turn]) = 4 / 12.
    #[test]
    fn turns_within_limit_and_duty() {
        let imp = Impairments { max_turn_rate_dps: Some(30.0), seed: 5, ..Default::default() };
        let mut m = Manoeuvres::new(&imp, 0).expect("on");
        let (mut turning, n) = (0usize, 400_000usize);
        for k in 0..n {
            let c = m.at(k as f64 * 0.01);
            assert!(c.turn_rate.abs() <= 30f64.to_radians() + 1e-12);
            if c.turn_rate != 0.0 {
                assert!(c.turn_rate.abs() >= 15f64.to_radians() - 1e-12);
                turning += 1;
            }
        }
        let duty = turning as f64 / n as f64;
        assert!((duty - 1.0 / 3.0).abs() < 0.04, "{duty}");
        assert!(Manoeuvres::new(&Impairments::default(), 0).is_none());
    }
}
