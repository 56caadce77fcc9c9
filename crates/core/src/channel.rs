//! Line-of-sight channel and pilot measurements (SPEC §2).
//!
//! H̄ = μ a_g(u, v) a_uᴴ(u_a) with |μ| = 1 and a fresh uniform phase per
//! block. A pilot measured with the unit-norm beam w gives
//! r = wᴴ H̄ f + wᴴ n, n ~ CN(0, σ² I), and the GS sees |r| only. SNR is
//! E_s/σ² per element before array gain, so σ² = 1/SNR with s = 1.
use crate::array::{dirichlet_sum, distinct_index, AxisBeam, Beam, Upa};
use num_complex::Complex64;
use rand::{Rng, RngExt};
use rand_distr::{Distribution, StandardNormal};
use std::f64::consts::PI;

/// dB → linear power ratio.
pub fn db_to_linear(db: f64) -> f64 {
    10f64.powf(db / 10.0)
}

/// The geometry of one block's LoS channel: GS arrival angles (u, v) in the
/// array frame, the UAV departure cosine u_a, and the array sizes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LosChannel {
    pub upa: Upa,
    /// UAV ULA size N_u.
    pub nu: usize,
    pub u: f64,
    pub v: f64,
    pub u_a: f64,
}

impl LosChannel {
    /// UAV-side coupling a_uᴴ(u_a) f of the precoder f = a_u(û_a)/√N_u.
    /// Equals √N_u when û_a = u_a.
    pub fn uav_coupling(&self, u_a_hat: f64) -> Complex64 {
        // a_uᴴ(u_a) a_u(û_a)/√N = Σ exp(−jπ n (û_a − u_a))/√N.
        dirichlet_sum(self.nu, u_a_hat - self.u_a) / (self.nu as f64).sqrt()
    }

    /// Normalised UAV-side gain G_a = |a_uᴴ f|²/N_u ∈ [0, 1] (SPEC §6).
    pub fn uav_gain(&self, u_a_hat: f64) -> f64 {
        self.uav_coupling(u_a_hat).norm_sqr() / self.nu as f64
    }

    /// Noiseless received amplitude wᴴ a_g(u,v) · a_uᴴ f (before the block phase μ).
    pub fn coupling(&self, beam: &Beam, u_a_hat: f64) -> Complex64 {
        self.upa.coupling(beam, self.u, self.v) * self.uav_coupling(u_a_hat)
    }
}

/// Per-axis coupling values of a batch, one per distinct axis beam.
#[derive(Default)]
struct AxisMemo {
    psi: Vec<AxisBeam>,
    vals: Vec<Complex64>,
}

impl AxisMemo {
    fn get(&mut self, x: AxisBeam, f: impl Fn(AxisBeam) -> Complex64) -> Complex64 {
        let i = distinct_index(&mut self.psi, x) as usize;
        if i == self.vals.len() {
            self.vals.push(f(x));
        }
        self.vals[i]
    }
}

/// One pilot block: the channel geometry, the UAV's precoder direction, the
/// block's random phase μ and the noise level. Each call to
/// [`PilotBlock::measure`] draws fresh noise per pilot.
#[derive(Debug, Clone, Copy)]
pub struct PilotBlock {
    pub channel: LosChannel,
    pub u_a_hat: f64,
    pub mu: Complex64,
    /// Noise variance σ² per element (= 1/SNR).
    pub noise_var: f64,
}

impl PilotBlock {
    /// A block with a fresh uniform phase μ, at `snr_db` per element.
    pub fn new<R: Rng + ?Sized>(channel: LosChannel, u_a_hat: f64, snr_db: f64, rng: &mut R) -> Self {
        let phase = rng.random::<f64>() * 2.0 * PI;
        PilotBlock { channel, u_a_hat, mu: Complex64::from_polar(1.0, phase), noise_var: 1.0 / db_to_linear(snr_db) }
    }

    /// The noiseless complex pilot μ wᴴ a_g a_uᴴ f for a beam.
    pub fn clean(&self, beam: &Beam) -> Complex64 {
        self.mu * self.channel.coupling(beam, self.u_a_hat)
    }

    /// One noisy complex pilot r = wᴴH̄f + wᴴn. Unit-norm w makes wᴴn a
    /// scalar CN(0, σ²) draw.
    pub fn measure_complex<R: Rng + ?Sized>(&self, beam: &Beam, rng: &mut R) -> Complex64 {
        let s = (self.noise_var / 2.0).sqrt();
        let re: f64 = StandardNormal.sample(rng);
        let im: f64 = StandardNormal.sample(rng);
        self.clean(beam) + Complex64::new(s * re, s * im)
    }

    /// The magnitudes |r| of a batch of beams, one fresh noise draw each
    /// (the same draws, in the same order, as [`PilotBlock::measure_complex`]
    /// beam by beam).
    ///
    /// A grid sweep has only 17 + 17 distinct steering cosines for 289
    /// beams, so the per-axis couplings are computed once per distinct
    /// axis beam and the UAV-side coupling once per batch.
    pub fn measure<R: Rng + ?Sized>(&self, beams: &[Beam], rng: &mut R) -> Vec<f64> {
        let ch = &self.channel;
        let g = self.mu * ch.uav_coupling(self.u_a_hat);
        let s = (self.noise_var / 2.0).sqrt();
        let mut cu = AxisMemo::default();
        let mut cv = AxisMemo::default();
        beams
            .iter()
            .map(|b| {
                let a = match b.axes() {
                    Some([ax, ay]) => cu.get(ax, |x| x.coupling(ch.upa.nx, ch.u)) * cv.get(ay, |x| x.coupling(ch.upa.ny, ch.v)),
                    None => ch.upa.coupling_reference(b, ch.u, ch.v),
                };
                let re: f64 = StandardNormal.sample(rng);
                let im: f64 = StandardNormal.sample(rng);
                (a * g + Complex64::new(s * re, s * im)).norm()
            })
            .collect()
    }

    /// Reference path: build the full received vector over the elements,
    /// y = a_g μ (a_uᴴ f) + n (n ~ CN(0, σ²I)), and combine r = wᴴ y. Slow;
    /// used to check that the scalar-noise fast path has the same statistics.
    pub fn measure_reference<R: Rng + ?Sized>(&self, beam: &Beam, rng: &mut R) -> Complex64 {
        let upa = self.channel.upa;
        let a = upa.response(self.channel.u, self.channel.v);
        let w = upa.weights(beam);
        let g = self.mu * self.channel.uav_coupling(self.u_a_hat);
        let s = (self.noise_var / 2.0).sqrt();
        a.iter()
            .zip(&w)
            .map(|(ai, wi)| {
                let re: f64 = StandardNormal.sample(rng);
                let im: f64 = StandardNormal.sample(rng);
                wi.conj() * (ai * g + Complex64::new(s * re, s * im))
            })
            .sum()
    }
}
