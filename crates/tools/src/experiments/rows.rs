//! Experiment rows and their CSV / table / JSON forms.
use serde::Serialize;
use std::fmt::Write as _;
use std::path::Path;

/// One result row. Every row names its scheme; the other fields are set
/// where they apply (absent from JSON, empty in CSV otherwise).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Row {
    pub scheme: String,
    /// Legend label: the scheme plus any parameter that distinguishes it
    /// (e.g. `gpr-hybrid η=0.005`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub variant: Option<String>,
    /// Accuracy case (tracking/gain).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub case: Option<String>,
    /// airtime / realism: `cold` (trajectories from a fresh start) or
    /// `steady` (long flights, the warm-up not scored).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub regime: Option<String>,
    /// The operator's declared sensor model against the truth (`true`,
    /// `sigma_g x0.5`, `snr x2`, …).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub declared: Option<String>,
    /// realism: the world's impairment profile (SPEC §9).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub profile: Option<String>,
    /// GS array elements per axis (realism).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub array: Option<usize>,
    /// Flights (trajectories) behind the row, their length and the scored
    /// part of each (s).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flights: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub flight_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scored_s: Option<f64>,
    /// Calibration rows: flight time (s) and the tracker's estimate minus
    /// the truth, averaged over flights (mount: deg, norm of yaw/tilt/roll;
    /// GPS offset: m, horizontal norm; latency: ms, absolute).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub t_s: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cal_mount_err_deg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cal_gps_offset_err_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cal_latency_err_ms: Option<f64>,
    /// shared-array: RF chains, UAVs on the array and their layout
    /// (`spread`: evenly in azimuth; `close`: two of them within one beamwidth).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rf_chains: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub vehicles: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub layout: Option<String>,
    /// shared-array: how streams on the air together are decoded (`mmse`, `per-chain`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub combiner: Option<String>,
    /// shared-array: mean data share of a vehicle, mean sum throughput of
    /// the array (bit/s/Hz), the 5th percentile of the per-vehicle mean
    /// throughput, the airtime bound (the same SEs, no pilots, the data
    /// symbols fully shared) and sum / bound.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub share: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sum_throughput: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub throughput_p5: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub throughput_bound: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bound_ratio: Option<f64>,
    /// What a row could not measure yet, in words.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub todo: Option<String>,
    /// `per_k`, `mean` (over k), `improvement`, `track` (representative
    /// trajectory), `point` (one SNR / bits point).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub kind: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub k: Option<u32>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub snr_db: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma_g_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma_g_ins_m: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigma_i_deg: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bits: Option<u8>,
    /// G_s = |D_s|.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub g_s: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub eta: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub epsilon: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub delta: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub trials: Option<usize>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mse_u: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mse_v: Option<f64>,
    /// Mean over trials of the per-trial CRB from the beams the scheme
    /// actually measured (SPEC §6).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub crb_u: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub crb_v: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mse_crb_u: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mse_crb_v: Option<f64>,
    /// Scheme-independent reference: CRB of D_s centred on the true direction.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub crb_ds_u: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub crb_ds_v: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mae_u: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mae_v: Option<f64>,
    /// (mae_u + mae_v)/2.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mae: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub iterations: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pilots: Option<f64>,
    /// Mean normalised gain G of the data beam.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gain: Option<f64>,
    /// 5th percentile of the per-block gain (airtime).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gain_p5: Option<f64>,
    /// Mean simulated SE (bps/Hz).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub se: Option<f64>,
    /// Mean measurement rounds per block, mean pilot air-time overhead, and
    /// mean effective SE (1 − overhead)·SE ([`uavbeam_core::airtime`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rounds: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub overhead: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub se_eff: Option<f64>,
    /// SE predicted from the MAEs (paper (eq:se), `se_from_mae`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub se_predicted: Option<f64>,
    /// Fraction of blocks whose estimate was rejected (prediction used).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rejected: Option<f64>,
    /// Horizontal position RMSE of the tracker's estimate (m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub pos_rmse_m: Option<f64>,
    /// Representative trajectory: truth and estimate (ENU m).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub true_x: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub true_y: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub est_x: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub est_y: Option<f64>,
    /// Improvement rows: the scheme compared against.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reference: Option<String>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gain_improvement_pct: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub se_improvement_pct: Option<f64>,
}

impl Row {
    pub fn new(scheme: &str) -> Self {
        Row { scheme: scheme.to_string(), ..Default::default() }
    }

    /// The legend label (variant, else scheme).
    pub fn label(&self) -> &str {
        self.variant.as_deref().unwrap_or(&self.scheme)
    }

    pub fn is_kind(&self, kind: &str) -> bool {
        self.kind.as_deref() == Some(kind)
    }
}

