//! What the GP schemes share: the per-block fit (warm-started from the
//! previous block's hyperparameters) and the ascent on the posterior mean
//! (paper Algorithms 1 and 2 with SPEC's errata: loop *while* the change
//! exceeds ε, step *uphill* x ← x + η g, stay inside the candidate span).
//!
//! Magnitudes are normalised by the block's largest measurement before the
//! fit, so η and ε are scale-free: a receiver does not know its absolute path
//! gain, and the same settings then work at any SNR or range.
//!
//! # GP backends
//! [`GpBackend::Lattice`] (default) fits the 289 grid points through the
//! Kronecker-structured [`LatticeGp`] and re-optimises it in place every block.
//! [`GpBackend::Dense`] fits the *same* points with the generic Cholesky
//! [`DenseGp`] (`DenseGp::optimise` each block, `DenseGp::append` for the
//! hybrid iterates); it exists as the benchmark baseline and as a cross-check,
//! not for production.
//!
//! # Per-block optimisation
//! Every block re-optimises the hyperparameters, warm-started from the last
//! block ([`GpFit`] holds the optimiser's stopping rules). Skipping the
//! re-optimisation is *not* free: block to block the ML hyperparameters move
//! by ~4 nats of log marginal likelihood (median; p90 ≈ 60) — each block is a
//! new noise draw on a pattern that slides across the grid — and keeping the
//! previous block's values moves the estimate by ~7e-4 (median), half the
//! RMS angle error. What is free is the optimiser's last few iterations:
//! [`GpFit::default`] stops once a step gains less than 1e-6·|lml| ≈ 1e-3 nats
//! (lml ≈ 800 on D_s), far below the ~0.5-nat resolution of the likelihood
//! itself; `docs/BENCHMARKS.md` has the measured trade-off.
use super::{argmax, BlockContext, SchemeOutput};
use crate::array::{Beam, CandidateSet};
use crate::frontend::{FrontEnd, FrontEndError};
use crate::gpr::{DenseGp, FitReport, GprError, Hyper, LatticeGp, MeanMode, OptimOptions, Posterior};
use serde::{Deserialize, Serialize};


/// Which GP implementation the GP schemes fit (`gp_backend = "lattice" | "dense"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GpBackend {
    /// Kronecker-structured lattice GP (production).
    #[default]
    Lattice,
    /// Generic dense Cholesky GP on the same points (benchmark baseline).
    Dense,
}

impl std::str::FromStr for GpBackend {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "lattice" => Ok(GpBackend::Lattice),
            "dense" => Ok(GpBackend::Dense),
            other => Err(format!("unknown GP backend {other:?} (expected lattice or dense)")),
        }
    }
}

/// What the GP is fitted to (config `gpr.target = "power" | "magnitude"`).
///
/// The paper fits the pilot magnitudes |y|. Near the first null (where D_s
/// ends, B_s = 2/N) |y| ≈ |Dirichlet| has a cusp that no smooth stationary
/// kernel represents, and the fitted posterior mean's maximiser is biased
/// by it (docs/RESULTS.md §3). The power |y|² is analytic everywhere (a
/// trigonometric polynomial of the steering direction), peaks at the same
/// direction, and the SE kernel interpolates it without that bias.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum GpTarget {
    /// Normalised magnitudes |y|/max|y| (the paper's literal choice).
    Magnitude,
    /// Normalised powers (|y|/max|y|)² (default).
    #[default]
    Power,
}

impl GpTarget {
    /// The fit target of a normalised magnitude.
    #[inline]
    pub fn of(self, magnitude: f64) -> f64 {
        match self {
            GpTarget::Magnitude => magnitude,
            GpTarget::Power => magnitude * magnitude,
        }
    }
    /// The normalised magnitude of a fit-target value (the posterior mean
    /// can dip below 0 off the data: clamp).
    #[inline]
    pub fn magnitude(self, target: f64) -> f64 {
        match self {
            GpTarget::Magnitude => target,
            GpTarget::Power => target.max(0.0).sqrt(),
        }
    }
    /// The normalised-magnitude noise variance implied by the GP's fitted
    /// noise variance, at the normalised peak (|y| ≈ 1): Var|y|² ≈ 4 Var|y|.
    pub fn magnitude_noise_var(self, target_noise_var: f64) -> f64 {
        match self {
            GpTarget::Magnitude => target_noise_var,
            GpTarget::Power => target_noise_var / 4.0,
        }
    }
}

