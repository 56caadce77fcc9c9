//! The frame scheduler against a symbol-by-symbol reference: no chain-symbol given twice, no vehicle on two chains at once, no two vehicles within the separation on the air together, shares by policy, admission and pilot allowances, and the interval-sweep SINR equal to the symbol-by-symbol one.
// Symbol-by-symbol loops are the point of a reference.
#![allow(clippy::needless_range_loop)]
use proptest::prelude::*;
use uavbeam_core::array::Upa;
use uavbeam_core::schedule::allocation::separation;
use num_complex::Complex64;
use uavbeam_core::array::Beam;
use uavbeam_core::schedule::sinr::{throughputs, throughputs_reference};
use uavbeam_core::schedule::{Combiner, Streams};
use uavbeam_core::schedule::{FrameParams, FrameSchedule, FrameScheduler, Policy, RunKind, Served};

const N: usize = 1120;

fn served(pilots: &[usize], uv: &[[f64; 2]]) -> Vec<Served<u32>> {
    pilots.iter().zip(uv).enumerate().map(|(i, (&p, &uv))| Served { key: i as u32, pilots: p, se: 8.0, uv }).collect()
}

/// Every invariant of a schedule, checked one symbol at a time.
fn check(s: &FrameSchedule<u32>, upa: &Upa, min_sep: f64, uv: &[[f64; 2]]) {
    let mut owner = vec![vec![None; s.symbols]; s.chains];
    let mut data = vec![0usize; s.allocations.len()];
    let mut pilots = 0;
    for r in &s.runs {
        assert!(r.start < r.end && r.end <= s.symbols && r.chain < s.chains, "{r:?}");
        for t in r.start..r.end {
            assert!(owner[r.chain][t].is_none(), "chain {} symbol {t} given twice", r.chain);
            owner[r.chain][t] = Some((r.vehicle, r.kind));
        }
        match r.kind {
            RunKind::Data => data[r.vehicle] += r.end - r.start,
            RunKind::Pilot => pilots += r.end - r.start,
        }
    }
    for (a, d) in s.allocations.iter().zip(&data) {
        assert_eq!(a.data_symbols, *d, "{a:?}");
    }
    assert_eq!(pilots, s.allocations.iter().map(|a| a.pilot_symbols).sum::<usize>());
    assert_eq!(s.split.pilots + s.split.data + s.split.idle, s.chains * s.symbols);
    for t in 0..s.symbols {
        let on: Vec<usize> = (0..s.chains).filter_map(|c| owner[c][t]).filter(|o| o.1 == RunKind::Data).map(|o| o.0).collect();
        for (x, &i) in on.iter().enumerate() {
            for &j in &on[x + 1..] {
                assert_ne!(i, j, "vehicle {i} on two chains at symbol {t}");
                assert!(separation(upa, uv[i], uv[j]) >= min_sep, "{i} and {j} paired at {t} though within {min_sep} beamwidths");
            }
        }
    }
}

#[test]
fn eight_vehicles_on_an_analog_array_share_the_data_symbols_equally() {
    let upa = Upa::new(8, 8);
    let mut s = FrameScheduler::new(FrameParams::default(), upa, N);
    let keys: Vec<u32> = (0..8).collect();
    let plan = s.begin(&keys);
    assert_eq!(plan.admitted.len(), 8);
    let uv: Vec<[f64; 2]> = (0..8).map(|i| [-0.7 + 0.2 * i as f64, 0.1]).collect();
    let f = s.finish(plan, &served(&[0; 8], &uv));
    for a in &f.allocations {
        assert_eq!(a.data_symbols, N / 8, "{a:?}");
        assert!((a.share - 0.125).abs() < 1e-12 && (a.throughput - 1.0).abs() < 1e-12);
    }
    assert_eq!(f.split.idle, 0);
    check(&f, &upa, 1.0, &uv);
}

#[test]
fn four_chains_serve_spread_vehicles_four_at_a_time_and_keep_close_ones_apart() {
    let upa = Upa::new(8, 8);
    let params = FrameParams { rf_chains: 4, ..FrameParams::default() };
    let mut s = FrameScheduler::new(params, upa, N);
    let keys: Vec<u32> = (0..8).collect();
    let spread: Vec<[f64; 2]> = (0..8).map(|i| [-0.7 + 0.2 * i as f64, if i % 2 == 0 { -0.3 } else { 0.3 }]).collect();
    let plan = s.begin(&keys);
    let f = s.finish(plan, &served(&[2; 8], &spread));
    for a in &f.allocations {
        assert_eq!(a.group, 1);
        assert!((a.share - 0.5).abs() < 0.01, "{a:?}");
    }
    check(&f, &upa, 1.0, &spread);
    // Two within one beamwidth: they take turns, the others are unchanged.
    let mut close = spread.clone();
    close[1] = [close[0][0] + 0.05, close[0][1]];
    let plan = s.begin(&keys);
    let f = s.finish(plan, &served(&[2; 8], &close));
    check(&f, &upa, 1.0, &close);
    assert_eq!(f.allocations[0].group, 2);
    assert!(f.allocations[0].data_symbols + f.allocations[1].data_symbols <= N);
}

