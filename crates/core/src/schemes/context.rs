//! What a scheme knows when a block starts ([`BlockContext`]), and how the reference array's settings scale to the array in use.
use super::flight::FlightPrior;
use super::params::SchemeParams;
use crate::array::{CandidateSet, Upa};
use crate::gpr::{Bounds, Hyper};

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
    /// The tracker's calibration asks for a pattern fit this block (its
    /// model check has had none for its probe interval): a scheme that
    /// would spend no pilot measures its cheapest fit instead.
    pub probe: bool,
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
        BlockContext { k, t, pred, upa, params, widen, flight: None, period_s, pilot_cost, nominal_rho, probe: false }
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

    /// A grid of `half_points` steps either side of `centre`, per axis. On
    /// an axis the array does not resolve (one element) the grid is the one
    /// point of the prediction, wherever `centre` is: the pattern is flat
    /// there, so no pilot is spent on it and the estimate keeps the flight
    /// data's direction.
    pub fn grid_at(&self, centre: [f64; 2], half_points: [usize; 2]) -> CandidateSet {
        let r = self.upa.resolves();
        let centre = [0, 1].map(|a| if r[a] { centre[a] } else { self.pred[a] });
        CandidateSet::grid_on(&self.upa, centre, self.grid_step(), half_points, self.params.bits)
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
