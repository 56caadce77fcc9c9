//! Structured (Kronecker) GP against the dense GP on the same points.

mod support;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use support::synth::{beam_lattice, beam_problem};
use uavbeam_core::gpr::{
    Bounds, DenseGp, GprError, Hyper, LatticeGp, MeanMode, OptimOptions, Posterior,
};

fn grid_points(us: &[f64], vs: &[f64]) -> Vec<[f64; 2]> {
    let mut x = Vec::new();
    for &u in us {
        for &v in vs {
            x.push([u, v]);
        }
    }
    x
}

#[track_caller]
fn close(got: f64, want: f64, rel: f64, scale: f64, what: &str) {
    let err = (got - want).abs();
    assert!(
        err <= rel * (want.abs() + scale),
        "{what}: got {got:.15e}, want {want:.15e} (err {err:.3e})"
    );
}

/// Compare every posterior quantity of `a` and `b` at random points around the grid.
fn compare(
    a: &dyn Posterior,
    b: &dyn Posterior,
    rng: &mut ChaCha8Rng,
    lo: [f64; 2],
    hi: [f64; 2],
    tol: f64,
) {
    assert_eq!(a.n_train(), b.n_train());
    let lml_scale = b.lml().abs().max(1.0);
    close(a.lml(), b.lml(), tol, lml_scale, "lml");
    let (ga, gb) = (a.lml_grad_log(), b.lml_grad_log());
    let gscale = gb.iter().fold(1.0f64, |m, v| m.max(v.abs()));
    for k in 0..4 {
        close(ga[k], gb[k], tol, gscale, "lml grad");
    }
    close(a.offset(), b.offset(), tol, 1.0, "offset");
    for _ in 0..40 {
        let x = [
            rng.random_range(lo[0]..hi[0]),
            rng.random_range(lo[1]..hi[1]),
        ];
        let (ma, gra) = a.mean_and_grad(x);
        let (mb, grb) = b.mean_and_grad(x);
        close(ma, mb, tol, 1.0, "mean");
        close(a.mean(x), mb, tol, 1.0, "mean()");
        let gs = grb[0].abs().max(grb[1].abs()).max(1.0);
        close(gra[0], grb[0], tol, gs, "dmean/du");
        close(gra[1], grb[1], tol, gs, "dmean/dv");
        close(
            a.variance(x),
            b.variance(x),
            tol,
            b.hyper().signal_var,
            "variance",
        );
    }
}

fn hypers() -> Vec<Hyper> {
    vec![
        Hyper {
            signal_var: 0.3,
            length: [0.12, 0.09],
            noise_var: 1e-3,
        },
        Hyper {
            signal_var: 0.05,
            length: [0.2, 0.2],
            noise_var: 2.5e-3,
        },
        Hyper {
            signal_var: 1.3,
            length: [0.05, 0.31],
            noise_var: 0.02,
        },
    ]
}

#[test]
fn lattice_matches_dense_on_beam_grids() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for &n in &[9usize, 17] {
        for mode in [MeanMode::Zero, MeanMode::SampleMean] {
            for h in hypers() {
                let (us, vs, y) = beam_problem([0.31, -0.12], [0.33, -0.1], n, 0.03, &mut rng);
                let lat = LatticeGp::fit(&us, &vs, &y, h, mode).unwrap();
                assert_eq!(lat.uses_centro_split(), (true, true));
                let den = DenseGp::fit(&grid_points(&us, &vs), &y, h, mode).unwrap();
                let lo = [us[0] - 0.05, vs[0] - 0.05];
                let hi = [us[n - 1] + 0.05, vs[n - 1] + 0.05];
                compare(&lat, &den, &mut rng, lo, hi, 1e-9);
            }
        }
    }
}

