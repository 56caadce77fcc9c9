//! `experiment realism` (beyond the paper, issue 26): every scheme in steady state in worlds that depart from the tracker's model — every impairment profile of SPEC §9 alone, `typical-site` and `ideal` — on 8×8 / 16×16 / 32×32 at 0 / 10 / 20 dB, and the calibration estimates' convergence over the flight.
//!
//! Rows `point`: per profile, array, SNR and scheme, gain mean and p5,
//! pilots and rounds per block, SE and effective SE over the scored part of
//! the flights. Rows `calibration`: flank-track's calibration estimates
//! minus the truth per second of flight (mount, GPS offset, latency), on the
//! profiles that have them. The tracker is told the operator's declaration
//! (σ_G 3 m white, the case's SNR): the world's truth is the profile.
use super::airtime::{heavy_plan, verdicts, OURS};
use super::flights::{fill, fly_all, FlightCase, FlightPlan, Flown};
use super::options::Options;
use super::plot::{self, Panel, Series};
use super::rows::{ExperimentOutput, Row};
use super::setup::{compared_schemes, is_heavy, Declared, Sensing, Variant};
use std::path::Path;

/// A named column of a row.
type RowValue = fn(&Row) -> Option<f64>;
use uavbeam_core::array::Upa;
use uavbeam_core::impairments::{profile, Impairments, PROFILES};

/// Default SNR points (dB) and arrays (elements per axis).
pub const SNRS: [f64; 3] = [0.0, 10.0, 20.0];
pub const ARRAYS: [usize; 3] = [8, 16, 32];

/// The profiles whose calibration (mount, GPS offset, latency) has a truth
/// to converge to.
pub const CALIBRATED: [&str; 4] = ["typical-site", "mount-error", "gps-offset", "latency"];

/// The operator's declaration: white GPS of σ_G = 3 m (typical-site's true
/// σ, without its correlation or offset), EGI of the paper's high accuracy.
pub fn sensing(snr_db: f64) -> Sensing {
    Sensing { sigma_g: 3.0, sigma_g_ins: 1.0, sigma_i_deg: 0.01, snr_db }
}

/// One array's cases (profile × SNR) on shared seeds: every profile and
/// SNR flies the same trajectories (common random numbers).
/// With `--impairments` the one world given, named `custom`.
fn cases(n: usize, profiles: &[String], snrs: &[f64], custom: Option<&Impairments>) -> anyhow::Result<Vec<(String, FlightCase)>> {
    let mut out = Vec::new();
    let named: Vec<(String, Option<Impairments>)> = match custom {
        Some(c) => vec![("custom".to_string(), Some(c.clone()))],
        None => profiles.iter().map(|p| (p.clone(), None)).collect(),
    };
    for (p, given) in &named {
        let imp = match given {
            Some(i) => i.clone(),
            None => profile(p).ok_or_else(|| anyhow::anyhow!("unknown impairment profile {p:?} (expected one of: {})", PROFILES.join(", ")))?,
        };
        for &snr in snrs {
            out.push((p.clone(), FlightCase { sensing: sensing(snr), impairments: imp.clone(), declared: Declared::TRUE, seed_key: n as u64 }));
        }
    }
    Ok(out)
}

fn point_row(v: &Variant, n: usize, name: &str, case: &FlightCase, plan: FlightPlan, flown: &Flown) -> Row {
    let mut row = v.row();
    row.case = Some(format!("{n}x{n}"));
    row.kind = Some("point".into());
    row.regime = Some("steady".into());
    row.declared = Some(case.declared.label());
    row.profile = Some(name.to_string());
    row.array = Some(n);
    case.sensing.tag(&mut row);
    fill(&flown.acc, &mut row);
    plan.tag(&mut row, case.sensing.world().pilot_period_s);
    row
}