/// CSV column order (the struct's field order).
pub const COLUMNS: &[&str] = &[
    "scheme", "variant", "case", "regime", "declared", "profile", "array", "flights", "flight_s", "scored_s", "t_s",
    "cal_mount_err_deg", "cal_gps_offset_err_m", "cal_latency_err_ms", "rf_chains", "vehicles", "layout", "combiner", "share", "sum_throughput",
    "throughput_p5", "throughput_bound", "bound_ratio", "todo", "kind", "k", "snr_db", "sigma_g_m", "sigma_g_ins_m", "sigma_i_deg", "bits", "g_s", "eta",
    "epsilon", "delta", "trials", "mse_u", "mse_v", "crb_u", "crb_v", "mse_crb_u", "mse_crb_v", "crb_ds_u", "crb_ds_v",
    "mae_u", "mae_v", "mae", "iterations", "pilots", "rounds", "overhead", "gain", "gain_p5", "se", "se_eff", "se_predicted", "rejected", "pos_rmse_m", "true_x",
    "true_y", "est_x", "est_y", "reference", "gain_improvement_pct", "se_improvement_pct",
];

/// A finished experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentOutput {
    pub experiment: &'static str,
    pub rows: Vec<Row>,
    /// Columns for the stdout table, and which row kinds it shows.
    pub table_columns: Vec<&'static str>,
    pub table_kinds: Vec<&'static str>,
    /// Lines printed under the table (settings, improvement summaries, the
    /// paper's claims as labelled reference text).
    pub notes: Vec<String>,
    /// Additional CSV files (name without extension, rows).
    pub extra_csv: Vec<(String, Vec<Row>)>,
    /// The experiment's self-checks (also printed under the table).
    pub checks: Vec<Check>,
}

/// What a failing check means (docs/RESULTS.md, "Self-checks").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CheckKind {
    /// A property of this implementation at the reference settings (the
    /// built-in 8×8 array, ≥ [`ENFORCED_MIN_TRIALS`] trials): failing it
    /// there is a regression, and `uavbeam experiment` exits non-zero.
    Requirement,
    /// The paper's claim tested on one of its variants (its literal GP
    /// target, η = 0.005, …): failing it is a finding about the claim under
    /// the corrected SPEC, reported and documented, never an error.
    Claim,
}

/// Fewest trials (trajectories for tracking/gain) at which a requirement is
/// enforced: below it a Monte Carlo comparison is noise, and is only reported.
pub const ENFORCED_MIN_TRIALS: usize = 100;

/// One self-check: `value` compared with `bound` by `rule` (`>=` or `<=`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Check {
    pub name: String,
    pub value: f64,
    pub rule: &'static str,
    pub bound: f64,
    pub pass: bool,
    pub kind: CheckKind,
    /// Whether a failure makes the run fail (a requirement at the reference settings).
    pub enforced: bool,
    /// What was compared, in words (e.g. the SNR points where it held).
    #[serde(skip_serializing_if = "String::is_empty")]
    pub detail: String,
}

impl Check {
    /// `value ≥ bound` (NaN fails).
    pub fn at_least(name: impl Into<String>, value: f64, bound: f64, kind: CheckKind) -> Self {
        Check { name: name.into(), value, rule: ">=", bound, pass: value >= bound, kind, enforced: false, detail: String::new() }
    }

    /// `value ≤ bound` (NaN fails).
    pub fn at_most(name: impl Into<String>, value: f64, bound: f64, kind: CheckKind) -> Self {
        Check { name: name.into(), value, rule: "<=", bound, pass: value <= bound, kind, enforced: false, detail: String::new() }
    }

    pub fn detail(mut self, d: impl Into<String>) -> Self {
        self.detail = d.into();
        self
    }

    /// Enforce it if it is a requirement and the run is at the reference settings.
    pub fn enforce_at(mut self, reference: bool) -> Self {
        self.enforced = reference && self.kind == CheckKind::Requirement;
        self
    }

    /// The line printed under the table.
    pub fn line(&self) -> String {
        let verdict = match (self.pass, self.kind, self.enforced) {
            (true, _, _) => "PASS",
            (false, CheckKind::Claim, _) => "FAIL (a finding about the paper's claim, not an error; docs/RESULTS.md, self-checks)",
            (false, CheckKind::Requirement, true) => "FAIL (regression: the run exits non-zero)",
            (false, CheckKind::Requirement, false) => "FAIL (not enforced: not the reference settings)",
        };
        let kind = match self.kind {
            CheckKind::Requirement => "requirement",
            CheckKind::Claim => "claim",
        };
        let num = |x: f64| if x.fract() == 0.0 && x.abs() < 1e9 { format!("{x:.0}") } else { format!("{x:.3}") };
        let detail = if self.detail.is_empty() { String::new() } else { format!(" [{}]", self.detail) };
        format!("check ({kind}): {} = {} (want {} {}){detail} -> {verdict}", self.name, num(self.value), self.rule, num(self.bound))
    }
}

