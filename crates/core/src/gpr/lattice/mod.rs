//! Structured GP on a full grid `us × vs` (Kronecker eigen-decomposition) plus extra off-lattice points handled through a bordered system.
//!
//! With `Ku = Qu Λu Quᵀ`, `Kv = Qv Λv Qvᵀ` (unit signal variance) and the row-major
//! vectorisation `y[i*nv + j]`, `K = (Qu⊗Qv) S (Qu⊗Qv)ᵀ` with `S_ij = σs² λu_i λv_j + σn²`,
//! and `(Qu⊗Qv)ᵀ vec(Y) = vec(Quᵀ Y Qv)`. Everything of the lattice part is computed in that
//! eigen basis ("~" quantities): `α̃ = Ỹ / S`, `log|K| = Σ log S`, and for the gradient
//! `D̃ = Qᵀ (∂K/∂log ℓ) Q` per axis. Extras `E` (m points) border the system:
//! `K_all = [[K_L, B], [Bᵀ, C]]`, Schur complement `Sc = C − Bᵀ K_L⁻¹ B` kept as a growing
//! packed Cholesky factor; `B`'s columns are separable (`σs² ku ⊗ kv`) so `W̃ = B̃ / S` costs
//! O(nu² + nv² + N) per point. With `r = y_E − Bᵀ K_L⁻¹ y_L`: `α_E = Sc⁻¹ r`,
//! `α_L = K_L⁻¹ (y_L − B α_E)`, `yᵀK⁻¹y = y_Lᵀ K_L⁻¹ y_L + rᵀ Sc⁻¹ r`,
//! `log|K| = log|K_L| + log|Sc|`, and the gradient uses the block inverse
//! `tr(K⁻¹ dK) = tr(K_L⁻¹ dK_L) + tr(Sc⁻¹ Wᵀ dK_L W) − 2 tr(Sc⁻¹ Wᵀ dB) + tr(Sc⁻¹ dC)`.
//!
//! Speed (see `docs/BENCHMARKS.md`): per axis the decomposition is cached by length scale
//! and survives translations of the grid; a grid symmetric about its centre (the tracker's
//! uniform lattice) gives a centrosymmetric K whose eigenvectors are symmetric or skew, so
//! with the orthogonal fold P the problem splits into two half-size blocks (`Q = P E`, E and
//! D̃ block diagonal) and all products are done block-wise on the folded data `Pᵀ Y P`.

// Index loops are the clearest way to write these small dense linear-algebra kernels.
#![allow(clippy::needless_range_loop)]

use crate::gpr::optim::{minimise_box_warm, LbfgsMemory, OptimOptions};
use crate::gpr::packed::{append_row, back_solve, forward_solve, row_start};
use crate::gpr::{
    check_append, kernel, mean_of, Bounds, FitReport, GprError, Hyper, MeanMode, Posterior, LN_2PI,
};

mod axis;
mod extras;
mod gradient;
mod kernels;
mod posterior;

use axis::Axis;
use extras::Extras;
use kernels::*;

/// Offset-independent lattice terms: α̃0 = ay − m·ao, α̃0ᵀ(Ỹ − m1̃) = qyy − 2m·qyo + m²·qoo.
#[derive(Debug, Clone, Default)]
struct LatticeTerms {
    /// Ỹ / S and 1̃ / S.
    ay: Vec<f64>,
    ao: Vec<f64>,
    qyy: f64,
    qyo: f64,
    qoo: f64,
    logdet: f64,
}

