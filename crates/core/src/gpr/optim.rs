//! Small projected L-BFGS for box-constrained minimisation in a few dimensions.
//!
//! Why not argmin: argmin 0.11's L-BFGS has no box constraints (a transform flattens the
//! objective at the bounds, where the fixture's restarts and our noise variance do end up),
//! and its executor allocates per iteration. For 4 hyperparameters a fixed-size,
//! allocation-free projected L-BFGS is ~250 lines; `docs/BENCHMARKS.md` has the measured
//! comparison and `tests/gpr_optim.rs` tests it against argmin and on bound-active problems.
//!
//! Algorithm (in the spirit of L-BFGS-B without the Cauchy-point subproblem, cf.
//! Bertsekas' two-metric projection and Kim–Sra–Dhillon's projected quasi-Newton):
//! 1. variables at a bound whose gradient points out of the box are *fixed* this iteration;
//! 2. direction `d = −H g` on the free variables, H the L-BFGS two-loop inverse Hessian
//!    (memory `m`, initial scaling `sᵀy/yᵀy`); falls back to steepest descent (and clears
//!    the memory) if `d` is not a descent direction;
//! 3. backtracking Armijo line search along the projected path `P(x + t d)` with safeguarded
//!    quadratic interpolation, starting from t = 1 (first iteration: step capped in ∞-norm);
//! 4. curvature pairs with `sᵀy ≤ 1e-10 yᵀy` are skipped;
//! 5. stop when the projected gradient `‖P(x − g) − x‖∞ ≤ pgtol`, when the relative decrease
//!    `(f_k − f_{k+1}) ≤ ftol · max(|f_k|, |f_{k+1}|, 1)` (scipy's `factr` test), or on limits.

// Index loops are the clearest way to write these small dense linear-algebra kernels.
#![allow(clippy::needless_range_loop)]

use super::GprError;

const MAX_MEM: usize = 20;

/// Options of [`minimise_box`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OptimOptions {
    /// Maximum L-BFGS iterations.
    pub max_iter: usize,
    /// Maximum objective evaluations (including the start point).
    pub max_evals: usize,
    /// Projected-gradient tolerance (∞-norm, absolute).
    pub pgtol: f64,
    /// Relative-decrease tolerance (scipy: factr · eps = 2.2e-9).
    pub ftol: f64,
    /// L-BFGS memory (clamped to 1..=20; 20 pairs keep curvature from earlier blocks in warm refits).
    pub memory: usize,
    /// Armijo constant.
    pub c1: f64,
    /// Cap on the ∞-norm of a steepest-descent step (first iteration and restarts).
    pub max_first_step: f64,
    /// Cap on the ∞-norm of any step.
    pub max_step: f64,
}

impl Default for OptimOptions {
    /// Precise: pgtol 1e-6, ftol 1e-12 (reaches scikit-learn's optimum to ~1e-9 in lml).
    fn default() -> Self {
        OptimOptions {
            max_iter: 200,
            max_evals: 400,
            pgtol: 1e-6,
            ftol: 1e-12,
            memory: 20,
            c1: 1e-4,
            max_first_step: 0.5,
            max_step: 4.0,
        }
    }
}

impl OptimOptions {
    /// Tolerances of scipy's L-BFGS-B as called by scikit-learn (pgtol 1e-5, factr 1e7).
    pub fn scipy_like() -> Self {
        OptimOptions {
            pgtol: 1e-5,
            ftol: 1e7 * f64::EPSILON,
            ..Default::default()
        }
    }

    /// For the tracker's per-block refit: stop once the lml changes by less than 1e-9
    /// relative or the projected gradient is below 1e-4. On 17×17 beam lattices the
    /// hyperparameters then agree with the precise optimum to ≤ 2e-4 in log space and the lml
    /// to < 1e-9 relative (`tests/gpr_lattice.rs`), far below the block-to-block spread
    /// of the hyperparameters (~0.1 in log space).
    pub fn tracking() -> Self {
        OptimOptions {
            pgtol: 1e-4,
            ftol: 1e-9,
            ..Default::default()
        }
    }
}

/// Why [`minimise_box`] stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// Projected gradient below `pgtol`.
    ProjectedGradient,
    /// Relative decrease below `ftol`: either the last step decreased f by less than
    /// `ftol·max(|f|,1)`, or the line search's first-order prediction `t·|gᵀd|` for every
    /// step it could still take fell below that (no resolvable progress left).
    RelativeDecrease,
    /// `max_iter` reached.
    MaxIterations,
    /// `max_evals` reached.
    MaxEvaluations,
    /// No decrease found along steepest descent.
    LineSearchFailed,
}

