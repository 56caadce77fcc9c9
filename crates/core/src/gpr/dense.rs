//! Dense GP on arbitrary training points (Cholesky, O(n³) fit, O(n²) append).

// Index loops are the clearest way to write these small dense linear-algebra kernels.
#![allow(clippy::needless_range_loop)]

use super::optim::{minimise_box, OptimOptions};
use super::packed::{append_row, back_solve, forward_solve, row_start};
use super::{
    check_append, check_point, kernel, mean_of, Bounds, FitReport, GprError, Hyper, MeanMode, Posterior, LN_2PI,
};

/// A GP fitted on arbitrary points by a Cholesky factorisation.
///
/// The factor is stored as a packed lower triangle (row `i` at `i(i+1)/2`), so
/// [`DenseGp::append`] adds one row in O(n²) without refactorising.
#[derive(Debug, Clone)]
pub struct DenseGp {
    hyper: Hyper,
    mean_mode: MeanMode,
    offset: f64,
    x: Vec<[f64; 2]>,
    y: Vec<f64>,
    /// Packed lower-triangular Cholesky factor of K = K_f + σn² I.
    l: Vec<f64>,
    /// L⁻¹ y (raw y).
    zy: Vec<f64>,
    /// L⁻¹ 1.
    z1: Vec<f64>,
    /// α = K⁻¹ (y − offset).
    alpha: Vec<f64>,
    /// Σ log L_ii = ½ log|K|.
    half_logdet: f64,
    /// False after a failed factorisation: the posterior then falls back to the prior.
    fitted: bool,
}

impl DenseGp {
    /// Fit with fixed hyperparameters.
    pub fn fit(
        x: &[[f64; 2]],
        y: &[f64],
        hyper: Hyper,
        mean_mode: MeanMode,
    ) -> Result<Self, GprError> {
        let mut gp = DenseGp {
            hyper,
            mean_mode,
            offset: 0.0,
            x: Vec::new(),
            y: Vec::new(),
            l: Vec::new(),
            zy: Vec::new(),
            z1: Vec::new(),
            alpha: Vec::new(),
            half_logdet: 0.0,
            fitted: false,
        };
        gp.refit(x, y, hyper)?;
        Ok(gp)
    }

    /// Refit in place (new data and/or hyperparameters), reusing the buffers.
    /// Errors: invalid input leaves the model unchanged; a failed factorisation (K not
    /// positive definite) leaves it unfitted ([`DenseGp::is_fitted`]).
    pub fn refit(&mut self, x: &[[f64; 2]], y: &[f64], hyper: Hyper) -> Result<(), GprError> {
        hyper.validate()?;
        if x.len() != y.len() {
            return Err(GprError::LengthMismatch {
                what: "y",
                expected: x.len(),
                got: y.len(),
            });
        }
        if x.is_empty() {
            return Err(GprError::Empty);
        }
        for &p in x {
            check_point(p, "training input")?;
        }
        if y.iter().any(|v| !v.is_finite()) {
            return Err(GprError::NonFinite("training output"));
        }
        if !(self.x.as_slice() == x && self.y.as_slice() == y) {
            self.x.clear();
            self.x.extend_from_slice(x);
            self.y.clear();
            self.y.extend_from_slice(y);
        }
        self.hyper = hyper;
        self.factorise()
    }

    fn factorise(&mut self) -> Result<(), GprError> {
        self.fitted = false;
        let n = self.x.len();
        let h = self.hyper;
        self.l.clear();
        self.l.resize(row_start(n), 0.0);
        let mut half_logdet = 0.0;
        for i in 0..n {
            let ri = row_start(i);
            for j in 0..=i {
                let rj = row_start(j);
                let mut s = kernel(&h, self.x[i], self.x[j]);
                if i == j {
                    s += h.noise_var;
                }
                let (li, lj) = (&self.l[ri..ri + j], &self.l[rj..rj + j]);
                for k in 0..j {
                    s -= li[k] * lj[k];
                }
                if i == j {
                    if !(s > 0.0 && s.is_finite()) {
                        return Err(GprError::NotPsd("Cholesky pivot <= 0"));
                    }
                    let d = s.sqrt();
                    self.l[ri + i] = d;
                    half_logdet += d.ln();
                } else {
                    self.l[ri + j] = s / self.l[rj + j];
                }
            }
        }
        self.half_logdet = half_logdet;
        self.zy.clear();
        self.zy.extend_from_slice(&self.y);
        forward_solve(&self.l, &mut self.zy);
        self.z1.clear();
        self.z1.resize(n, 1.0);
        forward_solve(&self.l, &mut self.z1);
        self.finish();
        self.fitted = true;
        Ok(())
    }

