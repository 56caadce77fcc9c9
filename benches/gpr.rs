//! GPR benchmarks: dense vs structured (lattice) path at G_s = 81 and 289.
//!
//! `cargo bench --bench gpr` runs (1) a custom sample loop printing median / p99 per row and
//! the dense/structured ratio measured in the same run, then (2) the criterion groups.
//! `GPR_BENCH=table` runs only (1), `GPR_BENCH=criterion` only (2).
//!
//! Data: `n × n` lattice, step 2/64, centred at a random point, UAV peak within ±0.06 of the
//! centre, `y = |D8(u−u0) D8(v−v0)| + N(0, 0.03²)`; SampleMean prior; start
//! `Hyper::beam_default()`, `Bounds::beam_default()`. Warm refits follow a block sequence:
//! the peak random-walks (~0.004 per block), the centre is the peak snapped to the lattice,
//! each block starts from the previous block's hyperparameters.

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::Criterion;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
#[path = "../tests/support/argmin_reference.rs"]
mod argmin_reference;
use argmin_reference::minimise_unbounded_argmin;
#[path = "../tests/support/synth.rs"]
#[allow(dead_code)]
mod synth;
use synth::{beam_lattice, lattice};
use uavbeam_core::gpr::{
    Bounds, DenseGp, FitReport, Hyper, LatticeGp, MeanMode, OptimOptions, Posterior,
};

const STEP: f64 = 2.0 / 64.0;
const NOISE: f64 = 0.03;

struct Block {
    us: Vec<f64>,
    vs: Vec<f64>,
    y: Vec<f64>,
    x: Vec<[f64; 2]>,
    peak: [f64; 2],
}

fn block(n: usize, centre: [f64; 2], peak: [f64; 2], rng: &mut ChaCha8Rng) -> Block {
    let (us, vs) = lattice(centre, n, STEP);
    let y = beam_lattice(&us, &vs, peak, NOISE, rng);
    let mut x = Vec::with_capacity(n * n);
    for &u in &us {
        for &v in &vs {
            x.push([u, v]);
        }
    }
    Block { us, vs, y, x, peak }
}

/// Independent random problems.
fn random_blocks(n: usize, count: usize, seed: u64) -> Vec<Block> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| {
            let c = [rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5)];
            let p = [
                c[0] + rng.random_range(-0.06..0.06),
                c[1] + rng.random_range(-0.06..0.06),
            ];
            block(n, c, p, &mut rng)
        })
        .collect()
}

/// A tracking sequence: the peak random-walks, the lattice follows it (snapped).
fn track_blocks(n: usize, count: usize, seed: u64) -> Vec<Block> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut p = [0.1, -0.2];
    (0..count)
        .map(|_| {
            p[0] += rng.random_range(-0.004..0.004);
            p[1] += rng.random_range(-0.004..0.004);
            let c = [(p[0] / STEP).round() * STEP, (p[1] / STEP).round() * STEP];
            block(n, c, p, &mut rng)
        })
        .collect()
}

struct Stats {
    median: Duration,
    p99: Duration,
    samples: usize,
    evals_median: f64,
}

fn stats(mut t: Vec<Duration>, mut evals: Vec<usize>) -> Stats {
    t.sort();
    evals.sort();
    let q = |p: f64| t[((t.len() as f64 - 1.0) * p).round() as usize];
    Stats {
        median: q(0.5),
        p99: q(0.99),
        samples: t.len(),
        evals_median: if evals.is_empty() {
            f64::NAN
        } else {
            evals[evals.len() / 2] as f64
        },
    }
}

fn fmt(d: Duration) -> String {
    let ns = d.as_nanos() as f64;
    if ns < 1e3 {
        format!("{ns:.0} ns")
    } else if ns < 1e6 {
        format!("{:.1} µs", ns / 1e3)
    } else {
        format!("{:.1} ms", ns / 1e6)
    }
}

