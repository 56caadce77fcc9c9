//! Cramér–Rao bound for the GS arrival direction (u, v) from pilot MAGNITUDES (SPEC §6), and the magnitude model μ(θ) with its gradient that the tracker's maximum-likelihood refinement reuses.
//!
//! # Model
//! A pilot with the unit-norm beam w_i gives y_i = |c · g_i(θ) + n_i|,
//! g_i = w_iᴴ a_g(u, v), n_i ~ CN(0, σ²) (fresh per pilot), |c| = |a_uᴴ f| the
//! UAV-side coupling (√N_u when the precoder is aligned; the block phase is
//! irrelevant to magnitudes). At high SNR y_i ≈ μ_i + Re(n_i e^{−j∠(c g_i)})
//! with μ_i = |c| |g_i| and noise variance σ²/2, so the Fisher information is
//!
//! J = Σ_i ∇μ_i ∇μ_iᵀ / (σ²/2),  ∇μ_i = |c| · Re{g_i* · w_iᴴ ∂a_g/∂θ} / |g_i|,
//!
//! and CRB = J⁻¹ (a 2×2 matrix; per-axis bounds on its diagonal). The
//! amplitude |c| and σ² are treated as known; in the SPEC's units E_s = 1 and
//! σ² = 1/SNR (= [`crate::channel::PilotBlock::noise_var`]).
//!
//! # Fast path
//! An exact beam, or an l-bit beam whose direction lies on the l-bit lattice
//! (lossless quantisation), has g_i = e^{jΦ_i(θ)} D_x(u−ψu) D_y(v−ψv)/√(NxNy)
//! with real Dirichlet amplitudes D (see [`dirichlet_real`]). Then
//! μ_i = |c| |D_x D_y|/√(NxNy) and ∇μ_i = |c| sgn(D_x D_y) (D_x′ D_y, D_x D_y′)/√(NxNy):
//! a handful of flops per beam instead of an element sum. This form is also
//! continuous at the nulls (D_x D_y = 0), where the g*/|g| form is 0/0: the
//! Fisher term ∇μ∇μᵀ does not depend on the sign chosen there (sgn(0) := +1).
//! Other beams (off-lattice quantised) use the element sums of
//! [`Upa::coupling_grad`]; at an exact null of such a beam the gradient is
//! set to 0 (the high-SNR model is meaningless there anyway).
//!
//! # Relation to the fully digital bound
//! With one complex snapshot of every element, y = c e^{jφ} a_g(θ) + n, and an
//! unknown phase φ, the per-axis CRB is 6/(π² SNR_tot (N² − 1)) with
//! SNR_tot = NxNy|c|²/σ² ([`MagnitudeModel::digital_crb`]). For any set of
//! exact steering beams the magnitude-only information equals the
//! unknown-phase information of the complex beam outputs (the phase of every
//! steering-beam coupling moves at the same rate, so all the phase information
//! is absorbed by the unknown common phase). A unitary (full DFT) beam set
//! therefore attains the digital bound exactly, and in general
//! J_mag ≼ λ_max(Σ w_i w_iᴴ) · J_digital. `tests/crb.rs` checks both.
use crate::array::{dirichlet_real, Beam, Upa};
use crate::channel::LosChannel;
use nalgebra::Matrix2;
use std::f64::consts::PI;

/// μ_i and ∇μ_i = (∂μ/∂u, ∂μ/∂v) for one beam.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MuGrad {
    pub mu: f64,
    pub grad: [f64; 2],
}

/// The noiseless magnitude model μ(θ) = |c| · |wᴴ a_g(u, v)| of an array.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MagnitudeModel {
    pub upa: Upa,
    /// UAV-side coupling magnitude |a_uᴴ f| (√N_u when aligned).
    pub uav_amp: f64,
}

/// Why a CRB could not be formed.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum CrbError {
    /// The Fisher information is (numerically) singular: the beams do not
    /// identify both axes (e.g. no beams, one beam, or all beams at the peak).
    #[error("singular Fisher information {fisher:?}: (u, v) not identifiable from these beams")]
    Singular { fisher: Matrix2<f64> },
    /// σ² not finite and positive, or a non-finite direction / amplitude.
    #[error("invalid input: {0}")]
    InvalidInput(&'static str),
}

/// A Cramér–Rao bound for (u, v).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crb {
    /// J (per-pilot sums, in units of 1/(spatial frequency)²).
    pub fisher: Matrix2<f64>,
    /// J⁻¹: bound on the error covariance of any unbiased estimator of (u, v).
    pub matrix: Matrix2<f64>,
}

