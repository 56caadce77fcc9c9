//! The projected L-BFGS of `uavbeam_core::gpr::optim`: test functions, active bounds, failed evaluations, and agreement with argmin's L-BFGS on unbounded problems.
mod support;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use support::argmin_reference::minimise_unbounded_argmin;
use uavbeam_core::gpr::optim::{minimise_box, minimise_box_warm, LbfgsMemory, OptimOptions, StopReason};
use uavbeam_core::gpr::GprError;

/// Extended Rosenbrock in N dimensions (minimum 0 at (1, …, 1)).
fn rosenbrock<const N: usize>(x: &[f64; N], g: &mut [f64; N]) -> Option<f64> {
    let mut f = 0.0;
    g.fill(0.0);
    for i in 0..N - 1 {
        let a = x[i + 1] - x[i] * x[i];
        let b = 1.0 - x[i];
        f += 100.0 * a * a + b * b;
        g[i] += -400.0 * x[i] * a - 2.0 * b;
        g[i + 1] += 200.0 * a;
    }
    Some(f)
}

const BIG: f64 = 1e6;

#[test]
fn rosenbrock_unbounded_2d_and_4d() {
    let opts = OptimOptions {
        max_iter: 500,
        max_evals: 2000,
        pgtol: 1e-9,
        ftol: 0.0,
        ..Default::default()
    };
    let r = minimise_box(rosenbrock::<2>, [-1.2, 1.0], [-BIG; 2], [BIG; 2], &opts).unwrap();
    eprintln!("2d: {r:?}");
    assert!(r.reason.converged(), "{r:?}");
    assert!(
        (r.x[0] - 1.0).abs() < 1e-7 && (r.x[1] - 1.0).abs() < 1e-7,
        "{r:?}"
    );
    let r = minimise_box(
        rosenbrock::<4>,
        [-1.2, 1.0, -1.2, 1.0],
        [-BIG; 4],
        [BIG; 4],
        &opts,
    )
    .unwrap();
    eprintln!("4d: {r:?}");
    assert!(r.reason.converged());
    // The 4-D extended Rosenbrock also has a local minimum near (−0.78, 0.61, 0.38, 0.15).
    assert!(r.f < 1e-12 || (r.f - 3.70).abs() < 0.05, "{r:?}");
    let r = minimise_box(
        rosenbrock::<4>,
        [0.5, 0.5, 0.5, 0.5],
        [-BIG; 4],
        [BIG; 4],
        &opts,
    )
    .unwrap();
    assert!(r.x.iter().all(|v| (v - 1.0).abs() < 1e-6), "{r:?}");
}

#[test]
fn rosenbrock_with_active_bound() {
    // Box x ∈ [−1.5, 0.8]²: optimum on the face x0 = 0.8 with x1 = 0.64 interior.
    let opts = OptimOptions {
        pgtol: 1e-10,
        ftol: 0.0,
        max_iter: 500,
        max_evals: 2000,
        ..Default::default()
    };
    let r = minimise_box(
        rosenbrock::<2>,
        [-1.2, 0.7],
        [-1.5, -1.5],
        [0.8, 0.8],
        &opts,
    )
    .unwrap();
    eprintln!("{r:?}");
    assert_eq!(r.reason, StopReason::ProjectedGradient);
    assert_eq!(r.x[0], 0.8);
    assert!((r.x[1] - 0.64).abs() < 1e-8, "{r:?}");
    // KKT: the gradient pushes out of the box at the active bound.
    assert!(r.g[0] < 0.0);
    // Both bounds active: unconstrained minimum (1,1) outside [−2, 0]².
    let r = minimise_box(
        rosenbrock::<2>,
        [-1.0, -1.0],
        [-2.0, -2.0],
        [0.0, 0.0],
        &opts,
    )
    .unwrap();
    let mut g = [0.0; 2];
    rosenbrock(&r.x, &mut g);
    assert!(kkt(&r.x, &g, &[-2.0, -2.0], &[0.0, 0.0], 1e-8), "{r:?}");
}

fn kkt<const N: usize>(x: &[f64; N], g: &[f64; N], lo: &[f64; N], hi: &[f64; N], tol: f64) -> bool {
    (0..N).all(|i| {
        if x[i] <= lo[i] {
            g[i] >= -tol
        } else if x[i] >= hi[i] {
            g[i] <= tol
        } else {
            g[i].abs() <= tol
        }
    })
}