impl std::str::FromStr for GpTarget {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "magnitude" => Ok(GpTarget::Magnitude),
            "power" => Ok(GpTarget::Power),
            other => Err(format!("unknown GP target {other:?} (expected magnitude or power)")),
        }
    }
}

/// How the GP schemes fit their GP each block (config `[…scheme.gp_fit]`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GpFit {
    /// GP implementation.
    pub backend: GpBackend,
    /// Relative lml-decrease stop of the per-block L-BFGS
    /// ([`OptimOptions::ftol`]; tracking() has 1e-9).
    pub ftol: f64,
    /// Projected-gradient stop ([`OptimOptions::pgtol`]); a warm start already
    /// this close to stationary costs one evaluation.
    pub pgtol: f64,
    /// Cap on objective evaluations per block ([`OptimOptions::max_evals`]).
    pub max_evals: usize,
}

impl Default for GpFit {
    fn default() -> Self {
        let t = OptimOptions::tracking();
        GpFit { backend: GpBackend::Lattice, ftol: 1e-6, pgtol: t.pgtol, max_evals: t.max_evals }
    }
}

impl GpFit {
    /// The optimiser options: [`OptimOptions::tracking`] with these stops.
    pub fn optim_options(&self) -> OptimOptions {
        OptimOptions { ftol: self.ftol, pgtol: self.pgtol, max_evals: self.max_evals, ..OptimOptions::tracking() }
    }
}

/// A fitted GP the ascent can climb and extend with measured iterates.
pub trait AscentGp: Posterior {
    /// Add one training point with the current hyperparameters.
    fn add_point(&mut self, x: [f64; 2], y: f64) -> Result<(), GprError>;
}

impl AscentGp for LatticeGp {
    fn add_point(&mut self, x: [f64; 2], y: f64) -> Result<(), GprError> {
        self.append(x, y)
    }
}

impl AscentGp for DenseGp {
    fn add_point(&mut self, x: [f64; 2], y: f64) -> Result<(), GprError> {
        self.append(x, y)
    }
}

enum Model {
    Lattice(Box<LatticeGp>),
    Dense(Box<DenseGp>),
}

impl Model {
    fn as_ascent(&mut self) -> &mut dyn AscentGp {
        match self {
            Model::Lattice(m) => m.as_mut(),
            Model::Dense(m) => m.as_mut(),
        }
    }
}

/// Cross-block GP state: the fitted model (its buffers are reused) and the
/// hyperparameters to warm-start from.
pub struct GpState {
    fit: GpFit,
    model: Option<Model>,
    hyper: Hyper,
    init: Hyper,
    /// Grid points of the dense backend (reused buffer).
    points: Vec<[f64; 2]>,
    /// Blocks where the GP fit failed and the scheme fell back to the
    /// strongest measured beam.
    pub fit_failures: u64,
}

/// The lattice measurements of one block.
pub struct GridData {
    pub cs: CandidateSet,
    /// Normalised magnitudes (max = 1), u-major like the candidate set.
    pub y: Vec<f64>,
    /// What the GP is fitted to, and the fitted values `target.of(y)`.
    pub target: GpTarget,
    pub targets: Vec<f64>,
    /// Normalisation: absolute = normalised × scale.
    pub scale: f64,
    /// Index of the strongest beam.
    pub best: usize,
}

/// How an ascent ended.
pub struct Ascent {
    pub x: [f64; 2],
    pub f: f64,
    pub iterations: usize,
}

impl GpState {
    /// Default fitting ([`GpFit::default`]: lattice backend).
    pub fn new(init: Hyper) -> Self {
        Self::with_fit(init, GpFit::default())
    }

    pub fn with_fit(init: Hyper, fit: GpFit) -> Self {
        GpState { fit, model: None, hyper: init, init, points: Vec::new(), fit_failures: 0 }
    }

    pub fn fit_params(&self) -> GpFit {
        self.fit
    }

    pub fn reset(&mut self) {
        self.hyper = self.init;
        self.model = None;
    }

    pub fn hyper(&self) -> Hyper {
        self.hyper
    }

    /// Measure D_s and normalise.
    pub fn measure_grid(ctx: &BlockContext, fe: &mut dyn FrontEnd) -> Result<GridData, FrontEndError> {
        let cs = ctx.candidate_set();
        let t0 = profile::now();
        let m = fe.measure(&cs.beams())?;
        profile::add(t0, |p, ns| p.measure_ns += ns);
        let (best, ymax) = argmax(&m.magnitudes);
        let scale = if ymax > 0.0 { ymax } else { 1.0 };
        let y: Vec<f64> = m.magnitudes.iter().map(|v| v / scale).collect();
        let target = ctx.params.gp_target;
        let targets = y.iter().map(|&v| target.of(v)).collect();
        Ok(GridData { cs, y, target, targets, scale, best })
    }

