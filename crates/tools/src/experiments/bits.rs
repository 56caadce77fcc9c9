//! `experiment bits` (paper Fig.
//! cdb_sz): angle MSE, gain and pilots per block vs phase-shifter resolution l = 3…7
//! (default; any list with `--bits`) for gpr-analog and the codebook at a fixed SNR,
//! each with our candidate grid (8 points per 2/N, 289 pilots at every l; the
//! shifters only shape the beams) and with the paper's lattice grid (step 2/2^l over
//! B_s = 2/N: G_s = (2·2^l/N + 1)², 9 … 1,089 pilots). Same world and trial definition
//! as `hybrid` (σ_G = 4 m, one block).
use super::accumulators::point_rows;
use super::runners::run_points;
use super::setup::Variant;
use super::hybrid::sensing;
use super::rows::{ExperimentOutput, Row};
use super::plot::{self, Legend, Panel, Series};
use super::options::Options;
use std::path::Path;

/// Bits swept by default (five points, as the paper's five G_s values;
/// `--bits 3,4,5,6,7,8` adds l = 8, G_s = 4225).
pub const BITS: [u8; 5] = [3, 4, 5, 6, 7];
/// SNR of the sweep (dB per element; the paper does not state it).
pub const SNR_DB: f64 = 10.0;

/// The paper's lattice as a grid density: step 2/2^l = (2/N)/(2^l/N).
fn paper_lattice(opts: &Options, bits: u8) -> f64 {
    2f64.powi(bits as i32) / opts.upa().nx as f64
}

fn variants(opts: &Options, bits: u8) -> Vec<Variant> {
    let v = vec![
        Variant::with("gpr-analog", "gpr-analog", |p| p.bits = bits),
        Variant::with("codebook", "codebook", |p| p.bits = bits),
        Variant::with("gpr-analog", "gpr-analog (paper lattice)", |p| {
            p.bits = bits;
            p.points_per_beamwidth = paper_lattice(opts, bits);
        }),
        Variant::with("codebook", "codebook (paper lattice)", |p| {
            p.bits = bits;
            p.points_per_beamwidth = paper_lattice(opts, bits);
        }),
    ];
    // The paper's lattice has no grid at all for a coarse l on a large array
    // (2^l/N < 1/2 points per 2/N): those points are left out.
    v.into_iter().filter(|v| opts.wants(v.scheme) && v.params.check(&opts.upa()).is_ok()).collect()
}

pub fn run(opts: &Options) -> anyhow::Result<ExperimentOutput> {
    let snr = opts.snrs.as_ref().and_then(|s| s.first().copied()).unwrap_or(SNR_DB);
    let bits = opts.bits.clone().unwrap_or_else(|| BITS.to_vec());
    let at = |b: &u8| (sensing(snr), variants(opts, *b));
    let res = run_points("bits", &bits, at, opts)?;
    let rows = point_rows(&bits, &res, at, |_, _| {});
    let gs = |paper: bool| -> Vec<String> {
        rows.iter()
            .filter(|r| r.scheme == "gpr-analog" && r.variant.is_some() == paper)
            .map(|r| format!("l={}: G_s={}", r.bits.unwrap_or(0), r.g_s.unwrap_or(0)))
            .collect()
    };
    let notes = vec![
        format!("settings: SNR = {snr} dB, sigma_G = 4 m, sigma_G,ins = 0, sigma_I = 0.01 deg; one block per trial"),
        format!("G_s per l, our grid (8 points per 2/N): {}", gs(false).join(", ")),
        format!("G_s per l, the paper's lattice (B_s = 2/N, step 2/2^l): {}", gs(true).join(", ")),
        "paper claims (reference text, not our output): MSE improves with l, markedly from l = 4 to 6 and little beyond 6; \
         the paper quotes G_s = {2, 4, 6, 12, 22} over its l range"
            .to_string(),
    ];
    Ok(ExperimentOutput {
        experiment: "bits",
        rows,
        table_columns: vec!["scheme", "bits", "g_s", "snr_db", "mse_u", "mse_v", "crb_u", "crb_v", "mae", "iterations", "pilots", "overhead", "gain", "se", "se_eff", "se_predicted"],
        table_kinds: vec!["point"],
        notes,
        extra_csv: Vec::new(),
        checks: Vec::new(),
    })
}

fn curves(rows: &[Row], f: impl Fn(&Row) -> Option<f64>) -> Vec<(String, Vec<(f64, f64)>)> {
    let mut labels: Vec<String> = Vec::new();
    for r in rows {
        if !labels.iter().any(|l| l == r.label()) {
            labels.push(r.label().to_string());
        }
    }
    labels
        .into_iter()
        .map(|l| {
            let pts = rows.iter().filter(|r| r.label() == l).filter_map(|r| Some((r.bits? as f64, f(r)?))).collect();
            (l, pts)
        })
        .collect()
}

pub fn plot(out: &ExperimentOutput, path: &Path) -> anyhow::Result<()> {
    let mut ls: Vec<u8> = out.rows.iter().filter_map(|r| r.bits).collect();
    ls.sort_unstable();
    ls.dedup();
    let nt = ls.len().max(2);
    let mut mse = Panel::new("MSE of u and v vs phase-shifter bits", "phase-shifter bits l", "MSE").log().legend(Legend::UpperRight).x_ticks(nt);
    for (l, pts) in curves(&out.rows, |r| r.mse_u) {
        mse.push(Series::new(format!("{l} (u)"), pts));
    }
    for (l, pts) in curves(&out.rows, |r| r.mse_v) {
        mse.push(Series::new(format!("{l} (v)"), pts).dashed());
    }
    if let Some((_, pts)) = curves(&out.rows, |r| r.crb_ds_u).into_iter().next() {
        mse.push(Series::new("CRB(u) of D_s at truth", pts).color(plotters::style::RGBColor(0, 0, 0)).dashed().no_markers());
    }
    let mut gs = Panel::new("Pilots per block", "phase-shifter bits l", "pilots (log)").log().legend(Legend::UpperLeft).x_ticks(nt);
    for (l, pts) in curves(&out.rows, |r| r.pilots) {
        gs.push(Series::new(l, pts));
    }
    let mut gain = Panel::new("Normalised gain of the data beam", "phase-shifter bits l", "gain").legend(Legend::LowerRight).x_ticks(nt);
    for (l, pts) in curves(&out.rows, |r| r.gain) {
        gain.push(Series::new(l, pts));
    }
    let trials = out.rows.first().and_then(|r| r.trials).unwrap_or(0);
    let snr = out.rows.first().and_then(|r| r.snr_db).unwrap_or(SNR_DB);
    plot::draw(path, &format!("Analog beamformer vs phase-shifter resolution (SNR {snr} dB, σ_G = 4 m, {trials} trials)"), &[mse, gain, gs], 3, (520, 420))
}
