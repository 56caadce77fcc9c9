//! The benchmark's premises: its world is the Scenario, the dense baseline computes the same thing as the lattice GP, and the GP optimiser's stopping rule (`GpFit::ftol`) costs no accuracy.
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use uavbeam_core::array::{Beam, Upa};
use uavbeam_tools::bench::tracker::{bench_world, BenchWorld, Stats};
use uavbeam_core::channel::db_to_linear;
use uavbeam_core::frontend::{FrontEnd, FrontEndError, Measurement, SteerAck};
use uavbeam_core::scenario::Scenario;
use uavbeam_core::schemes::{BlockContext, GpBackend, Scheme, SchemeParams};
use uavbeam_core::tracker::TrackerParams;

#[test]
fn bench_world_is_the_scenario() {
    let world = bench_world(5.0, 10.0);
    for scheme in ["gpr-hybrid", "codebook-tracking", "perturbation", "gps-only"] {
        let mut a = Scenario::new(world.clone(), TrackerParams::default(), scheme, 42).unwrap();
        let mut b = BenchWorld::new(world.clone(), TrackerParams::default(), scheme, 42).unwrap();
        for k in 0..40 {
            let ra = a.step().unwrap();
            let rb = b.step().unwrap();
            assert_eq!(ra.report, rb.record.report, "{scheme} block {k}");
            assert_eq!(ra.truth, rb.record.truth);
            assert_eq!((ra.gain, ra.se), (rb.record.gain, rb.record.se));
            assert!(rb.frontend_ns <= rb.total_ns);
        }
    }
}

#[test]
fn stats_interpolate_as_the_core_percentile() {
    let ns: Vec<u64> = (1..=200).map(|i| i * 1000).collect();
    let s = Stats::of(&ns);
    // Rank (n − 1)·p: 99.5 and 197.01 (uavbeam_core::stats::percentile).
    assert_eq!(s.median_us, 100.5);
    assert!((s.p99_us - 198.01).abs() < 1e-9, "{}", s.p99_us);
    assert_eq!(s.max_us, 200.0);
    assert!((s.mean_us - 100.5).abs() < 1e-12);
    assert_eq!(Stats::of(&[7000]).p99_us, 7.0);
}

/// Pilots whose noise is a deterministic function of (block, beam), so two
/// configurations measuring the same beam in the same block see the same
/// value: a paired comparison.
struct PairedNoise {
    upa: Upa,
    truth: [f64; 2],
    block: u64,
    noise_var: f64,
}

impl FrontEnd for PairedNoise {
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        let s = (self.noise_var / 2.0).sqrt();
        let amp = 8f64.sqrt();
        let magnitudes = beams
            .iter()
            .map(|b| {
                let seed = self.block.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ b.u.to_bits().rotate_left(17) ^ b.v.to_bits().rotate_left(41);
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let c = self.upa.coupling(b, self.truth[0], self.truth[1]) * amp;
                let (re, im): (f64, f64) = (StandardNormal.sample(&mut rng), StandardNormal.sample(&mut rng));
                (c + num_complex::Complex64::new(s * re, s * im)).norm()
            })
            .collect();
        Ok(Measurement { t: 0.0, magnitudes, noise_var: Some(self.noise_var) })
    }
    fn steer(&mut self, _: &Beam) -> Result<SteerAck, FrontEndError> {
        Ok(SteerAck::default())
    }
}

/// Run a GP scheme (`gpr-analog` or `gpr-hybrid`) with each parameter set on
/// the same moving tracks and the same pilot noise; per block (û, v̂) − truth
/// per configuration.
fn paired_errors(scheme: &str, configs: &[SchemeParams], tracks: u64, blocks: u64, snr_db: f64) -> Vec<Vec<[f64; 2]>> {
    let upa = Upa::default();
    let mut out = vec![Vec::new(); configs.len()];
    for track in 0..tracks {
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + track);
        let mut truth = [rng.random_range(-0.4..0.4), rng.random_range(-0.4..0.4)];
        let rate = [rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5)];
        let mut schemes: Vec<Box<dyn Scheme>> = configs.iter().map(|p| uavbeam_core::schemes::build(scheme, p).unwrap()).collect();
        for k in 0..blocks {
            for d in 0..2 {
                truth[d] += rate[d] * 0.01;
            }
            // Prediction error of a 5 m GPS at ~200 m: ~0.025 per axis.
            let pred = [truth[0] + 0.025 * rng.random::<f64>() - 0.0125, truth[1] + 0.025 * rng.random::<f64>() - 0.0125];
            for (i, (s, p)) in schemes.iter_mut().zip(configs).enumerate() {
                let ctx = BlockContext::new(k + 1, k as f64 * 0.01, pred, upa, p, 1.0);
                let mut fe = PairedNoise { upa, truth, block: track * 100_000 + k, noise_var: 1.0 / db_to_linear(snr_db) };
                let o = s.estimate(&ctx, &mut fe).unwrap();
                out[i].push([o.uv[0] - truth[0], o.uv[1] - truth[1]]);
            }
        }
    }
    out
}

