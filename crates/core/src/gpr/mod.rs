//! Gaussian process regression (GPR) for beam tracking (SPEC §5, paper §III-B).
//!
//! # Model
//! Kernel (squared-exponential ARD on 2-D inputs `x = (u, v)`):
//!
//! ```text
//! k(x, x') = σs² · exp(−½ Σ_d (x_d − x'_d)² / ℓ_d²)      K = K_f + σn² I (noise on the training diagonal only)
//! ```
//!
//! Hyperparameters θ = (σs², ℓu, ℓv, σn²) ([`Hyper`]); they are optimised in log space,
//! `θ_log = log(σs², ℓu, ℓv, σn²)` (scikit-learn's `theta` order, see [`Hyper::to_log`]).
//! Every gradient called `*_log` is ∂/∂θ_log. [`MeanMode`] chooses the prior mean:
//! [`MeanMode::Zero`] (scikit-learn's default, used by the fixture) or
//! [`MeanMode::SampleMean`] (the GP models `y − mean(y)` and predictions add the mean back;
//! SPEC §5 asks for this in the tracker because a zero-mean prior drags the posterior toward
//! 0 off the data). With `SampleMean` the log marginal likelihood is that of the centred
//! data `y − ȳ` under the zero-mean GP (ȳ treated as a constant); after appending points ȳ is
//! the mean over *all* training outputs, exactly as a refit from scratch would use.
//!
//! # Two fitted models, one interface
//! Both implement [`Posterior`] (mean, mean gradient wrt x, latent variance, lml and its
//! gradient wrt θ_log):
//!
//! * [`DenseGp`] — arbitrary training points; Cholesky fit (packed lower triangle),
//!   [`DenseGp::append`] extends the factor by one row in O(n²)
//!   (`l12 = L⁻¹k12`, `l22 = √(k22 − l12·l12)`) and updates α without refactorising.
//! * [`LatticeGp`] — training inputs are the full grid `us × vs` with `y` row-major
//!   (`y[i*nv + j]` at `(us[i], vs[j])`). `K = σs² Ku ⊗ Kv + σn² I` is handled through the
//!   symmetric eigen-decompositions of the two small factors (cached per length scale, and
//!   split into even/odd halves when the grid is symmetric about its centre); fit, lml,
//!   lml gradient and prediction never form the `G_s × G_s` matrix. Extra off-lattice points
//!   ([`LatticeGp::append`], the hybrid scheme's measured ascent iterates) are handled by a
//!   bordered system: the Schur complement `C − Bᵀ K_L⁻¹ B` of the extras is kept as a
//!   growing small Cholesky factor, so predictions, lml and its gradient are exact for the
//!   union of points (tests compare with [`DenseGp`] on the same union to 1e-9).
//!
//! # Fitting
//! * Fixed hyperparameters: [`DenseGp::fit`], [`LatticeGp::fit`].
//! * Maximum-likelihood hyperparameters: [`DenseGp::optimise`], [`LatticeGp::optimise`]
//!   (new model) and [`LatticeGp::reoptimise`] (refit in place reusing every buffer — the
//!   tracker's per-block call, warm-started from the previous block's [`Hyper`]). All use the
//!   bounded projected L-BFGS of [`optim`] in log space with the analytic gradient and return
//!   a [`FitReport`] (lml, evaluations, iterations, converged).
//!
//! Defaults for the beam problem (lattice step 2/64, main-lobe half-width 0.25, magnitudes
//! in 0..1): [`Hyper::beam_default`] and [`Bounds::beam_default`]. Options:
//! [`OptimOptions::default`] (precise) and [`OptimOptions::tracking`] (per-block refits).
//!
//! # Tracker usage
//! ```
//! use uavbeam_core::gpr::{Bounds, Hyper, LatticeGp, MeanMode, OptimOptions, Posterior};
//! # use rand::SeedableRng;
//! # use rand_distr::Distribution;
//! # let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
//! # // |D8(u − u0) D8(v − v0)|: the main lobe of an 8×8 array, 1 at the peak.
//! # fn d8(d: f64) -> f64 { let h = std::f64::consts::FRAC_PI_2 * d; if h.sin().abs() < 1e-12 { 1.0 } else { (8.0 * h).sin() / (8.0 * h.sin()) } }
//! # fn beam_magnitude(x: [f64; 2], peak: [f64; 2]) -> f64 { (d8(x[0] - peak[0]) * d8(x[1] - peak[1])).abs() }
//! # fn beam_problem(c: [f64; 2], peak: [f64; 2], n: usize, sd: f64, rng: &mut impl rand::Rng) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
//! #     let (step, h) = (2.0 / 64.0, (n as f64 - 1.0) / 2.0);
//! #     let us: Vec<f64> = (0..n).map(|i| c[0] + (i as f64 - h) * step).collect();
//! #     let vs: Vec<f64> = (0..n).map(|j| c[1] + (j as f64 - h) * step).collect();
//! #     let noise = rand_distr::Normal::new(0.0, sd).unwrap();
//! #     let y = us.iter().flat_map(|&u| vs.iter().map(move |&v| (u, v))).map(|(u, v)| beam_magnitude([u, v], peak) + noise.sample(rng)).collect();
//! #     (us, vs, y)
//! # }
//! let (bounds, opts) = (Bounds::beam_default(), OptimOptions::tracking());
//! // Block 0: lattice us × vs around the prediction, y[i*nv + j] measured at (us[i], vs[j]).
//! let (us, vs, y) = beam_problem([0.1, 0.2], [0.11, 0.19], 9, 0.03, &mut rng);
//! let (mut gp, rep) = LatticeGp::optimise(
//!     &us, &vs, &y, MeanMode::SampleMean, Hyper::beam_default(), &bounds, &opts)?;
//! assert!(rep.converged);
//! // Ascent on the posterior mean (x ← x + η g); hybrid scheme: measure and append each iterate.
//! let mut x = [us[4], vs[4]];
//! for _ in 0..5 {
//!     let (m, g) = gp.mean_and_grad(x);
//!     x = [x[0] + 0.005 * g[0], x[1] + 0.005 * g[1]];
//!     let measured = beam_magnitude(x, [0.11, 0.19]);
//!     gp.append(x, measured)?;            // off-lattice point, exact bordered update
//!     let _ = (m, gp.variance(x));
//! }
//! // Next block: warm start from this block's hyperparameters, buffers reused in place.
//! let (us2, vs2, y2) = beam_problem([0.1, 0.2], [0.112, 0.188], 9, 0.03, &mut rng);
//! let rep2 = gp.reoptimise(&us2, &vs2, &y2, rep.hyper, &bounds, &opts)?;
//! assert!(rep2.converged && gp.n_extras() == 0);
//! # Ok::<(), uavbeam_core::gpr::GprError>(())
//! ```
//!
//! All functions are synchronous, allocation-light (hot paths — [`Posterior::mean`],
//! [`Posterior::mean_and_grad`], [`LatticeGp::reoptimise`] — reuse buffers) and return
//! [`GprError`] instead of panicking on bad input.