impl StopReason {
    /// Whether this counts as convergence.
    pub fn converged(self) -> bool {
        matches!(
            self,
            StopReason::ProjectedGradient | StopReason::RelativeDecrease
        )
    }
}

/// Result of [`minimise_box`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OptimResult<const N: usize> {
    pub x: [f64; N],
    pub f: f64,
    pub g: [f64; N],
    pub evaluations: usize,
    pub iterations: usize,
    pub reason: StopReason,
}

#[inline]
fn dot<const N: usize>(a: &[f64; N], b: &[f64; N]) -> f64 {
    let mut s = 0.0;
    for i in 0..N {
        s += a[i] * b[i];
    }
    s
}

/// L-BFGS curvature memory. Keeping it between related problems (the tracker's per-block
/// refits, whose lml surfaces differ only slightly) lets a warm start take quasi-Newton
/// steps from the first iteration instead of re-learning the scaling by steepest descent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LbfgsMemory<const N: usize> {
    s: [[f64; N]; MAX_MEM],
    y: [[f64; N]; MAX_MEM],
    rho: [f64; MAX_MEM],
    len: usize,
    head: usize,
    gamma: f64,
}

impl<const N: usize> Default for LbfgsMemory<N> {
    fn default() -> Self {
        LbfgsMemory {
            s: [[0.0; N]; MAX_MEM],
            y: [[0.0; N]; MAX_MEM],
            rho: [0.0; MAX_MEM],
            len: 0,
            head: 0,
            gamma: 1.0,
        }
    }
}

