//! `experiment airtime` (beyond the paper): every scheme on the air — effective SE (pilots' air time counted, SPEC §6a) vs SNR on 8×8, 16×16 and 32×32 arrays at high and poor sensing accuracy, from a cold start and in steady state, with the operator's declaration off the truth, and the accuracy each scheme buys per pilot (MSE vs pilots per block, with the full-grid CRB).
//!
//! Regimes (`regime`): `cold` — the tracking scenario of SPEC §7
//! (trajectories of 20 blocks from a fresh start, GPS every 5 blocks);
//! `steady` — flights of `--seconds` (default 60 s), the first
//! `--warmup` seconds (default 10) not scored. SNR −10…30 dB. Schemes: every
//! registered one, gps-only once per predictor (paper, Kalman — the Kalman
//! settings derived from the declaration) and the ablation `flank-track (no
//! pilots)`. The tracker is told the operator's declaration (`declared`):
//! the truth, and at 10 dB σ_G or the SNR ×0.5 / ×2 (the schemes that read
//! it). Rows (`point`): means over trajectories and blocks, the 5th
//! percentile of the per-block gain, and (cold) the CRB of the full
//! candidate grid D_s at the truth (the accuracy gpr-hybrid's 289 pilots
//! could buy in one block). The notes say, per case, regime and
//! declaration, whether flank-track's effective SE is ahead of every other
//! scheme's, and its margin over the best gps-only.
use super::flights::{fill, fly_all, FlightCase, FlightPlan, Flown};
use super::runners::run_one_block;
use super::setup::{compared_schemes, is_heavy, Declared, Sensing, Variant, ABLATION};
use super::rows::{ExperimentOutput, Row};
use super::plot::{self, Legend, Panel, Series};
use super::options::Options;
use uavbeam_core::array::Upa;
use rayon::prelude::*;
use std::path::Path;

/// The scheme the experiment is about.
pub const OURS: &str = "flank-track";

/// Default SNR points (dB).
pub const SNRS: [f64; 5] = [-10.0, 0.0, 10.0, 20.0, 30.0];

/// Default arrays (elements per axis).
pub const ARRAYS: [usize; 3] = [8, 16, 32];

/// The SNR of the declared-model cases (dB).
pub const DECLARED_SNR: f64 = 10.0;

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

/// The heavy schemes' steady-state flights: a tenth of the others' length
/// (at least 6 s, warm-up a tenth, at least 1 s — never longer than the
/// others'), one flight per case.
pub fn heavy_plan(opts: &Options, period_s: f64) -> FlightPlan {
    let (s, w) = (opts.steady_seconds, opts.warmup_seconds);
    FlightPlan::seconds((s / 10.0).max(s.min(6.0)), (w / 10.0).max(w.min(1.0)), 1, period_s)
}

/// The plans of the two regimes for a variant.
fn plan(regime: &str, v: &Variant, o: &Options, trajectories: usize, steady_flights: usize) -> FlightPlan {
    let period = Sensing::world(&accuracy("poor", 0.0)).pilot_period_s;
    match regime {
        "cold" => FlightPlan { blocks: o.blocks, warmup: 0, flights: trajectories },
        _ if is_heavy(v.scheme) => heavy_plan(o, period),
        _ => FlightPlan::seconds(o.steady_seconds, o.warmup_seconds, steady_flights, period),
    }
}

/// The schemes that read the declared sensor model.
fn reads_declaration(v: &Variant) -> bool {
    v.scheme == "gps-only" || v.scheme == OURS
}

struct Point<'a> {
    id: &'a str,
    regime: &'a str,
    case: &'a FlightCase,
    plan: FlightPlan,
    crb: Option<[f64; 2]>,
}

fn point_row(v: &Variant, p: &Point, flown: &Flown) -> Row {
    let mut row = v.row();
    row.case = Some(p.id.to_string());
    row.kind = Some("point".into());
    row.regime = Some(p.regime.to_string());
    row.declared = Some(p.case.declared.label());
    p.case.sensing.tag(&mut row);
    fill(&flown.acc, &mut row);
    p.plan.tag(&mut row, p.case.sensing.world().pilot_period_s);
    if let Some(crb) = p.crb {
        row.crb_ds_u = Some(crb[0]);
        row.crb_ds_v = Some(crb[1]);
    }
    row
}