#[test]
fn random_convex_quadratics_in_random_boxes_satisfy_kkt() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    // pgtol below what rounding allows for some draws: the ftol rule must then stop us.
    let opts = OptimOptions {
        pgtol: 1e-10,
        ftol: 1e-14,
        ..Default::default()
    };
    for case in 0..200 {
        // f = ½ (x−c)ᵀ A (x−c), A = MᵀM + 0.1 I with condition number up to ~1e3.
        let mut m = [[0.0; 4]; 4];
        for row in m.iter_mut() {
            for v in row.iter_mut() {
                *v = rng.random_range(-3.0..3.0);
            }
        }
        let mut a = [[0.0; 4]; 4];
        for i in 0..4 {
            for j in 0..4 {
                a[i][j] =
                    (0..4).map(|k| m[k][i] * m[k][j]).sum::<f64>() + if i == j { 0.1 } else { 0.0 };
            }
        }
        let c: [f64; 4] = std::array::from_fn(|_| rng.random_range(-3.0..3.0));
        let lo: [f64; 4] = std::array::from_fn(|_| rng.random_range(-2.0..0.0));
        let hi: [f64; 4] = std::array::from_fn(|i| lo[i] + rng.random_range(0.1..3.0));
        let x0: [f64; 4] = std::array::from_fn(|_| rng.random_range(-4.0..4.0)); // may be outside
        let f = |x: &[f64; 4], g: &mut [f64; 4]| {
            let d: [f64; 4] = std::array::from_fn(|i| x[i] - c[i]);
            let mut v = 0.0;
            for i in 0..4 {
                g[i] = (0..4).map(|j| a[i][j] * d[j]).sum();
                v += 0.5 * d[i] * g[i];
            }
            Some(v)
        };
        let r = minimise_box(f, x0, lo, hi, &opts).unwrap();
        assert!(r.reason.converged(), "case {case}: {r:?}");
        assert!((0..4).all(|i| r.x[i] >= lo[i] && r.x[i] <= hi[i]));
        let mut g = [0.0; 4];
        f(&r.x, &mut g);
        let scale = a.iter().flatten().fold(1.0f64, |s, v| s.max(v.abs()));
        // ftol·|f| = 1e-14·|f| of remaining decrease allows |g| ~ √(2·‖A‖·1e-14·|f|).
        let tol = 1e-7 * scale + 10.0 * (2.0 * scale * 1e-14 * r.f.abs().max(1.0)).sqrt();
        assert!(kkt(&r.x, &g, &lo, &hi, tol), "case {case}: {r:?} g {g:?}");
    }
}

#[test]
fn failed_evaluations_are_avoided() {
    // Objective undefined (None) for x0 > 0.5; the minimiser of the defined part is
    // (0.5, 0.25) on the edge of the defined region, so we stop near it.
    let f = |x: &[f64; 2], g: &mut [f64; 2]| if x[0] > 0.5 { None } else { rosenbrock(x, g) };
    let opts = OptimOptions {
        max_iter: 2000,
        max_evals: 5000,
        ..Default::default()
    };
    let r = minimise_box(f, [-1.2, 1.0], [-BIG; 2], [BIG; 2], &opts).unwrap();
    eprintln!("{r:?}");
    assert!(r.x[0] <= 0.5 && r.f.is_finite());
    assert!(r.f < 0.26, "{r:?}");
    // Start point that cannot be evaluated: error, no panic.
    let bad = |_: &[f64; 2], _: &mut [f64; 2]| None;
    assert!(matches!(
        minimise_box(bad, [0.0, 0.0], [-1.0; 2], [1.0; 2], &opts),
        Err(GprError::NotPsd(_))
    ));
}

#[test]
fn limits_and_invalid_input() {
    let opts = OptimOptions {
        max_evals: 7,
        ..Default::default()
    };
    let r = minimise_box(rosenbrock::<2>, [-1.2, 1.0], [-BIG; 2], [BIG; 2], &opts).unwrap();
    assert_eq!(r.reason, StopReason::MaxEvaluations);
    assert!(r.evaluations <= 7);
    let opts = OptimOptions {
        max_iter: 3,
        ..Default::default()
    };
    let r = minimise_box(rosenbrock::<2>, [-1.2, 1.0], [-BIG; 2], [BIG; 2], &opts).unwrap();
    assert_eq!(r.reason, StopReason::MaxIterations);
    assert_eq!(r.iterations, 3);
    let o = OptimOptions::default();
    assert!(minimise_box(rosenbrock::<2>, [0.0, 0.0], [1.0, 0.0], [0.0, 1.0], &o).is_err());
    assert!(minimise_box(rosenbrock::<2>, [f64::NAN, 0.0], [-1.0; 2], [1.0; 2], &o).is_err());
    assert!(minimise_box(
        rosenbrock::<2>,
        [0.0, 0.0],
        [f64::NEG_INFINITY, 0.0],
        [1.0; 2],
        &o
    )
    .is_err());
}