impl Crb {
    /// Bound on var(û).
    pub fn u(&self) -> f64 {
        self.matrix[(0, 0)]
    }
    /// Bound on var(v̂).
    pub fn v(&self) -> f64 {
        self.matrix[(1, 1)]
    }
    /// [CRB_u, CRB_v].
    pub fn per_axis(&self) -> [f64; 2] {
        [self.u(), self.v()]
    }
}

/// Relative eigenvalue threshold below which J counts as singular.
const SINGULAR_RCOND: f64 = 1e-12;

/// Invert a symmetric PSD 2×2 Fisher matrix, or say why not.
pub fn crb_from_fisher(fisher: Matrix2<f64>) -> Result<Crb, CrbError> {
    if fisher.iter().any(|x| !x.is_finite()) {
        return Err(CrbError::InvalidInput("non-finite Fisher information"));
    }
    let (a, b, d) = (fisher[(0, 0)], 0.5 * (fisher[(0, 1)] + fisher[(1, 0)]), fisher[(1, 1)]);
    // Eigenvalues of [[a, b], [b, d]].
    let mean = 0.5 * (a + d);
    let rad = (0.25 * (a - d) * (a - d) + b * b).sqrt();
    let (lmax, lmin) = (mean + rad, mean - rad);
    if lmax <= 0.0 || lmin <= SINGULAR_RCOND * lmax {
        return Err(CrbError::Singular { fisher });
    }
    let det = a * d - b * b;
    let matrix = Matrix2::new(d / det, -b / det, -b / det, a / det);
    Ok(Crb { fisher, matrix })
}

/// [`crb_from_fisher`] for an array that may not resolve an axis
/// ([`Upa::resolves`]): on a one-element axis the pattern is flat, its
/// Fisher row is zero by construction, and the bound is +∞ there (no
/// estimator learns it from magnitudes) while the other axis's is 1/J of
/// its own information — not a singular-matrix failure.
pub fn crb_from_fisher_on(fisher: Matrix2<f64>, resolves: [bool; 2]) -> Result<Crb, CrbError> {
    match resolves {
        [true, true] => crb_from_fisher(fisher),
        _ => {
            if fisher.iter().any(|x| !x.is_finite()) {
                return Err(CrbError::InvalidInput("non-finite Fisher information"));
            }
            let mut matrix = Matrix2::zeros();
            for a in 0..2 {
                let j = fisher[(a, a)];
                matrix[(a, a)] = if !resolves[a] {
                    f64::INFINITY
                } else if j > 0.0 {
                    1.0 / j
                } else {
                    return Err(CrbError::Singular { fisher });
                };
            }
            Ok(Crb { fisher, matrix })
        }
    }
}

impl MagnitudeModel {
    /// Perfectly aligned UAV precoder: |c| = √N_u.
    pub fn aligned(upa: Upa, nu: usize) -> Self {
        MagnitudeModel { upa, uav_amp: (nu as f64).sqrt() }
    }

    /// An explicit UAV coupling magnitude |a_uᴴ f| (misaligned precoder).
    pub fn with_uav_amplitude(upa: Upa, uav_amp: f64) -> Self {
        MagnitudeModel { upa, uav_amp }
    }

    /// The model for a channel and the UAV's precoder direction û_a.
    pub fn from_channel(channel: &LosChannel, u_a_hat: f64) -> Self {
        MagnitudeModel { upa: channel.upa, uav_amp: channel.uav_coupling(u_a_hat).norm() }
    }

    /// μ = |c| · |wᴴ a_g(u, v)|.
    pub fn mu(&self, beam: &Beam, u: f64, v: f64) -> f64 {
        self.mu_grad(beam, u, v).mu
    }

