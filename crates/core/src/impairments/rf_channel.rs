//! One block's impaired channel ([`RfChannel`]: the physical response h, the UAV coupling, the achieved gain and SE) and its pilots ([`ImpairedBlock`]).
//!
//! # What a beam achieves
//! - The received amplitude of a data beam w is wᴴh · a_uᴴf (the UAV side
//!   as in the ideal model), so SE = log2(1 + SNR·N_u·|wᴴh|²·G_a) from the
//!   power actually received: a blockage, a dead element or a fade costs
//!   SE honestly. With h = a_g it is the ideal SE.
//! - The achieved gain G = |wᴴh|²/P, P = max |w'ᴴh|² over steering beams w'
//!   near the true LoS ([`super::peak`]): what the beam collects relative to
//!   what a perfect pointer could have collected from this very channel, so
//!   a blockage or a dead element is not blamed on the pointing. P is the
//!   LoS lobe's peak, not a global maximum (pointing at the ground image is
//!   not the tracker's task); a beam that beats it — one aimed at a
//!   stronger image while the LoS is blocked — reports G = 1. G ∈ [0, 1].
//!
//! # Cost
//! Pilots of separable beams (w = w_x ⊗ w_y) use wᴴh = Σ_ix q_x[ix]·t[ix],
//! t = the projection of h on the v-axis weights q_y: one O(NxNy)
//! projection per distinct v-axis beam of the batch and O(Nx) per beam,
//! with the weights built once per distinct axis beam and no allocation
//! per beam (a grid of 17 × 17 beams: 17 projections).
use super::peak::peak_steering;
use crate::array::{distinct_index, AxisBeam, Beam, Upa};
use crate::frontend::geometry::LinkGeometry;
use crate::channel::db_to_linear;
use crate::metrics::spectral_efficiency;
use num_complex::Complex64;
use rand::{Rng, RngExt};
use std::f64::consts::PI;
use rand_distr::{Distribution, StandardNormal};
use std::cell::OnceCell;

/// The impaired channel of one block (module docs).
#[derive(Debug, Clone)]
pub struct RfChannel {
    pub upa: Upa,
    pub nu: usize,
    /// The true geometry: (u, v) in the physical array frame.
    pub geometry: LinkGeometry,
    /// The physical response h (flat ix·Ny + iy).
    pub h: Vec<Complex64>,
    /// a_uᴴ f of the UAV precoder toward û_a.
    pub uav_coupling: Complex64,
    /// Whether the LoS is blocked in this block.
    pub blocked: bool,
    peak: OnceCell<f64>,
}

impl RfChannel {
    pub fn new(upa: Upa, nu: usize, geometry: LinkGeometry, h: Vec<Complex64>, uav_coupling: Complex64, blocked: bool) -> Self {
        RfChannel { upa, nu, geometry, h, uav_coupling, blocked, peak: OnceCell::new() }
    }

    /// wᴴh for any beam (the element sum of its weights when it does not
    /// factorise).
    pub fn coupling(&self, beam: &Beam) -> Complex64 {
        match beam.axes() {
            Some([ax, ay]) => {
                let qx = ax.conj_weights(self.upa.nx);
                let qy = ay.conj_weights(self.upa.ny);
                self.h.chunks_exact(self.upa.ny).zip(&qx).map(|(row, x)| x * row.iter().zip(&qy).map(|(h, y)| h * y).sum::<Complex64>()).sum()
            }
            None => self.coupling_weights(&self.upa.weights(beam)),
        }
    }

    /// wᴴh for explicit unit-norm weights w (element order ix·Ny + iy).
    pub fn coupling_weights(&self, w: &[Complex64]) -> Complex64 {
        w.iter().zip(&self.h).map(|(w, h)| w.conj() * h).sum()
    }

    /// P: the best steering beam's |w'ᴴh|² near the true LoS (computed once).
    pub fn peak_power(&self) -> f64 {
        *self.peak.get_or_init(|| peak_steering(&self.upa, &self.h, self.geometry.u, self.geometry.v).2)
    }

    /// G_a = |a_uᴴf|²/N_u.
    pub fn uav_gain(&self) -> f64 {
        self.uav_coupling.norm_sqr() / self.nu as f64
    }

