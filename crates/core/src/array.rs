//! Antenna arrays: ULA/UPA responses, unit-norm beams, phase quantisation, the realisable beam lattice and the candidate set D_s (SPEC §1, §5).
//!
//! Conventions (SPEC §1): a_x(u)[n] = exp(−jπ n u), n = 0…N−1;
//! a_g(u, v) = a_x(u) ⊗ a_y(v), so element (ix, iy) has flat index ix·Ny + iy.
//! A beam toward (ψu, ψv) is w = a_g(ψu, ψv)/√(NxNy), and the measured
//! coupling is wᴴ a_g(u, v).
//!
//! Every separable beam has a closed-form fast path (the product of two 1-D
//! Dirichlet sums); the element-by-element sums are kept as slow reference
//! paths so tests can check one against the other.
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Response of an N-element λ/2 ULA: a[n] = exp(−jπ n u).
pub fn ula_response(n: usize, u: f64) -> Vec<Complex64> {
    (0..n).map(|k| Complex64::from_polar(1.0, -PI * k as f64 * u)).collect()
}

/// Unit-norm ULA beam toward ψ: a(ψ)/√N.
pub fn ula_beam(n: usize, psi: f64) -> Vec<Complex64> {
    let s = 1.0 / (n as f64).sqrt();
    ula_response(n, psi).into_iter().map(|c| c * s).collect()
}

/// Σ_{k<n} exp(−jπ k d) in closed form: a Dirichlet kernel times a phase.
///
/// = exp(−jπ (n−1) d / 2) · sin(π n d / 2) / sin(π d / 2), with the removable
/// singularity at d ∈ 2ℤ handled (value n·(±1)^{…} from the limit).
pub fn dirichlet_sum(n: usize, d: f64) -> Complex64 {
    let nf = n as f64;
    let half = 0.5 * PI * d;
    let den = half.sin();
    let amp = if den.abs() < 1e-9 {
        // sin(n x)/sin(x) → n·cos(n x)/cos(x) as x → mπ.
        nf * (nf * half).cos() / half.cos()
    } else {
        (nf * half).sin() / den
    };
    Complex64::from_polar(1.0, -half * (nf - 1.0)) * amp
}

/// Derivative of [`dirichlet_sum`] with respect to d: Σ (−jπ k) exp(−jπ k d).
pub fn dirichlet_sum_deriv(n: usize, d: f64) -> Complex64 {
    // The sum is short (N ≤ 64 in practice) and this is off the hot path;
    // summing directly avoids a second singular closed form.
    (0..n)
        .map(|k| {
            let kf = k as f64;
            Complex64::new(0.0, -PI * kf) * Complex64::from_polar(1.0, -PI * kf * d)
        })
        .sum()
}

/// The real (signed) Dirichlet amplitude and its derivative:
/// D(d) = Σ_{k<n} cos(π (k − c) d) with c = (n−1)/2, so that
/// [`dirichlet_sum`]`(n, d) = exp(−jπ (n−1) d / 2) · D(d)` and
/// D(d) = sin(π n d/2)/sin(π d/2) away from d ∈ 2ℤ.
///
/// Returns (D(d), D′(d)). Evaluated by a rotation recurrence (two sin/cos
/// pairs and n complex products), so it is exact up to rounding everywhere,
/// including the removable singularities where the closed form cancels.
/// The phase factor has a constant rate −π(n−1)/2 in d, which is what makes
/// the magnitude-only Fisher information of steering beams separable.
pub fn dirichlet_real(n: usize, d: f64) -> (f64, f64) {
    let c = 0.5 * (n as f64 - 1.0);
    // z_k = exp(−jπ (k − c) d), z_0 = exp(jπ c d), z_{k+1} = z_k · exp(−jπ d).
    let mut z = Complex64::from_polar(1.0, PI * c * d);
    let step = Complex64::from_polar(1.0, -PI * d);
    let (mut amp, mut deriv) = (0.0, 0.0);
    for k in 0..n {
        let m = PI * (k as f64 - c);
        amp += z.re;
        // d/dd cos(m d) = −m sin(m d) = m · Im z_k.
        deriv += m * z.im;
        z *= step;
    }
    (amp, deriv)
}

/// Coupling of a unit-norm ULA beam toward ψ with the response at u:
/// a(ψ)ᴴ a(u)/√N = Σ exp(−jπ k (u−ψ))/√N.
pub fn ula_coupling(n: usize, psi: f64, u: f64) -> Complex64 {
    dirichlet_sum(n, u - psi) / (n as f64).sqrt()
}