/// The calibration rows of one unit: one per second of flight with its
/// mean errors, or — while the tracker reports no calibration — one row
/// saying so.
fn calibration_rows(v: &Variant, n: usize, name: &str, case: &FlightCase, flown: &Flown) -> Vec<Row> {
    let base = || {
        let mut r = v.row();
        r.case = Some(format!("{n}x{n}"));
        r.kind = Some("calibration".into());
        r.profile = Some(name.to_string());
        r.array = Some(n);
        r.snr_db = Some(case.sensing.snr_db);
        r
    };
    let mean = |s: &uavbeam_core::stats::ErrorStats| (s.count() > 0).then(|| s.mean());
    let rows: Vec<Row> = flown
        .calibration
        .bins
        .iter()
        .enumerate()
        .filter(|(_, b)| b.iter().any(|s| s.count() > 0))
        .map(|(i, b)| {
            let mut r = base();
            r.t_s = Some((i as f64 + 0.5) * flown.calibration.bin_s);
            r.cal_mount_err_deg = mean(&b[0]);
            r.cal_gps_offset_err_m = mean(&b[1]);
            r.cal_latency_err_ms = mean(&b[2]);
            r
        })
        .collect();
    if !rows.is_empty() {
        return rows;
    }
    let mut r = base();
    r.todo = Some("TODO: the tracker reports no calibration estimates yet (BlockReport.calibration, issue 26)".into());
    vec![r]
}

/// The selection: profiles, arrays, SNRs.
fn selection(opts: &Options) -> (Vec<String>, Vec<usize>, Vec<f64>) {
    let profiles = opts.profiles.clone().unwrap_or_else(|| PROFILES.iter().map(|s| s.to_string()).collect());
    let arrays = opts.arrays.clone().or_else(|| opts.array.map(|a| vec![a.nx])).unwrap_or_else(|| ARRAYS.to_vec());
    let snrs = opts.snrs.clone().unwrap_or_else(|| SNRS.to_vec());
    (profiles, arrays, snrs)
}

pub fn run(opts: &Options) -> anyhow::Result<ExperimentOutput> {
    let (profiles, arrays, snrs) = selection(opts);
    let period = sensing(0.0).world().pilot_period_s;
    let cheap = FlightPlan::seconds(opts.steady_seconds, opts.warmup_seconds, opts.steady_flights(), period);
    let heavy = heavy_plan(opts, period);
    let plan_for = |v: &Variant| if is_heavy(v.scheme) { heavy } else { cheap };
    let mut rows = Vec::new();
    let mut traces = Vec::new();
    for &n in &arrays {
        let upa = Upa::new(n, n);
        let o = Options { array: Some(upa), ..opts.clone() };
        let variants: Vec<Variant> = compared_schemes(&o).into_iter().filter(|v| v.params.check(&upa).is_ok()).collect();
        let named = cases(n, &profiles, &snrs, opts.impairments.as_ref())?;
        let list: Vec<FlightCase> = named.iter().map(|c| c.1.clone()).collect();
        let res = fly_all("realism", &list, &variants, plan_for, &o)?;
        for ((name, case), flown) in named.iter().zip(&res) {
            for (v, f) in variants.iter().zip(flown) {
                rows.push(point_row(v, n, name, case, plan_for(v), f));
                if v.label == OURS && CALIBRATED.contains(&name.as_str()) {
                    traces.extend(calibration_rows(v, n, name, case, f));
                }
            }
        }
    }
    let mut notes = vec![format!(
        "settings: steady state, {} flight(s) of {:.0} s per case (SPEC §3 free flight; the same trajectories for every profile and SNR), \
         the first {:.0} s not scored; the heavy schemes (codebook, perturbation, gpr-*: the whole candidate grid every block) fly 1 flight \
         of {:.0} s, the first {:.0} s not scored (a 60 s flight of each on 32x32 costs minutes); declared: white GPS sigma_G = 3 m, \
         sigma_G,ins = 1 m, sigma_I = 0.01 deg, the case's SNR (the world's truth is the profile, SPEC §9); calibration rows: flank-track on {}",
        cheap.flights,
        cheap.blocks as f64 * period,
        cheap.warmup as f64 * period,
        heavy.blocks as f64 * period,
        heavy.warmup as f64 * period,
        CALIBRATED.join(", "),
    )];
    notes.extend(verdicts(&rows));
    rows.extend(traces);
    Ok(ExperimentOutput {
        experiment: "realism",
        rows,
        table_columns: vec![
            "profile", "case", "snr_db", "scheme", "flights", "flight_s", "gain", "gain_p5", "pilots", "rounds", "se", "se_eff", "rejected",
        ],
        table_kinds: vec!["point"],
        notes,
        extra_csv: Vec::new(),
        checks: Vec::new(),
    })
}