/// The full-grid CRB at each case's first cold-start block (the cold
/// trajectories' seeds).
fn grid_crbs(sensing: &[Sensing], o: &Options) -> anyhow::Result<Vec<[f64; 2]>> {
    let reference = Variant::plain("gps-only");
    (0..sensing.len())
        .map(|c| {
            let per: Vec<[f64; 2]> = (0..o.trials)
                .into_par_iter()
                .map(|i| {
                    let seed = super::options::trial_seed(o.seed, "airtime", c as u64, i as u64);
                    run_one_block(&sensing[c], o, &reference, seed).map(|b| b.crb_ds)
                })
                .collect::<anyhow::Result<_>>()?;
            let m = |a: usize| per.iter().map(|x| x[a]).sum::<f64>() / per.len().max(1) as f64;
            Ok([m(0), m(1)])
        })
        .collect()
}

/// One array: both regimes, the truth and the declarations off it.
fn run_array(upa: Upa, snrs: &[f64], mc: &Options, steady_flights: usize, rows: &mut Vec<Row>) -> anyhow::Result<()> {
    let o = Options { array: Some(upa), ..mc.clone() };
    let variants: Vec<Variant> = compared_schemes(&o).into_iter().filter(|v| v.params.check(&upa).is_ok()).collect();
    let declared_variants: Vec<Variant> = variants.iter().filter(|v| reads_declaration(v)).cloned().collect();
    let ids: Vec<(String, Sensing)> = ["high", "poor"]
        .iter()
        .flat_map(|acc| snrs.iter().map(move |&snr| (case_id(upa.nx, acc), accuracy(acc, snr))))
        .collect();
    let sensing: Vec<Sensing> = ids.iter().map(|c| c.1).collect();
    let world = mc.impairments.clone().unwrap_or_default();
    let truth: Vec<FlightCase> = sensing.iter().enumerate().map(|(c, s)| FlightCase { impairments: world.clone(), ..FlightCase::ideal(*s, c as u64) }).collect();
    // The declarations off the truth at 10 dB, on the truth's seeds.
    let off: Vec<(usize, FlightCase)> = truth
        .iter()
        .enumerate()
        .filter(|(_, c)| c.sensing.snr_db == DECLARED_SNR)
        .flat_map(|(i, c)| Declared::OFF.map(|d| (i, FlightCase { declared: d, ..c.clone() })))
        .collect();
    let off_cases: Vec<FlightCase> = off.iter().map(|x| x.1.clone()).collect();
    let crbs = grid_crbs(&sensing, &o)?;
    let trajectories = o.trials;
    for regime in ["cold", "steady"] {
        let name = if regime == "cold" { "airtime" } else { "airtime-steady" };
        let planf = |v: &Variant| plan(regime, v, &o, trajectories, steady_flights);
        let res = fly_all(name, &truth, &variants, planf, &o)?;
        let res_off = fly_all(name, &off_cases, &declared_variants, planf, &o)?;
        let crb = |c: usize| (regime == "cold").then(|| crbs[c]);
        for (c, flown) in res.iter().enumerate() {
            let p = |v: &Variant| Point { id: &ids[c].0, regime, case: &truth[c], plan: planf(v), crb: crb(c) };
            rows.extend(variants.iter().zip(flown).map(|(v, f)| point_row(v, &p(v), f)));
        }
        for ((base, case), flown) in off.iter().zip(&res_off) {
            let p = |v: &Variant| Point { id: &ids[*base].0, regime, case, plan: planf(v), crb: None };
            rows.extend(declared_variants.iter().zip(flown).map(|(v, f)| point_row(v, &p(v), f)));
        }
    }
    Ok(())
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
    // within minutes; common random numbers keep the differences between
    // schemes tight.
    let trajectories = opts.trajectories.unwrap_or_else(|| (opts.trials / 10).clamp(opts.trials.min(10), opts.trials.max(1)));
    let mc = Options { trials: trajectories, ..opts.clone() };
    for &n in &arrays {
        let upa = match opts.array {
            Some(a) => a,
            None => Upa::new(n, n),
        };
        run_array(upa, &snrs, &mc, opts.steady_flights(), &mut rows)?;
    }
    let heavy = heavy_plan(opts, 0.01);
    let mut notes = vec![
        format!(
            "settings: cold = SPEC §7 tracking scenario, {trajectories} trajectories of {} blocks from a fresh start; \
             steady = {} flight(s) of {:.0} s (SPEC §3 free flight), the first {:.0} s not scored; the heavy schemes \
             (codebook, perturbation, gpr-*: the whole candidate grid every block) fly 1 flight of {:.0} s, the first {:.0} s \
             not scored, in steady state (their state is little more than the predictor; a full flight would cost hours); \
             high: sigma_G = 2 m, sigma_G,ins = 1 m, sigma_I = 0.01 deg; poor: sigma_G = 5 m, sigma_G,ins = 5 m, sigma_I = 0.05 deg; \
             declared = the operator's sensor model against the truth (the tracker's gps_sigma_h, nominal SNR and the \
             Kalman predictor's settings derive from it), off the truth at {DECLARED_SNR:.0} dB for gps-only and flank-track; \
             {ABLATION} = the same filter, never measuring; pilots cost T_sym = 8.93 us of T_p = 10 ms each (SPEC §6a); \
             gain_p5 = 5th percentile of the per-block gain; crb_ds = CRB of the full candidate grid D_s at the truth (cold, first block)",
            opts.blocks,
            opts.steady_flights(),
            opts.steady_seconds,
            opts.warmup_seconds,
            heavy.blocks as f64 * 0.01,
            heavy.warmup as f64 * 0.01,
        ),
    ];
    notes.extend(verdicts(&rows));
    Ok(ExperimentOutput {
        experiment: "airtime",
        rows,
        table_columns: vec![
            "case", "regime", "declared", "snr_db", "scheme", "flights", "gain", "gain_p5", "se", "se_eff", "pilots", "rounds", "overhead", "mse_u",
            "mse_v", "crb_ds_u",
        ],
        table_kinds: vec!["point"],
        notes,
        extra_csv: Vec::new(),
        checks: Vec::new(),
    })
}

