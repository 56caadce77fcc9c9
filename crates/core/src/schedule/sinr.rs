//! What a frame's timeline is worth: each vehicle's throughput (bit/s/Hz) from its data runs, where runs that overlap in time on other chains interfere through the receive beams' sidelobes.
//!
//! Uplink reception (the UAVs send, the array's R chains each form one
//! receive beam): vehicle i's stream, received on beam w_i, has the SNR
//! `signal[i]` = ρ_i·g(w_i, a_i) (ρ_i its aligned SNR with the array gain)
//! and collects every vehicle j on the air at the same time through w_i,
//! `leak(i, j)` = ρ_j·g(w_i, a_j) with g the normalised gain
//! |w_iᴴ a(u_j, v_j)|²/N. Each UAV has its own transmitter, so no power is
//! split between streams. The SE of a stretch is log2(1 + S/(1 + I));
//! with one chain (or no overlap) that is the block's SE exactly.
use super::scheduler::{FrameSchedule, RunKind};

/// Throughput of every allocation of `s` (bit/s/Hz over the whole frame).
pub fn throughputs<K>(s: &FrameSchedule<K>, signal: &[f64], leak: impl Fn(usize, usize) -> f64) -> Vec<f64> {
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
        for &i in &on_air {
            let interference: f64 = on_air.iter().filter(|&&j| j != i).map(|&j| leak(i, j)).sum();
            out[i] += (b - a) as f64 / n * (1.0 + signal[i] / (1.0 + interference)).log2();
        }
    }
    out
}

/// The same, symbol by symbol (the obviously correct reference the tests
/// hold the interval sweep to).
pub fn throughputs_reference<K>(s: &FrameSchedule<K>, signal: &[f64], leak: impl Fn(usize, usize) -> f64) -> Vec<f64> {
    let mut out = vec![0.0; s.allocations.len()];
    for t in 0..s.symbols {
        let on: Vec<usize> = s.runs.iter().filter(|r| r.kind == RunKind::Data && r.start <= t && t < r.end).map(|r| r.vehicle).collect();
        for &i in &on {
            let interference: f64 = on.iter().filter(|&&j| j != i).map(|&j| leak(i, j)).sum();
            out[i] += (1.0 + signal[i] / (1.0 + interference)).log2() / s.symbols as f64;
        }
    }
    out
}
