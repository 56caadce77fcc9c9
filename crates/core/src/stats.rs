//! One statistics path: the percentile definition, the running scalar accumulator [`ErrorStats`] and the block-summary accumulator [`BlockStats`] every summary (service, replay, experiments, benchmarks, demo) is built from.
//!
//! Pure: no clock, no I/O. Results depend only on the push order, so a
//! reduction in a fixed order is bit-identical on any thread count.
use crate::airtime::effective_se;
use serde::Serialize;

/// The p-th percentile (p ∈ [0, 100]) of samples sorted ascending: linear
/// interpolation between the order statistics at rank (n − 1)·p/100
/// (NumPy's default, Hyndman–Fan type 7). `None` when there are no samples
/// or p is out of range. The one definition every tool reports.
pub fn percentile_sorted(sorted: &[f64], p: f64) -> Option<f64> {
    if sorted.is_empty() || !(0.0..=100.0).contains(&p) {
        return None;
    }
    let h = (sorted.len() - 1) as f64 * p / 100.0;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    Some(sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo]))
}

/// [`percentile_sorted`] of samples in any order (sorts a copy by
/// `f64::total_cmp`; leave non-finite values out first).
pub fn percentile(samples: &[f64], p: f64) -> Option<f64> {
    let mut v = samples.to_vec();
    v.sort_by(f64::total_cmp);
    percentile_sorted(&v, p)
}

/// Running statistics of a scalar (an angle error, or a gain).
///
/// Moments are kept as plain sums (O(1) memory); samples are stored only if
/// constructed with [`ErrorStats::with_samples`], for percentiles.
/// Non-finite samples are not folded into the moments: they are counted in
/// [`ErrorStats::nonfinite`] so a failing estimator stays visible. Empty
/// statistics report NaN. Results are deterministic for a given push order;
/// [`ErrorStats::merge`] combines per-thread accumulators (merge in a fixed
/// order for bit-identical results).
#[derive(Debug, Clone, PartialEq)]
pub struct ErrorStats {
    count: u64,
    nonfinite: u64,
    sum: f64,
    sum_abs: f64,
    sum_sq: f64,
    min: f64,
    max: f64,
    samples: Option<Vec<f64>>,
    /// With [`ErrorStats::bounded`]: the most samples kept (reservoir
    /// sampling beyond that) and the reservoir's deterministic RNG state.
    cap: Option<usize>,
    rng: u64,
}

impl ErrorStats {
    /// Moments only.
    pub fn new() -> Self {
        ErrorStats {
            count: 0,
            nonfinite: 0,
            sum: 0.0,
            sum_abs: 0.0,
            sum_sq: 0.0,
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            samples: None,
            cap: None,
            rng: 0,
        }
    }

    /// Moments plus the samples (for percentiles); `capacity` preallocates.
    pub fn with_samples(capacity: usize) -> Self {
        ErrorStats { samples: Some(Vec::with_capacity(capacity)), ..Self::new() }
    }

    /// Keeps at most `cap` samples for percentiles — a uniform reservoir
    /// sample of all pushed values once more arrive (Vitter's algorithm R,
    /// deterministic) — so a long-running service's memory stays bounded.
    /// Moments stay exact; percentiles become estimates past `cap` samples.
    pub fn bounded(cap: usize) -> Self {
        ErrorStats { samples: Some(Vec::with_capacity(cap.min(4096))), cap: Some(cap.max(1)), rng: 0x9E37_79B9_7F4A_7C15, ..Self::new() }
    }

