//! argmin 0.11 L-BFGS (More–Thuente line search) as an alternative, *unbounded* backend.
//!
//! Kept for cross-checking `uavbeam_core::gpr::optim` (tests) and for the measured comparison in
//! `docs/BENCHMARKS.md`; the GP fits use the bounded projected L-BFGS. argmin calls the
//! cost and the gradient separately; a one-entry cache makes each (cost, gradient) pair at
//! the same point cost one objective evaluation, so evaluation counts are comparable.
//!
//! Found while testing: argmin 0.11's More–Thuente line search does not bound its own
//! iterations; near a minimum where f is flat to rounding (e.g. `tol_cost = 0`) it can spin
//! forever. We therefore cap the evaluations (`max_evals`) by failing the cost function and
//! return the best point seen.

use std::cell::RefCell;

use argmin::core::{CostFunction, Executor, Gradient, State};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;

use uavbeam_core::gpr::GprError;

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

/// Last evaluation: (x, f(x), ∇f(x)).
type Cached<const N: usize> = Option<([f64; N], f64, [f64; N])>;

struct Problem<'b, F, const N: usize> {
    f: RefCell<F>,
    cache: RefCell<Cached<N>>,
    book: &'b RefCell<Book<N>>,
}

/// Evaluation count and best point seen (survives an aborted run).
struct Book<const N: usize> {
    evals: usize,
    max_evals: usize,
    best: Option<([f64; N], f64)>,
}

impl<F, const N: usize> Problem<'_, F, N>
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
        {
            let mut b = self.book.borrow_mut();
            if b.evals >= b.max_evals {
                return Err(argmin::core::Error::msg("evaluation budget exhausted"));
            }
            b.evals += 1;
        }
        // Failed evaluations become +inf so the line search backs off.
        let v = (self.f.borrow_mut())(&x, &mut g).unwrap_or(f64::INFINITY);
        *self.cache.borrow_mut() = Some((x, v, g));
        let mut b = self.book.borrow_mut();
        if v.is_finite() && b.best.is_none_or(|(_, bf)| v < bf) {
            b.best = Some((x, v));
        }
        Ok((v, g))
    }
}

impl<F, const N: usize> CostFunction for Problem<'_, F, N>
where
    F: FnMut(&[f64; N], &mut [f64; N]) -> Option<f64>,
{
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, p: &Self::Param) -> Result<f64, argmin::core::Error> {
        Ok(self.eval(p)?.0)
    }
}

impl<F, const N: usize> Gradient for Problem<'_, F, N>
where
    F: FnMut(&[f64; N], &mut [f64; N]) -> Option<f64>,
{
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, p: &Self::Param) -> Result<Vec<f64>, argmin::core::Error> {
        Ok(self.eval(p)?.1.to_vec())
    }
}

/// Minimise `f` without bounds with argmin's L-BFGS (memory `m`, More–Thuente line search),
/// at most `max_iters` iterations and `max_evals` objective evaluations.
pub fn minimise_unbounded_argmin<const N: usize, F>(
    f: F,
    x0: [f64; N],
    m: usize,
    tol_grad: f64,
    tol_cost: f64,
    max_iters: u64,
    max_evals: usize,
) -> Result<ArgminResult<N>, GprError>
where
    F: FnMut(&[f64; N], &mut [f64; N]) -> Option<f64>,
{
    let book = RefCell::new(Book {
        evals: 0,
        max_evals,
        best: None,
    });
    let problem = Problem {
        f: RefCell::new(f),
        cache: RefCell::new(None),
        book: &book,
    };
    let ls = MoreThuenteLineSearch::new();
    let solver = LBFGS::new(ls, m)
        .with_tolerance_grad(tol_grad)
        .and_then(|s| s.with_tolerance_cost(tol_cost))
        .map_err(|_| GprError::InvalidBounds("argmin tolerances"))?;
    let run = Executor::new(problem, solver)
        .configure(|s| s.param(x0.to_vec()).max_iters(max_iters))
        .run();
    let (iterations, status, argmin_best) = match &run {
        Ok(res) => {
            let st = res.state();
            let best = st.get_best_param().map(|p| {
                let mut x = [0.0; N];
                x.copy_from_slice(&p[..N]);
                (x, st.get_best_cost())
            });
            (
                st.get_iter(),
                format!("{:?}", st.get_termination_status()),
                best,
            )
        }
        Err(e) => (0, format!("aborted: {e}"), None),
    };
    drop(run);
    let b = book.into_inner();
    let (x, fbest) = match (argmin_best, b.best) {
        (Some(a), Some(o)) => {
            if a.1 <= o.1 {
                a
            } else {
                o
            }
        }
        (Some(a), None) => a,
        (None, Some(o)) => o,
        (None, None) => return Err(GprError::NotPsd("argmin found no finite point")),
    };
    Ok(ArgminResult {
        x,
        f: fbest,
        evaluations: b.evals,
        iterations,
        status,
    })
}
