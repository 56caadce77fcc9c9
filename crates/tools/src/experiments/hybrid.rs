//! `experiment hybrid` (paper Fig.
//! hybridbf_mse): angle MSE with its CRB, iterations, pilots, and simulated vs
//! MAE-predicted SE against SNR 0–30 dB, σ_G = 4 m, for gpr-hybrid (η = 0.01 and
//! 0.005), the perturbation baseline and gpr-ml; gps-only as the no-pilot reference.
//!
//! One trial is one block from a fresh start: the prediction is one noisy GPS
//! fix (σ_G = 4 m per horizontal axis), the UAV precoder uses its EGI
//! (σ_G,ins = 0, σ_I = 0.01°: the effective channel is √N_u a_g up to a
//! negligible UAV-side loss). The CRB of each trial is computed at the true
//! direction from the beams the scheme actually measured (recorded by the
//! simulated front end, repeats included), at σ² = 1/SNR and the block's real
//! UAV-side coupling; rows report the mean over trials (`crb_u`, `crb_v`) and
//! MSE/CRB, plus the CRB of D_s centred on the truth (`crb_ds_*`).
use super::accumulators::point_rows;
use super::runners::run_points;
use super::setup::{Sensing, Variant, PERTURBATION_DELTA, PERTURBATION_ETA};
use super::rows::{db_list, Check, CheckKind, ExperimentOutput, Row};
use super::plot::{self, Panel, Series};
use super::options::Options;
use std::path::Path;

/// The accuracy case of the SNR sweeps (SPEC §7 items 3–4).
pub fn sensing(snr_db: f64) -> Sensing {
    Sensing { sigma_g: 4.0, sigma_g_ins: 0.0, sigma_i_deg: 0.01, snr_db }
}

/// The compared variants.
pub fn variants(opts: &Options) -> Vec<Variant> {
    use uavbeam_core::schemes::GpTarget;
    let v = vec![
        Variant::plain("gps-only"),
        // Default GP target: the pilot powers |y|² (GpTarget::Power).
        Variant::with("gpr-hybrid", "gpr-hybrid (η=0.01)", |p| p.eta = 0.01),
        Variant::with("gpr-hybrid", "gpr-hybrid (η=0.005)", |p| p.eta = 0.005),
        // The paper's literal target, the magnitudes |y|, and (diagnostic:
        // is its accuracy floor the stopping rule?) the same with a tiny ε.
        Variant::with("gpr-hybrid", "gpr-hybrid (η=0.01, magnitude target)", |p| {
            p.eta = 0.01;
            p.gp_target = GpTarget::Magnitude;
        }),
        Variant::with("gpr-hybrid", "gpr-hybrid (η=0.01, magnitude target, ε=1e-6)", |p| {
            p.eta = 0.01;
            p.epsilon = 1e-6;
            p.gp_target = GpTarget::Magnitude;
        }),
        // The tuned baseline (the library default, see PERTURBATION_DELTA)
        // and an untuned small-δ one.
        Variant::plain("perturbation"),
        Variant::with("perturbation", UNTUNED, |p| {
            p.perturbation_delta = 0.02;
            p.perturbation_eta = 0.01;
        }),
        Variant::plain("gpr-ml"),
    ];
    v.into_iter().filter(|v| opts.wants(v.scheme)).collect()
}

/// Label of the untuned perturbation variant.
const UNTUNED: &str = "perturbation (δ=0.02, η=0.01)";

pub const TABLE: &[&str] = &[
    "scheme", "snr_db", "mse_u", "mse_v", "crb_u", "crb_v", "mse_crb_u", "mse_crb_v", "mae", "iterations", "pilots", "rounds",
    "overhead", "gain", "se", "se_eff", "se_predicted", "rejected",
];

/// Run an SNR sweep for a variant list (shared with `analog`).
pub fn sweep(experiment: &'static str, variants: &[Variant], opts: &Options) -> anyhow::Result<Vec<Row>> {
    let snrs = opts.snr_points();
    let at = |s: &f64| (sensing(*s), variants.to_vec());
    let res = run_points(experiment, &snrs, at, opts)?;
    Ok(point_rows(&snrs, &res, at, |_, _| {}))
}

