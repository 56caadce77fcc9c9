//! `experiment gain` (paper Fig.
//! performance_tracking): normalised gain and SE of the data beam over k = 1…20, Monte
//! Carlo, for every scheme, in the high-accuracy case (σ_G = 2 m, σ_G,ins = 1 m, σ_I =
//! 0.01°) and the poor-accuracy case (σ_G = 5 m, σ_G,ins = 5 m, σ_I = 0.05°). The paper
//! does not state the SNR of this figure; we use the SNRs its tracking figure pairs
//! with the same σ_G: 20 dB (high) and 10 dB (poor).
//!
//! `improvement` rows: the mean (over trials and k) gain and SE of each
//! proposed scheme relative to each baseline, 100·(x_p/x_ref − 1) %.
use super::runners::run_time_series;
use super::setup::{all_schemes, Sensing};
use super::rows::{Check, CheckKind, ExperimentOutput, Row};
use super::plot::{Legend, Panel, Series};
use super::tracking::series_rows;
use super::options::Options;
use super::plot;
use std::path::Path;

pub fn cases() -> Vec<(&'static str, Sensing)> {
    vec![
        ("high", Sensing { sigma_g: 2.0, sigma_g_ins: 1.0, sigma_i_deg: 0.01, snr_db: 20.0 }),
        ("poor", Sensing { sigma_g: 5.0, sigma_g_ins: 5.0, sigma_i_deg: 0.05, snr_db: 10.0 }),
    ]
}

pub const PROPOSED: [&str; 3] = ["gpr-hybrid", "gpr-analog", "gpr-ml"];
pub const BASELINES: [&str; 4] = ["gps-only", "codebook", "codebook-tracking", "perturbation"];
pub const COMM_ONLY: [&str; 2] = ["codebook", "codebook-tracking"];

fn improvement_rows(rows: &[Row]) -> Vec<Row> {
    let mean = |case: &str, s: &str| rows.iter().find(|r| r.is_kind("mean") && r.case.as_deref() == Some(case) && r.scheme == s);
    let mut out = Vec::new();
    for (case, sensing) in cases() {
        for p in PROPOSED {
            for b in BASELINES {
                let (Some(rp), Some(rb)) = (mean(case, p), mean(case, b)) else { continue };
                let mut r = Row::new(p);
                r.case = Some(case.to_string());
                r.kind = Some("improvement".into());
                sensing.tag(&mut r);
                r.reference = Some(b.to_string());
                r.gain = rp.gain;
                r.se = rp.se;
                r.trials = rp.trials;
                r.gain_improvement_pct = Some(100.0 * (rp.gain.unwrap_or(f64::NAN) / rb.gain.unwrap_or(f64::NAN) - 1.0));
                r.se_improvement_pct = Some(100.0 * (rp.se.unwrap_or(f64::NAN) / rb.se.unwrap_or(f64::NAN) - 1.0));
                out.push(r);
            }
        }
    }
    out
}

/// The summary against the paper's claims, and the checks: in the poor
/// accuracy case every proposed scheme's mean gain beats gps-only's and
/// every communication-only scheme's (requirements, enforced at `reference`).
fn summary(rows: &[Row], reference: bool) -> (Vec<String>, Vec<Check>) {
    let imp = |case: &str, p: &str, b: &str| {
        rows.iter()
            .find(|r| r.is_kind("improvement") && r.case.as_deref() == Some(case) && r.scheme == p && r.reference.as_deref() == Some(b))
            .map(|r| (r.gain_improvement_pct.unwrap_or(f64::NAN), r.se_improvement_pct.unwrap_or(f64::NAN)))
    };
    let mut notes = Vec::new();
    let mut checks = Vec::new();
    for case in ["high", "poor"] {
        for p in PROPOSED {
            let Some((g, s)) = imp(case, p, "gps-only") else { continue };
            let comm: Vec<(&str, f64, f64)> = COMM_ONLY.iter().filter_map(|b| imp(case, p, b).map(|(g, s)| (*b, g, s))).collect();
            let (gc, sc) = comm.iter().fold((f64::INFINITY, f64::INFINITY), |(a, b), (_, x, y)| (a.min(*x), b.min(*y)));
            notes.push(format!(
                "ours [{case}] {p}: gain {g:+.2} %, SE {s:+.2} % vs gps-only; at least gain {gc:+.2} %, SE {sc:+.2} % vs communication-only"
            ));
            if case == "poor" {
                checks.push(Check::at_least(format!("[poor] {p}: gain over gps-only (%)"), g, 0.0, CheckKind::Requirement).enforce_at(reference));
                if let Some((b, _, _)) = comm.iter().min_by(|a, b| a.1.total_cmp(&b.1)) {
                    checks.push(
                        Check::at_least(format!("[poor] {p}: gain over the best communication-only scheme (%)"), gc, 0.0, CheckKind::Requirement)
                            .detail(b.to_string())
                            .enforce_at(reference),
                    );
                }
            }
        }
    }
    notes.push(
        "paper claims [poor] (reference text, not our output): proposed vs gps-only gain +2.6 %, SE +0.6 %; \
         vs communication-only at least gain +4.6 %, SE +1.1 %"
            .to_string(),
    );
    (notes, checks)
}