/// Index of `x` (bitwise) in a list of distinct steering values, appending it
/// if new — how the per-axis fast paths (pilot synthesis, the ML pattern fit)
/// share one 1-D factor among the beams of a grid. A linear scan from the most
/// recent value: D_s has only 17 distinct values per axis, repeated in runs (u)
/// or cycles (v).
pub(crate) fn distinct_index(list: &mut Vec<f64>, x: f64) -> u32 {
    match list.iter().rposition(|p| p.to_bits() == x.to_bits()) {
        Some(i) => i as u32,
        None => {
            list.push(x);
            (list.len() - 1) as u32
        }
    }
}

/// Uniform planar array of Nx × Ny elements at λ/2 in its own xy-plane.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Upa {
    pub nx: usize,
    pub ny: usize,
}

impl Default for Upa {
    fn default() -> Self {
        Upa { nx: 8, ny: 8 }
    }
}

/// A beam the front end can form: a steering direction, realised either
/// exactly (hybrid / digital baseband) or with l-bit analog phase shifters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Beam {
    pub u: f64,
    pub v: f64,
    /// `Some(l)`: every element phase rounded to a multiple of 2π/2^l.
    pub bits: Option<u8>,
}

impl Beam {
    /// Whether the beam's weights are a product of two ULA weight vectors
    /// (exact beams, and quantised beams on the lattice, whose rounded phases
    /// are exact), so its coupling is the product of two 1-D Dirichlet sums
    /// ([`Upa::coupling`] and the per-axis fast paths rely on this).
    pub fn separable(&self) -> bool {
        match self.bits {
            None => true,
            Some(bits) => {
                let l = Lattice::new(bits);
                l.is_on_lattice(self.u) && l.is_on_lattice(self.v)
            }
        }
    }

    pub fn exact(u: f64, v: f64) -> Self {
        Beam { u, v, bits: None }
    }
    pub fn quantised(u: f64, v: f64, bits: u8) -> Self {
        Beam { u, v, bits: Some(bits) }
    }
}

impl Upa {
    pub fn new(nx: usize, ny: usize) -> Self {
        Upa { nx, ny }
    }