/// A GP whose training inputs are the full grid `us × vs` (see module docs), plus
/// optional off-lattice points added with [`LatticeGp::append`].
#[derive(Debug, Clone)]
pub struct LatticeGp {
    hyper: Hyper,
    mean_mode: MeanMode,
    offset: f64,
    /// Offset of the lattice data alone (used by the optimiser's objective).
    lat_offset: f64,
    au: Axis,
    av: Axis,
    /// Lattice observations, row-major nu × nv.
    y: Vec<f64>,
    /// Puᵀ Y Pv (folded observations; = Y for non-centro axes).
    y_fold: Vec<f64>,
    /// Ỹ = Quᵀ Y Qv of the raw y, valid for (`yt_key`).
    yt: Vec<f64>,
    yt_key: (f64, f64),
    yt_valid: bool,
    /// S_ij = σs² λu_i λv_j + σn².
    s: Vec<f64>,
    /// α̃0 = (Ỹ − offset·1̃) / S (lattice-only solution).
    at0: Vec<f64>,
    /// α̃ of the lattice part of the full solution (= at0 without extras).
    at: Vec<f64>,
    /// Qu α̃ Qvᵀ: lattice weights in natural coordinates (for prediction).
    a_nat: Vec<f64>,
    tmp: Vec<f64>,
    /// Lattice terms that do not change when points are appended, cached by
    /// [`LatticeGp::finish`] for [`LatticeGp::finish_extras`].
    lat: LatticeTerms,
    ex: Extras,
    lml: f64,
    /// L-BFGS curvature pairs of the last optimisation (warm starts of [`LatticeGp::reoptimise`]).
    curvature: LbfgsMemory<4>,
    /// False after a failed (re)fit: the posterior then falls back to the prior.
    fitted: bool,
}

impl LatticeGp {
    fn empty(mean_mode: MeanMode, hyper: Hyper) -> Self {
        LatticeGp {
            hyper,
            mean_mode,
            offset: 0.0,
            lat_offset: 0.0,
            au: Axis::new(),
            av: Axis::new(),
            y: Vec::new(),
            y_fold: Vec::new(),
            yt: Vec::new(),
            yt_key: (f64::NAN, f64::NAN),
            yt_valid: false,
            s: Vec::new(),
            at0: Vec::new(),
            at: Vec::new(),
            a_nat: Vec::new(),
            tmp: Vec::new(),
            lat: LatticeTerms::default(),
            ex: Extras::default(),
            lml: f64::NAN,
            curvature: LbfgsMemory::default(),
            fitted: false,
        }
    }

    /// Fit with fixed hyperparameters on the grid `us × vs`, `y[i*nv + j]` at `(us[i], vs[j])`.
    pub fn fit(
        us: &[f64],
        vs: &[f64],
        y: &[f64],
        hyper: Hyper,
        mean_mode: MeanMode,
    ) -> Result<Self, GprError> {
        let mut gp = LatticeGp::empty(mean_mode, hyper);
        gp.set_data(us, vs, y)?;
        gp.set_hyper(hyper)?;
        Ok(gp)
    }

    /// Maximum-likelihood fit from `start` within `bounds` (new model).
    pub fn optimise(us: &[f64], vs: &[f64], y: &[f64], mean_mode: MeanMode, start: Hyper, bounds: &Bounds, opts: &OptimOptions) -> Result<(Self, FitReport), GprError> {
        let mut gp = LatticeGp::empty(mean_mode, start);
        let rep = gp.reoptimise(us, vs, y, start, bounds, opts)?;
        Ok((gp, rep))
    }

    /// Refit in place on new lattice data with hyperparameter optimisation warm-started
    /// from `start` (typically `self.hyper()` of the previous block). Clears the extras and
    /// reuses every buffer; eigen-decompositions are reused when the grid shape and a length
    /// scale are unchanged. Errors: invalid input leaves the model unchanged; a numerical
    /// failure (e.g. the start point's K not positive definite) leaves it unfitted
    /// ([`LatticeGp::is_fitted`]).
    pub fn reoptimise(
        &mut self,
        us: &[f64],
        vs: &[f64],
        y: &[f64],
        start: Hyper,
        bounds: &Bounds,
        opts: &OptimOptions,
    ) -> Result<FitReport, GprError> {
        let (lo, hi) = bounds.to_log()?;
        start.validate()?;
        self.set_data(us, vs, y)?;
        let start = bounds.clamp(&start);
        let mut curvature = self.curvature;
        let res = minimise_box_warm(
            |t, g| {
                let (f, gl) = self.eval_lattice(&Hyper::from_log(*t)).ok()?;
                for i in 0..4 {
                    g[i] = -gl[i];
                }
                Some(-f)
            },
            start.to_log(),
            lo,
            hi,
            opts,
            &mut curvature,
        )?;
        self.curvature = curvature;
        // exp(ln(b)) can miss a natural bound by an ulp: snap into the box.
        let hyper = bounds.clamp(&Hyper::from_log(res.x));
        self.set_hyper(hyper)?;
        Ok(FitReport {
            hyper,
            lml: self.lml,
            grad_log: [-res.g[0], -res.g[1], -res.g[2], -res.g[3]],
            evaluations: res.evaluations,
            iterations: res.iterations,
            converged: res.reason.converged(),
            reason: res.reason,
        })
    }