    /// Whether the model holds a valid fit. After a failed factorisation it does not, and
    /// the [`Posterior`] methods return the prior (mean = offset, gradient 0, variance σs²,
    /// lml NaN) until the next successful fit.
    pub fn is_fitted(&self) -> bool {
        self.fitted
    }

    fn finish(&mut self) {
        self.offset = match self.mean_mode {
            MeanMode::Zero => 0.0,
            MeanMode::SampleMean => mean_of(&self.y),
        };
        let m = self.offset;
        self.alpha.clear();
        self.alpha
            .extend(self.zy.iter().zip(&self.z1).map(|(a, b)| a - m * b));
        back_solve(&self.l, &mut self.alpha);
    }

    /// Add one training point in O(n²): extends the Cholesky factor by the row
    /// `l12 = L⁻¹ k12`, `l22 = √(k22 + σn² − l12·l12)` and updates α (and the sample mean).
    /// On error the model is unchanged.
    pub fn append(&mut self, x: [f64; 2], y: f64) -> Result<(), GprError> {
        check_append(x, y, self.fitted)?;
        let n = self.x.len();
        let h = self.hyper;
        let start = self.l.len();
        for xi in &self.x {
            self.l.push(kernel(&h, *xi, x));
        }
        let Some(l22) = append_row(&mut self.l, n, h.signal_var + h.noise_var) else {
            return Err(GprError::NotPsd("appended point makes K singular"));
        };
        let row = &self.l[start..start + n];
        let dzy: f64 = row.iter().zip(&self.zy).map(|(a, b)| a * b).sum();
        let dz1: f64 = row.iter().zip(&self.z1).map(|(a, b)| a * b).sum();
        self.zy.push((y - dzy) / l22);
        self.z1.push((1.0 - dz1) / l22);
        self.half_logdet += l22.ln();
        self.x.push(x);
        self.y.push(y);
        self.finish();
        Ok(())
    }

    /// Row `i` of the Cholesky factor L (entries `L[i][0..=i]`).
    pub fn cholesky_row(&self, i: usize) -> Option<&[f64]> {
        (i < self.x.len()).then(|| &self.l[row_start(i)..row_start(i) + i + 1])
    }

    /// α = K⁻¹ (y − offset).
    pub fn alpha(&self) -> &[f64] {
        &self.alpha
    }

    /// Training inputs.
    pub fn inputs(&self) -> &[[f64; 2]] {
        &self.x
    }

    /// Training outputs (raw).
    pub fn outputs(&self) -> &[f64] {
        &self.y
    }

    /// Maximum-likelihood fit: projected L-BFGS on θ_log from `start` within `bounds`.
    pub fn optimise(x: &[[f64; 2]], y: &[f64], mean_mode: MeanMode, start: Hyper, bounds: &Bounds, opts: &OptimOptions) -> Result<(Self, FitReport), GprError> {
        let (lo, hi) = bounds.to_log()?;
        start.validate()?;
        let start = bounds.clamp(&start);
        let mut gp = DenseGp::fit(x, y, start, mean_mode)?;
        let mut scratch = Vec::new();
        let res = minimise_box(
            |t, g| {
                gp.refit_hyper(Hyper::from_log(*t)).ok()?;
                let gl = gp.grad_with(&mut scratch);
                for i in 0..4 {
                    g[i] = -gl[i];
                }
                Some(-gp.lml())
            },
            start.to_log(),
            lo,
            hi,
            opts,
        )?;
        // exp(ln(b)) can miss a natural bound by an ulp: snap into the box.
        let hyper = bounds.clamp(&Hyper::from_log(res.x));
        if gp.hyper != hyper || !gp.is_fitted() {
            gp.refit_hyper(hyper)?;
        }
        let grad_log = gp.grad_with(&mut scratch);
        let report = FitReport {
            hyper,
            lml: gp.lml(),
            grad_log,
            evaluations: res.evaluations,
            iterations: res.iterations,
            converged: res.reason.converged(),
            reason: res.reason,
        };
        Ok((gp, report))
    }

    /// Refactorise with new hyperparameters, same data.
    /// Errors as [`DenseGp::refit`].
    pub fn refit_hyper(&mut self, hyper: Hyper) -> Result<(), GprError> {
        hyper.validate()?;
        self.hyper = hyper;
        self.factorise()
    }

