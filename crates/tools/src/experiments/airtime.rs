//! `experiment airtime` (beyond the paper): every scheme on the air — effective SE (pilots' air time counted, SPEC §6a) vs SNR on 8×8, 16×16 and 32×32 arrays at high and poor sensing accuracy, and the accuracy each scheme buys per pilot (MSE vs pilots per block, with the full-grid CRB).
//!
//! The tracking scenario of SPEC §7 (trajectories of 20 blocks from a fresh
//! start, GPS every 5 blocks), SNR −10…30 dB. Rows (`point`): per array,
//! accuracy, SNR and scheme, means over trajectories and blocks, the 5th
//! percentile of the per-block gain, and the CRB of the full candidate grid
//! D_s at the truth (the accuracy gpr-hybrid's 289 pilots could buy in one
//! block). The notes say, per point, whether flank-track's effective SE is
//! ahead of every other scheme's and, where not, by how much it is behind.
use super::accumulators::SeriesAcc;
use super::runners::{run_one_block, run_time_series, TrajectoryBlock};
use super::setup::{all_schemes, Sensing, Variant};
use super::rows::{ExperimentOutput, Row};
use super::plot::{self, Legend, Panel, Series};
use super::options::Options;
use uavbeam_core::array::Upa;
use uavbeam_core::stats::BlockStats;
use rayon::prelude::*;
use std::path::Path;

/// The scheme the experiment is about.
pub const OURS: &str = "flank-track";

/// Default SNR points (dB).
pub const SNRS: [f64; 5] = [-10.0, 0.0, 10.0, 20.0, 30.0];

/// Default arrays (elements per axis).
pub const ARRAYS: [usize; 3] = [8, 16, 32];

/// The paper's two sensing accuracies (SPEC §7 item 2, the `gain`
/// experiment's cases) at a given SNR.
pub fn accuracy(name: &str, snr_db: f64) -> Sensing {
    let cases = super::gain::cases();
    let s = cases.iter().find(|c| c.0 == name).or(cases.last()).map_or(cases[0].1, |c| c.1);
    Sensing { snr_db, ..s }
}

fn case_id(n: usize, acc: &str) -> String {
    format!("{n}x{n}-{acc}")
}

fn point_row(v: &Variant, id: &str, s: &Sensing, samples: &[&TrajectoryBlock], crb: [f64; 2]) -> Row {
    // Every gain kept, for its 5th percentile.
    let mut acc = SeriesAcc { block: BlockStats::with_samples(samples.len()), ..SeriesAcc::default() };
    for b in samples {
        acc.push(b);
    }
    let mut row = v.row();
    row.case = Some(id.to_string());
    row.kind = Some("point".into());
    s.tag(&mut row);
    acc.fill(&mut row);
    row.gain_p5 = acc.block.gain().percentile(5.0);
    row.crb_ds_u = Some(crb[0]);
    row.crb_ds_v = Some(crb[1]);
    row
}

