//! Beam-estimation schemes (SPEC §5 table), one type per file behind the [`Scheme`] trait.
//! A scheme takes the predicted direction and a front end, spends pilots, and returns
//! its estimate of the true direction (û, v̂). Pilots are counted by the tracker's
//! [`CountingFrontEnd`](crate::frontend::CountingFrontEnd), not by the scheme.
//!
//! Adding a scheme: write its file, declare its module below and add its
//! [`REGISTRY`] entry. Config validation, the experiments' all-scheme lists
//! and the plot colours derive from the registry.
use crate::array::{CandidateSet, Upa};
use crate::frontend::{FrontEnd, FrontEndError};
use crate::gpr::{Bounds, Hyper};
use serde::{Deserialize, Serialize};

pub mod codebook;
pub mod codebook_tracking;
pub mod flank_track;
pub mod flight;
pub mod gps_only;
pub mod gpr_analog;
pub mod gp;
pub mod gpr_hybrid;
pub mod gpr_ml;
pub mod limits;
pub mod nr_beam_mgmt;
pub mod perturbation;

pub use flight::{FlightNoise, FlightPrior};
pub use gp::{GpBackend, GpFit, GpTarget};
pub use limits::SettingError;
pub use nr_beam_mgmt::NrParams;

/// Tunable parameters shared by the schemes (config `[tracker]`/`[gpr]`;
/// defaults are the paper's settings where it gives them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SchemeParams {
    /// Phase-shifter bits l of the array (pilot and analog data beams are
    /// realised with them; they do not define the candidate set).
    pub bits: u8,
    /// Half-width B_s of D_s as a multiple of the paper's 2/N.
    pub half_width_factor: f64,
    /// Candidate-grid points per main-lobe half-width 2/N (peak to first
    /// null), per axis: the grid spacing is (2/N)/this on every array (8 is
    /// the paper's 6-bit lattice on 8×8: 17 × 17 beams over B_s = 2/N).
    pub points_per_beamwidth: f64,
    /// Ascent step η on the normalised posterior mean (paper: 0.01, 0.005),
    /// for the reference aperture (scaled by [`BlockContext::step`]).
    pub eta: f64,
    /// Convergence threshold ε on the normalised magnitude.
    pub epsilon: f64,
    /// Iteration cap t_max for ascents.
    pub max_iterations: usize,
    /// Perturbation baseline: perturbation size δ (spatial units, reference
    /// aperture; scaled by [`BlockContext::aperture_scale`]).
    pub perturbation_delta: f64,
    /// Perturbation baseline: gradient step (reference aperture, like η).
    pub perturbation_eta: f64,
    /// Codebook tracking: half-width of the local search in grid steps.
    pub tracking_window: usize,
    /// Codebook tracking: smoothing of the angular-rate estimate (0…1).
    pub tracking_rate_gain: f64,
    /// GP hyperparameter start (also the first block's warm start); length
    /// scales for the reference aperture ([`BlockContext::scale_hyper`]).
    pub gp_init: Hyper,
    /// GP hyperparameter bounds; lower length-scale bounds for the reference
    /// aperture ([`BlockContext::scale_bounds`]).
    pub gp_bounds: Bounds,
    /// How the GP schemes fit the GP each block (backend, optimiser stops).
    pub gp_fit: GpFit,
    /// What the GP schemes fit: the pilot magnitudes (paper) or powers.
    pub gp_target: GpTarget,
    /// `flank-track`: its loss bound, budget and acquisition settings.
    pub flank: flank_track::FlankParams,
    /// NR beam management: P1 and P3 sizes, beam-failure detection.
    pub nr: NrParams,
}

impl Default for SchemeParams {
    fn default() -> Self {
        SchemeParams {
            bits: 6,
            half_width_factor: 1.0,
            points_per_beamwidth: 8.0,
            eta: 0.01,
            epsilon: 1e-4,
            max_iterations: 30,
            perturbation_delta: perturbation::TUNED_DELTA,
            perturbation_eta: perturbation::TUNED_ETA,
            tracking_window: 2,
            tracking_rate_gain: 0.5,
            gp_init: Hyper::beam_default(),
            gp_bounds: Bounds::beam_default(),
            gp_fit: GpFit::default(),
            gp_target: GpTarget::default(),
            flank: flank_track::FlankParams::default(),
            nr: NrParams::default(),
        }
    }
}