impl<const N: usize> LbfgsMemory<N> {
    /// Forget all curvature pairs.
    pub fn clear(&mut self) {
        self.len = 0;
        self.head = 0;
        self.gamma = 1.0;
    }
    /// Number of stored pairs.
    pub fn len(&self) -> usize {
        self.len
    }
    /// No pairs stored.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// Minimise `f` over the box `[lo, hi]` from `x0` (projected into the box).
///
/// `f(x, grad)` returns the objective and writes its gradient, or `None` when the
/// objective cannot be evaluated at `x` (treated as +∞ by the line search). Fails only if the
/// start point cannot be evaluated or the bounds are invalid.
pub fn minimise_box<const N: usize, F>(
    f: F,
    x0: [f64; N],
    lo: [f64; N],
    hi: [f64; N],
    opts: &OptimOptions,
) -> Result<OptimResult<N>, GprError>
where
    F: FnMut(&[f64; N], &mut [f64; N]) -> Option<f64>,
{
    let mut mem = LbfgsMemory::default();
    minimise_box_warm(f, x0, lo, hi, opts, &mut mem)
}

/// [`minimise_box`] starting from (and updating) the curvature memory `memory`.
pub fn minimise_box_warm<const N: usize, F>(
    f: F,
    x0: [f64; N],
    lo: [f64; N],
    hi: [f64; N],
    opts: &OptimOptions,
    memory: &mut LbfgsMemory<N>,
) -> Result<OptimResult<N>, GprError>
where
    F: FnMut(&[f64; N], &mut [f64; N]) -> Option<f64>,
{
    for i in 0..N {
        if !(lo[i].is_finite() && hi[i].is_finite() && lo[i] <= hi[i]) {
            return Err(GprError::InvalidBounds("need finite lo <= hi"));
        }
        if !x0[i].is_finite() {
            return Err(GprError::NonFinite("optimiser start"));
        }
    }
    let mem = opts.memory.clamp(1, MAX_MEM);
    memory.len = memory.len.min(mem);
    let mut pb = Problem { f, lo, hi, opts, evals: 0, xt: [0.0; N], gt: [0.0; N] };

    let mut x = x0;
    pb.proj(&mut x);
    let mut g = [0.0; N];
    let mut fx =
        (pb.f)(&x, &mut g).ok_or(GprError::NotPsd("objective not finite at the start point"))?;
    if !fx.is_finite() || g.iter().any(|v| !v.is_finite()) {
        return Err(GprError::NotPsd("objective not finite at the start point"));
    }
    pb.evals = 1;
    let mut iters = 0usize;

    let reason = loop {
        // 5. Stop tests (the projected gradient, then the limits).
        if pb.projected_gradient(&x, &g) <= opts.pgtol {
            break StopReason::ProjectedGradient;
        }
        if iters >= opts.max_iter {
            break StopReason::MaxIterations;
        }
        if pb.evals >= opts.max_evals {
            break StopReason::MaxEvaluations;
        }
        // 1.–3. Fix the bound variables, choose a direction, search along it.
        let (free, qmask) = pb.free_variables(&x, &g);
        let f_new = match pb.step(&x, fx, &g, &free, &qmask, memory) {
            Ok(f_new) => f_new,
            Err(reason) => break reason,
        };
        iters += 1;
        // 4. The curvature pair of the accepted step.
        let mut s = [0.0; N];
        let mut yv = [0.0; N];
        for i in 0..N {
            s[i] = pb.xt[i] - x[i];
            yv[i] = pb.gt[i] - g[i];
        }
        memory.record(&s, &yv, mem);
        let rel = (fx - f_new) / fx.abs().max(f_new.abs()).max(1.0);
        x = pb.xt;
        g = pb.gt;
        fx = f_new;
        if rel <= opts.ftol {
            break StopReason::RelativeDecrease;
        }
    };
    Ok(OptimResult {
        x,
        f: fx,
        g,
        evaluations: pb.evals,
        iterations: iters,
        reason,
    })
}

impl<const N: usize> LbfgsMemory<N> {
    /// Step 2: the direction −H·q on the free variables by the L-BFGS
    /// two-loop recursion; `None` when it is no descent direction for `g`
    /// (or not finite).
    fn direction(&self, qmask: &[f64; N], free: &[bool; N], g: &[f64; N]) -> Option<[f64; N]> {
        let mut r = *qmask;
        let mut a = [0.0; MAX_MEM];
        for k in 0..self.len {
            let slot = (self.head + MAX_MEM - 1 - k) % MAX_MEM;
            a[k] = self.rho[slot] * dot(&self.s[slot], &r);
            for i in 0..N {
                r[i] -= a[k] * self.y[slot][i];
            }
        }
        for ri in r.iter_mut() {
            *ri *= self.gamma;
        }
        for k in (0..self.len).rev() {
            let slot = (self.head + MAX_MEM - 1 - k) % MAX_MEM;
            let b = self.rho[slot] * dot(&self.y[slot], &r);
            for i in 0..N {
                r[i] += self.s[slot][i] * (a[k] - b);
            }
        }
        let mut d = [0.0; N];
        for i in 0..N {
            d[i] = if free[i] { -r[i] } else { 0.0 };
        }
        if dot(g, &d) >= -1e-300 || d.iter().any(|v| !v.is_finite()) {
            None
        } else {
            Some(d)
        }
    }

    /// Step 4: keep the pair (s, y) unless its curvature `sᵀy` is too small
    /// (≤ 1e-10·yᵀy), in a memory of `mem` pairs.
    fn record(&mut self, s: &[f64; N], yv: &[f64; N], mem: usize) {
        let sy = dot(s, yv);
        let yy = dot(yv, yv);
        if sy > 1e-10 * yy && sy > 0.0 {
            self.s[self.head] = *s;
            self.y[self.head] = *yv;
            self.rho[self.head] = 1.0 / sy;
            self.head = (self.head + 1) % MAX_MEM;
            self.len = (self.len + 1).min(mem);
            self.gamma = sy / yy;
        }
    }
}

/// How a line search ended.
enum Search {
    /// Armijo holds at the trial point (its f; x and g in `Problem::xt`, `gt`).
    Accepted(f64),
    /// No step it could still take promises the decrease the `ftol` test asks for.
    Tiny,
    /// No acceptable point (or the evaluation budget ran out).
    Failed,
}

/// The objective, its box and the optimiser's settings, with the evaluation
/// count and the trial point of the current line search.
struct Problem<'a, const N: usize, F> {
    f: F,
    lo: [f64; N],
    hi: [f64; N],
    opts: &'a OptimOptions,
    evals: usize,
    xt: [f64; N],
    gt: [f64; N],
}