fn row(name: &str, gs: usize, dense: Option<&Stats>, lat: &Stats) {
    let d = dense.map_or("—".to_string(), |d| {
        format!("{} / {}", fmt(d.median), fmt(d.p99))
    });
    let de = dense.map_or("—".to_string(), |d| format!("{}", d.evals_median));
    let ratio = dense.map_or("—".to_string(), |d| {
        format!("{:.0}×", d.median.as_secs_f64() / lat.median.as_secs_f64())
    });
    println!(
        "| {name} | {gs} | {d} | {de} | {} / {} | {} | {ratio} | {} / {} |",
        fmt(lat.median),
        fmt(lat.p99),
        lat.evals_median,
        dense.map_or(0, |d| d.samples),
        lat.samples
    );
}

fn time_fit<F: FnMut(&Block) -> FitReport>(blocks: &[Block], reps: usize, mut f: F) -> Stats {
    let mut t = Vec::new();
    let mut e = Vec::new();
    for _ in 0..reps {
        for b in blocks {
            let t0 = Instant::now();
            let r = black_box(f(b));
            t.push(t0.elapsed());
            e.push(r.evaluations);
        }
    }
    stats(t, e)
}

/// Per-call time of `f` from batches of `batch` calls (p99 is over batch means).
fn time_query<F: FnMut(usize) -> f64>(samples: usize, batch: usize, mut f: F) -> Stats {
    let mut t = Vec::with_capacity(samples);
    let mut acc = 0.0;
    for s in 0..samples {
        let t0 = Instant::now();
        for k in 0..batch {
            acc += f(s * batch + k);
        }
        t.push(t0.elapsed() / batch as u32);
    }
    black_box(acc);
    stats(t, Vec::new())
}

