//! The scikit-learn oracle (`shared/fixtures/gpr_sklearn.json`) reproduced by the dense GP.
//! Skips (with a note) when the shared folder is not present.
mod support;

use serde_json::Value;
use uavbeam_core::gpr::{Bounds, DenseGp, Hyper, MeanMode, OptimOptions, Posterior};

fn fixture() -> Option<Value> {
    let p = support::prerequisites::shared_file("fixtures/gpr_sklearn.json")?;
    let text = std::fs::read_to_string(p).expect("read fixture");
    Some(serde_json::from_str(&text).expect("parse fixture"))
}

fn vecf(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn points(v: &Value) -> Vec<[f64; 2]> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let p = vecf(p);
            [p[0], p[1]]
        })
        .collect()
}

fn hyper_of(v: &Value) -> Hyper {
    let l = vecf(&v["length_scale"]);
    Hyper {
        signal_var: v["signal_variance"].as_f64().unwrap(),
        length: [l[0], l[1]],
        noise_var: v["noise_variance"].as_f64().unwrap(),
    }
}

#[track_caller]
fn close(got: f64, want: f64, rel: f64, abs: f64, what: &str) {
    let err = (got - want).abs();
    assert!(
        err <= rel * want.abs() + abs,
        "{what}: got {got:.15e}, want {want:.15e} (err {err:.3e})"
    );
}

#[test]
fn fixed_hyperparameters_match_sklearn() {
    let Some(fx) = fixture() else { return };
    let x = points(&fx["X_train"]);
    let y = vecf(&fx["y_train"]);
    let xt = points(&fx["X_test"]);
    let f = &fx["fixed"];
    let h = hyper_of(f);
    let gp = DenseGp::fit(&x, &y, h, MeanMode::Zero).unwrap();

    // θ order and log transform.
    let theta = vecf(&f["theta"]);
    for (a, b) in h.to_log().iter().zip(&theta) {
        close(*a, *b, 1e-14, 0.0, "theta");
    }
    close(gp.lml(), f["lml"].as_f64().unwrap(), 1e-9, 0.0, "lml");
    let g = gp.lml_grad_log();
    for (k, want) in vecf(&f["lml_grad_wrt_theta"]).iter().enumerate() {
        close(g[k], *want, 1e-9, 0.0, "lml grad wrt theta");
    }
    // Natural parameters: d/dp = d/dlog p / p.
    let nat = [h.signal_var, h.length[0], h.length[1], h.noise_var];
    for (k, want) in vecf(&f["lml_grad_wrt_natural_params"]).iter().enumerate() {
        close(
            g[k] / nat[k],
            *want,
            1e-9,
            0.0,
            "lml grad wrt natural params",
        );
    }
    for (a, b) in gp.alpha().iter().zip(vecf(&f["alpha_vector"])) {
        close(*a, b, 1e-9, 1e-12, "alpha");
    }
    let mean = vecf(&f["mean"]);
    let std_f = vecf(&f["std_latent_f"]);
    let var_f = vecf(&f["var_latent_f"]);
    let std_sk = vecf(&f["std_sklearn_including_noise"]);
    let grads = points(&f["mean_grad_wrt_x"]);
    for (i, &p) in xt.iter().enumerate() {
        close(gp.mean(p), mean[i], 1e-9, 1e-13, "mean");
        let v = gp.variance(p);
        close(v, var_f[i], 1e-9, 1e-15, "latent variance");
        close(v.sqrt(), std_f[i], 1e-9, 1e-15, "latent std");
        close(
            (v + h.noise_var).sqrt(),
            std_sk[i],
            1e-9,
            1e-15,
            "sklearn std (with noise)",
        );
        let (m, gr) = gp.mean_and_grad(p);
        close(m, mean[i], 1e-9, 1e-13, "mean (from mean_and_grad)");
        close(gr[0], grads[i][0], 1e-9, 1e-12, "dmean/du");
        close(gr[1], grads[i][1], 1e-9, 1e-12, "dmean/dv");
    }

    // Append the last training point onto the fit of the first n−1 and compare the new
    // Cholesky row; then the appended model must equal the full fit.
    let n = x.len();
    let mut gp2 = DenseGp::fit(&x[..n - 1], &y[..n - 1], h, MeanMode::Zero).unwrap();
    gp2.append(x[n - 1], y[n - 1]).unwrap();
    let row = gp2.cholesky_row(n - 1).unwrap();
    let l12 = vecf(&f["chol_last_row_append"]["l12"]);
    let l22 = f["chol_last_row_append"]["l22"].as_f64().unwrap();
    assert_eq!(l12.len(), n - 1);
    for (a, b) in row[..n - 1].iter().zip(&l12) {
        close(*a, *b, 1e-9, 1e-14, "l12");
    }
    close(row[n - 1], l22, 1e-9, 0.0, "l22");
    close(
        gp2.lml(),
        f["lml"].as_f64().unwrap(),
        1e-9,
        0.0,
        "lml after append",
    );
    for (i, &p) in xt.iter().enumerate() {
        close(gp2.mean(p), mean[i], 1e-9, 1e-13, "mean after append");
    }
}