impl SchemeParams {
    /// The candidate grid's spacing per axis on `upa`: (2/N)/points_per_beamwidth.
    pub fn grid_step(&self, upa: &Upa) -> [f64; 2] {
        let s = |n: usize| 2.0 / n as f64 / self.points_per_beamwidth;
        [s(upa.nx), s(upa.ny)]
    }

    /// Grid points either side of the centre of D_s, per axis, with the
    /// search widened by `widen` (the paper's m = B_s/Δ: 8 by default).
    pub fn half_points(&self, widen: f64) -> usize {
        (self.half_width_factor * widen * self.points_per_beamwidth).round().max(0.0) as usize
    }
}

/// What a scheme knows when a block starts.
#[derive(Debug, Clone, Copy)]
pub struct BlockContext<'a> {
    pub k: u64,
    /// Block time (s).
    pub t: f64,
    /// Predicted direction (ũ, ṽ) in the array frame.
    pub pred: [f64; 2],
    pub upa: Upa,
    pub params: &'a SchemeParams,
    /// Search widening (≥ 1): the tracker raises it while the prediction is
    /// uncertain (telemetry lost, coasting), so D_s grows to keep the UAV in.
    pub widen: f64,
    /// The raw flight data's direction and rate (the newest fix, not the
    /// predictor's output); `None` when built without a fix.
    pub flight: Option<FlightPrior>,
    /// Block period T_p (s) and one pilot's air time as a fraction of it.
    pub period_s: f64,
    pub pilot_cost: f64,
    /// The aligned receive SNR the tracker assumes before any pilot tells
    /// better (linear: per-element SNR · NxNy · Nu).
    pub nominal_rho: f64,
}

/// Elements per axis of the array the beamwidth-dependent settings are
/// written for (the paper's 8×8): η, the perturbation δ and η, and the GP
/// length-scale prior and bounds hold for it as given, and are scaled per axis
/// to the array in use ([`BlockContext::aperture_scale`]).
pub const REFERENCE_ELEMENTS: f64 = 8.0;

impl<'a> BlockContext<'a> {
    /// A context with no flight prior, the default 10 ms block, NR FR2
    /// pilot symbols and a 10 dB per-element SNR with an 8-element UAV array
    /// (tests, benches and replays that build one by hand).
    pub fn new(k: u64, t: f64, pred: [f64; 2], upa: Upa, params: &'a SchemeParams, widen: f64) -> Self {
        let period_s = 0.010;
        let pilot_cost = crate::airtime::Airtime::default().cost(1, 0, period_s).overhead;
        let nominal_rho = 10.0 * (upa.len() * 8) as f64;
        BlockContext { k, t, pred, upa, params, widen, flight: None, period_s, pilot_cost, nominal_rho }
    }

    /// Per axis, the beamwidth relative to the reference array's
    /// (`REFERENCE_ELEMENTS / N`): the main lobe (±2/N) and every angular
    /// scale of the beam pattern shrink with N, and the pattern's slopes grow
    /// with it. Settings in direction-cosine units are multiplied by this
    /// (lengths) or its square (gradient steps), so the ascent, the
    /// perturbation probes and the GP prior behave alike on every array
    /// (exactly 1 on 8×8: the paper's settings unchanged).
    pub fn aperture_scale(&self) -> [f64; 2] {
        [REFERENCE_ELEMENTS / self.upa.nx as f64, REFERENCE_ELEMENTS / self.upa.ny as f64]
    }

    /// A gradient step size for the reference array, per axis for this one.
    pub fn step(&self, eta: f64) -> [f64; 2] {
        let s = self.aperture_scale();
        [eta * s[0] * s[0], eta * s[1] * s[1]]
    }

    /// GP hyperparameters (length scales in direction cosines) for the
    /// reference array, scaled to this one.
    pub fn scale_hyper(&self, h: Hyper) -> Hyper {
        let s = self.aperture_scale();
        Hyper { length: [h.length[0] * s[0], h.length[1] * s[1]], ..h }
    }

    /// GP hyperparameter bounds for the reference array, scaled to this one.
    pub fn scale_bounds(&self, b: Bounds) -> Bounds {
        let s = self.aperture_scale();
        let l = |(lo, hi): (f64, f64), s: f64| (lo * s, hi);
        Bounds { length: [l(b.length[0], s[0]), l(b.length[1], s[1])], ..b }
    }

    /// The candidate grid's spacing per axis: (2/N)/points_per_beamwidth.
    pub fn grid_step(&self) -> [f64; 2] {
        self.params.grid_step(&self.upa)
    }