    /// lml gradient using `scratch` (resized to n²) for K⁻¹.
    pub fn grad_with(&self, scratch: &mut Vec<f64>) -> [f64; 4] {
        let n = self.x.len();
        scratch.clear();
        scratch.resize(n * n, 0.0);
        // Column j of L⁻¹ stored contiguously at scratch[j*n..], entries k >= j.
        for j in 0..n {
            let col = &mut scratch[j * n..(j + 1) * n];
            col[j] = 1.0 / self.l[row_start(j) + j];
            for k in (j + 1)..n {
                let rk = row_start(k);
                let mut s = 0.0;
                for i in j..k {
                    s += self.l[rk + i] * col[i];
                }
                col[k] = -s / self.l[rk + k];
            }
        }
        let h = self.hyper;
        let inv_l2 = [
            1.0 / (h.length[0] * h.length[0]),
            1.0 / (h.length[1] * h.length[1]),
        ];
        let mut g = [0.0; 4];
        for i in 0..n {
            let ci = &scratch[i * n..(i + 1) * n];
            for j in 0..=i {
                let cj = &scratch[j * n..(j + 1) * n];
                // K⁻¹_ij = Σ_{k >= max(i,j)} L⁻¹_ki L⁻¹_kj
                let mut kinv = 0.0;
                for k in i..n {
                    kinv += ci[k] * cj[k];
                }
                let w = self.alpha[i] * self.alpha[j] - kinv;
                let (xi, xj) = (self.x[i], self.x[j]);
                let du = xi[0] - xj[0];
                let dv = xi[1] - xj[1];
                let kf = kernel(&h, xi, xj);
                let mult = if i == j { 1.0 } else { 2.0 };
                let wk = mult * w * kf;
                g[0] += wk;
                g[1] += wk * du * du * inv_l2[0];
                g[2] += wk * dv * dv * inv_l2[1];
                if i == j {
                    g[3] += w * h.noise_var;
                }
            }
        }
        for gi in g.iter_mut() {
            *gi *= 0.5;
        }
        g
    }
}

impl Posterior for DenseGp {
    fn mean(&self, x: [f64; 2]) -> f64 {
        if !self.fitted {
            return self.offset;
        }
        let mut m = self.offset;
        for (xi, a) in self.x.iter().zip(&self.alpha) {
            m += a * kernel(&self.hyper, x, *xi);
        }
        m
    }

    fn mean_and_grad(&self, x: [f64; 2]) -> (f64, [f64; 2]) {
        let h = &self.hyper;
        if !self.fitted {
            return (self.offset, [0.0; 2]);
        }
        let inv = [
            1.0 / (h.length[0] * h.length[0]),
            1.0 / (h.length[1] * h.length[1]),
        ];
        let mut m = 0.0;
        let mut g = [0.0; 2];
        for (xi, a) in self.x.iter().zip(&self.alpha) {
            let ak = a * kernel(h, x, *xi);
            m += ak;
            g[0] += ak * (xi[0] - x[0]);
            g[1] += ak * (xi[1] - x[1]);
        }
        (m + self.offset, [g[0] * inv[0], g[1] * inv[1]])
    }

    /// Allocates an n-vector (L⁻¹ k*); not meant for the 10 ms hot loop.
    fn variance(&self, x: [f64; 2]) -> f64 {
        if !self.fitted {
            return self.hyper.signal_var;
        }
        let mut v: Vec<f64> = self
            .x
            .iter()
            .map(|xi| kernel(&self.hyper, x, *xi))
            .collect();
        forward_solve(&self.l, &mut v);
        (self.hyper.signal_var - v.iter().map(|a| a * a).sum::<f64>()).max(0.0)
    }

    fn lml(&self) -> f64 {
        if !self.fitted {
            return f64::NAN;
        }
        let m = self.offset;
        let quad: f64 = self
            .zy
            .iter()
            .zip(&self.z1)
            .map(|(a, b)| {
                let z = a - m * b;
                z * z
            })
            .sum();
        -0.5 * quad - self.half_logdet - 0.5 * self.x.len() as f64 * LN_2PI
    }

    /// Allocates an n² scratch for K⁻¹ (O(n³)).
    fn lml_grad_log(&self) -> [f64; 4] {
        if !self.fitted {
            return [f64::NAN; 4];
        }
        let mut s = Vec::new();
        self.grad_with(&mut s)
    }

    fn hyper(&self) -> Hyper {
        self.hyper
    }

    fn n_train(&self) -> usize {
        self.x.len()
    }

    fn offset(&self) -> f64 {
        self.offset
    }
}