    /// Replace the lattice data (clears extras; hyperparameters unchanged, call
    /// [`LatticeGp::set_hyper`] or [`LatticeGp::reoptimise`] next).
    fn set_data(&mut self, us: &[f64], vs: &[f64], y: &[f64]) -> Result<(), GprError> {
        let n = us.len() * vs.len();
        if y.len() != n {
            return Err(GprError::LengthMismatch {
                what: "y (nu*nv)",
                expected: n,
                got: y.len(),
            });
        }
        if y.iter().any(|v| !v.is_finite()) {
            return Err(GprError::NonFinite("training output"));
        }
        if us.is_empty() || vs.is_empty() {
            return Err(GprError::Empty);
        }
        if us.iter().chain(vs).any(|v| !v.is_finite()) {
            return Err(GprError::NonFinite("grid coordinate"));
        }
        if (us.len(), vs.len()) != (self.au.n(), self.av.n()) {
            self.curvature.clear();
        }
        self.fitted = false;
        self.au.set_points(us)?;
        self.av.set_points(vs)?;
        self.y.clear();
        self.y.extend_from_slice(y);
        for v in [
            &mut self.y_fold,
            &mut self.yt,
            &mut self.s,
            &mut self.at0,
            &mut self.at,
            &mut self.a_nat,
            &mut self.tmp,
        ] {
            v.clear();
            v.resize(n, 0.0);
        }
        let nv = vs.len();
        self.au.fold_rows(nv, &self.y, &mut self.tmp);
        self.av.fold_cols(us.len(), &self.tmp, &mut self.y_fold);
        self.yt_valid = false;
        self.ex.clear();
        self.offset = match self.mean_mode {
            MeanMode::Zero => 0.0,
            MeanMode::SampleMean => mean_of(y),
        };
        self.lat_offset = self.offset;
        self.lml = f64::NAN;
        Ok(())
    }

    /// Decompositions for `h.length` and Ỹ (cached).
    fn prepare(&mut self, h: &Hyper) -> Result<(), GprError> {
        h.validate()?;
        self.au.ensure(h.length[0])?;
        self.av.ensure(h.length[1])?;
        let key = (h.length[0], h.length[1]);
        if !(self.yt_valid && self.yt_key == key) {
            let (nu, nv) = (self.au.n(), self.av.n());
            // Ỹ = Quᵀ Y Qv = Euᵀ (Puᵀ Y Pv) Ev with block-diagonal E.
            let (bu, nbu) = self.au.blocks();
            let (bv, nbv) = self.av.blocks();
            bd_tmul(
                &bu[..nbu],
                &self.au.ebd,
                nu,
                &self.y_fold,
                nv,
                &mut self.tmp,
            );
            bd_rmul(&self.tmp, nu, &bv[..nbv], &self.av.ebd, nv, &mut self.yt);
            self.yt_key = key;
            self.yt_valid = true;
        }
        Ok(())
    }

