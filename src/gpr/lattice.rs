//! Structured GP on a full grid `us × vs` (Kronecker eigen-decomposition) plus extra
//! off-lattice points handled through a bordered system.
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

use super::eigen::sym_eigen;
use super::optim::{minimise_box_warm, LbfgsMemory, OptimOptions};
use super::packed::{back_solve, forward_solve, row_start};
use super::{
    check_point, kernel, mean_of, Bounds, FitReport, GprError, Hyper, MeanMode, Posterior, LN_2PI,
};

const STACK: usize = 256;

/// Run `f` with a zeroed scratch slice of length `n` (on the stack when small).
#[inline]
fn with_buf<R>(n: usize, f: impl FnOnce(&mut [f64]) -> R) -> R {
    if n <= STACK {
        let mut b = [0.0f64; STACK];
        f(&mut b[..n])
    } else {
        let mut v = vec![0.0; n];
        f(&mut v)
    }
}

/// One grid axis and the eigen-decomposition of its unit-variance kernel matrix.
#[derive(Debug, Clone)]
struct Axis {
    /// Grid coordinates.
    pts: Vec<f64>,
    /// pts − pts[0]: the kernel matrix depends only on these (cache key with `length`).
    rel: Vec<f64>,
    /// Grid symmetric about its midpoint → K centrosymmetric → split eigenproblem.
    centro: bool,
    /// Uniform spacing → K Toeplitz (n exponentials per decomposition).
    uniform: bool,
    /// Spacing of a uniform grid.
    step: f64,
    /// Length scale of the cached decomposition (NaN: none).
    length: f64,
    /// Eigenvectors as columns, row-major n×n (Q = P E).
    q: Vec<f64>,
    /// E: eigenvectors in the folded basis, block diagonal (n×n, zeros off the blocks).
    ebd: Vec<f64>,
    /// Eigenvalues (clamped at 0).
    lam: Vec<f64>,
    /// Qᵀ D Q with D = ∂K/∂log ℓ = K ⊙ Δ²/ℓ² (block diagonal for centro axes).
    dt: Vec<f64>,
    /// Qᵀ 1.
    ones_t: Vec<f64>,
    // scratch
    kmat: Vec<f64>,
    dmat: Vec<f64>,
    kblk: Vec<f64>,
    dblk: Vec<f64>,
    tvec: Vec<f64>,
    tdvec: Vec<f64>,
    tmp: Vec<f64>,
    tmp2: Vec<f64>,
    e: Vec<f64>,
    /// Number of decompositions computed (diagnostics).
    decompositions: usize,
}

impl Axis {
    fn new() -> Self {
        Axis {
            pts: Vec::new(),
            rel: Vec::new(),
            centro: false,
            uniform: false,
            step: 0.0,
            length: f64::NAN,
            q: Vec::new(),
            ebd: Vec::new(),
            lam: Vec::new(),
            dt: Vec::new(),
            ones_t: Vec::new(),
            kmat: Vec::new(),
            dmat: Vec::new(),
            kblk: Vec::new(),
            dblk: Vec::new(),
            tvec: Vec::new(),
            tdvec: Vec::new(),
            tmp: Vec::new(),
            tmp2: Vec::new(),
            e: Vec::new(),
            decompositions: 0,
        }
    }

    fn n(&self) -> usize {
        self.pts.len()
    }