fn rows_of<'a>(rows: &'a [Row], label: &str) -> Vec<&'a Row> {
    rows.iter().filter(|r| r.label() == label && r.is_kind("point")).collect()
}

/// The label of the default configuration (pilot-power target, η = 0.01):
/// its checks are requirements, every other variant's are the paper's claim
/// tested on it.
pub const DEFAULT_LABEL: &str = "gpr-hybrid (η=0.01)";

/// The self-checks (computed from the rows): each gpr-hybrid variant against
/// each perturbation baseline — lower MSE(u)+MSE(v), and fewer iterations, at
/// every SNR point (the paper's claim) — and gpr-ml within 2× the CRB.
/// `reference`: the run is at the reference settings (requirements enforced).
pub fn checks(rows: &[Row], reference: bool) -> Vec<Check> {
    let mut out = Vec::new();
    let mse = |r: &Row| r.mse_u.unwrap_or(f64::NAN) + r.mse_v.unwrap_or(f64::NAN);
    let gp_labels = point_labels(rows, |r| r.scheme == "gpr-hybrid");
    for base in ["perturbation", UNTUNED] {
        let pert = rows_of(rows, base);
        for label in &gp_labels {
            let gp = rows_of(rows, label);
            if gp.is_empty() || pert.len() != gp.len() {
                continue;
            }
            let kind = if label == DEFAULT_LABEL { CheckKind::Requirement } else { CheckKind::Claim };
            let snrs = |keep: &dyn Fn(&Row, &Row) -> bool| -> Vec<String> {
                gp.iter().zip(&pert).filter(|(g, p)| keep(g, p)).filter_map(|(g, _)| g.snr_db).map(|s| format!("{s}")).collect()
            };
            let lower = snrs(&|g, p| mse(g) < mse(p));
            let fewer = snrs(&|g, p| g.iterations.unwrap_or(f64::NAN) < p.iterations.unwrap_or(f64::NAN));
            let n = gp.len() as f64;
            out.push(
                Check::at_least(format!("{label} vs {base}: SNR points with lower MSE(u)+MSE(v)"), lower.len() as f64, n, kind)
                    .detail(db_list(&lower))
                    .enforce_at(reference),
            );
            out.push(
                Check::at_least(format!("{label} vs {base}: SNR points with fewer iterations"), fewer.len() as f64, n, kind)
                    .detail(db_list(&fewer))
                    .enforce_at(reference),
            );
        }
    }
    let ml = rows_of(rows, "gpr-ml");
    if !ml.is_empty() {
        let worst = ml
            .iter()
            .map(|r| r.mse_crb_u.unwrap_or(f64::NAN).max(r.mse_crb_v.unwrap_or(f64::NAN)))
            .fold(f64::NEG_INFINITY, f64::max);
        out.push(Check::at_most("gpr-ml: worst MSE/CRB over SNR", worst, 2.0, CheckKind::Requirement).enforce_at(reference));
    }
    out
}

pub fn run(opts: &Options) -> anyhow::Result<ExperimentOutput> {
    let vars = variants(opts);
    let rows = sweep("hybrid", &vars, opts)?;
    let mut notes = vec![
        format!(
            "settings: sigma_G = 4 m, sigma_G,ins = 0, sigma_I = 0.01 deg; one block per trial (prediction = one noisy GPS fix); \
             l = 6, G_s = 289; perturbation delta = {PERTURBATION_DELTA}, eta = {PERTURBATION_ETA}; epsilon = 1e-4, t_max = 30 for all"
        ),
        "CRB: per trial at the true (u, v) from the beams the scheme actually measured, sigma^2 = 1/SNR; rows: mean over trials"
            .to_string(),
    ];
    notes.push(
        "paper claims (reference text, not our output): GPR beats perturbation in MSE with much fewer iterations; \
         eta = 0.005 has higher MSE than eta = 0.01 despite more iterations; MAE-predicted SE coincides with simulated SE"
            .to_string(),
    );
    let mut extra_csv = Vec::new();
    if opts.sweep_perturbation {
        let (sweep_rows, sweep_notes) = perturbation_sweep(opts)?;
        notes.extend(sweep_notes);
        extra_csv.push(("perturbation_sweep".to_string(), sweep_rows));
    }
    let checks = checks(&rows, opts.reference());
    Ok(ExperimentOutput {
        experiment: "hybrid",
        rows,
        table_columns: TABLE.to_vec(),
        table_kinds: vec!["point"],
        notes,
        extra_csv,
        checks,
    })
}

