//! The lattice GP's posterior: mean, gradient and variance at any direction, its lml and hyperparameters.
use super::kernels::*;
use super::LatticeGp;
use crate::gpr::kernel;
use crate::gpr::packed::forward_solve;
use crate::gpr::{Hyper, Posterior};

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
    pub(super) fn mean_and_grad_impl(&self, x: [f64; 2], want_grad: bool) -> (f64, [f64; 2]) {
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
}
