//! One grid axis of the lattice GP and the eigen-decomposition of its kernel matrix, cached by length scale and folded when the grid is centrosymmetric.
use super::kernels::*;
use crate::gpr::eigen::sym_eigen;
use crate::gpr::GprError;

/// One grid axis and the eigen-decomposition of its unit-variance kernel matrix.
#[derive(Debug, Clone)]
pub(super) struct Axis {
    /// Grid coordinates.
    pub(super) pts: Vec<f64>,
    /// pts − pts[0]: the kernel matrix depends only on these (cache key with `length`).
    pub(super) rel: Vec<f64>,
    /// Grid symmetric about its midpoint → K centrosymmetric → split eigenproblem.
    pub(super) centro: bool,
    /// Uniform spacing → K Toeplitz (n exponentials per decomposition).
    pub(super) uniform: bool,
    /// Spacing of a uniform grid.
    pub(super) step: f64,
    /// Length scale of the cached decomposition (NaN: none).
    pub(super) length: f64,
    /// Eigenvectors as columns, row-major n×n (Q = P E).
    pub(super) q: Vec<f64>,
    /// E: eigenvectors in the folded basis, block diagonal (n×n, zeros off the blocks).
    pub(super) ebd: Vec<f64>,
    /// Eigenvalues (clamped at 0).
    pub(super) lam: Vec<f64>,
    /// Qᵀ D Q with D = ∂K/∂log ℓ = K ⊙ Δ²/ℓ² (block diagonal for centro axes).
    pub(super) dt: Vec<f64>,
    /// Qᵀ 1.
    pub(super) ones_t: Vec<f64>,
    // scratch
    pub(super) kmat: Vec<f64>,
    pub(super) dmat: Vec<f64>,
    pub(super) kblk: Vec<f64>,
    pub(super) dblk: Vec<f64>,
    pub(super) tvec: Vec<f64>,
    pub(super) tdvec: Vec<f64>,
    pub(super) tmp: Vec<f64>,
    pub(super) tmp2: Vec<f64>,
    pub(super) e: Vec<f64>,
    /// Number of decompositions computed (diagnostics).
    pub(super) decompositions: usize,
}

impl Axis {
    pub(super) fn new() -> Self {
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

    pub(super) fn n(&self) -> usize {
        self.pts.len()
    }

    /// Set the grid; keeps the cached decomposition when only the origin moved.
    pub(super) fn set_points(&mut self, pts: &[f64]) -> Result<(), GprError> {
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
    pub(super) fn ensure(&mut self, ell: f64) -> Result<(), GprError> {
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
    pub(super) fn eigen_centro(&mut self) -> Result<(), GprError> {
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
    pub(super) fn blocks(&self) -> ([(usize, usize); 2], usize) {
        let n = self.n();
        if self.centro {
            let ns = n / 2 + n % 2;
            ([(0, ns), (ns, n - ns)], 2)
        } else {
            ([(0, n), (0, 0)], 1)
        }
    }

    /// dst (n × nc, row-major) = Pᵀ src: fold the rows of `src` (identity if not centro).
    pub(super) fn fold_rows(&self, nc: usize, src: &[f64], dst: &mut [f64]) {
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
    pub(super) fn fold_cols(&self, nr: usize, src: &[f64], dst: &mut [f64]) {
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
    pub(super) fn project_kvec(&self, x: f64, ell: f64, weighted: bool, out: &mut [f64]) {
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
