//! Property tests (proptest with a fixed ChaCha seed: every run draws the same cases).

use proptest::prelude::*;
use uavbeam_core::gpr::{kernel, DenseGp, Hyper, LatticeGp, MeanMode, Posterior};

fn hyper_strategy() -> impl Strategy<Value = Hyper> {
    (
        -4.0f64..1.0,
        (-3.5f64..-0.5),
        (-3.5f64..-0.5),
        -9.0f64..-2.0,
    )
        .prop_map(|(s, a, b, n)| Hyper::from_log([s, a, b, n]))
}

fn points_strategy(max: usize) -> impl Strategy<Value = Vec<[f64; 2]>> {
    prop::collection::vec(
        (-0.5f64..0.5, -0.5f64..0.5).prop_map(|(u, v)| [u, v]),
        1..max,
    )
}

fn cfg() -> ProptestConfig {
    ProptestConfig {
        cases: 64,
        rng_algorithm: prop::test_runner::RngAlgorithm::ChaCha,
        rng_seed: prop::test_runner::RngSeed::Fixed(0x6770_7231),
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

proptest! {
    #![proptest_config(cfg())]

    #[test]
    fn kernel_matrix_is_psd(h in hyper_strategy(), x in points_strategy(40)) {
        let n = x.len();
        let k = nalgebra::DMatrix::from_fn(n, n, |i, j| kernel(&h, x[i], x[j]));
        let eig = nalgebra::SymmetricEigen::new(k);
        let min = eig.eigenvalues.iter().cloned().fold(f64::INFINITY, f64::min);
        prop_assert!(min >= -1e-10 * h.signal_var * n as f64, "min eigenvalue {min}");
    }

    #[test]
    fn dense_variance_between_zero_and_prior(
        h in hyper_strategy(),
        x in points_strategy(30),
        yseed in prop::collection::vec(-1.0f64..1.0, 30),
        q in prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 10),
        sample_mean in any::<bool>(),
    ) {
        let y = &yseed[..x.len()];
        let mode = if sample_mean { MeanMode::SampleMean } else { MeanMode::Zero };
        let gp = DenseGp::fit(&x, y, h, mode).unwrap();
        for (u, v) in q {
            let var = gp.variance([u, v]);
            prop_assert!(var >= 0.0);
            prop_assert!(var <= h.signal_var * (1.0 + 1e-12), "{var} > {}", h.signal_var);
        }
    }

    #[test]
    fn lattice_variance_between_zero_and_prior(
        h in hyper_strategy(),
        nu in 1usize..8,
        nv in 1usize..8,
        step in 0.01f64..0.08,
        yseed in prop::collection::vec(-1.0f64..1.0, 64),
        ex in points_strategy(5),
        q in prop::collection::vec((-1.0f64..1.0, -1.0f64..1.0), 10),
    ) {
        let us: Vec<f64> = (0..nu).map(|i| -0.2 + step * i as f64).collect();
        let vs: Vec<f64> = (0..nv).map(|j| 0.1 - step * (nv - 1 - j) as f64).collect();
        let y = &yseed[..nu * nv];
        let mut gp = LatticeGp::fit(&us, &vs, y, h, MeanMode::SampleMean).unwrap();
        for (k, p) in ex.iter().enumerate() {
            // Skip points that would make K singular (possible with tiny noise).
            let _ = gp.append(*p, yseed[k]);
        }
        for (u, v) in q {
            let var = gp.variance([u, v]);
            prop_assert!(var >= 0.0);
            prop_assert!(var <= h.signal_var * (1.0 + 1e-12), "{var} > {}", h.signal_var);
        }
    }

    #[test]
    fn dense_append_equals_refit(
        h in hyper_strategy(),
        x in points_strategy(25),
        extra in points_strategy(6),
        yseed in prop::collection::vec(-1.0f64..1.0, 32),
        sample_mean in any::<bool>(),
    ) {
        let mode = if sample_mean { MeanMode::SampleMean } else { MeanMode::Zero };
        let n = x.len();
        let y = &yseed[..n];
        let mut gp = DenseGp::fit(&x, y, h, mode).unwrap();
        let mut xs = x.clone();
        let mut ys = y.to_vec();
        for (k, p) in extra.iter().enumerate() {
            gp.append(*p, yseed[n + k]).unwrap();
            xs.push(*p);
            ys.push(yseed[n + k]);
        }
        let re = DenseGp::fit(&xs, &ys, h, mode).unwrap();
        assert_same(&gp, &re)?;
    }

    #[test]
    fn lattice_append_equals_refit(
        h in hyper_strategy(),
        n in 2usize..9,
        extra in points_strategy(6),
        yseed in prop::collection::vec(-1.0f64..1.0, 90),
        sample_mean in any::<bool>(),
    ) {
        let mode = if sample_mean { MeanMode::SampleMean } else { MeanMode::Zero };
        let step = 2.0 / 64.0;
        let us: Vec<f64> = (0..n).map(|i| 0.05 + step * i as f64).collect();
        let vs: Vec<f64> = (0..n).map(|j| -0.1 + step * j as f64).collect();
        let y = &yseed[..n * n];
        let mut gp = LatticeGp::fit(&us, &vs, y, h, mode).unwrap();
        let mut xs: Vec<[f64; 2]> = us.iter().flat_map(|&u| vs.iter().map(move |&v| [u, v])).collect();
        let mut ys = y.to_vec();
        for (k, p) in extra.iter().enumerate() {
            gp.append(*p, yseed[n * n + k]).unwrap();
            xs.push(*p);
            ys.push(yseed[n * n + k]);
        }
        let re = DenseGp::fit(&xs, &ys, h, mode).unwrap();
        assert_same(&gp, &re)?;
    }
}

fn assert_same(a: &dyn Posterior, b: &dyn Posterior) -> Result<(), TestCaseError> {
    // Tolerances relative to the conditioning: ill-conditioned draws (tiny noise, long
    // length scales) lose digits in *both* computations.
    let tol = 1e-7;
    let s = b.lml().abs().max(1.0);
    prop_assert!(
        (a.lml() - b.lml()).abs() <= tol * s,
        "lml {} vs {}",
        a.lml(),
        b.lml()
    );
    for &x in &[[0.0, 0.0], [0.1, -0.05], [0.3, 0.2], [-0.4, 0.45]] {
        let (ma, ga) = a.mean_and_grad(x);
        let (mb, gb) = b.mean_and_grad(x);
        let ms = mb.abs().max(1.0);
        prop_assert!((ma - mb).abs() <= tol * ms, "mean {ma} vs {mb}");
        let gs = gb[0].abs().max(gb[1].abs()).max(1.0);
        prop_assert!((ga[0] - gb[0]).abs() <= tol * gs && (ga[1] - gb[1]).abs() <= tol * gs);
        let sv = b.hyper().signal_var;
        prop_assert!((a.variance(x) - b.variance(x)).abs() <= tol * sv);
    }
    Ok(())
}