#[test]
fn agrees_with_argmin_on_unbounded_problems() {
    let mut rng = ChaCha8Rng::seed_from_u64(22);
    let opts = OptimOptions {
        pgtol: 1e-9,
        ftol: 0.0,
        max_iter: 1000,
        max_evals: 4000,
        ..Default::default()
    };
    let (mut ours_ev, mut theirs_ev) = (0usize, 0usize);
    for _ in 0..20 {
        let x0 = [rng.random_range(-2.0..2.0), rng.random_range(-1.0..3.0)];
        let a = minimise_unbounded_argmin(rosenbrock::<2>, x0, 6, 1e-9, 0.0, 1000, 4000).unwrap();
        let o = minimise_box(rosenbrock::<2>, x0, [-BIG; 2], [BIG; 2], &opts).unwrap();
        assert!(o.reason.converged(), "{o:?}");
        for i in 0..2 {
            assert!((a.x[i] - 1.0).abs() < 1e-5, "argmin {a:?}");
            assert!(
                (o.x[i] - a.x[i]).abs() < 1e-5,
                "ours {:?} vs argmin {:?}",
                o.x,
                a.x
            );
        }
        ours_ev += o.evaluations;
        theirs_ev += a.evaluations;
    }
    eprintln!("Rosenbrock 2-D, 20 starts: evaluations ours {ours_ev}, argmin {theirs_ev}");
    // A smooth strictly convex 4-D problem (log-sum-exp + quadratic) from random starts.
    for _ in 0..10 {
        let w: [f64; 4] = std::array::from_fn(|_| rng.random_range(-1.0..1.0));
        let f = move |x: &[f64; 4], g: &mut [f64; 4]| {
            let e: [f64; 4] = std::array::from_fn(|i| (x[i] * w[i]).exp());
            let s: f64 = e.iter().sum();
            let mut v = s.ln();
            for i in 0..4 {
                g[i] = w[i] * e[i] / s + 0.2 * (x[i] - 0.3 * i as f64);
                v += 0.1 * (x[i] - 0.3 * i as f64).powi(2);
            }
            Some(v)
        };
        let x0: [f64; 4] = std::array::from_fn(|_| rng.random_range(-3.0..3.0));
        let a = minimise_unbounded_argmin(f, x0, 6, 1e-10, 0.0, 1000, 4000).unwrap();
        let o = minimise_box(f, x0, [-BIG; 4], [BIG; 4], &opts).unwrap();
        for i in 0..4 {
            assert!(
                (o.x[i] - a.x[i]).abs() < 1e-6,
                "ours {:?} argmin {:?}",
                o.x,
                a.x
            );
        }
        assert!(o.f <= a.f + 1e-12);
    }
}

#[test]
fn warm_memory_speeds_up_a_related_problem() {
    // Two nearby ill-conditioned quadratics: the second solve reuses the curvature pairs.
    let quad = |c: f64| {
        move |x: &[f64; 4], g: &mut [f64; 4]| {
            let d = [1.0, 30.0, 300.0, 3000.0];
            let mut v = 0.0;
            for i in 0..4 {
                let e = x[i] - c * (i as f64 + 1.0);
                g[i] = d[i] * e;
                v += 0.5 * d[i] * e * e;
            }
            Some(v)
        }
    };
    let opts = OptimOptions {
        pgtol: 1e-8,
        ftol: 0.0,
        ..Default::default()
    };
    let mut mem = LbfgsMemory::default();
    let r1 = minimise_box_warm(quad(0.1), [0.0; 4], [-BIG; 4], [BIG; 4], &opts, &mut mem).unwrap();
    assert!(!mem.is_empty());
    let cold = minimise_box(quad(0.11), r1.x, [-BIG; 4], [BIG; 4], &opts).unwrap();
    let warm = minimise_box_warm(quad(0.11), r1.x, [-BIG; 4], [BIG; 4], &opts, &mut mem).unwrap();
    eprintln!(
        "cold {} evals, warm {} evals",
        cold.evaluations, warm.evaluations
    );
    assert!(warm.reason.converged() && cold.reason.converged());
    assert!(warm.evaluations < cold.evaluations);
    for i in 0..4 {
        assert!((warm.x[i] - 0.11 * (i as f64 + 1.0)).abs() < 1e-8);
    }
}