fn table() {
    let bounds = Bounds::beam_default();
    let precise = OptimOptions::default();
    let tracking = OptimOptions::tracking();
    let start = Hyper::beam_default();
    let mode = MeanMode::SampleMean;
    println!("| operation | G_s | dense median / p99 | dense evals | structured median / p99 | structured evals | dense/structured | samples (d / s) |");
    println!("|---|---|---|---|---|---|---|---|");
    for &n in &[9usize, 17] {
        let gs = n * n;
        let blocks = random_blocks(n, 40, 7 + n as u64);
        let dense_blocks = &blocks[..if n == 17 { 12 } else { 40 }];
        // Warm-up.
        for b in blocks.iter().take(5) {
            let _ = LatticeGp::optimise(&b.us, &b.vs, &b.y, mode, start, &bounds, &precise);
        }
        for (label, opts) in [
            ("fit+optimise, cold, precise", &precise),
            ("fit+optimise, cold, tracking tol.", &tracking),
        ] {
            let d = time_fit(dense_blocks, 1, |b| {
                DenseGp::optimise(&b.x, &b.y, mode, start, &bounds, opts)
                    .unwrap()
                    .1
            });
            let l = time_fit(&blocks, 25, |b| {
                LatticeGp::optimise(&b.us, &b.vs, &b.y, mode, start, &bounds, opts)
                    .unwrap()
                    .1
            });
            row(label, gs, Some(&d), &l);
        }
        // Warm-started refits along a tracking sequence.
        let seq = track_blocks(n, 400, 99 + n as u64);
        for (label, opts) in [
            ("warm refit, precise", &precise),
            ("warm refit, tracking tol.", &tracking),
        ] {
            let (mut lat, r0) = LatticeGp::optimise(
                &seq[0].us, &seq[0].vs, &seq[0].y, mode, start, &bounds, opts,
            )
            .unwrap();
            let mut h = r0.hyper;
            let l = time_fit(&seq[1..], 1, |b| {
                let r = lat
                    .reoptimise(&b.us, &b.vs, &b.y, h, &bounds, opts)
                    .unwrap();
                h = r.hyper;
                r
            });
            let dn = if n == 17 { 12 } else { 60 };
            let mut hd = r0.hyper;
            let d = time_fit(&seq[1..dn], 1, |b| {
                let r = DenseGp::optimise(&b.x, &b.y, mode, hd, &bounds, opts)
                    .unwrap()
                    .1;
                hd = r.hyper;
                r
            });
            row(label, gs, Some(&d), &l);
        }
        // One objective evaluation (lml + gradient): new length scales (re-decomposition)
        // vs only σs²/σn² changed (cached decompositions and Ỹ).
        {
            let b = &blocks[1];
            let mut gp = LatticeGp::fit(&b.us, &b.vs, &b.y, start, mode).unwrap();
            let mut dn = DenseGp::fit(&b.x, &b.y, start, mode).unwrap();
            let mut scratch = Vec::new();
            let hs: Vec<Hyper> = (0..64)
                .map(|k| Hyper {
                    length: [0.1 + 0.001 * k as f64, 0.12 - 0.0005 * k as f64],
                    ..start
                })
                .collect();
            let hsig: Vec<Hyper> = (0..64)
                .map(|k| Hyper {
                    signal_var: 0.1 + 0.002 * k as f64,
                    noise_var: 1e-3 * (1.0 + 0.01 * k as f64),
                    ..start
                })
                .collect();
            let d = time_query(if n == 17 { 40 } else { 400 }, 1, |k| {
                dn.refit_hyper(hs[k % 64]).unwrap();
                dn.grad_with(&mut scratch)[0]
            });
            let mut obj = gp.objective();
            let l = time_query(4000, 1, |k| obj.eval(&hs[k % 64]).unwrap().0);
            row("objective eval (lml + grad), new ℓ", gs, Some(&d), &l);
            let l = time_query(4000, 1, |k| obj.eval(&hsig[k % 64]).unwrap().0);
            row("objective eval, only σs²/σn² changed", gs, None, &l);
        }
        // Posterior queries on a fitted model.
        let b = &blocks[0];
        let (lat, rep) =
            LatticeGp::optimise(&b.us, &b.vs, &b.y, mode, start, &bounds, &precise).unwrap();
        let den = DenseGp::fit(&b.x, &b.y, rep.hyper, mode).unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let pts: Vec<[f64; 2]> = (0..1024)
            .map(|_| {
                [
                    b.peak[0] + rng.random_range(-0.1..0.1),
                    b.peak[1] + rng.random_range(-0.1..0.1),
                ]
            })
            .collect();
        let q = |gp: &dyn Posterior, k: usize| {
            let (m, g) = gp.mean_and_grad(pts[k % pts.len()]);
            m + g[0] + g[1]
        };
        let d = time_query(2000, 100, |k| q(&den, k));
        let l = time_query(2000, 100, |k| q(&lat, k));
        row("posterior mean + gradient", gs, Some(&d), &l);
        let d = time_query(300, 20, |k| den.variance(pts[k % pts.len()]));
        let l = time_query(2000, 100, |k| lat.variance(pts[k % pts.len()]));
        row("posterior variance", gs, Some(&d), &l);
        // Append 10 ascent iterates onto a fitted model (per append).
        let mut ta = Vec::new();
        let mut td = Vec::new();
        for rep_i in 0..60 {
            let mut l2 = lat.clone();
            let mut d2 = den.clone();
            for k in 0..10 {
                let x = pts[(rep_i * 10 + k) % pts.len()];
                let yx = b.y[0] + 0.01 * k as f64;
                let t0 = Instant::now();
                l2.append(x, yx).unwrap();
                ta.push(t0.elapsed());
                let t0 = Instant::now();
                d2.append(x, yx).unwrap();
                td.push(t0.elapsed());
            }
        }
        row(
            "append off-lattice point (1st–10th)",
            gs,
            Some(&stats(td, vec![])),
            &stats(ta, vec![]),
        );
        // Same lattice fit with argmin's unbounded L-BFGS on the same objective (comparison).
        let mut ev = Vec::new();
        let mut ta = Vec::new();
        let mut tl = Vec::new();
        let mut el = Vec::new();
        for _ in 0..10 {
            for b in &blocks {
                let t0 = Instant::now();
                let mut gp = LatticeGp::fit(&b.us, &b.vs, &b.y, start, mode).unwrap();
                let r = {
                    let mut obj = gp.objective();
                    minimise_unbounded_argmin(
                        |t: &[f64; 4], g: &mut [f64; 4]| {
                            let (f, gl) = obj.eval(&Hyper::from_log(*t)).ok()?;
                            for i in 0..4 {
                                g[i] = -gl[i];
                            }
                            Some(-f)
                        },
                        start.to_log(),
                        precise.memory,
                        1e-6,
                        1e-12,
                        200,
                        400,
                    )
                    .unwrap()
                };
                gp.set_hyper(Hyper::from_log(r.x)).unwrap();
                ta.push(t0.elapsed());
                ev.push(r.evaluations);
                black_box(gp.lml());
                let t0 = Instant::now();
                let rr = LatticeGp::optimise(&b.us, &b.vs, &b.y, mode, start, &bounds, &precise)
                    .unwrap()
                    .1;
                tl.push(t0.elapsed());
                el.push(rr.evaluations);
            }
        }
        let a = stats(ta, ev);
        let o = stats(tl, el);
        println!(
            "| structured fit: argmin L-BFGS (unbounded) vs own projected L-BFGS | {gs} | {} / {} | {} | {} / {} | {} | {:.2}× | {} / {} |",
            fmt(a.median), fmt(a.p99), a.evals_median, fmt(o.median), fmt(o.p99), o.evals_median,
            a.median.as_secs_f64() / o.median.as_secs_f64(), a.samples, o.samples
        );
    }
}

