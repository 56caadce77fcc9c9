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
    // One element (or none): the sum is 1 (0) whatever d, even ±∞, where
    // the closed form below is NaN — a 1-element axis has a flat pattern.
    if n <= 1 {
        return Complex64::new(n as f64, 0.0);
    }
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

/// Index of an axis beam (bitwise, with its bits) in a list of distinct ones,
/// appending it if new — how the per-axis fast paths (pilot synthesis, the ML
/// pattern fit) share one 1-D factor among the beams of a grid. A linear scan
/// from the most recent value: D_s has only 17 distinct values per axis,
/// repeated in runs (u) or cycles (v).
pub(crate) fn distinct_index(list: &mut Vec<AxisBeam>, x: AxisBeam) -> u32 {
    match list.iter().rposition(|p| p.psi.to_bits() == x.psi.to_bits() && p.bits == x.bits) {
        Some(i) => i as u32,
        None => {
            list.push(x);
            (list.len() - 1) as u32
        }
    }
}

/// The progressive phase of element k of a ULA beam toward ψ, rounded to a
/// multiple of 2π/2^l when `bits` says so: φ_k = −πkψ (or its rounding).
#[inline]
fn axis_phase(k: usize, psi: f64, bits: Option<u8>) -> f64 {
    let p = -PI * k as f64 * psi;
    match bits {
        None => p,
        Some(b) => {
            let step = 2.0 * PI / 2f64.powi(b as i32);
            (p / step).round() * step
        }
    }
}

/// One axis of a separable beam: its steering cosine ψ and, when its element
/// phases are rounded off the exact ones, the shifter bits (`None`: exact, or
/// quantised on the lattice, which is lossless).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisBeam {
    pub psi: f64,
    pub bits: Option<u8>,
}

impl AxisBeam {
    /// The conjugated unit-norm weights e^{−jφ_k}/√n of this axis: the 1-D
    /// coupling at u is Σ_k q_k e^{−jπku}.
    pub fn conj_weights(&self, n: usize) -> Vec<Complex64> {
        let s = 1.0 / (n as f64).sqrt();
        (0..n).map(|k| Complex64::from_polar(s, -axis_phase(k, self.psi, self.bits))).collect()
    }

    /// The 1-D coupling of this axis's unit-norm weights with the response at
    /// u: the Dirichlet closed form when exact, else the element sum.
    pub fn coupling(&self, n: usize, u: f64) -> Complex64 {
        match self.bits {
            None => ula_coupling(n, self.psi, u),
            Some(_) => {
                let step = Complex64::from_polar(1.0, -PI * u);
                let mut z = Complex64::new(1.0, 0.0);
                let mut c = Complex64::new(0.0, 0.0);
                for q in self.conj_weights(n) {
                    c += q * z;
                    z *= step;
                }
                c
            }
        }
    }

    /// The 1-D coupling at u and its derivative with respect to u.
    pub fn coupling_and_deriv(&self, n: usize, u: f64) -> (Complex64, Complex64) {
        match self.bits {
            None => {
                let s = 1.0 / (n as f64).sqrt();
                (ula_coupling(n, self.psi, u), dirichlet_sum_deriv(n, u - self.psi) * s)
            }
            Some(_) => {
                let step = Complex64::from_polar(1.0, -PI * u);
                let mut z = Complex64::new(1.0, 0.0);
                let (mut c, mut d) = (Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0));
                for (k, q) in self.conj_weights(n).into_iter().enumerate() {
                    let t = q * z;
                    c += t;
                    d += t * Complex64::new(0.0, -PI * k as f64);
                    z *= step;
                }
                (c, d)
            }
        }
    }

    /// The direction this axis beam's power pattern peaks at (its effective
    /// pointing): ψ itself when exact; for rounded phases, the maximiser of
    /// |c(u)| near ψ by Newton steps on the derivative (the main lobe is
    /// concave there). `n` elements.
    pub fn peak(&self, n: usize) -> f64 {
        let Some(_) = self.bits else { return self.psi };
        let q = self.conj_weights(n);
        // f(u) = |c(u)|², f′ = 2 Re(c̄ c′), f″ = 2 (|c′|² + Re(c̄ c″)).
        let mut u = self.psi;
        for _ in 0..8 {
            let step = Complex64::from_polar(1.0, -PI * u);
            let mut z = Complex64::new(1.0, 0.0);
            let (mut c, mut c1, mut c2) = (Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0), Complex64::new(0.0, 0.0));
            for (k, qk) in q.iter().enumerate() {
                let t = qk * z;
                let a = -PI * k as f64;
                c += t;
                c1 += t * Complex64::new(0.0, a);
                c2 += t * (-a * a);
                z *= step;
            }
            let f1 = 2.0 * (c.conj() * c1).re;
            let f2 = 2.0 * (c1.norm_sqr() + (c.conj() * c2).re);
            // Not concave here (or NaN): no Newton step to take.
            if f2.is_nan() || f2 >= 0.0 {
                break;
            }
            let du = (-f1 / f2).clamp(-0.5 / n as f64, 0.5 / n as f64);
            u += du;
            if du.abs() < 1e-12 {
                break;
            }
        }
        u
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