    /// Set the grid; keeps the cached decomposition when only the origin moved.
    fn set_points(&mut self, pts: &[f64]) -> Result<(), GprError> {
        if pts.is_empty() {
            return Err(GprError::Empty);
        }
        if pts.iter().any(|v| !v.is_finite()) {
            return Err(GprError::NonFinite("grid coordinate"));
        }
        let same_shape =
            pts.len() == self.pts.len() && pts.iter().zip(&self.rel).all(|(p, r)| p - pts[0] == *r);
        self.pts.clear();
        self.pts.extend_from_slice(pts);
        if same_shape {
            return Ok(());
        }
        let n = pts.len();
        self.rel.clear();
        self.rel.extend(pts.iter().map(|p| p - pts[0]));
        let span = self
            .rel
            .iter()
            .fold(0.0f64, |m, r| m.max(r.abs()))
            .max(f64::MIN_POSITIVE);
        self.centro = n >= 2
            && (0..n).all(|i| {
                ((self.rel[i]) - (self.rel[n - 1] - self.rel[n - 1 - i])).abs() <= 1e-12 * span
            });
        self.step = if n >= 2 {
            self.rel[n - 1] / (n - 1) as f64
        } else {
            0.0
        };
        self.uniform =
            n >= 2 && (0..n).all(|i| (self.rel[i] - i as f64 * self.step).abs() <= 1e-12 * span);
        self.length = f64::NAN;
        for v in [
            &mut self.q,
            &mut self.ebd,
            &mut self.kmat,
            &mut self.dmat,
            &mut self.kblk,
            &mut self.dblk,
            &mut self.tmp,
            &mut self.tmp2,
            &mut self.dt,
        ] {
            v.clear();
            v.resize(n * n, 0.0);
        }
        for v in [
            &mut self.lam,
            &mut self.e,
            &mut self.ones_t,
            &mut self.tvec,
            &mut self.tdvec,
        ] {
            v.clear();
            v.resize(n, 0.0);
        }
        Ok(())
    }

    /// Ensure the decomposition for length scale `ell` (cached).
    fn ensure(&mut self, ell: f64) -> Result<(), GprError> {
        if ell == self.length {
            return Ok(());
        }
        self.length = f64::NAN;
        let n = self.n();
        let c = -0.5 / (ell * ell);
        let inv = 1.0 / (ell * ell);
        // K (kmat) and D = ∂K/∂log ℓ = K ⊙ Δ²/ℓ² (dmat).
        if self.uniform {
            // Toeplitz: n exponentials instead of n(n+1)/2.
            let h = self.step;
            for k in 0..n {
                let d = k as f64 * h;
                let kv = (c * d * d).exp();
                self.tvec[k] = kv;
                self.tdvec[k] = kv * d * d * inv;
            }
            for i in 0..n {
                for j in 0..n {
                    let k = i.abs_diff(j);
                    self.kmat[i * n + j] = self.tvec[k];
                    self.dmat[i * n + j] = self.tdvec[k];
                }
            }
        } else {
            for i in 0..n {
                for j in 0..=i {
                    let d = self.rel[i] - self.rel[j];
                    let k = (c * d * d).exp();
                    let dk = k * d * d * inv;
                    self.kmat[i * n + j] = k;
                    self.kmat[j * n + i] = k;
                    self.dmat[i * n + j] = dk;
                    self.dmat[j * n + i] = dk;
                }
            }
        }
        self.ebd.fill(0.0);
        self.dt.fill(0.0);
        if self.centro {
            self.eigen_centro()?;
        } else {
            self.ebd.copy_from_slice(&self.kmat);
            sym_eigen(n, &mut self.ebd, &mut self.lam, &mut self.e)?;
            self.q.copy_from_slice(&self.ebd);
            matmul(n, n, n, &self.dmat, &self.q, &mut self.tmp);
            matmul_tn(n, n, n, &self.q, &self.tmp, &mut self.dt);
        }
        for l in self.lam.iter_mut() {
            *l = l.max(0.0);
        }
        for k in 0..n {
            let mut s = 0.0;
            for i in 0..n {
                s += self.q[i * n + k];
            }
            self.ones_t[k] = s;
        }
        self.length = ell;
        self.decompositions += 1;
        Ok(())
    }