#[test]
fn admission_refuses_beyond_r_over_min_share_and_offers_the_refused_again() {
    let upa = Upa::new(8, 8);
    let params = FrameParams { min_share: 0.25, ..FrameParams::default() };
    let mut s = FrameScheduler::new(params, upa, N);
    let plan = s.begin(&[1, 2, 3, 4, 5]);
    assert_eq!(plan.admitted, vec![1, 2, 3, 4]);
    assert_eq!(plan.refused, vec![5]);
    assert_eq!(plan.allowance(5), 0);
    assert_eq!(s.refusals, 1);
    s.forget(2);
    let plan = s.begin(&[1, 3, 4, 5]);
    assert_eq!(plan.admitted, vec![1, 3, 4, 5]);
    assert!(plan.refused.is_empty());
}

#[test]
fn allowances_guarantee_a_fair_part_and_pass_on_what_others_leave() {
    let upa = Upa::new(8, 8);
    let mut s = FrameScheduler::new(FrameParams::default(), upa, N);
    let mut plan = s.begin(&[1, 2, 3, 4]);
    // The data floor: ⌈0.02·1120⌉ = 23 symbols for each of 4 vehicles.
    assert_eq!(plan.pilot_budget, N - 4 * 23);
    let fair = plan.pilot_budget / 4;
    assert_eq!(plan.allowance(3), fair);
    plan.spend(3, 0);
    assert_eq!(plan.allowance(1), 2 * fair);
    plan.spend(1, 5000);
    // A vehicle cannot spend past its allowance; the last two keep theirs.
    assert_eq!(plan.allowance(2), fair);
    plan.spend(2, fair);
    assert_eq!(plan.allowance(4), plan.pilot_budget - 3 * fair);
}

#[test]
fn proportional_fair_gives_steady_vehicles_equal_time_and_a_faded_one_less() {
    let upa = Upa::new(8, 8);
    let params = FrameParams { policy: Policy::ProportionalFair, ..FrameParams::default() };
    let mut s = FrameScheduler::new(params, upa, N);
    let uv = [[-0.5, 0.0], [0.5, 0.0]];
    let mut f = None;
    for _ in 0..2000 {
        let plan = s.begin(&[0, 1]);
        f = Some(s.finish(plan, &[Served { key: 0, pilots: 0, se: 4.0, uv: uv[0] }, Served { key: 1, pilots: 0, se: 8.0, uv: uv[1] }]));
    }
    let f = f.unwrap_or_else(|| unreachable!());
    let d = [f.allocations[0].data_symbols as i64, f.allocations[1].data_symbols as i64];
    assert!((d[0] - d[1]).abs() <= 12, "steady PF should settle at equal time: {d:?}");
    // Vehicle 0 fades to a tenth of its SE for one frame: it waits.
    let plan = s.begin(&[0, 1]);
    let faded = s.finish(plan, &[Served { key: 0, pilots: 0, se: 0.4, uv: uv[0] }, Served { key: 1, pilots: 0, se: 8.0, uv: uv[1] }]);
    assert!(faded.allocations[0].data_symbols < faded.allocations[1].data_symbols / 4, "{:?}", faded.allocations);
    assert!(faded.allocations[0].data_symbols >= 23, "the floor holds: {:?}", faded.allocations);
}

