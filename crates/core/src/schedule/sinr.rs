//! What a frame's timeline is worth: each vehicle's throughput (bit/s/Hz) from its data runs, where runs that overlap in time on other chains interfere — through the receive beams' sidelobes, or what is left of them after the baseband's MMSE combiner across the chains.
//!
//! Uplink reception (the UAVs send, each of the array's R chains forms one
//! receive beam w_k, unit norm): the chain outputs are y = Σ_j √ρ_j h_j s_j + n
//! with h_j[k] = w_kᴴ a(u_j, v_j)/√N (so |h_j[k]|² is the normalised
//! gain g(w_k, a_j)), ρ_j vehicle j's aligned SNR with the array gain, and
//! noise of covariance Q = WᴴW (beams that overlap share noise). Each UAV
//! has its own transmitter: no power is split between streams.
//! - [`Combiner::PerChain`]: each chain decodes its own vehicle alone,
//!   SINR_i = ρ_i g(w_i, a_i) / (1 + Σ_j ρ_j g(w_i, a_j)) — the sidelobe
//!   leakage |w_iᴴ a(u_j, v_j)|² is all interference.
//! - [`Combiner::Mmse`]: the baseband combines the R chains (what a hybrid
//!   array's digital stage does), SINR_i = ρ_i h_iᴴ (Q + Σ_{j≠i} ρ_j h_j h_jᴴ)⁻¹ h_i.
//!
//! With one stream on the air both are ρ_i·g(w_i, a_i): the block's own SE.
use super::scheduler::{FrameSchedule, RunKind};
use crate::array::{Beam, Upa};
use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
pub use super::params::Combiner;

/// The streams of one frame: per vehicle (allocation index) its receive
/// beam's channel to every vehicle and the noise shared between beams.
#[derive(Debug, Clone)]
pub struct Streams {
    /// h[j][k] = w_kᴴ a_j / √N: vehicle j seen through vehicle k's beam.
    h: Vec<Vec<Complex64>>,
    /// Q[k][l] = w_kᴴ w_l.
    q: Vec<Vec<Complex64>>,
    rho: Vec<f64>,
}

impl Streams {
    /// Vehicle i's data beam `beams[i]`, its direction `dirs[i]` and its
    /// aligned SNR `rho[i]` (linear, with the array gain).
    pub fn new(upa: &Upa, beams: &[Beam], dirs: &[[f64; 2]], rho: &[f64]) -> Self {
        let n = beams.len();
        let norm = (upa.len() as f64).sqrt();
        let h = (0..n).map(|j| (0..n).map(|k| upa.coupling(&beams[k], dirs[j][0], dirs[j][1]) / norm).collect()).collect();
        let w: Vec<Vec<Complex64>> = beams.iter().map(|b| upa.weights(b)).collect();
        let q = (0..n).map(|k| (0..n).map(|l| w[k].iter().zip(&w[l]).map(|(a, b)| a.conj() * b).sum()).collect()).collect();
        Streams { h, q, rho: rho.to_vec() }
    }

    /// The SINR of stream `i` with the streams `on_air` (which include `i`).
    pub fn sinr(&self, combiner: Combiner, i: usize, on_air: &[usize]) -> f64 {
        match combiner {
            Combiner::PerChain => {
                let leak: f64 = on_air.iter().filter(|&&j| j != i).map(|&j| self.rho[j] * self.h[j][i].norm_sqr()).sum();
                self.rho[i] * self.h[i][i].norm_sqr() / (1.0 + leak)
            }
            Combiner::Mmse => self.mmse(i, on_air),
        }
    }

    /// ρ_i h_iᴴ R⁻¹ h_i with R = Q + Σ_{j≠i} ρ_j h_j h_jᴴ over the beams on the air.
    fn mmse(&self, i: usize, on_air: &[usize]) -> f64 {
        let m = on_air.len();
        let mut r = DMatrix::from_fn(m, m, |a, b| self.q[on_air[a]][on_air[b]]);
        for &j in on_air.iter().filter(|&&j| j != i) {
            let hj = DVector::from_fn(m, |a, _| self.h[j][on_air[a]]);
            r += (&hj * hj.adjoint()) * Complex64::from(self.rho[j]);
        }
        let hi = DVector::from_fn(m, |a, _| self.h[i][on_air[a]]);
        match r.cholesky() {
            Some(c) => self.rho[i] * hi.dotc(&c.solve(&hi)).re.max(0.0),
            // Two beams on one direction: R singular along it; the
            // per-chain figure is then the honest one.
            None => self.sinr(Combiner::PerChain, i, on_air),
        }
    }
}

/// Throughput of every allocation of `s` (bit/s/Hz over the whole frame):
/// Σ over the stretches its data is on the air of (length / N)·log2(1 + SINR),
/// with `sinr(i, on_air)` the SINR of allocation i among those on the air.
pub fn throughputs<K>(s: &FrameSchedule<K>, sinr: impl Fn(usize, &[usize]) -> f64) -> Vec<f64> {
    let data: Vec<_> = s.runs.iter().filter(|r| r.kind == RunKind::Data).collect();
    let mut cuts: Vec<usize> = data.iter().flat_map(|r| [r.start, r.end]).collect();
    cuts.sort_unstable();
    cuts.dedup();
    let mut out = vec![0.0; s.allocations.len()];
    let n = s.symbols.max(1) as f64;
    let mut on_air: Vec<usize> = Vec::with_capacity(s.chains);
    for w in cuts.windows(2) {
        let (a, b) = (w[0], w[1]);
        on_air.clear();
        on_air.extend(data.iter().filter(|r| r.start <= a && r.end >= b).map(|r| r.vehicle));
        on_air.sort_unstable();
        for &i in &on_air {
            out[i] += (b - a) as f64 / n * (1.0 + sinr(i, &on_air)).log2();
        }
    }
    out
}

/// The same, symbol by symbol (the obviously correct reference the tests
/// hold the interval sweep to).
pub fn throughputs_reference<K>(s: &FrameSchedule<K>, sinr: impl Fn(usize, &[usize]) -> f64) -> Vec<f64> {
    let mut out = vec![0.0; s.allocations.len()];
    for t in 0..s.symbols {
        let mut on: Vec<usize> = s.runs.iter().filter(|r| r.kind == RunKind::Data && r.start <= t && t < r.end).map(|r| r.vehicle).collect();
        on.sort_unstable();
        for &i in &on {
            out[i] += (1.0 + sinr(i, &on)).log2() / s.symbols as f64;
        }
    }
    out
}