    /// Number of elements.
    pub fn len(&self) -> usize {
        self.nx * self.ny
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// a_g(u, v) = a_x(u) ⊗ a_y(v).
    pub fn response(&self, u: f64, v: f64) -> Vec<Complex64> {
        let ax = ula_response(self.nx, u);
        let ay = ula_response(self.ny, v);
        kron(&ax, &ay)
    }

    /// Element phases (radians) of the unit-norm beam toward (ψu, ψv):
    /// w[ix·Ny+iy] = exp(j·phase)/√N with phase = −π(ix ψu + iy ψv).
    pub fn steering_phases(&self, psi_u: f64, psi_v: f64) -> Vec<f64> {
        let mut out = Vec::with_capacity(self.len());
        for ix in 0..self.nx {
            for iy in 0..self.ny {
                out.push(-PI * (ix as f64 * psi_u + iy as f64 * psi_v));
            }
        }
        out
    }

    /// The l-bit phase code (0 … 2^l − 1) of every element for a beam:
    /// the integer c with phase ≡ c·2π/2^l (mod 2π), rounded to nearest.
    ///
    /// # Panics
    /// If `bits > 32` (the codes would not fit a `u32`).
    pub fn phase_codes(&self, psi_u: f64, psi_v: f64, bits: u8) -> Vec<u32> {
        assert!(bits <= 32, "phase codes of {bits}-bit shifters do not fit u32");
        let levels = 1u64 << bits;
        let step = 2.0 * PI / levels as f64;
        self.steering_phases(psi_u, psi_v)
            .into_iter()
            .map(|p| ((p / step).round() as i64).rem_euclid(levels as i64) as u32)
            .collect()
    }

    /// Weight vector of a beam (unit norm), quantised if the beam says so.
    pub fn weights(&self, beam: &Beam) -> Vec<Complex64> {
        let s = 1.0 / (self.len() as f64).sqrt();
        match beam.bits {
            None => self
                .steering_phases(beam.u, beam.v)
                .into_iter()
                .map(|p| Complex64::from_polar(s, p))
                .collect(),
            Some(bits) => {
                // Round each phase to the nearest multiple of 2π/2^l. (Not via
                // `phase_codes`: its u32 codes truncate for l > 32.)
                let step = 2.0 * PI / 2f64.powi(bits as i32);
                self.steering_phases(beam.u, beam.v)
                    .into_iter()
                    .map(|p| Complex64::from_polar(s, (p / step).round() * step))
                    .collect()
            }
        }
    }

    /// Coupling wᴴ a_g(u, v) of a beam with the response toward (u, v).
    ///
    /// Fast path: an exact beam, or a quantised one whose direction lies on
    /// the l-bit lattice (quantisation is then lossless), factorises into
    /// two 1-D Dirichlet sums. Otherwise the element sum is used.
    pub fn coupling(&self, beam: &Beam, u: f64, v: f64) -> Complex64 {
        if beam.separable() {
            ula_coupling(self.nx, beam.u, u) * ula_coupling(self.ny, beam.v, v)
        } else {
            self.coupling_reference(beam, u, v)
        }
    }

    /// Slow, obviously correct wᴴ a_g by summing over elements.
    pub fn coupling_reference(&self, beam: &Beam, u: f64, v: f64) -> Complex64 {
        let w = self.weights(beam);
        let a = self.response(u, v);
        w.iter().zip(&a).map(|(wi, ai)| wi.conj() * ai).sum()
    }

    /// Gradient of the coupling with respect to the true (u, v):
    /// (wᴴ ∂a_g/∂u, wᴴ ∂a_g/∂v). Used by the Cramér–Rao bound and the
    /// maximum-likelihood refinement.
    pub fn coupling_grad(&self, beam: &Beam, u: f64, v: f64) -> (Complex64, [Complex64; 2]) {
        let w = self.weights(beam);
        let mut g = Complex64::new(0.0, 0.0);
        let mut du = Complex64::new(0.0, 0.0);
        let mut dv = Complex64::new(0.0, 0.0);
        for ix in 0..self.nx {
            for iy in 0..self.ny {
                let i = ix * self.ny + iy;
                let a = Complex64::from_polar(1.0, -PI * (ix as f64 * u + iy as f64 * v));
                let t = w[i].conj() * a;
                g += t;
                du += t * Complex64::new(0.0, -PI * ix as f64);
                dv += t * Complex64::new(0.0, -PI * iy as f64);
            }
        }
        (g, [du, dv])
    }

    /// Normalised beamforming gain |wᴴ a_g(u, v)|² / (NxNy) ∈ [0, 1] (SPEC §6).
    pub fn normalised_gain(&self, beam: &Beam, u: f64, v: f64) -> f64 {
        self.coupling(beam, u, v).norm_sqr() / self.len() as f64
    }
}

/// Kronecker product of two vectors (x-major).
pub fn kron(a: &[Complex64], b: &[Complex64]) -> Vec<Complex64> {
    let mut out = Vec::with_capacity(a.len() * b.len());
    for x in a {
        for y in b {
            out.push(x * y);
        }
    }
    out
}

/// The realisable spatial lattice of l-bit phase shifters: step Δ = 2/2^l,
/// so that the progressive phase π n Δ is a multiple of 2π/2^l (SPEC §1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lattice {
    pub bits: u8,
    pub step: f64,
}

impl Lattice {
    pub fn new(bits: u8) -> Self {
        // powi, not a shift: exact, and no overflow for l ≥ 64.
        Lattice { bits, step: 2.0 / 2f64.powi(bits as i32) }
    }

    /// Nearest lattice point.
    pub fn snap(&self, x: f64) -> f64 {
        (x / self.step).round() * self.step
    }

    pub fn is_on_lattice(&self, x: f64) -> bool {
        let r = x / self.step;
        (r - r.round()).abs() < 1e-9
    }
}

/// The candidate set D_s: a full (2m+1) × (2m+1) lattice grid centred on the
/// lattice point nearest the predicted direction (SPEC §5). With B_s = 2/N and
/// Δ = 2/2^l, m = round(B_s/Δ) (8 for N = 8, l = 6: 17 × 17 = 289 beams).
#[derive(Debug, Clone, PartialEq)]
pub struct CandidateSet {
    /// Grid abscissae along u (ascending).
    pub us: Vec<f64>,
    /// Grid abscissae along v (ascending).
    pub vs: Vec<f64>,
    pub lattice: Lattice,
}