    /// A grid of `half_points` steps either side of `centre`, per axis.
    pub fn grid_at(&self, centre: [f64; 2], half_points: [usize; 2]) -> CandidateSet {
        CandidateSet::grid(centre, self.grid_step(), half_points, self.params.bits)
    }

    /// D_s around a centre, with the configured and widened half-width.
    pub fn candidate_set_at(&self, centre: [f64; 2]) -> CandidateSet {
        let m = self.params.half_points(self.widen);
        self.grid_at(centre, [m, m])
    }

    /// D_s around the prediction (SPEC §5).
    pub fn candidate_set(&self) -> CandidateSet {
        self.candidate_set_at(self.pred)
    }
}

/// A scheme's estimate for one block.
#[derive(Debug, Clone, PartialEq)]
pub struct SchemeOutput {
    /// Estimated direction (û, v̂).
    pub uv: [f64; 2],
    /// Ascent / search iterations spent.
    pub iterations: usize,
    /// The span the estimate must lie in (the candidate set's bounding box),
    /// for the position update's rejection check; `None` = no constraint.
    pub span: Option<[[f64; 2]; 2]>,
    /// Estimated received magnitude at the estimate (absolute units), if the
    /// scheme measured pilots: used for predicted SE.
    pub peak_magnitude: Option<f64>,
    /// Per-axis error standard deviation the scheme expects (spatial units),
    /// if it can say: feeds the Kalman predictor and the predicted gain.
    pub angle_std: Option<[f64; 2]>,
    /// The scheme's model of the pilots failed (the GP fit) and it fell back
    /// to a cruder estimate: the tracker flags the block and does not trust
    /// `angle_std` for the predicted gain.
    pub fit_failed: bool,
}

impl SchemeOutput {
    pub fn span_of(cs: &CandidateSet) -> Option<[[f64; 2]; 2]> {
        Some([[cs.us[0], cs.vs[0]], [cs.us[cs.us.len() - 1], cs.vs[cs.vs.len() - 1]]])
    }
}

/// A beam-estimation scheme. Implementations keep their own state across
/// blocks (warm starts, rate estimates) and must not assume anything about
/// the front end beyond the trait.
pub trait Scheme: Send {
    /// The CLI/config name.
    fn name(&self) -> &'static str;
    /// Whether the data beam is formed by l-bit analog phase shifters
    /// (quantised) rather than exactly (hybrid/digital baseband).
    fn analog(&self) -> bool;
    /// Estimate the direction for this block.
    fn estimate(&mut self, ctx: &BlockContext, fe: &mut dyn FrontEnd) -> Result<SchemeOutput, FrontEndError>;
    /// Forget cross-block state (e.g. after a long telemetry loss).
    fn reset(&mut self) {}
}

type Ctor = fn(&SchemeParams) -> Box<dyn Scheme>;

/// Every scheme by name, in the order experiments list them.
pub const REGISTRY: &[(&str, Ctor)] = &[
    ("gps-only", |_| Box::new(gps_only::GpsOnly)),
    ("codebook", |_| Box::new(codebook::Codebook)),
    ("codebook-tracking", |_| Box::new(codebook_tracking::CodebookTracking::default())),
    ("nr-beam-mgmt", |_| Box::new(nr_beam_mgmt::NrBeamMgmt::default())),
    ("perturbation", |_| Box::new(perturbation::Perturbation)),
    ("gpr-analog", |p| Box::new(gpr_analog::GprAnalog::new(p))),
    ("gpr-hybrid", |p| Box::new(gpr_hybrid::GprHybrid::new(p))),
    ("gpr-ml", |p| Box::new(gpr_ml::GprMl::new(p))),
    ("flank-track", |_| Box::new(flank_track::FlankTrack::default())),
];

/// All scheme names.
pub fn names() -> impl Iterator<Item = &'static str> {
    REGISTRY.iter().map(|(n, _)| *n)
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("unknown scheme {0:?} (expected one of: {list})", list = names().collect::<Vec<_>>().join(", "))]
pub struct UnknownScheme(pub String);

/// Build a scheme by its name.
pub fn build(name: &str, params: &SchemeParams) -> Result<Box<dyn Scheme>, UnknownScheme> {
    REGISTRY
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, ctor)| ctor(params))
        .ok_or_else(|| UnknownScheme(name.to_string()))
}

/// Index and value of the largest element (first on ties; NaN-safe since
/// the front end guarantees finite magnitudes).
pub(crate) fn argmax(y: &[f64]) -> (usize, f64) {
    y.iter().copied().enumerate().fold((0, f64::NEG_INFINITY), |best, (i, v)| if v > best.1 { (i, v) } else { best })
}