#[test]
fn one_chain_scores_each_stream_at_its_own_snr() {
    let upa = Upa::new(8, 8);
    let mut s = FrameScheduler::new(FrameParams::default(), upa, N);
    let uv = [[-0.5, 0.0], [0.5, 0.0]];
    let plan = s.begin(&[0, 1]);
    let f = s.finish(plan, &served(&[10, 30], &uv));
    let signal = [100.0, 400.0];
    let t = throughputs(&f, |i, on: &[usize]| {
        assert_eq!(on.len(), 1, "one chain: one stream at a time");
        signal[i]
    });
    for (a, (t, sig)) in f.allocations.iter().zip(t.iter().zip(signal)) {
        assert!((t - a.share * (1.0f64 + sig).log2()).abs() < 1e-12, "{t} {a:?}");
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, rng_seed: proptest::test_runner::RngSeed::Fixed(28), ..ProptestConfig::default() })]

    #[test]
    fn every_schedule_keeps_its_invariants_and_the_sweep_matches_the_reference(
        chains in 1usize..6,
        pf in any::<bool>(),
        min_sep in 0.0f64..2.5,
        vehicles in proptest::collection::vec((0usize..400, -0.9f64..0.9, -0.9f64..0.9, 0.1f64..12.0), 1..20),
    ) {
        let upa = Upa::new(8, 8);
        let policy = if pf { Policy::ProportionalFair } else { Policy::RoundRobin };
        let params = FrameParams { rf_chains: chains, policy, min_separation: min_sep, ..FrameParams::default() };
        let mut s = FrameScheduler::new(params, upa, N);
        let keys: Vec<u32> = (0..vehicles.len() as u32).collect();
        let mut plan = s.begin(&keys);
        let mut list = Vec::new();
        for (k, &(p, u, v, se)) in keys.iter().zip(&vehicles) {
            let p = p.min(plan.allowance(*k));
            plan.spend(*k, p);
            list.push(Served { key: *k, pilots: p, se, uv: [u, v] });
        }
        let budget = plan.pilot_budget;
        let f = s.finish(plan, &list);
        prop_assert!(f.split.pilots <= budget);
        let uv: Vec<[f64; 2]> = list.iter().map(|s| s.uv).collect();
        check(&f, &upa, min_sep, &uv);
        // Spread and within admission: every vehicle has its floor.
        if f.allocations.iter().all(|a| a.group == 1) {
            for a in &f.allocations {
                prop_assert!(a.data_symbols + 1 >= 23, "{a:?}");
            }
        }
        let rho: Vec<f64> = list.iter().map(|s| 2f64.powf(s.se) - 1.0).collect();
        let beams: Vec<Beam> = uv.iter().map(|d| Beam::exact(d[0], d[1])).collect();
        let streams = Streams::new(&upa, &beams, &uv, &rho);
        for c in [Combiner::PerChain, Combiner::Mmse] {
            let fast = throughputs(&f, |i, on: &[usize]| streams.sinr(c, i, on));
            let slow = throughputs_reference(&f, |i, on: &[usize]| streams.sinr(c, i, on));
            for (a, b) in fast.iter().zip(&slow) {
                prop_assert!((a - b).abs() < 1e-9, "{a} {b}");
            }
        }
    }
}

/// Two streams: the MMSE SINR against Sherman–Morrison's closed form, the
/// per-chain SINR against the leakage formula, and orthogonal DFT beams
/// (u 2/N apart) losing nothing to each other.
#[test]
fn mmse_and_per_chain_sinr_match_their_closed_forms() {
    let upa = Upa::new(8, 8);
    let dirs = [[0.1, -0.2], [0.3, 0.1]];
    let beams: Vec<Beam> = dirs.iter().map(|d| Beam::exact(d[0] + 0.01, d[1] - 0.02)).collect();
    let rho = [2000.0, 5000.0];
    let s = Streams::new(&upa, &beams, &dirs, &rho);
    let n = (upa.len() as f64).sqrt();
    let h = |j: usize, k: usize| upa.coupling(&beams[k], dirs[j][0], dirs[j][1]) / n;
    let w: Vec<Vec<Complex64>> = beams.iter().map(|b| upa.weights(b)).collect();
    let q01: Complex64 = w[0].iter().zip(&w[1]).map(|(a, b)| a.conj() * b).sum();
    // R = Q + ρ1 h1 h1ᴴ (2×2, Hermitian), inverted by hand.
    let c = |x: f64| Complex64::from(x);
    let r = [
        [c(1.0 + rho[1] * h(1, 0).norm_sqr()), q01 + c(rho[1]) * h(1, 0) * h(1, 1).conj()],
        [q01.conj() + c(rho[1]) * h(1, 1) * h(1, 0).conj(), c(1.0 + rho[1] * h(1, 1).norm_sqr())],
    ];
    let det = r[0][0] * r[1][1] - r[0][1] * r[1][0];
    let inv = [[r[1][1] / det, -r[0][1] / det], [-r[1][0] / det, r[0][0] / det]];
    let h0 = [h(0, 0), h(0, 1)];
    let mut quad = Complex64::from(0.0);
    for a in 0..2 {
        for b in 0..2 {
            quad += h0[a].conj() * inv[a][b] * h0[b];
        }
    }
    let mmse = s.sinr(Combiner::Mmse, 0, &[0, 1]);
    assert!((mmse - rho[0] * quad.re).abs() < 1e-6 * mmse, "{mmse} vs {}", rho[0] * quad.re);
    let per_chain = s.sinr(Combiner::PerChain, 0, &[0, 1]);
    let want = rho[0] * upa.normalised_gain(&beams[0], dirs[0][0], dirs[0][1]) / (1.0 + rho[1] * upa.normalised_gain(&beams[0], dirs[1][0], dirs[1][1]));
    assert!((per_chain - want).abs() < 1e-9 * want);
    assert!(mmse >= per_chain, "MMSE never does worse: {mmse} {per_chain}");
    // Orthogonal beams: each stream keeps its own SNR.
    let dirs = [[0.0, 0.0], [0.25, 0.0]];
    let beams: Vec<Beam> = dirs.iter().map(|d| Beam::exact(d[0], d[1])).collect();
    let s = Streams::new(&upa, &beams, &dirs, &rho);
    for c in [Combiner::PerChain, Combiner::Mmse] {
        assert!((s.sinr(c, 0, &[0, 1]) / rho[0] - 1.0).abs() < 1e-9, "{c:?}");
    }
    assert!((s.sinr(Combiner::Mmse, 1, &[1]) - rho[1]).abs() < 1e-6);
}