mod dense;
pub mod eigen;
mod lattice;
mod packed;
pub mod optim;

pub use dense::DenseGp;
pub use lattice::{LatticeGp, LatticeObjective};
pub use optim::{LbfgsMemory, OptimOptions, OptimResult, StopReason};

/// Errors of the GPR module. No function of this module panics on bad input.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GprError {
    /// An input (coordinate, observation or hyperparameter) is NaN or infinite.
    #[error("non-finite input: {0}")]
    NonFinite(&'static str),
    /// Two inputs that must have matching lengths do not.
    #[error("length mismatch for {what}: expected {expected}, got {got}")]
    LengthMismatch {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    /// The kernel matrix (or a Schur complement of it) is not numerically positive definite.
    #[error("kernel matrix not positive definite: {0}")]
    NotPsd(&'static str),
    /// A hyperparameter is outside its domain (σs² > 0, ℓ > 0, σn² ≥ 0).
    #[error("invalid hyperparameter: {0}")]
    InvalidHyper(&'static str),
    /// Bounds are empty, non-finite or non-positive.
    #[error("invalid bounds: {0}")]
    InvalidBounds(&'static str),
    /// No training data.
    #[error("empty training set")]
    Empty,
    /// The eigen-solver did not converge (should not happen for finite symmetric input).
    #[error("eigen-decomposition did not converge")]
    EigenNoConvergence,
}

/// Prior mean of the GP.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MeanMode {
    /// Zero prior mean (scikit-learn's default; the fixture uses it).
    #[default]
    Zero,
    /// Model `y − mean(y)`; predictions add `mean(y)` back (SPEC §5).
    SampleMean,
}

/// Kernel hyperparameters in natural units.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Hyper {
    /// Signal variance σs².
    pub signal_var: f64,
    /// Length scales (ℓu, ℓv).
    pub length: [f64; 2],
    /// Noise variance σn² (added on the training diagonal).
    pub noise_var: f64,
}

impl Hyper {
    /// `log(σs², ℓu, ℓv, σn²)` — scikit-learn's `theta` order.
    pub fn to_log(&self) -> [f64; 4] {
        [
            self.signal_var.ln(),
            self.length[0].ln(),
            self.length[1].ln(),
            self.noise_var.ln(),
        ]
    }

    /// Inverse of [`Hyper::to_log`].
    pub fn from_log(t: [f64; 4]) -> Self {
        Hyper {
            signal_var: t[0].exp(),
            length: [t[1].exp(), t[2].exp()],
            noise_var: t[3].exp(),
        }
    }

    /// Start point for the beam problem: σs² = 0.1, ℓ = (0.12, 0.12), σn² = 1e-3
    /// (the main lobe of an 8-element array, |D8(d)| ≈ 1 − 26 d², is matched by a
    /// squared exponential with ℓ ≈ 0.14).
    pub fn beam_default() -> Self {
        Hyper {
            signal_var: 0.1,
            length: [0.12, 0.12],
            noise_var: 1e-3,
        }
    }

    /// Check the domain: σs² > 0, ℓ > 0, σn² ≥ 0, all finite.
    pub fn validate(&self) -> Result<(), GprError> {
        let all = [
            self.signal_var,
            self.length[0],
            self.length[1],
            self.noise_var,
        ];
        if all.iter().any(|v| !v.is_finite()) {
            return Err(GprError::NonFinite("hyperparameter"));
        }
        if self.signal_var <= 0.0 {
            return Err(GprError::InvalidHyper("signal_var must be > 0"));
        }
        if self.length[0] <= 0.0 || self.length[1] <= 0.0 {
            return Err(GprError::InvalidHyper("length scales must be > 0"));
        }
        if self.noise_var < 0.0 {
            return Err(GprError::InvalidHyper("noise_var must be >= 0"));
        }
        Ok(())
    }
}

/// Box bounds on the hyperparameters, in natural units (the optimiser works on their logs).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bounds {
    pub signal_var: (f64, f64),
    pub length: [(f64, f64); 2],
    pub noise_var: (f64, f64),
}

impl Bounds {
    /// Bounds for the beam problem (lattice step 0.03125, span ±0.25, y in 0..1):
    /// σs² ∈ [1e-4, 10], ℓ ∈ [0.015, 2] (half a lattice step to four spans), σn² ∈ [1e-8, 1].
    pub fn beam_default() -> Self {
        Bounds {
            signal_var: (1e-4, 10.0),
            length: [(0.015, 2.0), (0.015, 2.0)],
            noise_var: (1e-8, 1.0),
        }
    }

    /// Log-space bounds `(lo, hi)` in [`Hyper::to_log`] order; validates them.
    pub fn to_log(&self) -> Result<([f64; 4], [f64; 4]), GprError> {
        let pairs = [
            self.signal_var,
            self.length[0],
            self.length[1],
            self.noise_var,
        ];
        let mut lo = [0.0; 4];
        let mut hi = [0.0; 4];
        for (i, &(a, b)) in pairs.iter().enumerate() {
            if !(a.is_finite() && b.is_finite()) {
                return Err(GprError::InvalidBounds("non-finite bound"));
            }
            if a <= 0.0 || b < a {
                return Err(GprError::InvalidBounds("need 0 < lower <= upper"));
            }
            lo[i] = a.ln();
            hi[i] = b.ln();
        }
        Ok((lo, hi))
    }

    /// Clamp `h` into the box.
    pub fn clamp(&self, h: &Hyper) -> Hyper {
        Hyper {
            signal_var: h.signal_var.clamp(self.signal_var.0, self.signal_var.1),
            length: [
                h.length[0].clamp(self.length[0].0, self.length[0].1),
                h.length[1].clamp(self.length[1].0, self.length[1].1),
            ],
            noise_var: h.noise_var.clamp(self.noise_var.0, self.noise_var.1),
        }
    }
}

/// Result of a hyperparameter optimisation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitReport {
    /// Hyperparameters of the fitted model.
    pub hyper: Hyper,
    /// Log marginal likelihood at `hyper`.
    pub lml: f64,
    /// d lml / d θ_log at `hyper`.
    pub grad_log: [f64; 4],
    /// Objective evaluations (lml + gradient), including the start point.
    pub evaluations: usize,
    /// L-BFGS iterations.
    pub iterations: usize,
    /// True when a convergence test (projected gradient or relative decrease) fired.
    pub converged: bool,
    /// Why the optimiser stopped.
    pub reason: StopReason,
}

