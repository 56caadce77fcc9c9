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
    mut f: F,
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
    let proj = |x: &mut [f64; N]| {
        for i in 0..N {
            x[i] = x[i].clamp(lo[i], hi[i]);
        }
    };
    let mem = opts.memory.clamp(1, MAX_MEM);
    memory.len = memory.len.min(mem);

    let mut x = x0;
    proj(&mut x);
    let mut g = [0.0; N];
    let mut fx =
        f(&x, &mut g).ok_or(GprError::NotPsd("objective not finite at the start point"))?;
    if !fx.is_finite() || g.iter().any(|v| !v.is_finite()) {
        return Err(GprError::NotPsd("objective not finite at the start point"));
    }
    let mut evals = 1usize;
    let mut iters = 0usize;
    let mut xt = [0.0; N];
    let mut gt = [0.0; N];

    let reason = loop {
        // Projected gradient test.
        let mut pg = 0.0f64;
        for i in 0..N {
            pg = pg.max(((x[i] - g[i]).clamp(lo[i], hi[i]) - x[i]).abs());
        }
        if pg <= opts.pgtol {
            break StopReason::ProjectedGradient;
        }
        if iters >= opts.max_iter {
            break StopReason::MaxIterations;
        }
        if evals >= opts.max_evals {
            break StopReason::MaxEvaluations;
        }
        let mut free = [true; N];
        let mut q = g;
        for i in 0..N {
            if (x[i] <= lo[i] && g[i] > 0.0) || (x[i] >= hi[i] && g[i] < 0.0) {
                free[i] = false;
                q[i] = 0.0;
            }
        }
        let qmask = q;
        let mut accepted = false;
        let mut tried_sd = false;
        let mut f_new = f64::NAN;
        let mut tiny = false;
        while !accepted {
            let mut d = [0.0; N];
            let mut steepest = memory.len == 0 || tried_sd;
            if !steepest {
                let mut r = qmask;
                let mut a = [0.0; MAX_MEM];
                for k in 0..memory.len {
                    let slot = (memory.head + MAX_MEM - 1 - k) % MAX_MEM;
                    a[k] = memory.rho[slot] * dot(&memory.s[slot], &r);
                    for i in 0..N {
                        r[i] -= a[k] * memory.y[slot][i];
                    }
                }
                for ri in r.iter_mut() {
                    *ri *= memory.gamma;
                }
                for k in (0..memory.len).rev() {
                    let slot = (memory.head + MAX_MEM - 1 - k) % MAX_MEM;
                    let b = memory.rho[slot] * dot(&memory.y[slot], &r);
                    for i in 0..N {
                        r[i] += memory.s[slot][i] * (a[k] - b);
                    }
                }
                for i in 0..N {
                    d[i] = if free[i] { -r[i] } else { 0.0 };
                }
                if dot(&g, &d) >= -1e-300 || d.iter().any(|v| !v.is_finite()) {
                    steepest = true;
                }
            }
            let mut t;
            if steepest {
                for i in 0..N {
                    d[i] = -qmask[i];
                }
                let dn = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                t = (opts.max_first_step / dn).min(1.0);
            } else {
                let dn = d.iter().fold(0.0f64, |m, v| m.max(v.abs()));
                t = (opts.max_step / dn).min(1.0);
            }
            let dg = dot(&g, &d);
            // Backtracking Armijo along the projected path.
            let mut ls_ok = false;
            let f_tol_abs = opts.ftol * fx.abs().max(1.0);
            for _ in 0..40 {
                if evals >= opts.max_evals {
                    break;
                }
                if t * dg.abs() <= f_tol_abs {
                    // The first-order decrease at this step is below the relative-decrease
                    // tolerance (and at the rounding level of f): the step cannot make the
                    // progress the `ftol` test asks for.
                    tiny = true;
                    break;
                }
                for i in 0..N {
                    xt[i] = x[i] + t * d[i];
                }
                proj(&mut xt);
                if xt == x {
                    break;
                }
                let ft = match f(&xt, &mut gt) {
                    Some(v) if v.is_finite() && gt.iter().all(|z| z.is_finite()) => v,
                    _ => f64::INFINITY,
                };
                evals += 1;
                let mut step_dot = 0.0;
                for i in 0..N {
                    step_dot += g[i] * (xt[i] - x[i]);
                }
                let reference = if step_dot < 0.0 { step_dot } else { t * dg };
                if ft <= fx + opts.c1 * reference {
                    f_new = ft;
                    ls_ok = true;
                    break;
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
            if ls_ok {
                accepted = true;
            } else if tiny {
                break;
            } else if !steepest {
                // Memory misled us: clear it and retry with steepest descent.
                memory.len = 0;
                memory.head = 0;
                tried_sd = true;
            } else {
                break;
            }
        }
        if !accepted {
            break if tiny {
                StopReason::RelativeDecrease
            } else if evals >= opts.max_evals {
                StopReason::MaxEvaluations
            } else {
                StopReason::LineSearchFailed
            };
        }
        iters += 1;
        let mut s = [0.0; N];
        let mut yv = [0.0; N];
        for i in 0..N {
            s[i] = xt[i] - x[i];
            yv[i] = gt[i] - g[i];
        }
        let sy = dot(&s, &yv);
        let yy = dot(&yv, &yv);
        if sy > 1e-10 * yy && sy > 0.0 {
            memory.s[memory.head] = s;
            memory.y[memory.head] = yv;
            memory.rho[memory.head] = 1.0 / sy;
            memory.head = (memory.head + 1) % MAX_MEM;
            memory.len = (memory.len + 1).min(mem);
            memory.gamma = sy / yy;
        }
        let rel = (fx - f_new) / fx.abs().max(f_new.abs()).max(1.0);
        x = xt;
        g = gt;
        fx = f_new;
        if rel <= opts.ftol {
            break StopReason::RelativeDecrease;
        }
    };
    Ok(OptimResult {
        x,
        f: fx,
        g,
        evaluations: evals,
        iterations: iters,
        reason,
    })
}