/// SNR points for a check's detail: `0,5,10 dB`, or `none`.
pub fn db_list(points: &[String]) -> String {
    if points.is_empty() {
        "none".to_string()
    } else {
        format!("{} dB", points.join(","))
    }
}

/// The enforced checks that failed.
pub fn failed_requirements(checks: &[Check]) -> Vec<&Check> {
    checks.iter().filter(|c| c.enforced && !c.pass).collect()
}

fn rows_as_maps(rows: &[Row]) -> Vec<serde_json::Map<String, serde_json::Value>> {
    rows.iter()
        .map(|r| match serde_json::to_value(r) {
            Ok(serde_json::Value::Object(m)) => m,
            _ => serde_json::Map::new(),
        })
        .collect()
}

fn cell(v: Option<&serde_json::Value>) -> String {
    match v {
        None | Some(serde_json::Value::Null) => String::new(),
        Some(serde_json::Value::String(s)) => {
            if s.contains(',') || s.contains('"') {
                format!("\"{}\"", s.replace('"', "\"\""))
            } else {
                s.clone()
            }
        }
        Some(x) => x.to_string(),
    }
}

/// Write rows as CSV with every column any row uses.
pub fn write_csv(rows: &[Row], path: &Path) -> anyhow::Result<()> {
    let maps = rows_as_maps(rows);
    let cols: Vec<&str> = COLUMNS.iter().copied().filter(|c| maps.iter().any(|m| m.contains_key(*c))).collect();
    let mut s = cols.join(",");
    s.push('\n');
    for m in &maps {
        let line: Vec<String> = cols.iter().map(|c| cell(m.get(*c))).collect();
        s.push_str(&line.join(","));
        s.push('\n');
    }
    std::fs::write(path, s)?;
    Ok(())
}

fn fmt_num(col: &str, x: f64) -> String {
    if !x.is_finite() {
        return format!("{x}");
    }
    let sci = col.starts_with("mse_u") || col.starts_with("mse_v") || col.starts_with("crb") || col.starts_with("mae");
    if sci && !col.starts_with("mse_crb") {
        format!("{x:.3e}")
    } else if col.ends_with("_pct") || col == "mse_crb_u" || col == "mse_crb_v" {
        format!("{x:.2}")
    } else if col == "gain" || col == "gain_p5" {
        format!("{x:.5}")
    } else if col == "iterations" || col == "pilots" || col == "rounds" || col == "snr_db" || col.starts_with("sigma") {
        format!("{x:.1}")
    } else {
        format!("{x:.4}")
    }
}

/// The stdout table: the experiment's table columns for its table kinds,
/// then the notes.
pub fn render_table(out: &ExperimentOutput) -> String {
    let rows: Vec<&Row> = out
        .rows
        .iter()
        .filter(|r| out.table_kinds.is_empty() || out.table_kinds.iter().any(|k| r.is_kind(k)))
        .collect();
    let maps = rows_as_maps(&rows.iter().map(|r| (*r).clone()).collect::<Vec<_>>());
    let cols: Vec<&str> =
        out.table_columns.iter().copied().filter(|c| maps.iter().any(|m| m.contains_key(*c)) || *c == "scheme").collect();
    let cells: Vec<Vec<String>> = maps
        .iter()
        .zip(&rows)
        .map(|(m, r)| {
            cols.iter()
                .map(|c| match (*c, m.get(*c)) {
                    ("scheme", _) => r.label().to_string(),
                    (_, Some(serde_json::Value::Number(n))) if n.is_u64() || n.is_i64() => n.to_string(),
                    (_, Some(serde_json::Value::Number(n))) => n.as_f64().map(|x| fmt_num(c, x)).unwrap_or_default(),
                    (_, v) => cell(v),
                })
                .collect()
        })
        .collect();
    let widths: Vec<usize> =
        cols.iter().enumerate().map(|(i, c)| cells.iter().map(|r| r[i].chars().count()).max().unwrap_or(0).max(c.len())).collect();
    let mut s = String::new();
    let _ = writeln!(s, "== experiment {} ==", out.experiment);
    let header: Vec<String> = cols.iter().zip(&widths).map(|(c, w)| format!("{c:>w$}")).collect();
    let _ = writeln!(s, "{}", header.join("  "));
    for r in &cells {
        let line: Vec<String> = r.iter().zip(&widths).map(|(c, w)| format!("{c:>w$}")).collect();
        let _ = writeln!(s, "{}", line.join("  "));
    }
    for n in &out.notes {
        let _ = writeln!(s, "{n}");
    }
    for c in &out.checks {
        let _ = writeln!(s, "{}", c.line());
    }
    s
}
