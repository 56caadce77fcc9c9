//! Every analytic gradient against central finite differences.

mod support;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use support::synth::{beam_magnitude, beam_problem};
use uavbeam_core::gpr::{DenseGp, Hyper, LatticeGp, MeanMode, Posterior};

fn grid_points(us: &[f64], vs: &[f64]) -> Vec<[f64; 2]> {
    us.iter()
        .flat_map(|&u| vs.iter().map(move |&v| [u, v]))
        .collect()
}

/// Central difference of `f` at `t` along coordinate `k` in log space.
fn fd<F: Fn([f64; 4]) -> f64>(f: &F, t: [f64; 4], k: usize, h: f64) -> f64 {
    let mut a = t;
    let mut b = t;
    a[k] += h;
    b[k] -= h;
    (f(a) - f(b)) / (2.0 * h)
}

#[track_caller]
fn check_grad(analytic: [f64; 4], numeric: [f64; 4], what: &str) {
    let scale = numeric.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    for k in 0..4 {
        let err = (analytic[k] - numeric[k]).abs();
        assert!(
            err <= 1e-6 * scale,
            "{what}[{k}]: analytic {} vs numeric {} (err {err:.2e}, scale {scale:.2e})",
            analytic[k],
            numeric[k]
        );
    }
}

fn hypers() -> Vec<Hyper> {
    vec![
        Hyper {
            signal_var: 0.2,
            length: [0.1, 0.14],
            noise_var: 1e-3,
        },
        Hyper {
            signal_var: 0.7,
            length: [0.25, 0.06],
            noise_var: 1e-2,
        },
    ]
}

#[test]
fn dense_lml_gradient_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(10);
    let x: Vec<[f64; 2]> = (0..30)
        .map(|_| [rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3)])
        .collect();
    let y: Vec<f64> = x
        .iter()
        .map(|&p| beam_magnitude(p, [0.05, -0.02]) + 0.02 * rng.random::<f64>())
        .collect();
    for mode in [MeanMode::Zero, MeanMode::SampleMean] {
        for h in hypers() {
            let gp = DenseGp::fit(&x, &y, h, mode).unwrap();
            let f = |t: [f64; 4]| {
                DenseGp::fit(&x, &y, Hyper::from_log(t), mode)
                    .unwrap()
                    .lml()
            };
            let t = h.to_log();
            let num = [0, 1, 2, 3].map(|k| fd(&f, t, k, 1e-5));
            check_grad(gp.lml_grad_log(), num, "dense lml grad");
        }
    }
}

#[test]
fn lattice_lml_gradient_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for &n in &[9usize, 17] {
        let (us, vs, y) = beam_problem([0.2, 0.1], [0.21, 0.12], n, 0.03, &mut rng);
        let extras: Vec<([f64; 2], f64)> = (0..4)
            .map(|k| {
                let p = [0.2 + 0.013 * k as f64, 0.1 - 0.007 * k as f64];
                (p, beam_magnitude(p, [0.21, 0.12]))
            })
            .collect();
        for mode in [MeanMode::Zero, MeanMode::SampleMean] {
            for h in hypers() {
                for with_extras in [false, true] {
                    let build = |hh: Hyper| {
                        let mut g = LatticeGp::fit(&us, &vs, &y, hh, mode).unwrap();
                        if with_extras {
                            for &(p, v) in &extras {
                                g.append(p, v).unwrap();
                            }
                        }
                        g
                    };
                    let gp = build(h);
                    let f = |t: [f64; 4]| build(Hyper::from_log(t)).lml();
                    let t = h.to_log();
                    let num = [0, 1, 2, 3].map(|k| fd(&f, t, k, 1e-5));
                    check_grad(gp.lml_grad_log(), num, "lattice lml grad");
                }
                // The optimiser's objective (lattice only) too.
                let mut gp = LatticeGp::fit(&us, &vs, &y, h, mode).unwrap();
                let mut obj = gp.objective();
                let (f0, g0) = obj.eval(&h).unwrap();
                let t = h.to_log();
                let mut num = [0.0; 4];
                for (k, nk) in num.iter_mut().enumerate() {
                    let mut a = t;
                    let mut b = t;
                    a[k] += 1e-5;
                    b[k] -= 1e-5;
                    let fa = obj.eval(&Hyper::from_log(a)).unwrap().0;
                    let fb = obj.eval(&Hyper::from_log(b)).unwrap().0;
                    *nk = (fa - fb) / 2e-5;
                }
                check_grad(g0, num, "lattice objective grad");
                drop(obj);
                // Guard restored the fitted state.
                assert!((gp.lml() - f0).abs() <= 1e-10 * f0.abs().max(1.0));
            }
        }
    }
}

#[test]
fn posterior_mean_gradient_matches_finite_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let (us, vs, y) = beam_problem([-0.1, 0.3], [-0.08, 0.27], 17, 0.03, &mut rng);
    let h = Hyper {
        signal_var: 0.15,
        length: [0.12, 0.1],
        noise_var: 1e-3,
    };
    let mut lat = LatticeGp::fit(&us, &vs, &y, h, MeanMode::SampleMean).unwrap();
    let mut den = DenseGp::fit(&grid_points(&us, &vs), &y, h, MeanMode::SampleMean).unwrap();
    for stage in 0..2 {
        if stage == 1 {
            for k in 0..3 {
                let p = [-0.08 + 0.004 * k as f64, 0.27 - 0.003 * k as f64];
                let v = beam_magnitude(p, [-0.08, 0.27]);
                lat.append(p, v).unwrap();
                den.append(p, v).unwrap();
            }
        }
        for _ in 0..50 {
            let x = [rng.random_range(-0.4..0.2), rng.random_range(0.0..0.6)];
            let e = 1e-6;
            for gp in [&lat as &dyn Posterior, &den as &dyn Posterior] {
                let (_, g) = gp.mean_and_grad(x);
                let nu = (gp.mean([x[0] + e, x[1]]) - gp.mean([x[0] - e, x[1]])) / (2.0 * e);
                let nv = (gp.mean([x[0], x[1] + e]) - gp.mean([x[0], x[1] - e])) / (2.0 * e);
                let scale = g[0].abs().max(g[1].abs()).max(1e-2);
                assert!((g[0] - nu).abs() <= 1e-6 * scale, "du {} vs {nu}", g[0]);
                assert!((g[1] - nv).abs() <= 1e-6 * scale, "dv {} vs {nv}", g[1]);
            }
        }
    }
}