/// The tuning sweep of the perturbation baseline: δ × η at every SNR point,
/// ε and t_max as for the GP schemes. Returns the rows and a summary of the
/// best pair (minimum mean log MSE over SNR) and the per-SNR best.
pub fn perturbation_sweep(opts: &Options) -> anyhow::Result<(Vec<Row>, Vec<String>)> {
    let deltas = [0.01, 0.02, 0.04, 0.06, 0.08, 0.1, 0.125, 0.15, 0.2];
    let etas = [0.0025, 0.005, 0.0075, 0.01, 0.015, 0.02, 0.03];
    let mut vars = Vec::new();
    for &d in &deltas {
        for &e in &etas {
            vars.push(Variant::with("perturbation", &format!("perturbation (δ={d}, η={e})"), |p| {
                p.perturbation_delta = d;
                p.perturbation_eta = e;
            }));
        }
    }
    let rows = sweep("hybrid-perturbation-sweep", &vars, opts)?;
    let snrs = opts.snr_points();
    let mse = |r: &Row| 0.5 * (r.mse_u.unwrap_or(f64::NAN) + r.mse_v.unwrap_or(f64::NAN));
    let mut best: Option<(f64, &Variant)> = None;
    for v in &vars {
        let score: f64 = rows.iter().filter(|r| r.label() == v.label).map(|r| mse(r).ln()).sum::<f64>() / snrs.len() as f64;
        if best.is_none_or(|(b, _)| score < b) {
            best = Some((score, v));
        }
    }
    let mut notes = Vec::new();
    if let Some((_, v)) = best {
        notes.push(format!(
            "perturbation sweep: best single (delta, eta) over all SNR = ({}, {}) (minimum mean log MSE); used here: ({PERTURBATION_DELTA}, {PERTURBATION_ETA})",
            v.params.perturbation_delta, v.params.perturbation_eta
        ));
    }
    for &s in &snrs {
        let at: Vec<&Row> = rows.iter().filter(|r| r.snr_db == Some(s)).collect();
        if let Some(b) = at.iter().min_by(|a, b| mse(a).total_cmp(&mse(b))) {
            notes.push(format!(
                "perturbation sweep: SNR {s:>4} dB best (delta, eta) = ({}, {}): MSE {:.3e}, iterations {:.1}",
                b.delta.unwrap_or(f64::NAN),
                b.eta.unwrap_or(f64::NAN),
                mse(b),
                b.iterations.unwrap_or(f64::NAN)
            ));
        }
    }
    Ok((rows, notes))
}

/// The variant labels of the `point` rows that pass `keep`, in first-seen order.
fn point_labels(rows: &[Row], keep: impl Fn(&Row) -> bool) -> Vec<String> {
    let mut labels: Vec<String> = Vec::new();
    for r in rows.iter().filter(|r| r.is_kind("point") && keep(r)) {
        if !labels.iter().any(|l| l == r.label()) {
            labels.push(r.label().to_string());
        }
    }
    labels
}

/// Curves of one column over SNR per variant label (first-seen order).
pub fn curves(rows: &[Row], f: impl Fn(&Row) -> Option<f64>) -> Vec<(String, Vec<(f64, f64)>)> {
    point_labels(rows, |_| true)
        .into_iter()
        .map(|l| {
            let pts = rows
                .iter()
                .filter(|r| r.is_kind("point") && r.label() == l)
                .filter_map(|r| Some((r.snr_db?, f(r)?)))
                .collect();
            (l, pts)
        })
        .collect()
}

/// SE with perfect alignment on both sides, log2(1 + SNR·NxNy·Nu).
fn se_ideal(snr_db: f64) -> f64 {
    (1.0 + uavbeam_core::channel::db_to_linear(snr_db) * 512.0).log2()
}