#[test]
fn lattice_matches_dense_on_irregular_rectangular_grid() {
    // Non-uniform, non-symmetric axes of different sizes: the generic eigen path.
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let mut us: Vec<f64> = (0..7).map(|_| rng.random_range(-0.3..0.3)).collect();
    let mut vs: Vec<f64> = (0..5).map(|_| rng.random_range(-0.2..0.4)).collect();
    us.sort_by(|a, b| a.partial_cmp(b).unwrap());
    vs.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let y = beam_lattice(&us, &vs, [0.05, 0.1], 0.02, &mut rng);
    for mode in [MeanMode::Zero, MeanMode::SampleMean] {
        for h in hypers() {
            let lat = LatticeGp::fit(&us, &vs, &y, h, mode).unwrap();
            assert_eq!(lat.uses_centro_split(), (false, false));
            let den = DenseGp::fit(&grid_points(&us, &vs), &y, h, mode).unwrap();
            compare(&lat, &den, &mut rng, [-0.4, -0.3], [0.4, 0.5], 1e-9);
        }
    }
    // Even-sized symmetric axis (centro split, even case) by 1-point axis.
    let us: Vec<f64> = (0..6).map(|i| -0.1 + 0.04 * i as f64).collect();
    let vs = vec![0.07];
    let y = beam_lattice(&us, &vs, [0.0, 0.05], 0.02, &mut rng);
    let h = hypers()[0];
    let lat = LatticeGp::fit(&us, &vs, &y, h, MeanMode::SampleMean).unwrap();
    assert_eq!(lat.uses_centro_split(), (true, false));
    let den = DenseGp::fit(&grid_points(&us, &vs), &y, h, MeanMode::SampleMean).unwrap();
    compare(&lat, &den, &mut rng, [-0.2, 0.0], [0.2, 0.1], 1e-9);
}

#[test]
fn appended_off_lattice_points_match_dense_union() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for &n in &[9usize, 17] {
        for mode in [MeanMode::Zero, MeanMode::SampleMean] {
            let h = Hyper {
                signal_var: 0.25,
                length: [0.11, 0.13],
                noise_var: 4e-4,
            };
            let peak = [0.02, 0.04];
            let (us, vs, y) = beam_problem([0.0, 0.0], peak, n, 0.02, &mut rng);
            let mut lat = LatticeGp::fit(&us, &vs, &y, h, mode).unwrap();
            let mut xs = grid_points(&us, &vs);
            let mut ys = y.clone();
            let mut den_inc = DenseGp::fit(&xs, &ys, h, mode).unwrap();
            // A hybrid-scheme-like sequence of iterates converging to the peak; the first
            // iterate is a lattice point itself (Algorithm 1 starts from the best beam).
            let mut x = [us[2], vs[n - 3]];
            for _ in 0..6 {
                let yx = support::synth::beam_magnitude(x, peak)
                    + 0.02 * (rng.random::<f64>() - 0.5);
                lat.append(x, yx).unwrap();
                den_inc.append(x, yx).unwrap();
                xs.push(x);
                ys.push(yx);
                let den = DenseGp::fit(&xs, &ys, h, mode).unwrap();
                let lo = [us[0] - 0.05, vs[0] - 0.05];
                let hi = [us[n - 1] + 0.05, vs[n - 1] + 0.05];
                compare(&lat, &den, &mut rng, lo, hi, 1e-9);
                compare(&den_inc, &den, &mut rng, lo, hi, 1e-9);
                x = [
                    0.5 * (x[0] + peak[0]) + 0.003,
                    0.5 * (x[1] + peak[1]) - 0.002,
                ];
            }
            assert_eq!(lat.n_extras(), 6);
            // Changing hyperparameters re-borders the extras.
            let h2 = Hyper {
                signal_var: 0.4,
                length: [0.09, 0.15],
                noise_var: 1e-3,
            };
            lat.set_hyper(h2).unwrap();
            let den = DenseGp::fit(&xs, &ys, h2, mode).unwrap();
            compare(&lat, &den, &mut rng, [-0.3, -0.3], [0.3, 0.3], 1e-9);
            lat.clear_extras();
            let den = DenseGp::fit(&grid_points(&us, &vs), &y, h2, mode).unwrap();
            compare(&lat, &den, &mut rng, [-0.3, -0.3], [0.3, 0.3], 1e-9);
        }
    }
}