/// The groups of rows a verdict is about, in first-seen order: (case,
/// regime, declared, profile).
/// A verdict's group: case, regime, declaration, SNR label.
type Group = (Option<String>, Option<String>, Option<String>, Option<String>);

fn groups(rows: &[Row]) -> Vec<Group> {
    let mut out = Vec::new();
    for r in rows.iter().filter(|r| r.is_kind("point")) {
        let g = (r.case.clone(), r.regime.clone(), r.declared.clone(), r.profile.clone());
        if !out.contains(&g) {
            out.push(g);
        }
    }
    out
}

/// The best of `rows` by effective SE (label, value).
fn best<'a>(rows: impl Iterator<Item = &'a Row>) -> Option<(String, f64)> {
    rows.filter_map(|r| Some((r.label().to_string(), r.se_eff?))).fold(None, |b, (l, x)| match b {
        Some((_, y)) if y >= x => b,
        _ => Some((l, x)),
    })
}

/// Percent margin of `ours` over `other`.
fn margin(ours: f64, other: f64) -> f64 {
    100.0 * (ours - other) / other.abs().max(1e-12)
}

/// Per group (case, regime, declaration, profile) and SNR: is
/// flank-track's effective SE ahead of every other scheme's (the ablation
/// and both gps-only predictors included)? One line per group, listing
/// where it is not and by how much, and its margin over the best gps-only
/// (either predictor) at each SNR, naming it.
pub fn verdicts(rows: &[Row]) -> Vec<String> {
    let mut notes = Vec::new();
    for g in groups(rows) {
        let at: Vec<&Row> =
            rows.iter().filter(|r| r.is_kind("point") && (r.case.clone(), r.regime.clone(), r.declared.clone(), r.profile.clone()) == g).collect();
        let mut snrs: Vec<f64> = Vec::new();
        for x in at.iter().filter_map(|r| r.snr_db) {
            if !snrs.contains(&x) {
                snrs.push(x);
            }
        }
        let (mut ahead, mut total, mut short, mut vs_gps) = (0, 0, Vec::new(), Vec::new());
        for snr in snrs {
            let here: Vec<&Row> = at.iter().copied().filter(|r| r.snr_db == Some(snr)).collect();
            let Some(ours) = here.iter().find(|r| r.label() == OURS).and_then(|r| r.se_eff) else { continue };
            let Some((who, b)) = best(here.iter().copied().filter(|r| r.label() != OURS)) else { continue };
            total += 1;
            let m = margin(ours, b);
            if m >= 0.0 {
                ahead += 1;
            } else {
                short.push(format!("{snr:+.0} dB: {who} {m:+.3} %"));
            }
            if let Some((gw, gb)) = best(here.iter().copied().filter(|r| r.scheme == "gps-only")) {
                vs_gps.push(format!("{snr:+.0} dB {:+.3} % ({gw})", margin(ours, gb)));
            }
        }
        let tail = if short.is_empty() { String::new() } else { format!("; behind at {}", short.join(", ")) };
        let name: Vec<String> = [g.3, g.0, g.1, g.2.map(|d| format!("declared {d}"))].into_iter().flatten().collect();
        notes.push(format!(
            "{OURS} [{}]: effective SE ahead of every other scheme at {ahead}/{total} SNR points{tail}; vs the best gps-only: {}",
            name.join(", "),
            vs_gps.join(", ")
        ));
    }
    notes
}