fn criterion_benches() {
    let mut c = Criterion::default()
        .configure_from_args()
        .warm_up_time(Duration::from_millis(500));
    let bounds = Bounds::beam_default();
    let opts = OptimOptions::default();
    let start = Hyper::beam_default();
    let mode = MeanMode::SampleMean;
    for &n in &[9usize, 17] {
        let gs = n * n;
        let b = &random_blocks(n, 1, 3)[0];
        let (_, r) = LatticeGp::optimise(&b.us, &b.vs, &b.y, mode, start, &bounds, &opts).unwrap();
        println!(
            "criterion data set G_s = {gs}: {} evaluations, {r:?}",
            r.evaluations
        );
        let mut g = c.benchmark_group(format!("gpr_fit_optimise_{gs}"));
        g.sample_size(10)
            .measurement_time(Duration::from_secs(if n == 17 { 4 } else { 2 }));
        g.bench_function("dense", |bch| {
            bch.iter(|| DenseGp::optimise(&b.x, &b.y, mode, start, &bounds, &opts).unwrap())
        });
        g.bench_function("structured", |bch| {
            bch.iter(|| {
                LatticeGp::optimise(&b.us, &b.vs, &b.y, mode, start, &bounds, &opts).unwrap()
            })
        });
        g.finish();
        let (lat, rep) =
            LatticeGp::optimise(&b.us, &b.vs, &b.y, mode, start, &bounds, &opts).unwrap();
        let den = DenseGp::fit(&b.x, &b.y, rep.hyper, mode).unwrap();
        let x = [b.peak[0] + 0.01, b.peak[1] - 0.02];
        let mut g = c.benchmark_group(format!("gpr_mean_grad_{gs}"));
        g.measurement_time(Duration::from_secs(2));
        g.bench_function("dense", |bch| bch.iter(|| den.mean_and_grad(black_box(x))));
        g.bench_function("structured", |bch| {
            bch.iter(|| lat.mean_and_grad(black_box(x)))
        });
        g.finish();
    }
    c.final_summary();
}

fn main() {
    let which = std::env::var("GPR_BENCH").unwrap_or_default();
    // `cargo test --benches` runs bench binaries with `--bench` absent: keep that quick.
    let is_bench = std::env::args().any(|a| a == "--bench");
    if !is_bench {
        println!("gpr bench: run with `cargo bench --bench gpr`");
        return;
    }
    let load = || std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!("load average at start: {}", load().trim());
    if which != "criterion" {
        table();
        println!("load average after the table: {}", load().trim());
    }
    if which != "table" {
        criterion_benches();
    }
}
