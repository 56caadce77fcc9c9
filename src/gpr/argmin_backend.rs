//! argmin 0.11 L-BFGS (More–Thuente line search) as an alternative, *unbounded* backend.
//!
//! Kept for cross-checking [`super::optim`] (tests) and for the measured comparison in
//! `docs/BENCHMARKS.md`; the GP fits use the bounded projected L-BFGS. argmin calls the
//! cost and the gradient separately; a one-entry cache makes each (cost, gradient) pair at
//! the same point cost one objective evaluation, so evaluation counts are comparable.

use std::cell::RefCell;

use argmin::core::{CostFunction, Executor, Gradient, State};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;

use super::GprError;

/// Result of [`minimise_unbounded_argmin`].
#[derive(Debug, Clone, PartialEq)]
pub struct ArgminResult<const N: usize> {
    pub x: [f64; N],
    pub f: f64,
    /// Distinct objective evaluations.
    pub evaluations: usize,
    pub iterations: u64,
    /// argmin's termination status, as text.
    pub status: String,
}

struct Problem<F, const N: usize> {
    f: RefCell<F>,
    cache: RefCell<Option<([f64; N], f64, [f64; N])>>,
    evals: RefCell<usize>,
}

impl<F, const N: usize> Problem<F, N>
where
    F: FnMut(&[f64; N], &mut [f64; N]) -> Option<f64>,
{
    fn eval(&self, p: &[f64]) -> Result<(f64, [f64; N]), argmin::core::Error> {
        let mut x = [0.0; N];
        x.copy_from_slice(&p[..N]);
        if let Some((cx, cf, cg)) = *self.cache.borrow() {
            if cx == x {
                return Ok((cf, cg));
            }
        }
        let mut g = [0.0; N];
        *self.evals.borrow_mut() += 1;
        // Failed evaluations become +inf so the line search backs off.
        let v = (self.f.borrow_mut())(&x, &mut g).unwrap_or(f64::INFINITY);
        *self.cache.borrow_mut() = Some((x, v, g));
        Ok((v, g))
    }
}

impl<F, const N: usize> CostFunction for Problem<F, N>
where
    F: FnMut(&[f64; N], &mut [f64; N]) -> Option<f64>,
{
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, p: &Self::Param) -> Result<f64, argmin::core::Error> {
        Ok(self.eval(p)?.0)
    }
}

impl<F, const N: usize> Gradient for Problem<F, N>
where
    F: FnMut(&[f64; N], &mut [f64; N]) -> Option<f64>,
{
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, p: &Self::Param) -> Result<Vec<f64>, argmin::core::Error> {
        Ok(self.eval(p)?.1.to_vec())
    }
}

/// Minimise `f` without bounds with argmin's L-BFGS (memory `m`, More–Thuente line search).
pub fn minimise_unbounded_argmin<const N: usize, F>(
    f: F,
    x0: [f64; N],
    m: usize,
    tol_grad: f64,
    tol_cost: f64,
    max_iters: u64,
) -> Result<ArgminResult<N>, GprError>
where
    F: FnMut(&[f64; N], &mut [f64; N]) -> Option<f64>,
{
    let problem = Problem {
        f: RefCell::new(f),
        cache: RefCell::new(None),
        evals: RefCell::new(0),
    };
    let ls = MoreThuenteLineSearch::new();
    let solver = LBFGS::new(ls, m)
        .with_tolerance_grad(tol_grad)
        .and_then(|s| s.with_tolerance_cost(tol_cost))
        .map_err(|_| GprError::InvalidBounds("argmin tolerances"))?;
    let res = Executor::new(problem, solver)
        .configure(|s| s.param(x0.to_vec()).max_iters(max_iters))
        .run()
        .map_err(|_| GprError::NotPsd("argmin run failed"))?;
    let state = res.state();
    let best = state
        .get_best_param()
        .ok_or(GprError::NotPsd("argmin returned no parameter"))?;
    let mut x = [0.0; N];
    x.copy_from_slice(&best[..N]);
    let evaluations = match res.problem().problem.as_ref() {
        Some(p) => *p.evals.borrow(),
        None => 0,
    };
    Ok(ArgminResult {
        x,
        f: state.get_best_cost(),
        evaluations,
        iterations: state.get_iter(),
        status: format!("{:?}", state.get_termination_status()),
    })
}