    /// Achieved gain G and SE of a beam whose coupling wᴴh is `c` (module docs).
    pub fn evaluate_coupling(&self, c: Complex64, snr_db: f64) -> (f64, f64) {
        let power = c.norm_sqr();
        let peak = self.peak_power();
        let g = if peak > 0.0 { (power / peak).min(1.0) } else { 0.0 };
        let n = self.upa.len() as f64;
        // spectral_efficiency multiplies by NxNy·G; pass |wᴴh|²/(NxNy).
        (g, spectral_efficiency(snr_db, self.upa.nx, self.upa.ny, self.nu, power / n, self.uav_gain()))
    }

    /// Achieved gain G and SE of a data beam (module docs).
    pub fn evaluate(&self, beam: &Beam, snr_db: f64) -> (f64, f64) {
        self.evaluate_coupling(self.coupling(beam), snr_db)
    }
}

/// One pilot block on an impaired channel: the block phase μ, the true
/// noise σ² the pilots draw and the σ² the receiver reports.
#[derive(Debug, Clone)]
pub struct ImpairedBlock {
    pub channel: RfChannel,
    pub mu: Complex64,
    pub noise_var: f64,
    pub noise_var_reported: f64,
}

/// Per-batch cache of the axis weights and v-projections (module docs).
struct Projections {
    xs: Vec<AxisBeam>,
    qx: Vec<Complex64>,
    ys: Vec<AxisBeam>,
    t: Vec<Complex64>,
}

impl Projections {
    fn new() -> Self {
        Projections { xs: Vec::new(), qx: Vec::new(), ys: Vec::new(), t: Vec::new() }
    }

    /// wᴴh of the separable beam (ax, ay).
    fn coupling(&mut self, ch: &RfChannel, ax: AxisBeam, ay: AxisBeam) -> Complex64 {
        let (nx, ny) = (ch.upa.nx, ch.upa.ny);
        let i = distinct_index(&mut self.xs, ax) as usize;
        if i * nx == self.qx.len() {
            self.qx.extend(ax.conj_weights(nx));
        }
        let j = distinct_index(&mut self.ys, ay) as usize;
        if j * nx == self.t.len() {
            let qy = ay.conj_weights(ny);
            self.t.extend(ch.h.chunks_exact(ny).map(|row| row.iter().zip(&qy).map(|(h, y)| h * y).sum::<Complex64>()));
        }
        self.qx[i * nx..(i + 1) * nx].iter().zip(&self.t[j * nx..(j + 1) * nx]).map(|(x, t)| x * t).sum()
    }
}

impl ImpairedBlock {
    /// A block on `channel` at `snr_db`: a fresh phase μ from `rng` (the one
    /// draw the ideal `PilotBlock::new` makes), the true σ² = 1/SNR and the
    /// reported σ²·`noise_report_factor`.
    pub fn draw<R: Rng + ?Sized>(channel: RfChannel, snr_db: f64, noise_report_factor: f64, rng: &mut R) -> Self {
        let phase = rng.random::<f64>() * 2.0 * PI;
        let noise_var = 1.0 / db_to_linear(snr_db);
        ImpairedBlock { channel, mu: Complex64::from_polar(1.0, phase), noise_var, noise_var_reported: noise_var * noise_report_factor }
    }

    /// The noiseless complex pilot μ·wᴴh·a_uᴴf.
    pub fn clean(&self, beam: &Beam) -> Complex64 {
        self.mu * self.channel.coupling(beam) * self.channel.uav_coupling
    }

    /// The magnitudes |r| of a batch, one CN(0, σ²) draw per pilot in beam
    /// order (the same draws as the ideal `PilotBlock::measure`).
    pub fn measure<R: Rng + ?Sized>(&self, beams: &[Beam], rng: &mut R) -> Vec<f64> {
        let ch = &self.channel;
        let g = self.mu * ch.uav_coupling;
        let s = (self.noise_var / 2.0).sqrt();
        let mut memo = Projections::new();
        beams
            .iter()
            .map(|b| {
                let a = match b.axes() {
                    Some([ax, ay]) => memo.coupling(ch, ax, ay),
                    None => ch.coupling(b),
                };
                let re: f64 = StandardNormal.sample(rng);
                let im: f64 = StandardNormal.sample(rng);
                (a * g + Complex64::new(s * re, s * im)).norm()
            })
            .collect()
    }
}
