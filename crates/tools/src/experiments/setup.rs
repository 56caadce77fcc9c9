//! The experiments' setup: the base tracker (the built-in config through the one mapping), the paper's sensing cases and the scheme variants.
use super::options::{base_tracker, Options};
use super::rows::Row;
use uavbeam_core::scenario::WorldParams;
use uavbeam_core::schemes::SchemeParams;
use uavbeam_core::tracker::{KalmanParams, PredictorKind, TrackerParams};

/// The perturbation baseline's δ and η in every experiment: the library
/// defaults, tuned by the sweep `experiment hybrid --sweep-perturbation`.
pub use uavbeam_core::schemes::perturbation::{TUNED_DELTA as PERTURBATION_DELTA, TUNED_ETA as PERTURBATION_ETA};

/// Sensor accuracy and pilot SNR of one experiment case (SPEC §7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensing {
    /// GPS σ_G per horizontal axis (m).
    pub sigma_g: f64,
    /// On-board EGI position σ_G,ins (m).
    pub sigma_g_ins: f64,
    /// EGI attitude σ_I (deg).
    pub sigma_i_deg: f64,
    /// Pilot SNR per element (dB).
    pub snr_db: f64,
}

impl Sensing {
    /// The world of SPEC §7 (GS at 25 m, UAV at 200 m, x, y ~ U[10, 100] m,
    /// T_GPS = 50 ms, T_INS = 20 ms, T_p = 10 ms) with these sensor errors.
    pub fn world(&self) -> WorldParams {
        let mut w = WorldParams::default();
        w.gps.sigma_h_m = self.sigma_g;
        w.egi.sigma_pos_h_m = self.sigma_g_ins;
        w.egi.sigma_att_deg = self.sigma_i_deg;
        w.snr_db = self.snr_db;
        w
    }

    /// The world of one seeded trajectory: this sensing, with the
    /// `--impairments` world of `opts` if one was given (the ideal world
    /// untouched; each trajectory draws the impairments from its seed).
    pub fn world_in(&self, opts: &Options, seed: u64) -> WorldParams {
        let mut w = self.world();
        if let Some(i) = opts.impairments.as_ref().filter(|i| !i.is_ideal()) {
            w.impairments = uavbeam_core::impairments::Impairments { seed: i.seed ^ seed, ..i.clone() };
        }
        w
    }

    /// Tracker parameters for a scheme variant: the tracker is told the GPS σ
    /// and SNR of the case (for its predicted gain/SE only).
    pub fn tracker(&self, opts: &Options, params: &SchemeParams) -> TrackerParams {
        self.declared_tracker(opts, params, opts.predictor, Declared::TRUE)
    }

    /// Tracker parameters as the operator declares them: σ_G and the SNR
    /// scaled by `declared` against the world's truth, and the Kalman
    /// predictor's settings derived from that declaration
    /// ([`declared_kalman`]), as flank-track's filter takes its own.
    pub fn declared_tracker(&self, opts: &Options, params: &SchemeParams, predictor: PredictorKind, declared: Declared) -> TrackerParams {
        let mut tp = TrackerParams {
            upa: opts.upa(),
            scheme: params.clone(),
            predictor,
            gps_sigma_h: self.sigma_g * declared.sigma_g,
            nominal_snr_db: self.snr_db + 10.0 * declared.snr.log10(),
            ..base_tracker()
        };
        tp.kalman = declared_kalman(&tp);
        tp
    }

    /// Fill the sensing fields of a row.
    pub fn tag(&self, row: &mut Row) {
        row.sigma_g_m = Some(self.sigma_g);
        row.sigma_g_ins_m = Some(self.sigma_g_ins);
        row.sigma_i_deg = Some(self.sigma_i_deg);
        row.snr_db = Some(self.snr_db);
    }
}

/// The Kalman predictor's settings from the operator's declaration in `tp`
/// (the same numbers flank-track's filter is given): declared GPS σ_G per
/// horizontal axis, vertical 1.5 σ_G (SPEC §9's rule for receivers without
/// RTK), the declared fix velocity σ, and the white acceleration whose
/// velocity random walk matches the declared Gauss–Markov speed wander
/// (stationary σ_w, correlation τ: spectral density 2σ_w²/τ).
pub fn declared_kalman(tp: &TrackerParams) -> KalmanParams {
    KalmanParams {
        gps_sigma_h: tp.gps_sigma_h,
        gps_sigma_v: 1.5 * tp.gps_sigma_h,
        gps_vel_sigma: tp.gps_vel_sigma,
        accel_sigma: tp.wander_mps * (2.0 / tp.wander_tau_s.max(1e-3)).sqrt(),
        ..KalmanParams::default()
    }
}