/// The effective-SE panels' floor (% vs gps-only).
const FLOOR_PCT: f64 = -1.5;

pub fn plot(out: &ExperimentOutput, path: &Path) -> anyhow::Result<()> {
    // The truth's declaration only; one panel per case and regime.
    let pts: Vec<&Row> = out.rows.iter().filter(|r| r.is_kind("point") && r.declared.as_deref().is_none_or(|d| d == "true")).collect();
    let mut cases: Vec<(String, String)> = Vec::new();
    let mut labels: Vec<String> = Vec::new();
    for r in &pts {
        if let Some(c) = &r.case {
            let key = (c.clone(), r.regime.clone().unwrap_or_default());
            if !cases.contains(&key) {
                cases.push(key);
            }
        }
        if !labels.iter().any(|l| l == r.label()) {
            labels.push(r.label().to_string());
        }
    }
    let mut panels = Vec::new();
    // Effective SE vs SNR, one panel per array and accuracy (relative to
    // gps-only, so that the differences of a fraction of a percent show).
    for (c, regime) in &cases {
        let inside = |r: &&&Row| r.case.as_deref() == Some(c) && r.regime.as_deref().unwrap_or_default() == regime;
        // The leaders differ by fractions of a percent: the panel shows
        // −1.5 % … and leaves the far-behind schemes to the table.
        let mut p = Panel::new(format!("Effective SE vs the best gps-only, {c}, {regime} (below −1.5 %: see the table)"), "SNR [dB]", "(1 − o)·SE / SE_best gps-only − 1 [%]")
            .legend(Legend::LowerRight);
        let base = |snr: f64| best(pts.iter().filter(inside).filter(|r| r.snr_db == Some(snr) && r.scheme == "gps-only").map(|r| &**r)).map(|b| b.1);
        for l in &labels {
            let s: Vec<(f64, f64)> = pts
                .iter()
                .filter(inside)
                .filter(|r| r.label() == l)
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
    for (c, _) in cases.iter().filter(|c| c.0.ends_with("-poor") && c.1 == "cold") {
        let mut p = Panel::new(format!("MSE vs pilots per block, {c}, cold, 10 dB"), "log10(pilots per block)", "MSE(u) + MSE(v)").log().legend(Legend::UpperRight);
        let at: Vec<&&Row> = pts.iter().filter(|r| r.case.as_deref() == Some(c) && r.regime.as_deref() == Some("cold") && r.snr_db == Some(10.0)).collect();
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
    plot::draw(path, &format!("Pilots on the air: effective SE and accuracy per pilot ({trials} cold-start blocks per point; steady: see the CSV)"), &panels, 2, (640, 420))
}