fn rmse(e: &[[f64; 2]]) -> f64 {
    (e.iter().map(|x| x[0] * x[0] + x[1] * x[1]).sum::<f64>() / (2 * e.len()) as f64).sqrt()
}

fn dist(a: &[f64; 2], b: &[f64; 2]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}

/// Sorted |Δ(û, v̂)| between two configurations' estimates.
fn deltas(a: &[[f64; 2]], b: &[[f64; 2]]) -> Vec<f64> {
    let mut d: Vec<f64> = a.iter().zip(b).map(|(x, y)| dist(x, y)).collect();
    d.sort_by(f64::total_cmp);
    d
}

#[test]
fn gp_optimiser_stop_costs_no_accuracy() {
    let precise = SchemeParams { gp_fit: uavbeam_core::schemes::GpFit { ftol: 1e-9, ..Default::default() }, ..Default::default() };
    let default = SchemeParams::default();
    assert_eq!(default.gp_fit.ftol, 1e-6);
    let configs = [precise, default];
    // gpr-analog measures only D_s, so both configurations see identical
    // data: the estimates differ only through the optimiser's stop.
    let e = paired_errors("gpr-analog", &configs, 8, 50, 10.0);
    let (r0, r1) = (rmse(&e[0]), rmse(&e[1]));
    let d = deltas(&e[0], &e[1]);
    let (med, p99, max) = (d[d.len() / 2], d[d.len() * 99 / 100], d[d.len() - 1]);
    eprintln!("gpr-analog: rmse ftol 1e-9 {r0:.4e}, ftol 1e-6 {r1:.4e}; |Δ(û,v̂)| median {med:.1e}, p99 {p99:.1e}, max {max:.1e}");
    assert!((r1 / r0 - 1.0).abs() < 0.005, "rmse {r0} vs {r1}");
    assert!(p99 < 0.05 * r0, "estimates moved: p99 |Δ| {p99} vs rmse {r0}");
    // gpr-hybrid measures its iterates, so a 1e-6 difference in an iterate is
    // a different pilot (different noise): the estimates decorrelate within
    // the scheme's own noise and only the statistics can be compared.
    // Paired test on the squared errors: mean difference within 3 standard errors.
    let e = paired_errors("gpr-hybrid", &configs, 8, 50, 10.0);
    let (r0, r1) = (rmse(&e[0]), rmse(&e[1]));
    let sq = |x: &[f64; 2]| x[0] * x[0] + x[1] * x[1];
    let diff: Vec<f64> = e[0].iter().zip(&e[1]).map(|(a, b)| sq(b) - sq(a)).collect();
    let n = diff.len() as f64;
    let mean = diff.iter().sum::<f64>() / n;
    let se = (diff.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
    eprintln!("gpr-hybrid: rmse ftol 1e-9 {r0:.4e}, ftol 1e-6 {r1:.4e}; paired Δ(err²) {mean:.2e} ± {se:.2e}");
    assert!(mean.abs() < 3.0 * se + 1e-9, "squared error changed: {mean} ± {se}");
    assert!((r1 / r0 - 1.0).abs() < 0.05, "rmse {r0} vs {r1}");
}

#[test]
fn dense_baseline_computes_what_the_lattice_gp_computes() {
    let lattice = SchemeParams::default();
    let mut dense = SchemeParams::default();
    dense.gp_fit.backend = GpBackend::Dense;
    let configs = [lattice, dense];
    // Same data (analog) → same fit and ascent, up to the optimisers' paths
    // (the lattice GP keeps L-BFGS curvature across blocks, the dense one does
    // not; both stop at ftol = 1e-6, so hyperparameters agree to ~1e-3).
    let e = paired_errors("gpr-analog", &configs, 2, 4, 10.0);
    let d = deltas(&e[0], &e[1]);
    eprintln!("analog lattice vs dense: max |Δ| {:.1e}", d[d.len() - 1]);
    assert!(d[d.len() - 1] < 5e-5, "{d:?}");
    // Hybrid at high SNR (iterates' noise too small to decorrelate them).
    let e = paired_errors("gpr-hybrid", &configs, 2, 4, 60.0);
    let d = deltas(&e[0], &e[1]);
    eprintln!("hybrid (60 dB) lattice vs dense: max |Δ| {:.1e}", d[d.len() - 1]);
    assert!(d[d.len() - 1] < 5e-5, "{d:?}");
}

/// The study behind `GpFit::default()` (docs/BENCHMARKS.md, "Tracker"):
/// per block of moving scenarios, the precise ML optimum vs each stopping
/// rule's warm-started result — objective evaluations, lml shortfall, and
/// how far the posterior-mean argmax moves. Also "keep last block's
/// hyperparameters" (no re-optimisation). Run with
/// `cargo test --release --test tracker_bench -- --ignored --nocapture`.
#[test]
#[ignore]
fn gp_fit_stopping_rules_study() {
    use uavbeam_core::array::CandidateSet;
    use uavbeam_core::gpr::{Bounds, Hyper, LatticeGp, MeanMode, OptimOptions, Posterior};
    use uavbeam_core::schemes::gp::ascend;
    let world = bench_world(5.0, 10.0);
    let tp = TrackerParams::default();
    let bounds = Bounds::beam_default();
    let t = OptimOptions::tracking();
    let variants: Vec<(&str, Option<OptimOptions>)> = vec![
        ("tracking() (ftol 1e-9)", Some(t)),
        ("ftol 1e-7", Some(OptimOptions { ftol: 1e-7, ..t })),
        ("ftol 1e-6 (default)", Some(OptimOptions { ftol: 1e-6, ..t })),
        ("ftol 1e-5", Some(OptimOptions { ftol: 1e-5, ..t })),
        ("ftol 1e-6, max_evals 12", Some(OptimOptions { ftol: 1e-6, max_evals: 12, ..t })),
        ("max_evals 4", Some(OptimOptions { max_evals: 4, ..t })),
        ("never re-optimise (block 0's)", None),
        ("skip one block (last block's optimum)", None),
    ];
    let nv = variants.len();
    let (mut ev, mut dl, mut dx) = (vec![Vec::new(); nv], vec![Vec::new(); nv], vec![Vec::new(); nv]);
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    for seed in 0..12 {
        let mut sc = Scenario::new(world.clone(), tp.clone(), "gpr-hybrid", seed).unwrap();
        let mut models: Vec<Option<LatticeGp>> = vec![None; nv];
        let mut hs = vec![Hyper::beam_default(); nv];
        let mut h_precise = Hyper::beam_default();
        for k in 0..100 {
            let r = sc.step().unwrap();
            let cs = CandidateSet::paper(&tp.upa, r.report.pred_uv[0], r.report.pred_uv[1], 6);
            let m = sc.fe.block().unwrap().measure(&cs.beams(), &mut rng);
            let top = m.iter().cloned().fold(0.0, f64::max);
            let y: Vec<f64> = m.iter().map(|v| v / top).collect();
            let best = (0..y.len()).max_by(|&a, &b| y[a].total_cmp(&y[b])).unwrap();
            let (mut gp0, r0) =
                LatticeGp::optimise(&cs.us, &cs.vs, &y, MeanMode::SampleMean, h_precise, &bounds, &OptimOptions::default()).unwrap();
            h_precise = r0.hyper;
            let a0 = ascend(&mut gp0, cs.point(best), &cs, [0.01; 2], 1e-12, 3000, None).unwrap();
            // What the default chain had before this block.
            let h_last = hs[2];
            for v in 0..nv {
                let (gp, evals) = match (&variants[v].1, k) {
                    (_, 0) | (Some(_), _) => {
                        let o = variants[v].1.unwrap_or(t);
                        let rep = match models[v].as_mut() {
                            Some(g) => g.reoptimise(&cs.us, &cs.vs, &y, hs[v], &bounds, &o).unwrap(),
                            None => {
                                let (g, rep) = LatticeGp::optimise(&cs.us, &cs.vs, &y, MeanMode::SampleMean, hs[v], &bounds, &o).unwrap();
                                models[v] = Some(g);
                                rep
                            }
                        };
                        hs[v] = rep.hyper;
                        (models[v].as_mut().unwrap(), rep.evaluations)
                    }
                    (None, _) => {
                        // Fixed hyperparameters, fitted to this block's data.
                        let h = if v == nv - 1 { h_last } else { hs[v] };
                        models[v] = Some(LatticeGp::fit(&cs.us, &cs.vs, &y, h, MeanMode::SampleMean).unwrap());
                        (models[v].as_mut().unwrap(), 0)
                    }
                };
                if k == 0 {
                    continue;
                }
                let a = ascend(gp, cs.point(best), &cs, [0.01; 2], 1e-12, 3000, None).unwrap();
                ev[v].push(evals as f64);
                dl[v].push(r0.lml - gp.lml());
                dx[v].push(dist(&a.x, &a0.x));
            }
        }
    }
    let q = |v: &[f64], p: f64| {
        let mut s = v.to_vec();
        s.sort_by(f64::total_cmp);
        s[((p * s.len() as f64) as usize).min(s.len() - 1)]
    };
    println!("| stopping rule | evals mean | evals p99 | Δlml median | Δlml p99 | |Δx| median | |Δx| p99 |");
    println!("|---|---|---|---|---|---|---|");
    for v in 0..nv {
        println!(
            "| {} | {:.2} | {:.0} | {:.1e} | {:.1e} | {:.1e} | {:.1e} |",
            variants[v].0,
            ev[v].iter().sum::<f64>() / ev[v].len() as f64,
            q(&ev[v], 0.99),
            q(&dl[v], 0.5),
            q(&dl[v], 0.99),
            q(&dx[v], 0.5),
            q(&dx[v], 0.99)
        );
    }
}