#[test]
fn optimised_fits_agree() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let bounds = Bounds::beam_default();
    let opts = OptimOptions::default();
    for &n in &[9usize, 17] {
        for mode in [MeanMode::Zero, MeanMode::SampleMean] {
            let (us, vs, y) = beam_problem([0.1, 0.2], [0.12, 0.17], n, 0.02, &mut rng);
            let start = Hyper::beam_default();
            let (lat, rl) = LatticeGp::optimise(&us, &vs, &y, mode, start, &bounds, &opts).unwrap();
            let (den, rd) =
                DenseGp::optimise(&grid_points(&us, &vs), &y, mode, start, &bounds, &opts).unwrap();
            eprintln!("n={n} {mode:?}\n lattice {rl:?}\n dense   {rd:?}");
            assert!(rl.converged && rd.converged);
            close(rl.lml, rd.lml, 1e-8, 1.0, "optimised lml");
            let (a, b) = (rl.hyper.to_log(), rd.hyper.to_log());
            for k in 0..4 {
                close(a[k], b[k], 1e-6, 1.0, "optimised log hyper");
            }
            close(lat.lml(), rl.lml, 1e-12, 1.0, "model lml = report lml");
            close(den.lml(), rd.lml, 1e-12, 1.0, "model lml = report lml");
            // At the optimum the lattice model equals a dense fit with its hyperparameters.
            let den2 = DenseGp::fit(&grid_points(&us, &vs), &y, rl.hyper, mode).unwrap();
            compare(&lat, &den2, &mut rng, [-0.2, -0.1], [0.4, 0.5], 1e-9);
        }
    }
}

#[test]
fn warm_refit_on_shifted_grid_reuses_decompositions() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let bounds = Bounds::beam_default();
    let opts = OptimOptions::default();
    let (us, vs, y) = beam_problem([0.1, 0.2], [0.11, 0.21], 17, 0.02, &mut rng);
    let (mut lat, r0) = LatticeGp::optimise(
        &us,
        &vs,
        &y,
        MeanMode::SampleMean,
        Hyper::beam_default(),
        &bounds,
        &opts,
    )
    .unwrap();
    // Refit the same data from its own optimum: converged at once, no new decomposition.
    let d0 = lat.decompositions();
    let r1 = lat
        .reoptimise(&us, &vs, &y, r0.hyper, &bounds, &opts)
        .unwrap();
    assert!(r1.evaluations <= 2, "{r1:?}");
    assert_eq!(lat.decompositions(), d0);
    // Changing only σs²/σn² reuses the decompositions.
    lat.set_hyper(Hyper {
        signal_var: 0.3,
        noise_var: 2e-3,
        ..r0.hyper
    })
    .unwrap();
    assert_eq!(lat.decompositions(), d0);
    lat.set_hyper(Hyper {
        length: [0.2, r0.hyper.length[1]],
        ..r0.hyper
    })
    .unwrap();
    assert_eq!(lat.decompositions(), (d0.0 + 1, d0.1));
    // Shifted block: new centre, moved peak.
    let (us2, vs2, y2) = beam_problem([0.1 + 2.0 / 64.0, 0.2], [0.125, 0.205], 17, 0.02, &mut rng);
    let r2 = lat
        .reoptimise(&us2, &vs2, &y2, r0.hyper, &bounds, &opts)
        .unwrap();
    let (_, rc) = LatticeGp::optimise(
        &us2,
        &vs2,
        &y2,
        MeanMode::SampleMean,
        Hyper::beam_default(),
        &bounds,
        &opts,
    )
    .unwrap();
    eprintln!("cold {rc:?}\nwarm {r2:?}");
    assert!(r2.converged);
    assert!(r2.evaluations < rc.evaluations);
    close(r2.lml, rc.lml, 1e-8, 1.0, "warm vs cold lml");
    let den = DenseGp::fit(
        &grid_points(&us2, &vs2),
        &y2,
        r2.hyper,
        MeanMode::SampleMean,
    )
    .unwrap();
    compare(&lat, &den, &mut rng, [0.0, 0.0], [0.3, 0.4], 1e-9);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let h = Hyper::beam_default();
    let us = [0.0, 0.1, 0.2];
    let vs = [0.0, 0.1];
    let y = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6];
    assert!(matches!(
        LatticeGp::fit(&us, &vs, &y[..5], h, MeanMode::Zero),
        Err(GprError::LengthMismatch { .. })
    ));
    let mut yn = y;
    yn[2] = f64::NAN;
    assert!(matches!(
        LatticeGp::fit(&us, &vs, &yn, h, MeanMode::Zero),
        Err(GprError::NonFinite(_))
    ));
    assert!(matches!(
        LatticeGp::fit(&[0.0, f64::INFINITY, 0.2], &vs, &y, h, MeanMode::Zero),
        Err(GprError::NonFinite(_))
    ));
    assert!(matches!(
        LatticeGp::fit(&[], &vs, &[], h, MeanMode::Zero),
        Err(GprError::Empty)
    ));
    let bad = Hyper {
        signal_var: -1.0,
        ..h
    };
    assert!(matches!(
        LatticeGp::fit(&us, &vs, &y, bad, MeanMode::Zero),
        Err(GprError::InvalidHyper(_))
    ));
    let nanh = Hyper {
        length: [f64::NAN, 0.1],
        ..h
    };
    assert!(matches!(
        DenseGp::fit(&[[0.0, 0.0]], &[1.0], nanh, MeanMode::Zero),
        Err(GprError::NonFinite(_))
    ));
    assert!(matches!(
        DenseGp::fit(&[[0.0, 0.0]], &[1.0, 2.0], h, MeanMode::Zero),
        Err(GprError::LengthMismatch { .. })
    ));
    assert!(matches!(
        DenseGp::fit(&[], &[], h, MeanMode::Zero),
        Err(GprError::Empty)
    ));
    // Duplicate points without noise: not positive definite.
    let h0 = Hyper {
        noise_var: 0.0,
        ..h
    };
    assert!(matches!(
        DenseGp::fit(&[[0.0, 0.0], [0.0, 0.0]], &[1.0, 1.0], h0, MeanMode::Zero),
        Err(GprError::NotPsd(_))
    ));
    let mut d = DenseGp::fit(&[[0.0, 0.0]], &[1.0], h0, MeanMode::Zero).unwrap();
    assert!(matches!(
        d.append([0.0, 0.0], 1.0),
        Err(GprError::NotPsd(_))
    ));
    assert_eq!(d.n_train(), 1);
    assert!(d.append([f64::NAN, 0.0], 1.0).is_err());
    // Lattice append of a point onto a noiseless lattice point: singular, model unchanged.
    let mut lat = LatticeGp::fit(
        &us,
        &vs,
        &y,
        Hyper {
            noise_var: 1e-6,
            ..h
        },
        MeanMode::Zero,
    )
    .unwrap();
    let before = lat.mean([0.05, 0.05]);
    assert!(lat.append([0.1, f64::NAN], 0.3).is_err());
    assert_eq!(lat.n_extras(), 0);
    assert_eq!(lat.mean([0.05, 0.05]), before);
    // Bad bounds.
    let bb = Bounds {
        noise_var: (1.0, 0.1),
        ..Bounds::beam_default()
    };
    assert!(matches!(
        LatticeGp::optimise(
            &us,
            &vs,
            &y,
            MeanMode::Zero,
            h,
            &bb,
            &OptimOptions::default()
        ),
        Err(GprError::InvalidBounds(_))
    ));
}

