//! Settings of the GP schemes' fit: which GP implementation, what it is fitted to, and the optimiser's stopping rules.
use crate::gpr::OptimOptions;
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