    /// Eigen-decomposition of a centrosymmetric K via its even/odd halves:
    /// eigenvectors are symmetric ([a; c; Ja]) or skew ([a; 0; −Ja]). With the orthogonal
    /// fold P (columns (e_a ± e_{n−1−a})/√2 and e_mid), PᵀKP and PᵀDP are block diagonal;
    /// Q = P·E with E = blockdiag(E_s, E_a) and D̃ = blockdiag(E_sᵀ D_s E_s, E_aᵀ D_a E_a).
    fn eigen_centro(&mut self) -> Result<(), GprError> {
        let n = self.n();
        let m = n / 2;
        let odd = n % 2 == 1;
        let ns = m + odd as usize;
        let na = m;
        // Half blocks of K (into kblk) and D (into dblk): sym at [0, ns²), skew after.
        fold_centro(n, &self.kmat, &mut self.kblk);
        fold_centro(n, &self.dmat, &mut self.dblk);
        let (ks, ka) = self.kblk.split_at_mut(ns * ns);
        let (lam_s, lam_a) = self.lam.split_at_mut(ns);
        sym_eigen(ns, ks, lam_s, &mut self.e)?;
        sym_eigen(na, &mut ka[..na * na], lam_a, &mut self.e)?;
        // D̃ blocks = E_bᵀ D_b E_b, scattered into dt; E blocks into ebd.
        for &(off, len) in &[(0usize, ns), (ns, na)] {
            let boff = if off == 0 { 0 } else { ns * ns };
            let eb = &self.kblk[boff..boff + len * len];
            let db = &self.dblk[boff..boff + len * len];
            matmul(len, len, len, db, eb, &mut self.tmp);
            matmul_tn(len, len, len, eb, &self.tmp[..len * len], &mut self.tmp2);
            for i in 0..len {
                for j in 0..len {
                    self.dt[(off + i) * n + off + j] = self.tmp2[i * len + j];
                    self.ebd[(off + i) * n + off + j] = eb[i * len + j];
                }
            }
        }
        // Full eigenvectors Q = P E: columns 0..ns symmetric, ns..n skew.
        let inv_r2 = std::f64::consts::FRAC_1_SQRT_2;
        self.q.fill(0.0);
        let es = &self.kblk[..ns * ns];
        for c in 0..ns {
            for a in 0..m {
                let v = es[a * ns + c] * inv_r2;
                self.q[a * n + c] = v;
                self.q[(n - 1 - a) * n + c] = v;
            }
            if odd {
                self.q[m * n + c] = es[m * ns + c];
            }
        }
        let ea = &self.kblk[ns * ns..ns * ns + na * na];
        for c in 0..na {
            for a in 0..m {
                let v = ea[a * na + c] * inv_r2;
                self.q[a * n + ns + c] = v;
                self.q[(n - 1 - a) * n + ns + c] = -v;
            }
        }
        Ok(())
    }

    /// Blocks of the eigen basis: [(0, ns), (ns, na)] for centro axes, [(0, n)] otherwise.
    fn blocks(&self) -> ([(usize, usize); 2], usize) {
        let n = self.n();
        if self.centro {
            let ns = n / 2 + n % 2;
            ([(0, ns), (ns, n - ns)], 2)
        } else {
            ([(0, n), (0, 0)], 1)
        }
    }

    /// dst (n × nc, row-major) = Pᵀ src: fold the rows of `src` (identity if not centro).
    fn fold_rows(&self, nc: usize, src: &[f64], dst: &mut [f64]) {
        let n = self.n();
        if !self.centro {
            dst[..n * nc].copy_from_slice(&src[..n * nc]);
            return;
        }
        let m = n / 2;
        let ns = m + n % 2;
        let r = std::f64::consts::FRAC_1_SQRT_2;
        for a in 0..m {
            let b = n - 1 - a;
            for j in 0..nc {
                let (x, y) = (src[a * nc + j], src[b * nc + j]);
                dst[a * nc + j] = (x + y) * r;
                dst[(ns + a) * nc + j] = (x - y) * r;
            }
        }
        if n % 2 == 1 {
            dst[m * nc..(m + 1) * nc].copy_from_slice(&src[m * nc..(m + 1) * nc]);
        }
    }

    /// dst (nr × n) = src P: fold the columns of `src` (identity if not centro).
    fn fold_cols(&self, nr: usize, src: &[f64], dst: &mut [f64]) {
        let n = self.n();
        if !self.centro {
            dst[..nr * n].copy_from_slice(&src[..nr * n]);
            return;
        }
        let m = n / 2;
        let ns = m + n % 2;
        let r = std::f64::consts::FRAC_1_SQRT_2;
        for i in 0..nr {
            let row = &src[i * n..(i + 1) * n];
            let out = &mut dst[i * n..(i + 1) * n];
            for a in 0..m {
                let (x, y) = (row[a], row[n - 1 - a]);
                out[a] = (x + y) * r;
                out[ns + a] = (x - y) * r;
            }
            if n % 2 == 1 {
                out[m] = row[m];
            }
        }
    }