pub fn run(opts: &Options) -> anyhow::Result<ExperimentOutput> {
    let arrays: Vec<usize> = match opts.array {
        Some(a) => vec![a.nx],
        None => ARRAYS.to_vec(),
    };
    let snrs = opts.snrs.clone().unwrap_or_else(|| SNRS.to_vec());
    let mut rows = Vec::new();
    // 30 points × every scheme: half the trajectories of tracking/gain
    // (trials/10 unless --trajectories), so that `experiment all` stays
    // within its two minutes; common random numbers keep the differences
    // between schemes tight.
    let trajectories = opts.trajectories.unwrap_or_else(|| (opts.trials / 10).clamp(opts.trials.min(10), opts.trials.max(1)));
    let mc = Options { trials: trajectories, ..opts.clone() };
    for &n in &arrays {
        let upa = match opts.array {
            Some(a) => a,
            None => Upa::new(n, n),
        };
        let o = Options { array: Some(upa), ..mc.clone() };
        let variants: Vec<Variant> = all_schemes(&o).into_iter().filter(|v| v.params.check(&upa).is_ok()).collect();
        let cases: Vec<(String, Sensing)> = ["high", "poor"]
            .iter()
            .flat_map(|acc| snrs.iter().map(move |&snr| (case_id(upa.nx, acc), accuracy(acc, snr))))
            .collect();
        let sensing: Vec<Sensing> = cases.iter().map(|c| c.1).collect();
        let res = run_time_series("airtime", &sensing, &variants, &o)?;
        // The full-grid CRB at each trajectory's first block (same seeds).
        let reference = Variant::plain("gps-only");
        let trials = o.trials;
        let crbs: Vec<[f64; 2]> = (0..cases.len())
            .map(|c| {
                let per: Vec<[f64; 2]> = (0..trials)
                    .into_par_iter()
                    .map(|i| {
                        let seed = super::options::trial_seed(o.seed, "airtime", c as u64, i as u64);
                        run_one_block(&sensing[c], &o, &reference, seed).map(|b| b.crb_ds)
                    })
                    .collect::<anyhow::Result<_>>()?;
                let m = |a: usize| per.iter().map(|x| x[a]).sum::<f64>() / per.len().max(1) as f64;
                Ok([m(0), m(1)])
            })
            .collect::<anyhow::Result<_>>()?;
        for (c, ((id, s), trials)) in cases.iter().zip(&res).enumerate() {
            for (j, v) in variants.iter().enumerate() {
                let samples: Vec<&TrajectoryBlock> = trials.iter().flat_map(|t| t[j].iter()).collect();
                rows.push(point_row(v, id, s, &samples, crbs[c]));
            }
        }
    }
    let mut notes = vec![format!(
        "settings: SPEC §7 tracking scenario, trajectories of {} blocks; high: sigma_G = 2 m, sigma_G,ins = 1 m, sigma_I = 0.01 deg; \
         poor: sigma_G = 5 m, sigma_G,ins = 5 m, sigma_I = 0.05 deg; pilots cost T_sym = 8.93 us of T_p = 10 ms each (SPEC §6a); \
         gain_p5 = 5th percentile of the per-block gain; crb_ds = CRB of the full candidate grid D_s at the truth (first block)",
        opts.blocks
    )];
    notes.extend(verdicts(&rows));
    Ok(ExperimentOutput {
        experiment: "airtime",
        rows,
        table_columns: vec!["case", "snr_db", "scheme", "gain", "gain_p5", "se", "se_eff", "pilots", "rounds", "overhead", "mse_u", "mse_v", "crb_ds_u"],
        table_kinds: vec!["point"],
        notes,
        extra_csv: Vec::new(),
        checks: Vec::new(),
    })
}

/// Per point: is flank-track's effective SE ahead of every other scheme's?
/// One line per case, listing the points where it is not and by how much.
pub fn verdicts(rows: &[Row]) -> Vec<String> {
    let mut cases: Vec<String> = Vec::new();
    for r in rows {
        if let Some(c) = &r.case {
            if !cases.contains(c) {
                cases.push(c.clone());
            }
        }
    }
    let mut notes = Vec::new();
    for c in &cases {
        let at: Vec<&Row> = rows.iter().filter(|r| r.case.as_deref() == Some(c)).collect();
        let mut snrs: Vec<f64> = at.iter().filter_map(|r| r.snr_db).collect();
        snrs.dedup();
        let (mut ahead, mut total, mut short) = (0, 0, Vec::new());
        for snr in snrs {
            let here: Vec<&&Row> = at.iter().filter(|r| r.snr_db == Some(snr)).collect();
            let Some(ours) = here.iter().find(|r| r.label() == OURS).and_then(|r| r.se_eff) else { continue };
            let best = here
                .iter()
                .filter(|r| r.label() != OURS && r.scheme != OURS)
                .filter_map(|r| Some((r.label().to_string(), r.se_eff?)))
                .fold(None::<(String, f64)>, |b, (l, x)| match b {
                    Some((_, y)) if y >= x => b,
                    _ => Some((l, x)),
                });
            let Some((who, best)) = best else { continue };
            total += 1;
            let margin = 100.0 * (ours - best) / best.abs().max(1e-12);
            if margin >= 0.0 {
                ahead += 1;
            } else {
                short.push(format!("{snr:+.0} dB: {who} {margin:+.3} %"));
            }
        }
        let tail = if short.is_empty() { String::new() } else { format!("; behind at {}", short.join(", ")) };
        notes.push(format!("{OURS} [{c}]: effective SE ahead of every other scheme at {ahead}/{total} SNR points{tail}"));
    }
    notes
}