    /// Lattice-only lml and gradient wrt θ_log at `h` (extras ignored), with the offset
    /// fixed by the lattice data. Leaves S and α̃0 for `h` in the buffers.
    fn eval_lattice(&mut self, h: &Hyper) -> Result<(f64, [f64; 4]), GprError> {
        self.prepare(h)?;
        let (nu, nv) = (self.au.n(), self.av.n());
        let (ss, sn) = (h.signal_var, h.noise_var);
        let m = self.lat_offset;
        let (lu, lv) = (&self.au.lam, &self.av.lam);
        let (ou, ov) = (&self.au.ones_t, &self.av.ones_t);
        let (du, dv) = (&self.au.dt, &self.av.dt);
        let mut quad = 0.0;
        let mut logdet = 0.0;
        let (mut g_s, mut g_n, mut tr_u, mut tr_v) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..nu {
            let lui = lu[i];
            let dui = du[i * nu + i];
            // log|K| row by row: Σ_j ln S_ij = ln Π_j S_ij in chunks of 8 (one ln per chunk;
            // 8 factors in [1e-30, 1e30] cannot leave the normal range).
            let mut prod = 1.0;
            let mut cnt = 0;
            for j in 0..nv {
                let k = i * nv + j;
                let pf = ss * lui * lv[j];
                let s = pf + sn;
                if !(s > 0.0 && s.is_finite()) {
                    return Err(GprError::NotPsd("lattice eigenvalue <= 0"));
                }
                let inv = 1.0 / s;
                let yc = self.yt[k] - m * ou[i] * ov[j];
                let a = yc * inv;
                self.s[k] = s;
                self.at0[k] = a;
                quad += yc * a;
                if (1e-30..=1e30).contains(&s) {
                    prod *= s;
                    cnt += 1;
                    if cnt == 8 {
                        logdet += prod.ln();
                        prod = 1.0;
                        cnt = 0;
                    }
                } else {
                    logdet += s.ln();
                }
                let w = a * a - inv;
                g_s += pf * w;
                g_n += w;
                tr_u += dui * lv[j] * inv;
                tr_v += lui * dv[j * nv + j] * inv;
            }
            logdet += prod.ln();
        }
        // Quadratic forms α̃ᵀ (D̃u ⊗ Λv) α̃ and α̃ᵀ (Λu ⊗ D̃v) α̃.
        let a = &self.at0;
        let (bu, nbu) = self.au.blocks();
        let (bv, nbv) = self.av.blocks();
        bd_tmul(&bu[..nbu], du, nu, a, nv, &mut self.tmp);
        let mut q_u = 0.0;
        for i in 0..nu {
            for j in 0..nv {
                q_u += a[i * nv + j] * self.tmp[i * nv + j] * lv[j];
            }
        }
        bd_rmul(a, nu, &bv[..nbv], dv, nv, &mut self.tmp);
        let mut q_v = 0.0;
        for i in 0..nu {
            let mut r = 0.0;
            for j in 0..nv {
                r += a[i * nv + j] * self.tmp[i * nv + j];
            }
            q_v += lu[i] * r;
        }
        let n = (nu * nv) as f64;
        let lml = -0.5 * quad - 0.5 * logdet - 0.5 * n * LN_2PI;
        let grad = [
            0.5 * g_s,
            0.5 * ss * (q_u - tr_u),
            0.5 * ss * (q_v - tr_v),
            0.5 * sn * g_n,
        ];
        Ok((lml, grad))
    }

    /// Set fixed hyperparameters and refit (keeps the lattice data; the extras are
    /// re-bordered with the new hyperparameters).
    ///
    /// Errors: invalid `hyper` leaves the model unchanged; a numerical failure of the lattice
    /// part leaves it unfitted ([`LatticeGp::is_fitted`] false, posterior = prior); if an
    /// extra point can no longer be bordered (singular with the new hyperparameters) it and
    /// the later extras are dropped and the error is returned with the rest fitted.
    pub fn set_hyper(&mut self, hyper: Hyper) -> Result<(), GprError> {
        hyper.validate()?;
        if let Err(e) = self.eval_lattice(&hyper) {
            self.fitted = false;
            return Err(e);
        }
        self.hyper = hyper;
        let mut result = Ok(());
        let extras = (self.ex.m() > 0).then(|| {
            let xs = std::mem::take(&mut self.ex.x);
            let ys = std::mem::take(&mut self.ex.y);
            self.ex.clear();
            (xs, ys)
        });
        // The lattice terms for the new S and Ỹ, then the extras re-bordered on them.
        self.finish();
        if let Some((xs, ys)) = extras {
            for (x, y) in xs.iter().zip(&ys) {
                if let Err(e) = self.append_inner(*x, *y) {
                    result = Err(e);
                    break;
                }
            }
            self.finish_extras();
        }
        result
    }

    /// Whether the model holds a valid fit. After a failed (re)fit it does not, and the
    /// [`Posterior`] methods return the prior (mean = offset, gradient 0, variance σs²,
    /// lml NaN) until the next successful fit.
    pub fn is_fitted(&self) -> bool {
        self.fitted
    }

