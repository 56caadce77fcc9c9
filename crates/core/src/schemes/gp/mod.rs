//! The GP machinery the GP schemes share: the per-block fit (warm-started from the previous block's hyperparameters) and the ascent on the posterior mean (paper Algorithms 1 and 2 with SPEC's errata: loop *while* the change exceeds ε, step *uphill* x ← x + η g, stay inside the candidate span).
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
//!
//! - [`settings`]: the backend, the fit target and the optimiser's stopping rules;
//! - [`state`]: the cross-block model store and the per-block fit;
//! - [`ascent`]: the climb on the posterior mean and its conversion to a scheme output;
//! - [`profile`]: opt-in per-thread timers for `uavbeam bench tracker`.
pub mod ascent;
pub mod profile;
pub mod settings;
pub mod state;

pub use ascent::{ascend, fallback, measure_exact, output, Ascent};
pub use settings::{GpBackend, GpFit, GpTarget};
pub use state::{AscentGp, GpState, GridData};