/// How a beam's element phases are realised.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Phases {
    /// Exact phases (hybrid / digital baseband).
    Exact,
    /// l-bit analog phase shifters, every element's phase rounded to the
    /// nearest of the 2^l codes (the data beam: the best per-element rounding).
    Rounded(u8),
    /// l-bit analog phase shifters set to the sum of the two axes' rounded
    /// progressive phases: w = w_x ⊗ w_y with w_x, w_y rounded ULA beams
    /// (codes add mod 2^l, so it is realisable by the same shifters). The
    /// pilot codebook's beams: they factorise, so measuring and modelling a
    /// grid of them costs per-axis work, and each axis has a well-defined
    /// effective pointing ([`AxisBeam::peak`]). On the lattice it equals
    /// [`Phases::Rounded`] (both lossless).
    PerAxis(u8),
}

/// A beam the front end can form: a steering direction and how its element
/// phases are realised.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Beam {
    pub u: f64,
    pub v: f64,
    pub phases: Phases,
}

impl Beam {
    /// Its two axis beams if the weights are a product of two ULA weight
    /// vectors (exact beams, per-axis quantised beams, and rounded beams on
    /// the lattice, whose rounded phases are exact), so its coupling is the
    /// product of two 1-D couplings ([`Upa::coupling`] and the per-axis fast
    /// paths rely on this). `None` for a rounded beam off the lattice.
    pub fn axes(&self) -> Option<[AxisBeam; 2]> {
        let exact = |psi| AxisBeam { psi, bits: None };
        match self.phases {
            Phases::Exact => Some([exact(self.u), exact(self.v)]),
            Phases::Rounded(bits) => {
                let l = Lattice::new(bits);
                (l.is_on_lattice(self.u) && l.is_on_lattice(self.v)).then(|| [exact(self.u), exact(self.v)])
            }
            Phases::PerAxis(bits) => {
                let l = Lattice::new(bits);
                let axis = |psi| AxisBeam { psi, bits: (!l.is_on_lattice(psi)).then_some(bits) };
                Some([axis(self.u), axis(self.v)])
            }
        }
    }

    /// Whether the beam factorises per axis ([`Beam::axes`]).
    pub fn separable(&self) -> bool {
        self.axes().is_some()
    }

    /// Whether both axes are exact steering vectors (then each 1-D factor is
    /// a closed-form Dirichlet sum).
    pub fn dirichlet(&self) -> bool {
        matches!(self.axes(), Some([a, b]) if a.bits.is_none() && b.bits.is_none())
    }

    /// The shifter resolution, if the beam is quantised.
    pub fn bits(&self) -> Option<u8> {
        match self.phases {
            Phases::Exact => None,
            Phases::Rounded(b) | Phases::PerAxis(b) => Some(b),
        }
    }