impl CandidateSet {
    /// D_s around the prediction (ũ, ṽ) with half-width `half_width` (B_s).
    pub fn around(u_pred: f64, v_pred: f64, half_width_u: f64, half_width_v: f64, lattice: Lattice) -> Self {
        let axis = |c: f64, hw: f64| {
            let c0 = lattice.snap(c);
            let m = (hw / lattice.step).round() as i64;
            (-m..=m).map(|i| c0 + i as f64 * lattice.step).collect::<Vec<_>>()
        };
        CandidateSet { us: axis(u_pred, half_width_u), vs: axis(v_pred, half_width_v), lattice }
    }

    /// The paper's default: B_s = 2/N on each axis.
    pub fn paper(upa: &Upa, u_pred: f64, v_pred: f64, bits: u8) -> Self {
        Self::around(u_pred, v_pred, 2.0 / upa.nx as f64, 2.0 / upa.ny as f64, Lattice::new(bits))
    }

    /// G_s = |D_s|.
    pub fn len(&self) -> usize {
        self.us.len() * self.vs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Point i (u-major: i = iu·|vs| + iv, matching the GP lattice layout).
    pub fn point(&self, i: usize) -> [f64; 2] {
        [self.us[i / self.vs.len()], self.vs[i % self.vs.len()]]
    }

    pub fn points(&self) -> impl Iterator<Item = [f64; 2]> + '_ {
        self.us.iter().flat_map(move |&u| self.vs.iter().map(move |&v| [u, v]))
    }

    /// The beams of D_s, realisable by `bits`-bit phase shifters.
    pub fn beams(&self) -> Vec<Beam> {
        self.points().map(|[u, v]| Beam::quantised(u, v, self.lattice.bits)).collect()
    }

    /// Whether (u, v) lies inside the span of the grid (SPEC §5: the ascent
    /// iterate must stay inside it).
    pub fn contains(&self, u: f64, v: f64) -> bool {
        let (u0, u1) = (self.us[0], self.us[self.us.len() - 1]);
        let (v0, v1) = (self.vs[0], self.vs[self.vs.len() - 1]);
        (u0..=u1).contains(&u) && (v0..=v1).contains(&v)
    }

    /// Clamp a point into the span.
    pub fn clamp(&self, u: f64, v: f64) -> [f64; 2] {
        [
            u.clamp(self.us[0], self.us[self.us.len() - 1]),
            v.clamp(self.vs[0], self.vs[self.vs.len() - 1]),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dirichlet_matches_direct_sum() {
        for n in [1usize, 2, 7, 8, 16] {
            for &d in &[0.0, 1e-12, 0.013, -0.25, 0.5, 1.0, 2.0, -2.0, 3.7, 4.0] {
                let direct: Complex64 = (0..n).map(|k| Complex64::from_polar(1.0, -PI * k as f64 * d)).sum();
                let c = dirichlet_sum(n, d);
                assert!((c - direct).norm() < 1e-9, "n={n} d={d}: {c} vs {direct}");
            }
        }
    }

    #[test]
    fn dirichlet_real_matches_complex_sum() {
        for n in [1usize, 2, 7, 8, 16] {
            for &d in &[0.0, 1e-12, 0.013, -0.25, 0.5, 1.0, 2.0, -2.0, 3.7, 4.0] {
                let (a, da) = dirichlet_real(n, d);
                let phase = Complex64::from_polar(1.0, -0.5 * PI * (n as f64 - 1.0) * d);
                assert!((phase * a - dirichlet_sum(n, d)).norm() < 1e-9, "n={n} d={d}");
                let h = 1e-6;
                let fd = (dirichlet_real(n, d + h).0 - dirichlet_real(n, d - h).0) / (2.0 * h);
                assert!((fd - da).abs() < 1e-6 * (1.0 + da.abs()), "n={n} d={d}: {fd} vs {da}");
            }
        }
    }

    #[test]
    fn candidate_set_paper_size() {
        let upa = Upa::default();
        let cs = CandidateSet::paper(&upa, 0.137, -0.201, 6);
        assert_eq!(cs.len(), 289);
        assert!(cs.us.iter().all(|&u| cs.lattice.is_on_lattice(u)));
        // centred on the nearest lattice point
        assert!((cs.us[8] - cs.lattice.snap(0.137)).abs() < 1e-15);
    }
}