    /// out = Qᵀ k(x) with k_i = exp(−½ (x − p_i)²/ℓ²) (unit variance), optionally weighted
    /// by `(x − p_i)²/ℓ²` (for ∂/∂log ℓ).
    fn project_kvec(&self, x: f64, ell: f64, weighted: bool, out: &mut [f64]) {
        let n = self.n();
        out.fill(0.0);
        let c = -0.5 / (ell * ell);
        for i in 0..n {
            let d = x - self.pts[i];
            let mut ki = (c * d * d).exp();
            if weighted {
                ki *= d * d / (ell * ell);
            }
            let qi = &self.q[i * n..(i + 1) * n];
            for k in 0..n {
                out[k] += qi[k] * ki;
            }
        }
    }
}

/// C (m×n) = A (m×k) · B (k×n), row-major.
fn matmul(m: usize, k: usize, n: usize, a: &[f64], b: &[f64], c: &mut [f64]) {
    c[..m * n].fill(0.0);
    for i in 0..m {
        let ci = &mut c[i * n..(i + 1) * n];
        for p in 0..k {
            let aip = a[i * k + p];
            let bp = &b[p * n..(p + 1) * n];
            for j in 0..n {
                ci[j] += aip * bp[j];
            }
        }
    }
}

/// C (m×n) = Aᵀ · B with A (k×m), B (k×n), row-major.
fn matmul_tn(m: usize, k: usize, n: usize, a: &[f64], b: &[f64], c: &mut [f64]) {
    c[..m * n].fill(0.0);
    for p in 0..k {
        let bp = &b[p * n..(p + 1) * n];
        for i in 0..m {
            let api = a[p * m + i];
            let ci = &mut c[i * n..(i + 1) * n];
            for j in 0..n {
                ci[j] += api * bp[j];
            }
        }
    }
}

/// C (m×n) = A (m×k) · Bᵀ with B (n×k), row-major.
fn matmul_nt(m: usize, k: usize, n: usize, a: &[f64], b: &[f64], c: &mut [f64]) {
    for i in 0..m {
        let ai = &a[i * k..(i + 1) * k];
        for j in 0..n {
            c[i * n + j] = dotv(ai, &b[j * k..(j + 1) * k]);
        }
    }
}

/// Half blocks of a centrosymmetric n×n matrix M: PᵀMP = blockdiag(M_s, M_a), written as
/// M_s (ns×ns) followed by M_a (na×na) into `out`.
fn fold_centro(n: usize, k: &[f64], out: &mut [f64]) {
    let m = n / 2;
    let odd = n % 2 == 1;
    let ns = m + odd as usize;
    let na = m;
    let r2 = std::f64::consts::SQRT_2;
    let (sym, rest) = out.split_at_mut(ns * ns);
    let skew = &mut rest[..na * na];
    for a in 0..m {
        for b in 0..m {
            let kab = k[a * n + b];
            let kaj = k[a * n + (n - 1 - b)];
            sym[a * ns + b] = kab + kaj;
            skew[a * na + b] = kab - kaj;
        }
        if odd {
            let v = r2 * k[a * n + m];
            sym[a * ns + m] = v;
            sym[m * ns + a] = v;
        }
    }
    if odd {
        sym[m * ns + m] = k[m * n + m];
    }
}

/// out (n×nc) = Bᵀ X for block-diagonal B (n×n, row-major, zero off the blocks).
fn bd_tmul(blocks: &[(usize, usize)], b: &[f64], n: usize, x: &[f64], nc: usize, out: &mut [f64]) {
    out[..n * nc].fill(0.0);
    for &(s, l) in blocks {
        for i in s..s + l {
            let xi = &x[i * nc..(i + 1) * nc];
            for k in s..s + l {
                let bik = b[i * n + k];
                let ok = &mut out[k * nc..(k + 1) * nc];
                for j in 0..nc {
                    ok[j] += bik * xi[j];
                }
            }
        }
    }
}

/// out (nr×n) = X B for block-diagonal B (n×n).
fn bd_rmul(x: &[f64], nr: usize, blocks: &[(usize, usize)], b: &[f64], n: usize, out: &mut [f64]) {
    for r in 0..nr {
        let xr = &x[r * n..(r + 1) * n];
        let or = &mut out[r * n..(r + 1) * n];
        or.fill(0.0);
        for &(s, l) in blocks {
            for j in s..s + l {
                let xrj = xr[j];
                let bj = &b[j * n + s..j * n + s + l];
                let oc = &mut or[s..s + l];
                for c in 0..l {
                    oc[c] += xrj * bj[c];
                }
            }
        }
    }
}