/// The effective-SE panels' floor (% vs gps-only).
const FLOOR_PCT: f64 = -1.5;

pub fn plot(out: &ExperimentOutput, path: &Path) -> anyhow::Result<()> {
    let pts: Vec<&Row> = out.rows.iter().filter(|r| r.is_kind("point")).collect();
    let mut cases: Vec<String> = Vec::new();
    let mut labels: Vec<String> = Vec::new();
    for r in &pts {
        if let Some(c) = &r.case {
            if !cases.contains(c) {
                cases.push(c.clone());
            }
        }
        if !labels.iter().any(|l| l == r.label()) {
            labels.push(r.label().to_string());
        }
    }
    let mut panels = Vec::new();
    // Effective SE vs SNR, one panel per array and accuracy (relative to
    // gps-only, so that the differences of a fraction of a percent show).
    for c in &cases {
        // The leaders differ by fractions of a percent: the panel shows
        // −1.5 % … and leaves the far-behind schemes to the table.
        let mut p = Panel::new(format!("Effective SE vs gps-only, {c} (below −1.5 %: see the table)"), "SNR [dB]", "(1 − o)·SE / SE_gps-only − 1 [%]")
            .legend(Legend::LowerRight);
        let base = |snr: f64| pts.iter().find(|r| r.case.as_deref() == Some(c) && r.snr_db == Some(snr) && r.label() == "gps-only").and_then(|r| r.se_eff);
        for l in &labels {
            let s: Vec<(f64, f64)> = pts
                .iter()
                .filter(|r| r.case.as_deref() == Some(c) && r.label() == l)
                .filter_map(|r| {
                    let snr = r.snr_db?;
                    let b = base(snr)?;
                    Some((snr, 100.0 * (r.se_eff? / b - 1.0)))
                })
                .filter(|(_, y)| *y >= FLOOR_PCT)
                .collect();
            if !s.is_empty() {
                p.push(Series::new(l.clone(), s));
            }
        }
        panels.push(p);
    }
    // Accuracy per pilot: MSE(u)+MSE(v) vs pilots per block at 10 dB, poor
    // accuracy, per array, with the full-grid CRB as a reference line.
    for c in cases.iter().filter(|c| c.ends_with("-poor")) {
        let mut p = Panel::new(format!("MSE vs pilots per block, {c}, 10 dB"), "log10(pilots per block)", "MSE(u) + MSE(v)").log().legend(Legend::UpperRight);
        let at: Vec<&&Row> = pts.iter().filter(|r| r.case.as_deref() == Some(c) && r.snr_db == Some(10.0)).collect();
        for r in &at {
            let (Some(pl), Some(mu), Some(mv)) = (r.pilots, r.mse_u, r.mse_v) else { continue };
            if pl > 0.0 {
                p.push(Series::new(r.label().to_string(), vec![(pl.log10(), mu + mv)]));
            }
        }
        if let Some(r) = at.first() {
            if let (Some(cu), Some(cv)) = (r.crb_ds_u, r.crb_ds_v) {
                let xs: Vec<f64> = at.iter().filter_map(|r| r.pilots).filter(|p| *p > 0.0).map(f64::log10).collect();
                let (lo, hi) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(*x), b.max(*x)));
                if lo.is_finite() {
                    p.push(Series::new("CRB of the full grid D_s (289 pilots)", vec![(lo, cu + cv), (hi, cu + cv)]).dashed().no_markers());
                }
            }
        }
        panels.push(p);
    }
    let trials = pts.first().and_then(|r| r.trials).unwrap_or(0);
    plot::draw(path, &format!("Pilots on the air: effective SE and accuracy per pilot ({trials} blocks per point)"), &panels, 2, (640, 420))
}