impl<const N: usize, F> Problem<'_, N, F>
where
    F: FnMut(&[f64; N], &mut [f64; N]) -> Option<f64>,
{
    fn proj(&self, x: &mut [f64; N]) {
        for i in 0..N {
            x[i] = x[i].clamp(self.lo[i], self.hi[i]);
        }
    }

    /// ‖P(x − g) − x‖∞.
    fn projected_gradient(&self, x: &[f64; N], g: &[f64; N]) -> f64 {
        let mut pg = 0.0f64;
        for i in 0..N {
            pg = pg.max(((x[i] - g[i]).clamp(self.lo[i], self.hi[i]) - x[i]).abs());
        }
        pg
    }

    /// Step 1: variables at a bound whose gradient points out of the box are
    /// fixed this iteration; the gradient with those entries zeroed.
    fn free_variables(&self, x: &[f64; N], g: &[f64; N]) -> ([bool; N], [f64; N]) {
        let mut free = [true; N];
        let mut q = *g;
        for i in 0..N {
            if (x[i] <= self.lo[i] && g[i] > 0.0) || (x[i] >= self.hi[i] && g[i] < 0.0) {
                free[i] = false;
                q[i] = 0.0;
            }
        }
        (free, q)
    }

    /// Steps 2–3: the quasi-Newton direction, or steepest descent when the
    /// memory is empty, gives no descent direction, or misled the search
    /// (then the memory is cleared); the line search along it. `Ok`: f at
    /// the accepted point (in `xt`, `gt`); `Err`: why no step was taken.
    fn step(&mut self, x: &[f64; N], fx: f64, g: &[f64; N], free: &[bool; N], qmask: &[f64; N], memory: &mut LbfgsMemory<N>) -> Result<f64, StopReason> {
        let mut tried_sd = false;
        loop {
            let mut d = [0.0; N];
            let mut steepest = memory.len == 0 || tried_sd;
            if !steepest {
                match memory.direction(qmask, free, g) {
                    Some(dq) => d = dq,
                    None => steepest = true,
                }
            }
            let t;
            if steepest {
                for i in 0..N {
                    d[i] = -qmask[i];
                }
                let dn = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                t = (self.opts.max_first_step / dn).min(1.0);
            } else {
                let dn = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                t = (self.opts.max_step / dn).min(1.0);
            }
            match self.line_search(x, fx, g, &d, t) {
                Search::Accepted(f_new) => return Ok(f_new),
                Search::Tiny => return Err(StopReason::RelativeDecrease),
                Search::Failed if !steepest => {
                    // Memory misled us: clear it and retry with steepest descent.
                    memory.len = 0;
                    memory.head = 0;
                    tried_sd = true;
                }
                Search::Failed if self.evals >= self.opts.max_evals => return Err(StopReason::MaxEvaluations),
                Search::Failed => return Err(StopReason::LineSearchFailed),
            }
        }
    }

    /// Step 3: backtracking Armijo along the projected path `P(x + t d)`
    /// from `t`, with safeguarded quadratic interpolation.
    fn line_search(&mut self, x: &[f64; N], fx: f64, g: &[f64; N], d: &[f64; N], mut t: f64) -> Search {
        let dg = dot(g, d);
        let f_tol_abs = self.opts.ftol * fx.abs().max(1.0);
        for _ in 0..40 {
            if self.evals >= self.opts.max_evals {
                return Search::Failed;
            }
            if t * dg.abs() <= f_tol_abs {
                // The first-order decrease at this step is below the relative-decrease
                // tolerance (and at the rounding level of f): the step cannot make the
                // progress the `ftol` test asks for.
                return Search::Tiny;
            }
            for i in 0..N {
                self.xt[i] = x[i] + t * d[i];
            }
            let mut xt = self.xt;
            self.proj(&mut xt);
            self.xt = xt;
            if self.xt == *x {
                return Search::Failed;
            }
            let ft = match (self.f)(&self.xt, &mut self.gt) {
                Some(v) if v.is_finite() && self.gt.iter().all(|z| z.is_finite()) => v,
                _ => f64::INFINITY,
            };
            self.evals += 1;
            let mut step_dot = 0.0;
            for i in 0..N {
                step_dot += g[i] * (self.xt[i] - x[i]);
            }
            let reference = if step_dot < 0.0 { step_dot } else { t * dg };
            if ft <= fx + self.opts.c1 * reference {
                return Search::Accepted(ft);
            }
            let t_new = if ft.is_finite() {
                let denom = 2.0 * (ft - fx - dg * t);
                if denom > 0.0 {
                    -dg * t * t / denom
                } else {
                    0.5 * t
                }
            } else {
                0.2 * t
            };
            t = t_new.clamp(0.1 * t, 0.5 * t);
        }
        Search::Failed
    }
}
