//! Performance metrics (SPEC §6, paper §"Effect of Angular Estimation Errors on Beamforming performance").
//!
//! * G = |wᴴ a_g(u, v)|²/(NxNy) ∈ [0, 1]: normalised gain of the data beam
//!   against the truth; G_a = |a_uᴴ f|²/N_u on the UAV side.
//! * SE = log2(1 + SNR · NxNy · N_u · G · G_a), SNR = E_s/σ² per element.
//! * The paper's closed form p̂(δ) and the SE it predicts from the MAE.
//! * [`AngleErrors`]: per-axis angle-error statistics ([`ErrorStats`],
//!   defined with the percentile in [`crate::stats`]).
//!
//! # SNR mapping of the paper's (eq:se)
//! The paper writes SNR_o ≃ E_s p̂(δ)²/(σ_n² ‖w‖²), with p̂ the magnitude of
//! wᴴ H̄_e s for the effective channel H̄_e = √N_u a_g (UAV precoder aligned),
//! σ_n² the per-element noise variance and a unit-norm w (‖w‖ = 1). SPEC's SNR
//! is E_s/σ² per element, so SNR_o = SNR · p̂². Since p̂² = N_u · NxNy · Ĝ with
//! Ĝ = [D_Nx(δ_u) D_Ny(δ_v)/(NxNy)]², the predicted SE
//! log2(1 + SNR · p̂²) is exactly the simulated formula with G → Ĝ, G_a → 1,
//! so the two are directly comparable (the prediction assumes a perfectly
//! aligned UAV precoder, as the paper does).
//!
//! # Which δ
//! The paper uses one δ for both axes. [`se_from_mae`] takes the per-axis MAEs
//! and evaluates the product gain at an error of δ_u on u and δ_v on v; with
//! δ_u = δ_v = δ it is the paper's formula. It predicts from E|x − x̂| by
//! plugging the mean error into the gain (the paper's approximation
//! E[p̄] ≃ p̂(δ)), not by averaging the gain.
//!
//! # Outside the main lobe
//! The closed form is valid for |δ| ≤ 2/N. Beyond it the Dirichlet kernel
//! has side lobes that would make the "prediction" rise again with a larger
//! error; instead |δ| is clamped to the first null 2/N, where p̂ = 0 (the
//! beam has missed: predicted SE = 0). A NaN δ gives NaN. p̂ is even in δ.
use crate::array::{dirichlet_real, Beam, Upa};
use crate::channel::{db_to_linear, LosChannel};
/// The scalar accumulator lives with the rest of the statistics path.
pub use crate::stats::ErrorStats;

/// Normalised gain G = |wᴴ a_g(u, v)|²/(NxNy) of a data beam against the
/// true direction (u, v).
pub fn beam_gain(upa: &Upa, beam: &Beam, u: f64, v: f64) -> f64 {
    upa.normalised_gain(beam, u, v)
}

/// UAV-side gain G_a = |a_uᴴ(u_a) f|²/N_u with f = a_u(û_a)/√N_u.
pub fn uav_gain(nu: usize, u_a: f64, u_a_hat: f64) -> f64 {
    let (d, _) = dirichlet_real(nu, u_a_hat - u_a);
    d * d / (nu * nu) as f64
}

/// SE = log2(1 + SNR · NxNy · N_u · G · G_a) [bps/Hz], SNR in dB per element.
pub fn spectral_efficiency(snr_db: f64, nx: usize, ny: usize, nu: usize, g: f64, g_a: f64) -> f64 {
    let array_gain = (nx * ny * nu) as f64;
    (1.0 + db_to_linear(snr_db) * array_gain * g * g_a).log2()
}

/// G, G_a and SE of one data beam in one block.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DataBeamMetrics {
    pub gain: f64,
    pub uav_gain: f64,
    pub se: f64,
}