/// The operator's declared sensor model against the world's truth: factors
/// on σ_G and on the (linear) SNR.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Declared {
    pub sigma_g: f64,
    pub snr: f64,
}

impl Declared {
    /// The declaration equals the truth.
    pub const TRUE: Declared = Declared { sigma_g: 1.0, snr: 1.0 };
    /// The declarations `experiment airtime` runs beside the truth.
    pub const OFF: [Declared; 4] =
        [Declared { sigma_g: 0.5, snr: 1.0 }, Declared { sigma_g: 2.0, snr: 1.0 }, Declared { sigma_g: 1.0, snr: 0.5 }, Declared { sigma_g: 1.0, snr: 2.0 }];

    /// The `declared` column: `true`, `sigma_g x0.5`, `snr x2`, ….
    pub fn label(&self) -> String {
        let mut parts = Vec::new();
        if self.sigma_g != 1.0 {
            parts.push(format!("sigma_g x{}", self.sigma_g));
        }
        if self.snr != 1.0 {
            parts.push(format!("snr x{}", self.snr));
        }
        if parts.is_empty() { "true".to_string() } else { parts.join(" ") }
    }
}

/// A scheme with its parameters and legend label.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    pub label: String,
    pub scheme: &'static str,
    pub params: SchemeParams,
    /// The tracker's predictor for this variant (`None`: the options').
    pub predictor: Option<PredictorKind>,
}

impl Variant {
    /// The scheme with the default parameters (the paper's, and the tuned
    /// perturbation δ/η).
    pub fn plain(scheme: &'static str) -> Self {
        Variant { label: scheme.to_string(), scheme, params: base_tracker().scheme, predictor: None }
    }

    /// gps-only with a given predictor, labelled `gps-only (paper)` /
    /// `gps-only (kalman)`.
    pub fn gps_only(predictor: PredictorKind) -> Self {
        Variant { label: format!("gps-only ({})", predictor.as_str()), predictor: Some(predictor), ..Variant::plain("gps-only") }
    }

    /// The ablation: flank-track's filter on the flight data alone, no pilots.
    pub fn ablation() -> Self {
        Variant::with("flank-track", ABLATION, |p| p.flank.pilots = false)
    }

    /// The predictor this variant's tracker runs.
    pub fn predictor_or(&self, opts: &Options) -> PredictorKind {
        self.predictor.unwrap_or(opts.predictor)
    }

    /// Its tracker as the operator declares the sensors.
    pub fn tracker(&self, s: &Sensing, opts: &Options, declared: Declared) -> TrackerParams {
        s.declared_tracker(opts, &self.params, self.predictor_or(opts), declared)
    }

    /// A labelled variant with modified parameters.
    pub fn with(scheme: &'static str, label: &str, f: impl FnOnce(&mut SchemeParams)) -> Self {
        let mut params = base_tracker().scheme;
        f(&mut params);
        Variant { label: label.to_string(), scheme, params, predictor: None }
    }

    /// A row for this variant (variant label only if it differs).
    pub fn row(&self) -> Row {
        let mut r = Row::new(self.scheme);
        if self.label != self.scheme {
            r.variant = Some(self.label.clone());
        }
        r
    }
}

/// The ablation's label.
pub const ABLATION: &str = "flank-track (no pilots)";

/// Every registered scheme as a plain variant, filtered by the options.
pub fn all_schemes(opts: &Options) -> Vec<Variant> {
    uavbeam_core::schemes::names().filter(|n| opts.wants(n)).map(Variant::plain).collect()
}

/// The schemes the beyond-the-paper experiments compare: every registered
/// scheme, gps-only once per predictor (paper, Kalman) and the ablation
/// (selected by `--schemes flank-track`), filtered by the options.
pub fn compared_schemes(opts: &Options) -> Vec<Variant> {
    let mut out = Vec::new();
    for n in uavbeam_core::schemes::names().filter(|n| opts.wants(n)) {
        match n {
            "gps-only" => out.extend([PredictorKind::Paper, PredictorKind::Kalman].map(Variant::gps_only)),
            "flank-track" => out.extend([Variant::plain(n), Variant::ablation()]),
            _ => out.push(Variant::plain(n)),
        }
    }
    out
}

/// Schemes that measure at least the whole candidate grid every block: a
/// steady-state flight costs them hundreds of times more compute than the
/// others, and their tracker state is little more than the predictor, so
/// the long-flight experiments give them shorter flights (and say so).
pub fn is_heavy(scheme: &str) -> bool {
    matches!(scheme, "codebook" | "perturbation" | "gpr-analog" | "gpr-hybrid" | "gpr-ml")
}