#[test]
fn tracking_tolerances_stay_close_to_the_precise_optimum() {
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let bounds = Bounds::beam_default();
    let (mut max_dt, mut max_dl) = (0.0f64, 0.0f64);
    for _ in 0..20 {
        let c = [rng.random_range(-0.5..0.5), rng.random_range(-0.5..0.5)];
        let p = [
            c[0] + rng.random_range(-0.06..0.06),
            c[1] + rng.random_range(-0.06..0.06),
        ];
        let (us, vs, y) = beam_problem(c, p, 17, 0.03, &mut rng);
        let start = Hyper::beam_default();
        let mode = MeanMode::SampleMean;
        let (_, rp) =
            LatticeGp::optimise(&us, &vs, &y, mode, start, &bounds, &OptimOptions::default())
                .unwrap();
        let (_, rt) = LatticeGp::optimise(
            &us,
            &vs,
            &y,
            mode,
            start,
            &bounds,
            &OptimOptions::tracking(),
        )
        .unwrap();
        assert!(rp.converged && rt.converged);
        assert!(rt.lml <= rp.lml + 1e-9 * rp.lml.abs());
        max_dl = max_dl.max((rp.lml - rt.lml).abs() / rp.lml.abs());
        for (a, b) in rp.hyper.to_log().iter().zip(rt.hyper.to_log()) {
            max_dt = max_dt.max((a - b).abs());
        }
    }
    eprintln!("tracking vs precise: max |Δθ_log| {max_dt:.2e}, max rel Δlml {max_dl:.2e}");
    assert!(max_dl < 1e-8, "{max_dl}");
    assert!(max_dt < 1e-3, "{max_dt}");
}