/// The fitted posterior, common to [`DenseGp`] and [`LatticeGp`].
pub trait Posterior {
    /// Posterior mean of the latent f at `x` (including the prior mean offset).
    fn mean(&self, x: [f64; 2]) -> f64;
    /// Posterior mean and its gradient wrt x: `Σ α_i k(x, x_i)(x_i − x)/ℓ²` per axis.
    fn mean_and_grad(&self, x: [f64; 2]) -> (f64, [f64; 2]);
    /// Posterior variance of the latent f at `x` (no observation noise; add
    /// [`Hyper::noise_var`] for the variance of a new measurement, as scikit-learn's `std`).
    fn variance(&self, x: [f64; 2]) -> f64;
    /// Log marginal likelihood of the training data.
    fn lml(&self) -> f64;
    /// d lml / d θ_log, θ_log = log(σs², ℓu, ℓv, σn²).
    fn lml_grad_log(&self) -> [f64; 4];
    /// Hyperparameters of the model.
    fn hyper(&self) -> Hyper;
    /// Number of training points.
    fn n_train(&self) -> usize;
    /// Prior mean offset added to predictions (0 for [`MeanMode::Zero`]).
    fn offset(&self) -> f64;
}

/// The kernel `k(a, b)` (no noise term).
#[inline]
pub fn kernel(h: &Hyper, a: [f64; 2], b: [f64; 2]) -> f64 {
    let du = (a[0] - b[0]) / h.length[0];
    let dv = (a[1] - b[1]) / h.length[1];
    h.signal_var * (-0.5 * (du * du + dv * dv)).exp()
}

pub(crate) const LN_2PI: f64 = 1.837_877_066_409_345_3;

pub(crate) fn check_point(x: [f64; 2], what: &'static str) -> Result<(), GprError> {
    if x[0].is_finite() && x[1].is_finite() {
        Ok(())
    } else {
        Err(GprError::NonFinite(what))
    }
}

/// The checks every GP's `append` makes before touching the model.
pub(crate) fn check_append(x: [f64; 2], y: f64, fitted: bool) -> Result<(), GprError> {
    check_point(x, "appended input")?;
    if !y.is_finite() {
        return Err(GprError::NonFinite("appended output"));
    }
    if !fitted {
        return Err(GprError::NotPsd("model not fitted (a previous fit failed)"));
    }
    Ok(())
}

pub(crate) fn mean_of(y: &[f64]) -> f64 {
    if y.is_empty() {
        0.0
    } else {
        y.iter().sum::<f64>() / y.len() as f64
    }
}
