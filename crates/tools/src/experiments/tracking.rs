//! `experiment tracking` (paper Fig.
//! pos_tracking): position tracking over blocks k = 1…20 for every scheme, σ_G = 2 m /
//! SNR 20 dB and σ_G = 5 m / SNR 10 dB, σ_G,ins = 0, σ_I = 0.01°. The plot shows one
//! representative seeded trajectory (trial 0 of each case: truth and each scheme's
//! estimated track, east/north) and the Monte Carlo horizontal position RMSE per k; the
//! CSV has both (`per_k` rows: RMSE over trials plus the representative trial's
//! true/estimated position; `mean` rows: over k).
use super::accumulators::SeriesAcc;
use super::runners::{run_time_series, TrajectoryBlock};
use super::setup::{all_schemes, Sensing, Variant};
use super::rows::{ExperimentOutput, Row};
use super::plot::{self, Legend, Panel, Series};
use super::options::Options;
use std::path::Path;

/// (case id, sensing).
pub fn cases() -> Vec<(&'static str, Sensing)> {
    vec![
        ("sigmaG2-snr20", Sensing { sigma_g: 2.0, sigma_g_ins: 0.0, sigma_i_deg: 0.01, snr_db: 20.0 }),
        ("sigmaG5-snr10", Sensing { sigma_g: 5.0, sigma_g_ins: 0.0, sigma_i_deg: 0.01, snr_db: 10.0 }),
    ]
}

/// Reduce `[case][trial][variant][k]` into `per_k` and `mean` rows. With
/// `track`, per-k rows also carry trial 0's true and estimated positions.
pub fn series_rows(cases: &[(&str, Sensing)], variants: &[Variant], res: &[Vec<Vec<Vec<TrajectoryBlock>>>], blocks: usize, track: bool) -> Vec<Row> {
    let mut rows = Vec::new();
    for ((id, sensing), trials) in cases.iter().zip(res) {
        for (j, v) in variants.iter().enumerate() {
            let mut all = SeriesAcc::default();
            for k in 0..blocks {
                let mut acc = SeriesAcc::default();
                for t in trials {
                    acc.push(&t[j][k]);
                    all.push(&t[j][k]);
                }
                let mut row = v.row();
                row.case = Some(id.to_string());
                row.kind = Some("per_k".into());
                row.k = Some(k as u32 + 1);
                sensing.tag(&mut row);
                acc.fill(&mut row);
                if track {
                    if let Some(s) = trials.first().map(|t| t[j][k]) {
                        row.true_x = Some(s.true_xy[0]);
                        row.true_y = Some(s.true_xy[1]);
                        row.est_x = Some(s.est_xy[0]);
                        row.est_y = Some(s.est_xy[1]);
                    }
                }
                rows.push(row);
            }
            let mut row = v.row();
            row.case = Some(id.to_string());
            row.kind = Some("mean".into());
            sensing.tag(&mut row);
            all.fill(&mut row);
            row.trials = trials.len().into();
            rows.push(row);
        }
        // per-k rows' `trials` is the number of trajectories too
        for r in rows.iter_mut().filter(|r| r.case.as_deref() == Some(id)) {
            r.trials = Some(trials.len());
        }
    }
    rows
}

pub fn run(opts: &Options) -> anyhow::Result<ExperimentOutput> {
    let cases = cases();
    let variants = all_schemes(opts);
    let sensing: Vec<Sensing> = cases.iter().map(|c| c.1).collect();
    let mc = Options { trials: opts.trajectories(), ..opts.clone() };
    let res = run_time_series("tracking", &sensing, &variants, &mc)?;
    let rows = series_rows(&cases, &variants, &res, opts.blocks, true);
    let notes = vec![
        "settings: case sigmaG2-snr20: sigma_G = 2 m, SNR 20 dB; case sigmaG5-snr10: sigma_G = 5 m, SNR 10 dB; sigma_G,ins = 0, sigma_I = 0.01 deg; \
         GPS every 5 blocks, EGI every 2; pos_rmse_m = horizontal RMSE of the tracker's position estimate over trials (table: over trials and k)"
            .to_string(),
        "paper claims (reference text, not our output): GPS-only follows each GPS error until the next fix; the integrated schemes stay on the true track"
            .to_string(),
    ];
    Ok(ExperimentOutput {
        experiment: "tracking",
        rows,
        table_columns: vec!["case", "scheme", "pos_rmse_m", "mae", "gain", "se", "se_eff", "pilots", "rounds", "overhead", "iterations", "rejected"],
        table_kinds: vec!["mean"],
        notes,
        extra_csv: Vec::new(),
        checks: Vec::new(),
    })
}

pub fn plot(out: &ExperimentOutput, path: &Path) -> anyhow::Result<()> {
    let mut panels = Vec::new();
    let case_ids: Vec<String> = cases().iter().map(|c| c.0.to_string()).collect();
    let title = |id: &str| match id {
        "sigmaG2-snr20" => "σ_G = 2 m, SNR 20 dB",
        _ => "σ_G = 5 m, SNR 10 dB",
    };
    let per_k: Vec<&Row> = out.rows.iter().filter(|r| r.is_kind("per_k")).collect();
    let labels = |id: &str| {
        let mut l: Vec<String> = Vec::new();
        for r in per_k.iter().filter(|r| r.case.as_deref() == Some(id)) {
            if !l.iter().any(|x| x == r.label()) {
                l.push(r.label().to_string());
            }
        }
        l
    };
    for id in &case_ids {
        let mut p = Panel::new(format!("Track (trial 0), {}", title(id)), "east x [m]", "north y [m]").legend(Legend::UpperLeft);
        let ls = labels(id);
        if let Some(first) = ls.first() {
            let truth: Vec<(f64, f64)> = per_k
                .iter()
                .filter(|r| r.case.as_deref() == Some(id) && r.label() == first)
                .filter_map(|r| Some((r.true_x?, r.true_y?)))
                .collect();
            for l in &ls {
                let pts = per_k
                    .iter()
                    .filter(|r| r.case.as_deref() == Some(id) && r.label() == l)
                    .filter_map(|r| Some((r.est_x?, r.est_y?)))
                    .collect();
                p.push(Series::new(l.clone(), pts).width(1));
            }
            // the truth last, on top
            p.push(Series::new("truth", truth).width(3));
        }
        panels.push(p);
    }
    for id in &case_ids {
        let mut p = Panel::new(format!("Horizontal position RMSE, {}", title(id)), "block k", "RMSE [m]").log().legend(Legend::LowerRight).pad(0.05, 0.05);
        for l in labels(id) {
            let pts = per_k
                .iter()
                .filter(|r| r.case.as_deref() == Some(id) && r.label() == l)
                .filter_map(|r| Some((r.k? as f64, r.pos_rmse_m?)))
                .collect();
            p.push(Series::new(l, pts));
        }
        panels.push(p);
    }
    let trials = out.rows.first().and_then(|r| r.trials).unwrap_or(0);
    plot::draw(path, &format!("Position tracking, k = 1…20 (RMSE over {trials} trajectories)"), &panels, 2, (640, 480))
}