    fn next_rand(&mut self) -> u64 {
        // splitmix64: a tiny, well-mixed deterministic generator.
        self.rng = self.rng.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.rng;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    pub fn push(&mut self, x: f64) {
        if !x.is_finite() {
            self.nonfinite += 1;
            return;
        }
        self.count += 1;
        self.sum += x;
        self.sum_abs += x.abs();
        self.sum_sq += x * x;
        self.min = self.min.min(x);
        self.max = self.max.max(x);
        match self.cap {
            Some(cap) if self.samples.as_ref().is_some_and(|s| s.len() >= cap) => {
                let j = (self.next_rand() % self.count) as usize;
                if let Some(s) = &mut self.samples {
                    if j < cap {
                        s[j] = x;
                    }
                }
            }
            _ => {
                if let Some(s) = &mut self.samples {
                    s.push(x);
                }
            }
        }
    }

    /// Fold another accumulator in (samples are appended if both keep them;
    /// if only one does, the merged result keeps none).
    pub fn merge(&mut self, other: &ErrorStats) {
        self.count += other.count;
        self.nonfinite += other.nonfinite;
        self.sum += other.sum;
        self.sum_abs += other.sum_abs;
        self.sum_sq += other.sum_sq;
        self.min = self.min.min(other.min);
        self.max = self.max.max(other.max);
        match (&mut self.samples, &other.samples) {
            (Some(s), Some(o)) => s.extend_from_slice(o),
            (s, _) => *s = None,
        }
    }

    /// Number of finite samples.
    pub fn count(&self) -> u64 {
        self.count
    }
    /// Number of rejected non-finite samples.
    pub fn nonfinite(&self) -> u64 {
        self.nonfinite
    }
    fn per(&self, s: f64) -> f64 {
        if self.count == 0 {
            f64::NAN
        } else {
            s / self.count as f64
        }
    }
    /// Mean (the bias, for errors).
    pub fn mean(&self) -> f64 {
        self.per(self.sum)
    }
    /// Mean squared value E(x²) (the MSE, for errors).
    pub fn mse(&self) -> f64 {
        self.per(self.sum_sq)
    }
    /// Mean absolute value E|x| (the MAE δ, for errors).
    pub fn mae(&self) -> f64 {
        self.per(self.sum_abs)
    }
    pub fn rmse(&self) -> f64 {
        self.mse().sqrt()
    }
    /// Population variance E(x²) − E(x)² (clamped at 0).
    pub fn variance(&self) -> f64 {
        let m = self.mean();
        (self.mse() - m * m).max(0.0)
    }
    pub fn min(&self) -> f64 {
        if self.count == 0 { f64::NAN } else { self.min }
    }
    pub fn max(&self) -> f64 {
        if self.count == 0 { f64::NAN } else { self.max }
    }
    /// The stored samples, if kept.
    pub fn samples(&self) -> Option<&[f64]> {
        self.samples.as_deref()
    }

    /// p-th percentile (p ∈ [0, 100]) of the kept samples, by [`percentile`].
    /// `None` if samples are not kept, there are none, or p is out of range.
    /// Sorts a copy (one allocation per call).
    pub fn percentile(&self, p: f64) -> Option<f64> {
        percentile(self.samples.as_ref()?, p)
    }
}

impl Default for ErrorStats {
    fn default() -> Self {
        Self::new()
    }
}


/// One block as every summary sees it: what the tracker spent on it, what
/// the beam achieved (from the truth, or the UAV's acknowledgement) and how
/// long the tracker took. `None`: not known for this block (no ack, not timed).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct BlockSample {
    /// Achieved normalised gain and spectral efficiency (bps/Hz).
    pub gain: Option<f64>,
    pub se: Option<f64>,
    pub pilots: usize,
    pub rounds: usize,
    /// Pilot air-time overhead of the block (0…1).
    pub overhead: f64,
    pub iterations: usize,
    /// Tracker compute time (µs).
    pub compute_us: Option<f64>,
    /// The estimate was rejected and the beam fell back to the prediction.
    pub fallback: bool,
}

/// Running summary of a stream of blocks: means of every figure, the
/// gain's and the compute time's percentiles (when samples are kept), blocks
/// and fallbacks. Non-finite figures are counted apart by each
/// [`ErrorStats`], never folded into a mean.
#[derive(Debug, Clone, PartialEq)]
pub struct BlockStats {
    blocks: u64,
    fallbacks: u64,
    gain: ErrorStats,
    se: ErrorStats,
    /// (1 − overhead)·SE: the SE on the air time the pilots leave.
    se_eff: ErrorStats,
    pilots: ErrorStats,
    rounds: ErrorStats,
    overhead: ErrorStats,
    iterations: ErrorStats,
    compute_us: ErrorStats,
}

impl BlockStats {
    /// The gain and compute-time accumulators from `keep`, the rest moments only.
    fn keeping(keep: impl Fn() -> ErrorStats) -> Self {
        let m = ErrorStats::new;
        BlockStats { blocks: 0, fallbacks: 0, gain: keep(), se: m(), se_eff: m(), pilots: m(), rounds: m(), overhead: m(), iterations: m(), compute_us: keep() }
    }

    /// Means only (no percentiles).
    pub fn new() -> Self {
        Self::keeping(ErrorStats::new)
    }

    /// Gains and compute times keep every sample, for percentiles
    /// (`capacity` preallocates).
    pub fn with_samples(capacity: usize) -> Self {
        Self::keeping(|| ErrorStats::with_samples(capacity))
    }

    /// Gains and compute times keep at most `cap` samples each (a reservoir,
    /// [`ErrorStats::bounded`]): bounded memory however long the stream.
    pub fn bounded(cap: usize) -> Self {
        Self::keeping(|| ErrorStats::bounded(cap))
    }