impl DataBeamMetrics {
    /// Evaluate the data beam `beam` (GS side) and the UAV precoder toward
    /// û_a against the true channel at `snr_db`.
    pub fn evaluate(channel: &LosChannel, beam: &Beam, u_a_hat: f64, snr_db: f64) -> Self {
        let gain = beam_gain(&channel.upa, beam, channel.u, channel.v);
        let uav_gain = channel.uav_gain(u_a_hat);
        let se = spectral_efficiency(snr_db, channel.upa.nx, channel.upa.ny, channel.nu, gain, uav_gain);
        DataBeamMetrics { gain, uav_gain, se }
    }
}

/// Whether |δ| ≤ 2/N, the main lobe where the paper's closed form holds.
pub fn in_main_lobe(delta: f64, n: usize) -> bool {
    delta.abs() <= 2.0 / n as f64
}

/// Main-lobe Dirichlet factor sin(πNδ/2)/(√N sin(πδ/2)), |δ| clamped to 2/N.
fn lobe_factor(delta: f64, n: usize) -> f64 {
    if delta.is_nan() {
        return f64::NAN;
    }
    let d = delta.abs();
    if d >= 2.0 / n as f64 {
        return 0.0; // at or past the first null (exactly 0, not rounding noise)
    }
    (dirichlet_real(n, d).0 / (n as f64).sqrt()).max(0.0)
}

/// The paper's p̂ generalised to per-axis errors:
/// √N_u · sin(πNxδ_u/2)/(√Nx sin(πδ_u/2)) · sin(πNyδ_v/2)/(√Ny sin(πδ_v/2)).
/// p̂(0, 0) = √(N_u Nx Ny). Clamped to 0 outside the main lobe (module doc).
pub fn p_hat_axes(delta_u: f64, delta_v: f64, nx: usize, ny: usize, nu: usize) -> f64 {
    (nu as f64).sqrt() * lobe_factor(delta_u, nx) * lobe_factor(delta_v, ny)
}

/// The paper's closed form p̂(δ): the same error δ on both axes.
pub fn p_hat(delta: f64, nx: usize, ny: usize, nu: usize) -> f64 {
    p_hat_axes(delta, delta, nx, ny, nu)
}

/// Normalised gain Ĝ = p̂²/(N_u NxNy) ∈ [0, 1] predicted for per-axis errors.
pub fn predicted_gain(delta_u: f64, delta_v: f64, nx: usize, ny: usize) -> f64 {
    let p = p_hat_axes(delta_u, delta_v, nx, ny, 1);
    p * p / (nx * ny) as f64
}

/// SE predicted from the per-axis MAEs (paper (eq:se)):
/// log2(1 + SNR · p̂(δ_u, δ_v)²) = log2(1 + SNR · NxNy · N_u · Ĝ), which is
/// [`spectral_efficiency`] with G = Ĝ and G_a = 1.
pub fn se_from_mae(mae_u: f64, mae_v: f64, snr_db: f64, nx: usize, ny: usize, nu: usize) -> f64 {
    let p = p_hat_axes(mae_u, mae_v, nx, ny, nu);
    (1.0 + db_to_linear(snr_db) * p * p).log2()
}

/// Per-axis angle-error statistics: e_u = û − u, e_v = v̂ − v (spatial
/// frequencies, not wrapped).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct AngleErrors {
    pub u: ErrorStats,
    pub v: ErrorStats,
}

impl AngleErrors {
    pub fn new() -> Self {
        AngleErrors { u: ErrorStats::new(), v: ErrorStats::new() }
    }

    /// Record one estimate against the truth.
    pub fn push(&mut self, u_true: f64, v_true: f64, u_hat: f64, v_hat: f64) {
        self.u.push(u_hat - u_true);
        self.v.push(v_hat - v_true);
    }

    pub fn merge(&mut self, other: &AngleErrors) {
        self.u.merge(&other.u);
        self.v.merge(&other.v);
    }

    /// SE predicted from these MAEs ([`se_from_mae`]).
    pub fn predicted_se(&self, snr_db: f64, nx: usize, ny: usize, nu: usize) -> f64 {
        se_from_mae(self.u.mae(), self.v.mae(), snr_db, nx, ny, nu)
    }
}