    /// Refresh everything derived from S, Ỹ and the extras (after a (re)fit):
    /// the cached lattice terms, then [`LatticeGp::finish_extras`].
    fn finish(&mut self) {
        let (nu, nv) = (self.au.n(), self.av.n());
        let n = nu * nv;
        let (ou, ov) = (&self.au.ones_t, &self.av.ones_t);
        let t = &mut self.lat;
        t.ay.resize(n, 0.0);
        t.ao.resize(n, 0.0);
        let (mut qyy, mut qyo, mut qoo, mut logdet) = (0.0, 0.0, 0.0, 0.0);
        for i in 0..nu {
            for j in 0..nv {
                let k = i * nv + j;
                let inv = 1.0 / self.s[k];
                let (y, o) = (self.yt[k], ou[i] * ov[j]);
                t.ay[k] = y * inv;
                t.ao[k] = o * inv;
                qyy += y * y * inv;
                qyo += y * o * inv;
                qoo += o * o * inv;
                logdet += self.s[k].ln();
            }
        }
        (t.qyy, t.qyo, t.qoo, t.logdet) = (qyy, qyo, qoo, logdet);
        let ex = &mut self.ex;
        ex.p.clear();
        ex.q.clear();
        for k in 0..ex.m() {
            let b = &ex.bt[k * n..(k + 1) * n];
            ex.p.push(dotv(b, &t.ay));
            ex.q.push(dotv(b, &t.ao));
        }
        self.finish_extras();
    }

    /// Recompute offset, α̃0, extras weights, α̃, natural-coordinate weights and
    /// the lml from the cached lattice terms: after an append this is
    /// O(N + m·N + m²) with no logarithms or divisions over the lattice.
    fn finish_extras(&mut self) {
        let (nu, nv) = (self.au.n(), self.av.n());
        let n = nu * nv;
        let me = self.ex.m();
        self.offset = match self.mean_mode {
            MeanMode::Zero => 0.0,
            MeanMode::SampleMean => {
                (self.y.iter().sum::<f64>() + self.ex.y.iter().sum::<f64>()) / (n + me) as f64
            }
        };
        let m = self.offset;
        let t = &self.lat;
        for ((a, ay), ao) in self.at0.iter_mut().zip(&t.ay).zip(&t.ao) {
            *a = ay - m * ao;
        }
        let mut quad = t.qyy - 2.0 * m * t.qyo + m * m * t.qoo;
        let mut logdet = t.logdet;
        self.at.copy_from_slice(&self.at0);
        if me > 0 {
            let ex = &mut self.ex;
            ex.r.clear();
            for k in 0..me {
                ex.r.push(ex.y[k] - m - (ex.p[k] - m * ex.q[k]));
            }
            // c = Sc⁻¹ r; quad += rᵀ c.
            ex.c.clear();
            ex.c.extend_from_slice(&ex.r);
            forward_solve(&ex.lc, &mut ex.c);
            quad += ex.c.iter().map(|v| v * v).sum::<f64>();
            back_solve(&ex.lc, &mut ex.c);
            for k in 0..me {
                logdet += 2.0 * ex.lc[row_start(k) + k].ln();
                let ck = ex.c[k];
                let w = &ex.wt[k * n..(k + 1) * n];
                for (a, wv) in self.at.iter_mut().zip(w) {
                    *a -= ck * wv;
                }
            }
        }
        // a_nat = Qu α̃ Qvᵀ.
        matmul(nu, nu, nv, &self.au.q, &self.at, &mut self.tmp);
        matmul_nt(nu, nv, nv, &self.tmp, &self.av.q, &mut self.a_nat);
        self.lml = -0.5 * quad - 0.5 * logdet - 0.5 * (n + me) as f64 * LN_2PI;
        self.fitted = true;
    }

    /// Add an off-lattice training point (e.g. a measured ascent iterate) with the current
    /// hyperparameters. Predictions, lml and its gradient are then exactly those of the
    /// dense GP on the union of points. Cost O(nu² + nv² + m·N + m²) plus the O(N^{3/2})
    /// refresh of the prediction weights. On error the model is unchanged.
    pub fn append(&mut self, x: [f64; 2], y: f64) -> Result<(), GprError> {
        check_append(x, y, self.fitted)?;
        self.append_inner(x, y)?;
        self.finish_extras();
        Ok(())
    }

