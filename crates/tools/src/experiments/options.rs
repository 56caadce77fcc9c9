//! What an experiment runs with: the options, the tracker they start from, the per-trial seeds, the progress bar and the thread pool.
use super::rows;
use indicatif::{ProgressBar, ProgressStyle};
use uavbeam_core::array::Upa;
use uavbeam_core::tracker::{PredictorKind, TrackerParams};

/// The tracker the experiments start from: the built-in configuration
/// (the paper's settings) through the one config → tracker mapping, as the
/// service and the replay use it; each experiment then varies what it studies.
pub fn base_tracker() -> TrackerParams {
    uavbeam_station::config::Config::default().tracker_params()
}

/// What an experiment needs besides its own fixed settings.
#[derive(Debug, Clone)]
pub struct Options {
    pub trials: usize,
    pub seed: u64,
    /// `None`: the global rayon pool.
    pub threads: Option<usize>,
    pub predictor: PredictorKind,
    /// Restrict to these scheme names (variants keep their labels).
    pub schemes: Option<Vec<String>>,
    /// SNR points (dB) for the SNR sweeps.
    pub snrs: Option<Vec<f64>>,
    /// Bits swept by `bits` (`None`: [`super::bits::BITS`]).
    pub bits: Option<Vec<u8>>,
    /// The GS array (`None`: the built-in configuration's).
    pub array: Option<Upa>,
    /// Trajectories of the tracking/gain Monte Carlo (`None`: see [`Options::trajectories`]).
    pub trajectories: Option<usize>,
    /// Blocks per trajectory (tracking/gain).
    pub blocks: usize,
    pub sweep_perturbation: bool,
    pub progress: bool,
    /// Steady-state flights (airtime, realism): length and the warm-up not
    /// scored (s).
    pub steady_seconds: f64,
    pub warmup_seconds: f64,
    /// realism: only these impairment profiles / arrays (elements per axis).
    pub profiles: Option<Vec<String>>,
    pub arrays: Option<Vec<usize>>,
    /// The world of every experiment (`--impairments`; `None`: ideal, the
    /// paper's world). Each trajectory draws the impairments from its seed.
    pub impairments: Option<uavbeam_core::impairments::Impairments>,
}


impl Default for Options {
    fn default() -> Self {
        Options {
            trials: 200,
            seed: 1,
            threads: None,
            predictor: PredictorKind::Paper,
            schemes: None,
            snrs: None,
            bits: None,
            array: None,
            trajectories: None,
            blocks: 20,
            sweep_perturbation: false,
            progress: false,
            steady_seconds: 60.0,
            warmup_seconds: 10.0,
            profiles: None,
            impairments: None,
            arrays: None,
        }
    }
}

impl Options {
    /// The GS array the experiments use.
    pub fn upa(&self) -> Upa {
        self.array.unwrap_or_else(|| base_tracker().upa)
    }

    /// Whether a run with these options is at the reference settings where
    /// requirement checks are enforced: the built-in array and at least
    /// [`rows::ENFORCED_MIN_TRIALS`] trials (docs/RESULTS.md, "Self-checks").
    pub fn reference(&self) -> bool {
        self.upa() == base_tracker().upa && self.trials >= rows::ENFORCED_MIN_TRIALS
    }

    /// Whether scheme `name` is selected.
    pub fn wants(&self, name: &str) -> bool {
        self.schemes.as_ref().is_none_or(|s| s.iter().any(|x| x == name))
    }

    /// Trajectories of the tracking/gain Monte Carlo: as given, else
    /// trials/5 clamped to [min(20, trials), trials].
    pub fn trajectories(&self) -> usize {
        self.trajectories.unwrap_or_else(|| (self.trials / 5).clamp(self.trials.min(20), self.trials))
    }

    /// Steady-state flights per case (airtime, realism): as given by
    /// `--trajectories`, else trials/200, at least 1 — a 60 s flight is
    /// 300 cold-start trajectories' worth of blocks.
    pub fn steady_flights(&self) -> usize {
        self.trajectories.unwrap_or(self.trials / 200).max(1)
    }

    /// The SNR points of the sweeps.
    pub fn snr_points(&self) -> Vec<f64> {
        self.snrs.clone().unwrap_or_else(|| (0..=6).map(|i| 5.0 * i as f64).collect())
    }

    /// A progress bar on stderr (hidden when disabled or not a terminal).
    pub(crate) fn progress_bar(&self, name: &str, len: u64) -> ProgressBar {
        if !self.progress {
            return ProgressBar::hidden();
        }
        let pb = ProgressBar::new(len);
        if let Ok(style) = ProgressStyle::with_template("{prefix:>9} [{elapsed_precise}] {wide_bar} {pos}/{len} (eta {eta})") {
            pb.set_style(style);
        }
        pb.set_prefix(name.to_string());
        // Redrawn on a clock, not only when a trial ends: between two slow
        // trials the elapsed time and the ETA (its rate decays while nothing
        // finishes) keep moving instead of freezing at their last value.
        pb.enable_steady_tick(std::time::Duration::from_millis(250));
        pb
    }

    /// Run `f` on this run's thread pool.
    pub(crate) fn install<T: Send>(&self, f: impl FnOnce() -> T + Send) -> anyhow::Result<T> {
        match self.threads {
            None => Ok(f()),
            Some(n) => {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(n.max(1)).build()?;
                Ok(pool.install(f))
            }
        }
    }
}

/// Deterministic per-trial seed from (seed, experiment, case, trial):
/// SplitMix64 finalisers chained over an FNV-1a hash of the name.
pub fn trial_seed(seed: u64, experiment: &str, case: u64, trial: u64) -> u64 {
    fn mix(mut z: u64) -> u64 {
        z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    let name = experiment.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3));
    mix(mix(mix(mix(seed) ^ name) ^ case) ^ trial)
}