    /// μ and ∇μ for one beam (fast separable path where possible).
    pub fn mu_grad(&self, beam: &Beam, u: f64, v: f64) -> MuGrad {
        if beam.dirichlet() {
            let (dx, dx1) = dirichlet_real(self.upa.nx, u - beam.u);
            let (dy, dy1) = dirichlet_real(self.upa.ny, v - beam.v);
            let k = self.uav_amp / (self.upa.len() as f64).sqrt();
            let a = dx * dy;
            let s = if a < 0.0 { -k } else { k };
            MuGrad { mu: k * a.abs(), grad: [s * dx1 * dy, s * dx * dy1] }
        } else if let Some([ax, ay]) = beam.axes() {
            // Per-axis quantised beams still factorise: c = c_x c_y.
            let (cx, dx) = ax.coupling_and_deriv(self.upa.nx, u);
            let (cy, dy) = ay.coupling_and_deriv(self.upa.ny, v);
            let c = cx * cy;
            let mag = c.norm();
            let grad = if mag > 0.0 {
                let gc = c.conj();
                [self.uav_amp * (gc * dx * cy).re / mag, self.uav_amp * (gc * cx * dy).re / mag]
            } else {
                [0.0, 0.0]
            };
            MuGrad { mu: self.uav_amp * mag, grad }
        } else {
            self.mu_grad_reference(beam, u, v)
        }
    }

    /// μ and ∇μ by the SPEC's formula over the element sums (slow reference).
    pub fn mu_grad_reference(&self, beam: &Beam, u: f64, v: f64) -> MuGrad {
        let (g, [du, dv]) = self.upa.coupling_grad(beam, u, v);
        let mag = g.norm();
        let grad = if mag > 0.0 {
            let gc = g.conj();
            [self.uav_amp * (gc * du).re / mag, self.uav_amp * (gc * dv).re / mag]
        } else {
            [0.0, 0.0]
        };
        MuGrad { mu: self.uav_amp * mag, grad }
    }

    /// μ and ∇μ for a batch of beams, written into `out` (cleared first;
    /// reuse it across calls to avoid allocation).
    pub fn mu_grad_batch(&self, beams: &[Beam], u: f64, v: f64, out: &mut Vec<MuGrad>) {
        out.clear();
        out.extend(beams.iter().map(|b| self.mu_grad(b, u, v)));
    }

    /// J = Σ ∇μ_i ∇μ_iᵀ / (σ²/2) at the true (u, v).
    pub fn fisher(&self, beams: &[Beam], u: f64, v: f64, noise_var: f64) -> Matrix2<f64> {
        let (mut juu, mut juv, mut jvv) = (0.0, 0.0, 0.0);
        for b in beams {
            let [gu, gv] = self.mu_grad(b, u, v).grad;
            juu += gu * gu;
            juv += gu * gv;
            jvv += gv * gv;
        }
        let s = 2.0 / noise_var;
        Matrix2::new(s * juu, s * juv, s * juv, s * jvv)
    }

    /// CRB = J⁻¹ for the beams `beams` measured once each at noise variance
    /// σ² = `noise_var` (= 1/SNR in linear units). Never panics.
    pub fn crb(&self, beams: &[Beam], u: f64, v: f64, noise_var: f64) -> Result<Crb, CrbError> {
        if !(noise_var.is_finite() && noise_var > 0.0) {
            return Err(CrbError::InvalidInput("noise variance must be finite and > 0"));
        }
        if !(u.is_finite() && v.is_finite() && self.uav_amp.is_finite()) {
            return Err(CrbError::InvalidInput("non-finite direction or UAV amplitude"));
        }
        crb_from_fisher_on(self.fisher(beams, u, v, noise_var), self.upa.resolves())
    }

    /// Per-axis CRB, with +∞ where (u, v) is not identifiable.
    pub fn crb_per_axis(&self, beams: &[Beam], u: f64, v: f64, noise_var: f64) -> [f64; 2] {
        self.crb(beams, u, v, noise_var).map(|c| c.per_axis()).unwrap_or([f64::INFINITY; 2])
    }

    /// The fully digital bound (one complex snapshot of all elements, unknown
    /// phase) at the same amplitude and noise: [CRB_u, CRB_v] with
    /// SNR_tot = NxNy |c|²/σ².
    pub fn digital_crb(&self, noise_var: f64) -> [f64; 2] {
        let snr_tot = self.upa.len() as f64 * self.uav_amp * self.uav_amp / noise_var;
        [digital_crb_axis(self.upa.nx, snr_tot), digital_crb_axis(self.upa.ny, snr_tot)]
    }
}

/// Closed-form single-tone CRB of one axis of a fully digital array with an
/// unknown phase: 6/(π² SNR_tot (N² − 1)), SNR_tot the total SNR over the
/// array (+∞ for N ≤ 1).
pub fn digital_crb_axis(n: usize, snr_tot: f64) -> f64 {
    let n2 = (n * n) as f64;
    6.0 / (PI * PI * snr_tot * (n2 - 1.0))
}