    fn append_inner(&mut self, x: [f64; 2], y: f64) -> Result<(), GprError> {
        let h = self.hyper;
        let (nu, nv) = (self.au.n(), self.av.n());
        let n = nu * nv;
        let me = self.ex.m();
        let ex = &mut self.ex;
        let b_start = ex.bt.len();
        ex.bt.resize(b_start + n, 0.0);
        ex.wt.resize(b_start + n, 0.0);
        let mut wb = 0.0;
        with_buf(nu, |ku| {
            with_buf(nv, |kv| {
                self.au.project_kvec(x[0], h.length[0], false, ku);
                self.av.project_kvec(x[1], h.length[1], false, kv);
                for i in 0..nu {
                    for j in 0..nv {
                        let k = i * nv + j;
                        let b = h.signal_var * ku[i] * kv[j];
                        let w = b / self.s[k];
                        ex.bt[b_start + k] = b;
                        ex.wt[b_start + k] = w;
                        wb += w * b;
                    }
                }
            })
        });
        // New Schur row: s_k = k(x_k, x) − w̃_kᵀ b̃_new, then forward-solve with Lc.
        let bnew = &ex.bt[b_start..b_start + n];
        for k in 0..me {
            let d = dotv(&ex.wt[k * n..(k + 1) * n], bnew);
            ex.lc.push(kernel(&h, ex.x[k], x) - d);
        }
        if append_row(&mut ex.lc, me, h.signal_var + h.noise_var - wb).is_none() {
            ex.bt.truncate(b_start);
            ex.wt.truncate(b_start);
            return Err(GprError::NotPsd("appended point makes K singular"));
        }
        ex.x.push(x);
        ex.y.push(y);
        let bnew = &ex.bt[b_start..b_start + n];
        ex.p.push(dotv(bnew, &self.lat.ay));
        ex.q.push(dotv(bnew, &self.lat.ao));
        Ok(())
    }

    /// Forget the optimiser's curvature memory (the next [`LatticeGp::reoptimise`] then
    /// starts like a cold start from its `start`). Kept automatically otherwise: it is what
    /// makes warm-started refits take ~3–6 evaluations.
    pub fn forget_curvature(&mut self) {
        self.curvature.clear();
    }

    /// Access to the lattice-only objective (lml and d lml/d θ_log at arbitrary
    /// hyperparameters, with the same caches the optimiser uses), e.g. for another optimiser
    /// or finite-difference checks. The model is restored to its fitted state when the
    /// returned guard is dropped.
    pub fn objective(&mut self) -> LatticeObjective<'_> {
        LatticeObjective { gp: self }
    }

    /// Remove all off-lattice points.
    pub fn clear_extras(&mut self) {
        self.ex.clear();
        self.finish();
    }

    /// Number of off-lattice points.
    pub fn n_extras(&self) -> usize {
        self.ex.m()
    }

    /// Grid sizes (nu, nv).
    pub fn grid_shape(&self) -> (usize, usize) {
        (self.au.n(), self.av.n())
    }

    /// Grid axes.
    pub fn grid(&self) -> (&[f64], &[f64]) {
        (&self.au.pts, &self.av.pts)
    }

    /// Whether the centrosymmetric split eigen-solver is used for (u, v).
    pub fn uses_centro_split(&self) -> (bool, bool) {
        (self.au.centro, self.av.centro)
    }

    /// Eigen-decompositions computed so far for (u, v) (cache diagnostics).
    pub fn decompositions(&self) -> (usize, usize) {
        (self.au.decompositions, self.av.decompositions)
    }

    /// Posterior mean at every lattice point (row-major), written into `out`.
    pub fn mean_on_grid(&self, out: &mut [f64]) -> Result<(), GprError> {
        let (nu, nv) = (self.au.n(), self.av.n());
        if out.len() != nu * nv {
            return Err(GprError::LengthMismatch {
                what: "mean_on_grid output",
                expected: nu * nv,
                got: out.len(),
            });
        }
        for i in 0..nu {
            for j in 0..nv {
                out[i * nv + j] = self.mean([self.au.pts[i], self.av.pts[j]]);
            }
        }
        Ok(())
    }
}

/// Guard returned by [`LatticeGp::objective`].
pub struct LatticeObjective<'a> {
    gp: &'a mut LatticeGp,
}

impl LatticeObjective<'_> {
    /// Lattice-only log marginal likelihood and its gradient wrt θ_log at `h`
    /// (offset fixed by the lattice data as in [`LatticeGp::reoptimise`]).
    pub fn eval(&mut self, h: &Hyper) -> Result<(f64, [f64; 4]), GprError> {
        self.gp.eval_lattice(h)
    }
}

impl Drop for LatticeObjective<'_> {
    fn drop(&mut self) {
        let h = self.gp.hyper;
        // The model was valid at `h` before, so this cannot fail; keep the state if it did.
        let _ = self.gp.set_hyper(h);
    }
}