pub fn run(opts: &Options) -> anyhow::Result<ExperimentOutput> {
    let cases = cases();
    let variants = all_schemes(opts);
    let sensing: Vec<Sensing> = cases.iter().map(|c| c.1).collect();
    let mc = Options { trials: opts.trajectories(), ..opts.clone() };
    let res = run_time_series("gain", &sensing, &variants, &mc)?;
    let mut rows = series_rows(&cases, &variants, &res, opts.blocks, false);
    let imp = improvement_rows(&rows);
    rows.extend(imp);
    let mut notes = vec![
        "settings: high: sigma_G = 2 m, sigma_G,ins = 1 m, sigma_I = 0.01 deg, SNR 20 dB; poor: sigma_G = 5 m, sigma_G,ins = 5 m, sigma_I = 0.05 deg, SNR 10 dB \
         (the paper gives no SNR for this figure); gain = G of the GS data beam, SE includes the UAV-side G_a; means over trials and k = 1..20"
            .to_string(),
    ];
    let (summary_notes, checks) = summary(&rows, mc.reference());
    notes.extend(summary_notes);
    Ok(ExperimentOutput {
        experiment: "gain",
        rows,
        table_columns: vec!["case", "scheme", "reference", "gain", "se", "se_eff", "mae", "pilots", "rounds", "overhead", "iterations", "gain_improvement_pct", "se_improvement_pct"],
        table_kinds: vec!["mean"],
        notes,
        extra_csv: Vec::new(),
        checks,
    })
}

pub fn plot(out: &ExperimentOutput, path: &Path) -> anyhow::Result<()> {
    let per_k: Vec<&Row> = out.rows.iter().filter(|r| r.is_kind("per_k")).collect();
    let mut panels = Vec::new();
    for (case, title) in [("high", "high accuracy (σ_G = 2 m, σ_G,ins = 1 m, σ_I = 0.01°, 20 dB)"), ("poor", "poor accuracy (σ_G = 5 m, σ_G,ins = 5 m, σ_I = 0.05°, 10 dB)")] {
        let mut labels: Vec<String> = Vec::new();
        for r in per_k.iter().filter(|r| r.case.as_deref() == Some(case)) {
            if !labels.iter().any(|l| l == r.label()) {
                labels.push(r.label().to_string());
            }
        }
        let mut g = Panel::new(format!("Normalised gain, {title}"), "block k", "normalised gain G").legend(Legend::LowerLeft).pad(0.9, 0.05);
        let mut s = Panel::new(format!("Spectral efficiency, {title}"), "block k", "SE [bps/Hz]").legend(Legend::LowerLeft).pad(0.9, 0.05);
        for l in &labels {
            let sel = |f: fn(&Row) -> Option<f64>| -> Vec<(f64, f64)> {
                per_k.iter().filter(|r| r.case.as_deref() == Some(case) && r.label() == l).filter_map(|r| Some((r.k? as f64, f(r)?))).collect()
            };
            g.push(Series::new(l.clone(), sel(|r| r.gain)));
            s.push(Series::new(l.clone(), sel(|r| r.se)));
        }
        panels.push(g);
        panels.push(s);
    }
    let trials = out.rows.first().and_then(|r| r.trials).unwrap_or(0);
    plot::draw(path, &format!("Beamforming performance over k = 1…20 ({trials} trajectories)"), &panels, 2, (640, 440))
}