    /// Fit the GP to the grid with ML hyperparameters, warm-started.
    /// `None` if the fit failed (counted; the caller falls back).
    pub fn fit(&mut self, ctx: &BlockContext, g: &GridData) -> Option<&mut dyn AscentGp> {
        let t0 = profile::now();
        let bounds = ctx.params.gp_bounds;
        let opts = self.fit.optim_options();
        let start = bounds.clamp(&self.hyper);
        let result: Result<FitReport, GprError> = match self.fit.backend {
            GpBackend::Lattice => match self.model.as_mut() {
                Some(Model::Lattice(m)) => m.reoptimise(&g.cs.us, &g.cs.vs, &g.targets, start, &bounds, &opts),
                _ => LatticeGp::optimise(&g.cs.us, &g.cs.vs, &g.targets, MeanMode::SampleMean, start, &bounds, &opts).map(|(m, r)| {
                    self.model = Some(Model::Lattice(Box::new(m)));
                    r
                }),
            },
            GpBackend::Dense => {
                self.points.clear();
                self.points.extend(g.cs.points());
                DenseGp::optimise(&self.points, &g.targets, MeanMode::SampleMean, start, &bounds, &opts).map(|(m, r)| {
                    self.model = Some(Model::Dense(Box::new(m)));
                    r
                })
            }
        };
        profile::add(t0, |p, ns| {
            p.fit_ns += ns;
            p.fits += 1;
            if let Ok(r) = &result {
                p.fit_evals += r.evaluations as u64;
            }
        });
        match result {
            Ok(r) => {
                self.hyper = r.hyper;
                self.model.as_mut().map(Model::as_ascent)
            }
            Err(e) => {
                tracing::debug!(error = %e, "GP fit failed; falling back to the strongest beam");
                self.fit_failures += 1;
                self.model = None;
                self.hyper = self.init;
                None
            }
        }
    }
}

/// Ascend the posterior mean from `x0`. With `measure`, each iterate is
/// measured (one pilot, hybrid) and appended to the training set before the
/// next gradient; without, the posterior is fixed (analog).
pub fn ascend(
    gp: &mut dyn AscentGp,
    x0: [f64; 2],
    cs: &CandidateSet,
    eta: f64,
    epsilon: f64,
    max_iterations: usize,
    mut measure: Option<&mut dyn FnMut([f64; 2]) -> Result<f64, FrontEndError>>,
) -> Result<Ascent, FrontEndError> {
    let t_start = profile::now();
    let (mut t_measure, mut t_append, mut appends) = (0u64, 0u64, 0u64);
    let mut x = x0;
    // The gradient for the next step is taken where the convergence check
    // already evaluated the posterior mean (same point, same model).
    let (mut f_prev, mut g) = gp.mean_and_grad(x);
    let mut iterations = 0;
    while iterations < max_iterations {
        iterations += 1;
        let x_new = cs.clamp(x[0] + eta * g[0], x[1] + eta * g[1]);
        if !(x_new[0].is_finite() && x_new[1].is_finite()) {
            // A degenerate posterior: never ask the front end for a NaN beam.
            break;
        }
        if let Some(m) = measure.as_mut() {
            let t0 = profile::now();
            let y = m(x_new)?;
            let t1 = profile::now();
            let appended = gp.add_point(x_new, y);
            if let (Some(t0), Some(t1)) = (t0, t1) {
                t_measure += (t1 - t0).as_nanos() as u64;
                t_append += t1.elapsed().as_nanos() as u64;
                appends += 1;
            }
            if appended.is_err() {
                // A point the GP cannot take (numerically a duplicate): stop here.
                x = x_new;
                break;
            }
        }
        // The change is judged on the posterior mean at the iterate (for the
        // hybrid scheme it already includes the new measurement): comparing
        // raw noisy magnitudes would stop at random.
        let (f, g_new) = gp.mean_and_grad(x_new);
        x = x_new;
        g = g_new;
        let change = (f - f_prev).abs();
        f_prev = f;
        if change < epsilon {
            break;
        }
    }
    profile::add(t_start, |p, ns| {
        p.measure_ns += t_measure;
        p.append_ns += t_append;
        p.appends += appends;
        p.ascent_ns += ns.saturating_sub(t_measure + t_append);
        p.ascent_iterations += iterations as u64;
    });
    Ok(Ascent { x, f: f_prev, iterations })
}

