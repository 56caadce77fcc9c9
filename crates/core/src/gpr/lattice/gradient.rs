//! The gradient of the lattice GP's log marginal likelihood in its log-hyperparameters (lattice part in the eigen basis, extras through the block inverse).
use super::kernels::*;
use super::LatticeGp;
use crate::gpr::kernel;
use crate::gpr::packed::{back_solve, forward_solve};

impl LatticeGp {
    /// Apply G̃^p (∂K_L/∂θ_log,p in the eigen basis) to `x` (nu×nv) into `out`.
    pub(super) fn apply_dk(&self, p: usize, x: &[f64], out: &mut [f64]) {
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
    pub(super) fn grad_full(&self) -> [f64; 4] {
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