/// The six panels of an SNR sweep: MSE(u), MSE(v) with CRBs, iterations,
/// SE simulated (solid) and MAE-predicted (dashed), the SE shortfall from
/// perfect alignment (the same, on a log scale, where the curves separate),
/// and pilots per block. `skip` labels are left out of the iteration and
/// prediction curves (gps-only spends none).
pub fn sweep_panels(rows: &[Row], crb_label: &str, skip: &[&str]) -> Vec<Panel> {
    let mut panels = Vec::new();
    type Get = fn(&Row) -> Option<f64>;
    let axes: [(&str, Get, Get, Get); 2] = [
        ("u", |r| r.mse_u, |r| r.crb_u, |r| r.crb_ds_u),
        ("v", |r| r.mse_v, |r| r.crb_v, |r| r.crb_ds_v),
    ];
    let black = plotters::style::RGBColor(0, 0, 0);
    for ((axis, mse, crb, crb_ds), letter) in axes.into_iter().zip(["a", "b"]) {
        let mut p = Panel::new(format!("({letter}) MSE of {axis}; CRB dashed"), "SNR per element [dB]", format!("MSE({axis}), CRB"))
            .log()
            .pad(0.05, 0.05);
        for (l, pts) in curves(rows, mse) {
            p.push(Series::new(l, pts));
        }
        if let Some((_, pts)) = curves(rows, crb).into_iter().find(|(l, _)| l == crb_label) {
            p.push(Series::new(format!("CRB ({crb_label} beams)"), pts).color(plot::color_for(crb_label)).dashed().no_markers());
        }
        if let Some((_, pts)) = curves(rows, crb_ds).into_iter().next() {
            p.push(Series::new("CRB (D_s at truth)", pts).color(black).dashed().no_markers());
        }
        panels.push(p);
    }
    let mut it = Panel::new("(c) Iterations to convergence", "SNR per element [dB]", "iterations");
    for (l, pts) in curves(rows, |r| r.iterations) {
        if !skip.contains(&l.as_str()) {
            it.push(Series::new(l, pts));
        }
    }
    panels.push(it);
    let mut se = Panel::new("(d) SE: simulated (solid), from MAE (dashed)", "SNR per element [dB]", "SE [bps/Hz]");
    let mut loss = Panel::new("(e) SE shortfall from perfect alignment: sim. (solid), from MAE (dashed)", "SNR per element [dB]", "log2(1+512·SNR) − SE")
        .log()
        .pad(0.05, 0.05);
    for (l, pts) in curves(rows, |r| r.se) {
        se.push(Series::new(l.clone(), pts.clone()));
        loss.push(Series::new(l, pts.iter().map(|&(x, y)| (x, se_ideal(x) - y)).collect()));
    }
    for (l, pts) in curves(rows, |r| r.se_predicted) {
        if !skip.contains(&l.as_str()) {
            let c = plot::color_for(&l);
            se.push(Series::new(format!("{l} (from MAE)"), pts.clone()).color(c).dashed().no_markers());
            loss.push(Series::new(format!("{l} (from MAE)"), pts.iter().map(|&(x, y)| (x, se_ideal(x) - y)).collect()).color(c).dashed().no_markers());
        }
    }
    panels.push(se);
    panels.push(loss);
    let mut pil = Panel::new("(f) Pilots per block", "SNR per element [dB]", "pilots");
    for (l, pts) in curves(rows, |r| r.pilots) {
        if !skip.contains(&l.as_str()) {
            pil.push(Series::new(l, pts));
        }
    }
    panels.push(pil);
    panels
}

pub fn plot(out: &ExperimentOutput, path: &Path) -> anyhow::Result<()> {
    let panels = sweep_panels(&out.rows, "gpr-ml", &["gps-only"]);
    let trials = out.rows.first().and_then(|r| r.trials).unwrap_or(0);
    plot::draw_shared(path, &format!("Hybrid beamformer: angle estimation vs SNR (σ_G = 4 m, {trials} trials)"), &panels, 3, (600, 440), 3)
}