    pub fn exact(u: f64, v: f64) -> Self {
        Beam { u, v, phases: Phases::Exact }
    }
    /// Every element's phase rounded ([`Phases::Rounded`]).
    pub fn quantised(u: f64, v: f64, bits: u8) -> Self {
        Beam { u, v, phases: Phases::Rounded(bits) }
    }
    /// Per-axis rounded phases ([`Phases::PerAxis`]).
    pub fn per_axis(u: f64, v: f64, bits: u8) -> Self {
        Beam { u, v, phases: Phases::PerAxis(bits) }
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

    /// Whether the array resolves direction along each axis (u, v): an axis
    /// of one element has a flat pattern — its gain does not depend on that
    /// direction cosine, so no pilot can say anything about it (a ULA).
    pub fn resolves(&self) -> [bool; 2] {
        [self.nx >= 2, self.ny >= 2]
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
        match beam.phases {
            Phases::Exact => self
                .steering_phases(beam.u, beam.v)
                .into_iter()
                .map(|p| Complex64::from_polar(s, p))
                .collect(),
            Phases::PerAxis(bits) => {
                let mut out = Vec::with_capacity(self.len());
                for ix in 0..self.nx {
                    let px = axis_phase(ix, beam.u, Some(bits));
                    for iy in 0..self.ny {
                        out.push(Complex64::from_polar(s, px + axis_phase(iy, beam.v, Some(bits))));
                    }
                }
                out
            }
            Phases::Rounded(bits) => {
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
    /// Fast path: a beam that factorises ([`Beam::axes`]) is the product of
    /// two 1-D couplings (Dirichlet sums when exact). Otherwise the element
    /// sum is used.
    pub fn coupling(&self, beam: &Beam, u: f64, v: f64) -> Complex64 {
        match beam.axes() {
            Some([ax, ay]) => ax.coupling(self.nx, u) * ay.coupling(self.ny, v),
            None => self.coupling_reference(beam, u, v),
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

/// The candidate set D_s: a full (2m_u+1) × (2m_v+1) grid of pilot beams
/// centred on the grid point nearest the predicted direction (SPEC §5).
///
/// The grid is defined by the beam pattern, not by the phase lattice: its
/// spacing is a fraction of the main-lobe half-width 2/N (peak to first
/// null), so every array gets the same number of points across its lobe and
/// the pilot count does not grow with the shifter resolution. The pilot beams
/// are realised by the l-bit shifters per axis ([`Phases::PerAxis`]): a
/// grid point off the l-bit lattice is a slightly distorted beam, whose
/// effective pointing [`CandidateSet::effective_axes`] gives. With 8 points
/// per 2/N on 8×8 at l = 6 the grid is the paper's lattice (17 × 17 = 289).
#[derive(Debug, Clone, PartialEq)]
pub struct CandidateSet {
    /// Grid abscissae along u (ascending).
    pub us: Vec<f64>,
    /// Grid abscissae along v (ascending).
    pub vs: Vec<f64>,
    /// Grid spacing per axis.
    pub step: [f64; 2],
    /// Shifter bits the pilot beams are realised with.
    pub bits: u8,
}

impl CandidateSet {
    /// A grid with `half_points` points either side of the grid point
    /// (multiple of `step`) nearest `centre`, per axis.
    pub fn grid(centre: [f64; 2], step: [f64; 2], half_points: [usize; 2], bits: u8) -> Self {
        let axis = |c: f64, s: f64, m: usize| {
            let c0 = (c / s).round() * s;
            let m = m as i64;
            (-m..=m).map(|i| c0 + i as f64 * s).collect::<Vec<_>>()
        };
        CandidateSet { us: axis(centre[0], step[0], half_points[0]), vs: axis(centre[1], step[1], half_points[1]), step, bits }
    }

    /// [`CandidateSet::grid`] on `upa`: an axis the array does not resolve
    /// ([`Upa::resolves`]) gets the one abscissa `centre` itself (not snapped
    /// to the grid), since its pattern is flat and a pilot along it buys
    /// nothing; the other axes are as [`CandidateSet::grid`] makes them.
    pub fn grid_on(upa: &Upa, centre: [f64; 2], step: [f64; 2], half_points: [usize; 2], bits: u8) -> Self {
        let mut cs = Self::grid(centre, step, half_points, bits);
        let [ru, rv] = upa.resolves();
        if !ru {
            cs.us = vec![centre[0]];
        }
        if !rv {
            cs.vs = vec![centre[1]];
        }
        cs
    }

    /// The paper's D_s: the l-bit lattice (step 2/2^l) over B_s = 2/N on
    /// each axis (one point, the prediction, on an axis of one element).
    pub fn paper(upa: &Upa, u_pred: f64, v_pred: f64, bits: u8) -> Self {
        let l = Lattice::new(bits);
        let m = |n: usize| (2.0 / n as f64 / l.step).round() as usize;
        Self::grid_on(upa, [u_pred, v_pred], [l.step, l.step], [m(upa.nx), m(upa.ny)], bits)
    }

    /// Where each grid abscissa's realised axis beam actually peaks
    /// ([`AxisBeam::peak`]; the abscissa itself where the grid lies on the
    /// lattice): the inputs an estimator of the pattern should use.
    pub fn effective_axes(&self, upa: &Upa) -> (Vec<f64>, Vec<f64>) {
        let eff = |xs: &[f64], n: usize| xs.iter().map(|&psi| self.axis_beam(psi).peak(n)).collect::<Vec<_>>();
        (eff(&self.us, upa.nx), eff(&self.vs, upa.ny))
    }

    /// The realised axis beam of grid abscissa ψ (as [`Beam::axes`] forms it).
    fn axis_beam(&self, psi: f64) -> AxisBeam {
        AxisBeam { psi, bits: (!Lattice::new(self.bits).is_on_lattice(psi)).then_some(self.bits) }
    }

    /// Where grid beam i (u-major) actually points ([`Self::effective_axes`]).
    pub fn effective_point(&self, upa: &Upa, i: usize) -> [f64; 2] {
        let [u, v] = self.point(i);
        [self.axis_beam(u).peak(upa.nx), self.axis_beam(v).peak(upa.ny)]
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

    /// The pilot beams of D_s, realised per axis by the `bits`-bit shifters.
    pub fn beams(&self) -> Vec<Beam> {
        self.points().map(|[u, v]| Beam::per_axis(u, v, self.bits)).collect()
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
        let l = Lattice::new(6);
        assert!(cs.us.iter().all(|&u| l.is_on_lattice(u)));
        // centred on the nearest lattice point
        assert!((cs.us[8] - l.snap(0.137)).abs() < 1e-15);
    }
}