/// The plots: per array and SNR, the gain loss 1 − gain (log10) and the
/// effective SE against the best gps-only per profile (x = the profile's
/// index, named in the panel title); flank-track's calibration error
/// against flight time.
pub fn plot(out: &ExperimentOutput, path: &Path) -> anyhow::Result<()> {
    let pts: Vec<&Row> = out.rows.iter().filter(|r| r.is_kind("point")).collect();
    let mut keys: Vec<(String, f64)> = Vec::new();
    let (mut profiles, mut labels): (Vec<String>, Vec<String>) = (Vec::new(), Vec::new());
    for r in &pts {
        let k = (r.case.clone().unwrap_or_default(), r.snr_db.unwrap_or(f64::NAN));
        if !keys.contains(&k) {
            keys.push(k);
        }
        if let Some(p) = &r.profile {
            if !profiles.contains(p) {
                profiles.push(p.clone());
            }
        }
        if !labels.iter().any(|l| l == r.label()) {
            labels.push(r.label().to_string());
        }
    }
    let index: Vec<String> = profiles.iter().enumerate().map(|(i, p)| format!("{i} {p}")).collect();
    let x_of = |r: &Row| r.profile.as_ref().and_then(|p| profiles.iter().position(|q| q == p)).map(|i| i as f64);
    let mut panels = Vec::new();
    for (case, snr) in &keys {
        let here: Vec<&&Row> = pts.iter().filter(|r| r.case.as_ref() == Some(case) && r.snr_db == Some(*snr)).collect();
        let mut g = Panel::new(format!("1 − gain, {case}, {snr:+.0} dB"), "profile", "1 − gain (log10)").log().x_ticks(profiles.len());
        let mut e = Panel::new(format!("Effective SE vs the best gps-only, {case}, {snr:+.0} dB"), "profile", "(1 − o)·SE / SE_best gps-only − 1 [%]")
            .x_ticks(profiles.len());
        for l in &labels {
            let mine: Vec<&&&Row> = here.iter().filter(|r| r.label() == l).collect();
            let loss: Vec<(f64, f64)> = mine.iter().filter_map(|r| Some((x_of(r)?, 1.0 - r.gain?))).collect();
            let rel: Vec<(f64, f64)> = mine
                .iter()
                .filter_map(|r| {
                    let base = here
                        .iter()
                        .filter(|q| q.scheme == "gps-only" && q.profile == r.profile)
                        .filter_map(|q| q.se_eff)
                        .fold(f64::NEG_INFINITY, f64::max);
                    Some((x_of(r)?, 100.0 * (r.se_eff? / base - 1.0)))
                })
                .filter(|(_, y)| y.is_finite() && *y >= -2.0)
                .collect();
            if !loss.is_empty() {
                g.push(Series::new(l.clone(), loss));
            }
            if !rel.is_empty() {
                e.push(Series::new(l.clone(), rel));
            }
        }
        panels.push(g);
        panels.push(e);
    }
    let cal: Vec<&Row> = out.rows.iter().filter(|r| r.is_kind("calibration") && r.t_s.is_some()).collect();
    if !cal.is_empty() {
        let what: [(&str, RowValue); 3] =
            [("mount error (deg)", |r| r.cal_mount_err_deg), ("GPS offset error (m)", |r| r.cal_gps_offset_err_m), ("latency error (ms)", |r| r.cal_latency_err_ms)];
        for (name, get) in what {
            let mut p = Panel::new(format!("flank-track calibration: {name} vs flight time"), "t [s]", name);
            let mut groups: Vec<String> = Vec::new();
            for r in &cal {
                let g = format!("{} {} {:+.0} dB", r.profile.as_deref().unwrap_or(""), r.case.as_deref().unwrap_or(""), r.snr_db.unwrap_or(0.0));
                if !groups.contains(&g) {
                    groups.push(g);
                }
            }
            for g in groups {
                let s: Vec<(f64, f64)> = cal
                    .iter()
                    .filter(|r| format!("{} {} {:+.0} dB", r.profile.as_deref().unwrap_or(""), r.case.as_deref().unwrap_or(""), r.snr_db.unwrap_or(0.0)) == g)
                    .filter_map(|r| Some((r.t_s?, get(r)?)))
                    .collect();
                if !s.is_empty() {
                    p.push(Series::new(g, s).no_markers());
                }
            }
            panels.push(p);
        }
    }
    let title = format!("The world as it is: every scheme in steady state per impairment profile ({})", index.join(", "));
    plot::draw_shared(path, &title, &panels, 2, (640, 400), 4)
}