#[test]
fn failed_refits_fall_back_to_the_prior() {
    let h = Hyper {
        signal_var: 0.3,
        length: [0.1, 0.1],
        noise_var: 1e-3,
    };
    let x = [[0.0, 0.0], [0.0, 0.0], [0.1, 0.0]];
    let y = [0.5, 0.6, 0.2];
    let mut d = DenseGp::fit(&x, &y, h, MeanMode::SampleMean).unwrap();
    assert!(d.is_fitted());
    let err = d.refit_hyper(Hyper {
        noise_var: 0.0,
        ..h
    });
    assert!(matches!(err, Err(GprError::NotPsd(_))));
    assert!(!d.is_fitted());
    let off = d.offset();
    assert_eq!(d.mean_and_grad([0.05, 0.0]), (off, [0.0, 0.0]));
    assert_eq!(d.variance([0.05, 0.0]), 0.3);
    assert!(d.lml().is_nan());
    assert!(d.append([0.2, 0.0], 0.1).is_err());
    d.refit_hyper(h).unwrap();
    assert!(d.is_fitted() && d.lml().is_finite());

    // Lattice with a repeated coordinate and no noise: S has zeros.
    let us = [0.0, 0.0, 0.05];
    let vs = [0.0, 0.05];
    let yl = [0.1, 0.2, 0.15, 0.25, 0.3, 0.1];
    let mut l = LatticeGp::fit(&us, &vs, &yl, h, MeanMode::Zero).unwrap();
    assert!(matches!(
        l.set_hyper(Hyper {
            noise_var: 0.0,
            ..h
        }),
        Err(GprError::NotPsd(_))
    ));
    assert!(!l.is_fitted());
    assert_eq!(l.mean_and_grad([0.02, 0.02]), (0.0, [0.0, 0.0]));
    assert_eq!(l.variance([0.02, 0.02]), 0.3);
    assert!(l.lml().is_nan() && l.lml_grad_log()[0].is_nan());
    assert!(l.append([0.01, 0.01], 0.2).is_err());
    l.set_hyper(h).unwrap();
    assert!(l.is_fitted() && l.lml().is_finite());
}

#[test]
fn degenerate_data_optimises_without_error() {
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let bounds = Bounds::beam_default();
    let (us, vs) = support::synth::lattice([0.0, 0.0], 17, 2.0 / 64.0);
    let noise: Vec<f64> = (0..289)
        .map(|_| 0.05 * (rng.random::<f64>() - 0.5))
        .collect();
    let cases: Vec<(&str, Vec<f64>, MeanMode)> = vec![
        (
            "constant, sample mean",
            vec![0.5; 289],
            MeanMode::SampleMean,
        ),
        ("zeros, zero mean", vec![0.0; 289], MeanMode::Zero),
        ("pure noise", noise, MeanMode::SampleMean),
        (
            "far peak (tail only)",
            beam_lattice(&us, &vs, [0.6, -0.6], 0.01, &mut rng),
            MeanMode::SampleMean,
        ),
    ];
    for (name, y, mode) in cases {
        for opts in [OptimOptions::default(), OptimOptions::tracking()] {
            let (gp, r) =
                LatticeGp::optimise(&us, &vs, &y, mode, Hyper::beam_default(), &bounds, &opts)
                    .unwrap();
            eprintln!("{name}: {r:?}");
            assert!(r.lml.is_finite() && gp.is_fitted(), "{name}");
            assert!(
                r.converged || r.evaluations >= opts.max_evals || r.iterations >= opts.max_iter,
                "{name}: {r:?}"
            );
            assert_eq!(bounds.clamp(&r.hyper), r.hyper, "{name}: outside bounds");
            let (m, g) = gp.mean_and_grad([0.01, 0.02]);
            assert!(m.is_finite() && g[0].is_finite() && g[1].is_finite());
        }
    }
}

/// The synthetic data's main lobe (tests/support/synth.rs) has the shape the GP tests assume.
#[test]
fn synthetic_main_lobe_shape() {
    assert!((support::synth::dirichlet(8, 0.0) - 1.0).abs() < 1e-15);
    assert!(support::synth::dirichlet(8, 0.25).abs() < 1e-12);
    assert!(support::synth::dirichlet(8, 0.1) > 0.5 && support::synth::dirichlet(8, 0.1) < 1.0);
    assert!((support::synth::dirichlet(8, 1e-7) - 1.0).abs() < 1e-9);
}