/// Off-lattice training points bordering the lattice system.
#[derive(Debug, Clone, Default)]
struct Extras {
    x: Vec<[f64; 2]>,
    y: Vec<f64>,
    /// B̃ columns: (Qu⊗Qv)ᵀ k(X_L, x_k), m × N.
    bt: Vec<f64>,
    /// W̃ = B̃ / S, m × N.
    wt: Vec<f64>,
    /// Packed Cholesky factor of the Schur complement.
    lc: Vec<f64>,
    /// Weights of the extras in α (α_E = Sc⁻¹ r).
    c: Vec<f64>,
    /// Scratch r = y_E − offset − B̃ᵀ α̃0.
    r: Vec<f64>,
    /// B̃_kᵀ (Ỹ/S) and B̃_kᵀ (1̃/S) per extra, so r needs no N-long dot
    /// products when the offset moves (r_k = y_k − m − (p_k − m q_k)).
    p: Vec<f64>,
    q: Vec<f64>,
}

impl Extras {
    fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.bt.clear();
        self.wt.clear();
        self.lc.clear();
        self.c.clear();
        self.r.clear();
        self.p.clear();
        self.q.clear();
    }
    fn m(&self) -> usize {
        self.x.len()
    }
}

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
    pub fn optimise(
        us: &[f64],
        vs: &[f64],
        y: &[f64],
        mean_mode: MeanMode,
        start: Hyper,
        bounds: &Bounds,
        opts: &OptimOptions,
    ) -> Result<(Self, FitReport), GprError> {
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
        check_point(x, "appended input")?;
        if !y.is_finite() {
            return Err(GprError::NonFinite("appended output"));
        }
        if !self.fitted {
            return Err(GprError::NotPsd("model not fitted (a previous fit failed)"));
        }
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
        let l_start = ex.lc.len();
        let bnew = &ex.bt[b_start..b_start + n];
        for k in 0..me {
            let d = dotv(&ex.wt[k * n..(k + 1) * n], bnew);
            ex.lc.push(kernel(&h, ex.x[k], x) - d);
        }
        for j in 0..me {
            let rj = row_start(j);
            let mut s = ex.lc[l_start + j];
            for k in 0..j {
                s -= ex.lc[rj + k] * ex.lc[l_start + k];
            }
            ex.lc[l_start + j] = s / ex.lc[rj + j];
        }
        let row = &ex.lc[l_start..l_start + me];
        let l22sq = h.signal_var + h.noise_var - wb - row.iter().map(|v| v * v).sum::<f64>();
        if !(l22sq > 0.0 && l22sq.is_finite()) {
            ex.lc.truncate(l_start);
            ex.bt.truncate(b_start);
            ex.wt.truncate(b_start);
            return Err(GprError::NotPsd("appended point makes K singular"));
        }
        ex.lc.push(l22sq.sqrt());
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

impl Posterior for LatticeGp {
    fn mean(&self, x: [f64; 2]) -> f64 {
        self.mean_and_grad_impl(x, false).0
    }

    fn mean_and_grad(&self, x: [f64; 2]) -> (f64, [f64; 2]) {
        self.mean_and_grad_impl(x, true)
    }

    fn variance(&self, x: [f64; 2]) -> f64 {
        let h = &self.hyper;
        if !self.fitted {
            return h.signal_var;
        }
        let (nu, nv) = (self.au.n(), self.av.n());
        let n = nu * nv;
        let me = self.ex.m();
        with_buf(nu, |ku| {
            with_buf(nv, |kv| {
                self.au.project_kvec(x[0], h.length[0], false, ku);
                self.av.project_kvec(x[1], h.length[1], false, kv);
                let ss = h.signal_var;
                let mut quad = 0.0;
                for i in 0..nu {
                    for j in 0..nv {
                        let kt = ss * ku[i] * kv[j];
                        quad += kt * kt / self.s[i * nv + j];
                    }
                }
                if me > 0 {
                    quad += with_buf(me, |q| {
                        for k in 0..me {
                            let w = &self.ex.wt[k * n..(k + 1) * n];
                            let mut d = 0.0;
                            for i in 0..nu {
                                let mut r = 0.0;
                                for j in 0..nv {
                                    r += w[i * nv + j] * kv[j];
                                }
                                d += r * ku[i];
                            }
                            q[k] = kernel(h, x, self.ex.x[k]) - ss * d;
                        }
                        forward_solve(&self.ex.lc, q);
                        q.iter().map(|v| v * v).sum::<f64>()
                    });
                }
                (ss - quad).max(0.0)
            })
        })
    }

    fn lml(&self) -> f64 {
        if self.fitted {
            self.lml
        } else {
            f64::NAN
        }
    }

    fn lml_grad_log(&self) -> [f64; 4] {
        if !self.fitted {
            return [f64::NAN; 4];
        }
        self.grad_full()
    }

    fn hyper(&self) -> Hyper {
        self.hyper
    }

    fn n_train(&self) -> usize {
        self.au.n() * self.av.n() + self.ex.m()
    }

    fn offset(&self) -> f64 {
        self.offset
    }
}

impl LatticeGp {
    #[inline]
    fn mean_and_grad_impl(&self, x: [f64; 2], want_grad: bool) -> (f64, [f64; 2]) {
        let h = &self.hyper;
        if !self.fitted {
            return (self.offset, [0.0; 2]);
        }
        let (nu, nv) = (self.au.n(), self.av.n());
        let cu = -0.5 / (h.length[0] * h.length[0]);
        let cv = -0.5 / (h.length[1] * h.length[1]);
        let (mut m, mut gu, mut gv) = (0.0, 0.0, 0.0);
        with_buf(2 * nv, |buf| {
            let (kv, kvd) = buf.split_at_mut(nv);
            for j in 0..nv {
                let d = self.av.pts[j] - x[1];
                kv[j] = (cv * d * d).exp();
                kvd[j] = kv[j] * d;
            }
            for i in 0..nu {
                let d = self.au.pts[i] - x[0];
                let ku = (cu * d * d).exp();
                let row = &self.a_nat[i * nv..(i + 1) * nv];
                let mut r = 0.0;
                let mut rd = 0.0;
                if want_grad {
                    for j in 0..nv {
                        r += row[j] * kv[j];
                        rd += row[j] * kvd[j];
                    }
                } else {
                    for j in 0..nv {
                        r += row[j] * kv[j];
                    }
                }
                m += ku * r;
                gu += ku * d * r;
                gv += ku * rd;
            }
        });
        let ss = h.signal_var;
        m *= ss;
        gu *= ss;
        gv *= ss;
        for (xk, ck) in self.ex.x.iter().zip(&self.ex.c) {
            let ak = ck * kernel(h, x, *xk);
            m += ak;
            gu += ak * (xk[0] - x[0]);
            gv += ak * (xk[1] - x[1]);
        }
        let inv_u = 1.0 / (h.length[0] * h.length[0]);
        let inv_v = 1.0 / (h.length[1] * h.length[1]);
        (m + self.offset, [gu * inv_u, gv * inv_v])
    }

    /// Apply G̃^p (∂K_L/∂θ_log,p in the eigen basis) to `x` (nu×nv) into `out`.
    fn apply_dk(&self, p: usize, x: &[f64], out: &mut [f64]) {
        let h = &self.hyper;
        let (nu, nv) = (self.au.n(), self.av.n());
        let (lu, lv) = (&self.au.lam, &self.av.lam);
        match p {
            0 => {
                for i in 0..nu {
                    for j in 0..nv {
                        out[i * nv + j] = h.signal_var * lu[i] * lv[j] * x[i * nv + j];
                    }
                }
            }
            1 => {
                matmul(nu, nu, nv, &self.au.dt, x, out);
                for i in 0..nu {
                    for j in 0..nv {
                        out[i * nv + j] *= h.signal_var * lv[j];
                    }
                }
            }
            2 => {
                matmul(nu, nv, nv, x, &self.av.dt, out);
                for i in 0..nu {
                    for j in 0..nv {
                        out[i * nv + j] *= h.signal_var * lu[i];
                    }
                }
            }
            _ => {
                for (o, v) in out.iter_mut().zip(x) {
                    *o = h.noise_var * v;
                }
            }
        }
    }

    /// Full lml gradient wrt θ_log including the extras (block-inverse formula, see module
    /// docs). Allocates O(m·N + m²); not used by the optimiser.
    fn grad_full(&self) -> [f64; 4] {
        let h = &self.hyper;
        let (nu, nv) = (self.au.n(), self.av.n());
        let n = nu * nv;
        let me = self.ex.m();
        let ex = &self.ex;
        // Sc⁻¹ (m×m) from its Cholesky factor.
        let mut sinv = vec![0.0; me * me];
        let mut col = vec![0.0; me];
        for j in 0..me {
            col.fill(0.0);
            col[j] = 1.0;
            forward_solve(&ex.lc, &mut col);
            back_solve(&ex.lc, &mut col);
            for i in 0..me {
                sinv[i * me + j] = col[i];
            }
        }
        // d̃B^p_l for all l (m × N) per parameter, computed on the fly.
        let mut dbt = vec![0.0; me * n];
        let mut gx = vec![0.0; n];
        let mut ku = vec![0.0; nu];
        let mut kv = vec![0.0; nv];
        let mut out = [0.0; 4];
        for (p, o) in out.iter_mut().enumerate() {
            // d̃B columns.
            for l in 0..me {
                let xl = ex.x[l];
                let dst = &mut dbt[l * n..(l + 1) * n];
                match p {
                    0 => dst.copy_from_slice(&ex.bt[l * n..(l + 1) * n]),
                    3 => dst.fill(0.0),
                    _ => {
                        self.au.project_kvec(xl[0], h.length[0], p == 1, &mut ku);
                        self.av.project_kvec(xl[1], h.length[1], p == 2, &mut kv);
                        for i in 0..nu {
                            for j in 0..nv {
                                dst[i * nv + j] = h.signal_var * ku[i] * kv[j];
                            }
                        }
                    }
                }
            }
            let dc = |k: usize, l: usize| -> f64 {
                let (a, b) = (ex.x[k], ex.x[l]);
                let kf = kernel(h, a, b);
                match p {
                    0 => kf,
                    1 => kf * (a[0] - b[0]).powi(2) / (h.length[0] * h.length[0]),
                    2 => kf * (a[1] - b[1]).powi(2) / (h.length[1] * h.length[1]),
                    _ => {
                        if k == l {
                            h.noise_var
                        } else {
                            0.0
                        }
                    }
                }
            };
            // term1 = ãᵀ G̃ ã, tr1 = Σ diag(G̃)/S.
            self.apply_dk(p, &self.at, &mut gx);
            let mut term = dotv(&self.at, &gx);
            let mut tr = 0.0;
            for i in 0..nu {
                for j in 0..nv {
                    let diag = match p {
                        0 => h.signal_var * self.au.lam[i] * self.av.lam[j],
                        1 => h.signal_var * self.au.dt[i * nu + i] * self.av.lam[j],
                        2 => h.signal_var * self.au.lam[i] * self.av.dt[j * nv + j],
                        _ => h.noise_var,
                    };
                    tr += diag / self.s[i * nv + j];
                }
            }
            if me > 0 {
                // term2 = 2 Σ_l c_l ãᵀ d̃B_l; term3 = cᵀ dC c.
                for l in 0..me {
                    term += 2.0 * ex.c[l] * dotv(&self.at, &dbt[l * n..(l + 1) * n]);
                    for k in 0..me {
                        term += ex.c[k] * ex.c[l] * dc(k, l);
                    }
                }
                // tr2 = Σ Sinv_kl w̃_kᵀ G̃ w̃_l; tr3 = −2 Σ Sinv_kl w̃_kᵀ d̃B_l; tr4 = Σ Sinv_kl dC_kl.
                for l in 0..me {
                    self.apply_dk(p, &ex.wt[l * n..(l + 1) * n], &mut gx);
                    for k in 0..me {
                        let wk = &ex.wt[k * n..(k + 1) * n];
                        let s_kl = sinv[k * me + l];
                        tr += s_kl
                            * (dotv(wk, &gx) - 2.0 * dotv(wk, &dbt[l * n..(l + 1) * n]) + dc(k, l));
                    }
                }
            }
            *o = 0.5 * (term - tr);
        }
        out
    }
}

/// Dot product with eight independent accumulators: a single running sum is
/// bound by the add latency (and cannot be vectorised, FP addition not being
/// associative); the appends spend most of their time in these.
#[inline]
fn dotv(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let (ca, cb) = (a.chunks_exact(8), b.chunks_exact(8));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    let mut acc = [0.0f64; 8];
    for (x, y) in ca.zip(cb) {
        for i in 0..8 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}
