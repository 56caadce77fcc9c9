//! `experiment analog` (paper Fig.
//! analobf_mse): the analog beamformer — angle MSE with CRB, iterations, pilots and
//! simulated vs MAE-predicted SE against SNR for gpr-analog (η = 0.01, ε = 1e-4 and the
//! finer η = 0.005, ε = 1e-5 the paper mentions) and the codebook (strongest beam of
//! D_s), l = 6 bits. Same world and trial definition as `hybrid` (σ_G = 4 m, one block
//! per trial). Every beam of these schemes is an on-lattice l-bit beam of D_s, so the
//! CRB of the measured beams is the CRB of D_s around the prediction.
use super::setup::Variant;
use super::hybrid::{self, sweep, sweep_panels};
use super::rows::{db_list, Check, CheckKind, ExperimentOutput, Row};
use super::plot;
use super::options::Options;
use std::path::Path;

pub fn variants(opts: &Options) -> Vec<Variant> {
    let v = vec![
        Variant::with("gpr-analog", "gpr-analog (η=0.01)", |p| p.eta = 0.01),
        Variant::with("gpr-analog", "gpr-analog (η=0.005, ε=1e-5)", |p| {
            p.eta = 0.005;
            p.epsilon = 1e-5;
        }),
        Variant::plain("codebook"),
    ];
    v.into_iter().filter(|v| opts.wants(v.scheme)).collect()
}

pub fn run(opts: &Options) -> anyhow::Result<ExperimentOutput> {
    let rows = sweep("analog", &variants(opts), opts)?;
    let mut notes = vec![
        "settings: sigma_G = 4 m, sigma_G,ins = 0, sigma_I = 0.01 deg; one block per trial; l = 6, G_s = 289; t_max = 30".to_string(),
        "CRB: per trial at the true (u, v) from the measured beams (= D_s around the prediction), sigma^2 = 1/SNR".to_string(),
    ];
    let by = |label: &str| rows.iter().filter(|r| r.label() == label).collect::<Vec<_>>();
    let gp = by("gpr-analog (η=0.01)");
    let cb = by("codebook");
    let mut checks = Vec::new();
    if !gp.is_empty() && gp.len() == cb.len() {
        let mse = |r: &Row| r.mse_u.unwrap_or(f64::NAN) + r.mse_v.unwrap_or(f64::NAN);
        let lower: Vec<String> = gp.iter().zip(&cb).filter(|(g, c)| mse(g) < mse(c)).filter_map(|(g, _)| g.snr_db).map(|s| format!("{s}")).collect();
        checks.push(
            Check::at_least("gpr-analog (η=0.01) vs codebook: SNR points with lower MSE(u)+MSE(v)", lower.len() as f64, gp.len() as f64, CheckKind::Requirement)
                .detail(db_list(&lower))
                .enforce_at(opts.reference()),
        );
    }
    notes.push(
        "paper claims (reference text, not our output): gpr-analog beats the codebook in MSE; smaller eta/epsilon improve accuracy \
         at more iterations; iterations roughly constant over 0-30 dB; MAE-predicted SE slightly off the simulated one at low SNR"
            .to_string(),
    );
    Ok(ExperimentOutput {
        experiment: "analog",
        rows,
        table_columns: hybrid::TABLE.to_vec(),
        table_kinds: vec!["point"],
        notes,
        extra_csv: Vec::new(),
        checks,
    })
}

pub fn plot(out: &ExperimentOutput, path: &Path) -> anyhow::Result<()> {
    let panels = sweep_panels(&out.rows, "codebook", &[]);
    let trials = out.rows.first().and_then(|r| r.trials).unwrap_or(0);
    plot::draw_shared(path, &format!("Analog beamformer (l = 6): angle estimation vs SNR (σ_G = 4 m, {trials} trials)"), &panels, 3, (600, 440), 3)
}