    /// Fold one block in.
    pub fn push(&mut self, b: &BlockSample) {
        self.blocks += 1;
        self.fallbacks += u64::from(b.fallback);
        if let Some(g) = b.gain {
            self.gain.push(g);
        }
        if let Some(se) = b.se {
            self.se.push(se);
            self.se_eff.push(effective_se(se, b.overhead));
        }
        self.pilots.push(b.pilots as f64);
        self.rounds.push(b.rounds as f64);
        self.overhead.push(b.overhead);
        self.iterations.push(b.iterations as f64);
        if let Some(us) = b.compute_us {
            self.compute_us.push(us);
        }
    }

    /// Blocks pushed, and those whose estimate fell back to the prediction.
    pub fn blocks(&self) -> u64 {
        self.blocks
    }
    pub fn fallbacks(&self) -> u64 {
        self.fallbacks
    }
    /// Fallbacks per block (NaN before the first block).
    pub fn fallback_share(&self) -> f64 {
        if self.blocks == 0 { f64::NAN } else { self.fallbacks as f64 / self.blocks as f64 }
    }
    pub fn gain(&self) -> &ErrorStats {
        &self.gain
    }
    pub fn se(&self) -> &ErrorStats {
        &self.se
    }
    pub fn se_eff(&self) -> &ErrorStats {
        &self.se_eff
    }
    pub fn pilots(&self) -> &ErrorStats {
        &self.pilots
    }
    pub fn rounds(&self) -> &ErrorStats {
        &self.rounds
    }
    pub fn overhead(&self) -> &ErrorStats {
        &self.overhead
    }
    pub fn iterations(&self) -> &ErrorStats {
        &self.iterations
    }
    pub fn compute_us(&self) -> &ErrorStats {
        &self.compute_us
    }

    /// The figures every block summary reports (NaN where nothing was pushed
    /// or, for percentiles, no samples are kept).
    pub fn summary(&self) -> BlockSummary {
        let pct = |s: &ErrorStats, p: f64| s.percentile(p).unwrap_or(f64::NAN);
        BlockSummary {
            blocks: self.blocks,
            gain_mean: self.gain.mean(),
            gain_p5: pct(&self.gain, 5.0),
            se_mean: self.se.mean(),
            se_eff_mean: self.se_eff.mean(),
            pilots_mean: self.pilots.mean(),
            rounds_mean: self.rounds.mean(),
            overhead_mean: self.overhead.mean(),
            iterations_mean: self.iterations.mean(),
            compute_us_median: pct(&self.compute_us, 50.0),
            compute_us_p99: pct(&self.compute_us, 99.0),
        }
    }
}

impl Default for BlockStats {
    fn default() -> Self {
        Self::new()
    }
}

/// What a block summary reports (the service's per-vehicle summary, the
/// replay's per-scheme row), in the service summary's field order.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BlockSummary {
    pub blocks: u64,
    pub gain_mean: f64,
    /// 5th percentile of the achieved gain.
    pub gain_p5: f64,
    pub se_mean: f64,
    /// Mean (1 − pilot overhead)·SE.
    pub se_eff_mean: f64,
    pub pilots_mean: f64,
    pub rounds_mean: f64,
    pub overhead_mean: f64,
    pub iterations_mean: f64,
    pub compute_us_median: f64,
    pub compute_us_p99: f64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentile_interpolates_between_order_statistics() {
        let v = [4.0, 1.0, 3.0, 2.0];
        assert_eq!(percentile(&v, 0.0), Some(1.0));
        assert_eq!(percentile(&v, 50.0), Some(2.5));
        assert_eq!(percentile(&v, 100.0), Some(4.0));
        assert_eq!(percentile(&[7.0], 99.0), Some(7.0));
        assert_eq!(percentile(&[], 50.0), None);
        assert_eq!(percentile(&v, 101.0), None);
    }

    #[test]
    fn block_stats_means_skip_unknown_and_count_every_block() {
        let mut s = BlockStats::with_samples(4);
        let b = BlockSample { gain: Some(0.5), se: Some(4.0), pilots: 10, rounds: 2, overhead: 0.5, iterations: 3, compute_us: Some(100.0), fallback: false };
        s.push(&b);
        s.push(&BlockSample { gain: None, se: None, compute_us: None, fallback: true, ..b });
        let m = s.summary();
        assert_eq!((m.blocks, s.fallbacks()), (2, 1));
        assert_eq!((m.gain_mean, m.se_mean, m.se_eff_mean), (0.5, 4.0, 2.0));
        assert_eq!((m.pilots_mean, m.compute_us_median), (10.0, 100.0));
        assert_eq!(s.fallback_share(), 0.5);
        assert!(BlockStats::new().summary().gain_p5.is_nan());
    }
}