#[test]
fn optimised_hyperparameters_match_sklearn() {
    let Some(fx) = fixture() else { return };
    let x = points(&fx["X_train"]);
    let y = vecf(&fx["y_train"]);
    let xt = points(&fx["X_test"]);
    let o = &fx["optimized"];
    let start = hyper_of(&o["initial"]);
    let b = &o["bounds"];
    let pair = |v: &Value| {
        let p = vecf(v);
        (p[0], p[1])
    };
    let bounds = Bounds {
        signal_var: pair(&b["signal_variance"]),
        length: [pair(&b["length_scale"]), pair(&b["length_scale"])],
        noise_var: pair(&b["noise_variance"]),
    };
    let (gp, rep) = DenseGp::optimise(
        &x,
        &y,
        MeanMode::Zero,
        start,
        &bounds,
        &OptimOptions::default(),
    )
    .unwrap();
    eprintln!("sklearn optimise: {rep:?}");
    assert!(rep.converged);
    let want = hyper_of(o);
    close(
        rep.lml,
        o["lml"].as_f64().unwrap(),
        1e-6,
        0.0,
        "optimised lml",
    );
    // Our optimum must be at least as good as scipy's (to rounding).
    assert!(rep.lml >= o["lml"].as_f64().unwrap() - 1e-9);
    close(
        rep.hyper.signal_var,
        want.signal_var,
        1e-3,
        0.0,
        "signal_var",
    );
    close(rep.hyper.length[0], want.length[0], 1e-3, 0.0, "length_u");
    close(rep.hyper.length[1], want.length[1], 1e-3, 0.0, "length_v");
    close(rep.hyper.noise_var, want.noise_var, 1e-3, 0.0, "noise_var");
    let theta = vecf(&o["theta"]);
    for (a, b) in rep.hyper.to_log().iter().zip(&theta) {
        close(*a, *b, 0.0, 1e-3, "optimised theta");
    }
    let mean = vecf(&o["mean"]);
    let std_f = vecf(&o["std_latent_f"]);
    let std_sk = vecf(&o["std_sklearn_including_noise"]);
    for (i, &p) in xt.iter().enumerate() {
        close(gp.mean(p), mean[i], 1e-3, 1e-6, "optimised mean");
        close(
            gp.variance(p).sqrt(),
            std_f[i],
            1e-3,
            1e-6,
            "optimised latent std",
        );
        close(
            (gp.variance(p) + rep.hyper.noise_var).sqrt(),
            std_sk[i],
            1e-3,
            1e-6,
            "optimised sklearn std",
        );
    }
}

#[test]
fn local_optima_from_listed_starts() {
    // Each listed restart converges to (at least) the lml scipy found from it.
    let Some(fx) = fixture() else { return };
    let x = points(&fx["X_train"]);
    let y = vecf(&fx["y_train"]);
    let o = &fx["optimized"];
    let b = &o["bounds"];
    let pair = |v: &Value| {
        let p = vecf(v);
        (p[0], p[1])
    };
    let bounds = Bounds {
        signal_var: pair(&b["signal_variance"]),
        length: [pair(&b["length_scale"]), pair(&b["length_scale"])],
        noise_var: pair(&b["noise_variance"]),
    };
    let mut best = f64::NEG_INFINITY;
    for run in o["local_optima_from_each_start"].as_array().unwrap() {
        let st = vecf(&run["start_theta"]);
        let start = Hyper::from_log([st[0], st[1], st[2], st[3]]);
        let (_, rep) = DenseGp::optimise(
            &x,
            &y,
            MeanMode::Zero,
            start,
            &bounds,
            &OptimOptions::default(),
        )
        .unwrap();
        let want = run["lml"].as_f64().unwrap();
        eprintln!(
            "start {st:?}: lml {} (scipy {want}), evals {}",
            rep.lml, rep.evaluations
        );
        assert!(
            rep.lml >= want - 1e-5 * want.abs(),
            "lml {} < scipy {want}",
            rep.lml
        );
        best = best.max(rep.lml);
    }
    close(
        best,
        o["lml"].as_f64().unwrap(),
        1e-6,
        0.0,
        "best over restarts",
    );
}