/// Output for a GP scheme's estimate.
///
/// Its angular std is reported as the lattice-cell bound step/√12 of the
/// strongest beam the ascent starts from: conservative (the GP estimate is
/// typically ~7× better), but without *some* value the Kalman predictor
/// treats the GP schemes' positions as uninformative (covariance 1e6) and
/// their predictions degrade to GPS-only, and the predicted gain falls back
/// to the GPS error.
pub fn output(g: &GridData, a: &Ascent) -> SchemeOutput {
    let s = g.cs.lattice.step / 12f64.sqrt();
    SchemeOutput {
        uv: a.x,
        iterations: a.iterations,
        span: SchemeOutput::span_of(&g.cs),
        peak_magnitude: Some(g.target.magnitude(a.f) * g.scale),
        angle_std: Some([s, s]),
    }
}

/// Output when the GP fit failed: the strongest measured beam.
pub fn fallback(g: &GridData) -> SchemeOutput {
    let s = g.cs.lattice.step / 12f64.sqrt();
    SchemeOutput {
        uv: g.cs.point(g.best),
        iterations: 0,
        span: SchemeOutput::span_of(&g.cs),
        peak_magnitude: Some(g.scale),
        angle_std: Some([s, s]),
    }
}

/// An exact (hybrid) beam measurement as a closure for [`ascend`].
/// Returns the normalised magnitude; the caller converts it to the fit target.
pub fn measure_exact<'a>(fe: &'a mut dyn FrontEnd, scale: f64) -> impl FnMut([f64; 2]) -> Result<f64, FrontEndError> + 'a {
    move |x: [f64; 2]| Ok(fe.measure(&[Beam::exact(x[0], x[1])])?.magnitudes[0] / scale)
}

/// Opt-in, per-thread timers of the GP schemes (for `uavbeam bench tracker`):
/// where a block's time goes. Disabled (one thread-local flag test per timer)
/// unless [`profile::start`] was called on this thread.
pub mod profile {
    use std::cell::{Cell, RefCell};
    use std::time::Instant;

    /// Accumulated GP-scheme time on this thread since [`start`] (ns).
    #[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
    pub struct GpProfile {
        /// Hyperparameter optimisation + final fit.
        pub fit_ns: u64,
        pub fits: u64,
        /// Objective evaluations the optimiser spent.
        pub fit_evals: u64,
        /// Ascent: posterior mean/gradient evaluations and bookkeeping
        /// (excluding appends and front-end measurements).
        pub ascent_ns: u64,
        pub ascent_iterations: u64,
        /// Appending measured iterates to the GP.
        pub append_ns: u64,
        pub appends: u64,
        /// Inside the front end (measurements issued by the GP schemes).
        pub measure_ns: u64,
        /// gpr-ml's pattern fit.
        pub ml_fit_ns: u64,
        pub ml_fits: u64,
    }

    thread_local! {
        static ON: Cell<bool> = const { Cell::new(false) };
        static ACC: RefCell<GpProfile> = RefCell::new(GpProfile::default());
    }

    /// Start (or restart) collecting on this thread.
    pub fn start() {
        ON.with(|o| o.set(true));
        ACC.with(|a| *a.borrow_mut() = GpProfile::default());
    }

    /// Stop collecting and return what was collected.
    pub fn stop() -> GpProfile {
        ON.with(|o| o.set(false));
        ACC.with(|a| std::mem::take(&mut *a.borrow_mut()))
    }

    /// The current totals (collection continues).
    pub fn snapshot() -> GpProfile {
        ACC.with(|a| *a.borrow())
    }

    /// `Some(now)` when collecting.
    #[inline]
    pub fn now() -> Option<Instant> {
        if ON.with(|o| o.get()) {
            Some(Instant::now())
        } else {
            None
        }
    }

    /// Add the time since `t0` (if collecting) with `f(profile, ns)`.
    #[inline]
    pub fn add(t0: Option<Instant>, f: impl FnOnce(&mut GpProfile, u64)) {
        if let Some(t0) = t0 {
            let ns = t0.elapsed().as_nanos() as u64;
            ACC.with(|a| f(&mut a.borrow_mut(), ns));
        }
    }
}

