//! Replaying a dataset through schemes, causally: each scheme drives its own dataset front end from the first sample; a scheme that uses the fixes first spends full sweeps on calibration (counted as reads, scored as the samples they are) and starts from the calibration of those samples only.
use crate::calibrate::{calibrate, Calibration, CalibrationError, Sweep};
use crate::codebook::{Codebook, Directions};
use crate::format::Dataset;
use crate::frontend::DatasetFrontEnd;
use crate::schemes::exhaustive::Exhaustive;
use crate::schemes::gps_track::{GpsTrack, TrackParams};
use crate::schemes::local_search::LocalSearch;
use crate::schemes::nr::NrBeamMgmt;
use crate::schemes::position_only::PositionOnly;
use crate::schemes::{full_sweep, Step, SweepScheme};
use crate::score::{Score, Scorer};
use nalgebra::Vector3;
use serde::Serialize;
use uavbeam_core::frontend::FrontEndError;

/// A scheme and its settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SchemeSpec {
    Exhaustive,
    PositionOnly,
    LocalSearch { k: usize },
    NrBeamMgmt { stride: usize, p1_period: usize },
    GpsTrack(TrackParams),
}

/// The scheme names `--scheme` takes, default settings each.
pub const SCHEMES: [&str; 5] = ["gps-track", "position-only", "local-search", "nr-beam-mgmt", "exhaustive"];

impl SchemeSpec {
    pub fn by_name(name: &str) -> Option<SchemeSpec> {
        Some(match name {
            "exhaustive" => SchemeSpec::Exhaustive,
            "position-only" => SchemeSpec::PositionOnly,
            "local-search" => SchemeSpec::LocalSearch { k: 2 },
            "nr-beam-mgmt" => SchemeSpec::NrBeamMgmt { stride: 4, p1_period: 10 },
            "gps-track" => SchemeSpec::GpsTrack(TrackParams::default()),
            _ => return None,
        })
    }

    /// The family a variant belongs to (one curve per family).
    pub fn family(&self) -> &'static str {
        match self {
            SchemeSpec::Exhaustive => "exhaustive",
            SchemeSpec::PositionOnly => "position-only",
            SchemeSpec::LocalSearch { .. } => "local-search",
            SchemeSpec::NrBeamMgmt { .. } => "nr-beam-mgmt",
            SchemeSpec::GpsTrack(_) => "gps-track",
        }
    }

    pub fn uses_fixes(&self) -> bool {
        matches!(self, SchemeSpec::PositionOnly | SchemeSpec::GpsTrack(_))
    }

    fn build(&self, cb: &Codebook, order: &[[f64; 2]], cal: Option<Calibration>) -> Box<dyn SweepScheme> {
        match (*self, cal) {
            (SchemeSpec::PositionOnly, Some(c)) => Box::new(PositionOnly::new(c)),
            (SchemeSpec::GpsTrack(p), Some(c)) => Box::new(GpsTrack::new(cb, c, p)),
            (SchemeSpec::LocalSearch { k }, _) => Box::new(LocalSearch::new(k, order)),
            (SchemeSpec::NrBeamMgmt { stride, p1_period }, _) => Box::new(NrBeamMgmt::new(stride, p1_period, order)),
            _ => Box::new(Exhaustive),
        }
    }

    /// The variants a loss-against-reads curve sweeps for this family.
    pub fn variants(&self) -> Vec<SchemeSpec> {
        match self {
            SchemeSpec::LocalSearch { .. } => (1..=4).map(|k| SchemeSpec::LocalSearch { k }).collect(),
            SchemeSpec::NrBeamMgmt { stride, .. } => [5, 10, 20, 40].map(|p| SchemeSpec::NrBeamMgmt { stride: *stride, p1_period: p }).to_vec(),
            SchemeSpec::GpsTrack(p) => [1, 2, 3, 5, 10].map(|read_every| SchemeSpec::GpsTrack(TrackParams { read_every, ..*p })).to_vec(),
            s => vec![*s],
        }
    }
}

/// How a replay runs.
#[derive(Debug, Clone)]
pub struct ReplayOptions {
    /// Full sweeps spent on calibration by the schemes that use the fixes
    /// (0 when the codebook and the orientation are both known).
    pub calibration_sweeps: usize,
    /// One full sweep every this many samples while calibrating (the
    /// geometry must change between them for the array's axis to show);
    /// in between, a local search of ±1 beam around the last choice.
    pub calibration_stride: usize,
    /// `gps-track` (which keeps calibrating from its reads) stops sweeping
    /// once a fit of the sweeps so far has predicted the next
    /// [`HELD_OUT_HITS`] sweeps' strongest beams within one beam, from
    /// [`MIN_EARLY_SWEEPS`] sweeps on; position-only, which has nothing after
    /// its calibration, always spends them all.
    pub early_stop: bool,
}

/// Fewest sweeps before an early stop, and the held-out sweeps in a row a
/// fit must predict.
pub const MIN_EARLY_SWEEPS: usize = 12;
pub const HELD_OUT_HITS: usize = 4;
/// An early stop also needs the sweeps' strongest beams to span this many
/// beam steps: a UAV that hovered through them is predicted by any fit, and
/// says nothing about the axis.
pub const MIN_EARLY_SPAN: usize = 6;

impl Default for ReplayOptions {
    fn default() -> Self {
        ReplayOptions { calibration_sweeps: 40, calibration_stride: 25, early_stop: true }
    }
}

/// What calibration found, for the report.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CalibrationSummary {
    pub sweeps: usize,
    /// The array x-axis: azimuth (from North, clockwise) and elevation, deg.
    pub axis_deg: [f64; 2],
    pub residual: f64,
    pub directions_u: Vec<f64>,
}

#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error("calibration: {0}")]
    Calibration(#[from] CalibrationError),
    #[error("front end: {0}")]
    FrontEnd(#[from] FrontEndError),
}

/// One scheme's run: its score and the calibration it used.
#[derive(Debug, Clone)]
pub struct Run {
    pub spec: SchemeSpec,
    pub score: Score,
    pub calibration: Option<Calibration>,
    /// The calibration at the end (a scheme that refits from its reads).
    pub final_calibration: Option<Calibration>,
    /// The core calibration filter's estimates at the end (known orientation).
    pub mount_report: Option<uavbeam_core::tracker::calibration::CalibrationReport>,
    /// The beam selected at every sample.
    pub selected: Vec<usize>,
}

/// The order-only directions for schemes that need no geometry.
fn order_dirs(cb: &Codebook) -> Vec<[f64; 2]> {
    match &cb.directions {
        Directions::Known(d) => d.clone(),
        Directions::Unknown => (0..cb.beams).map(|k| [k as f64 / cb.beams as f64, 0.0]).collect(),
    }
}

/// The fix's horizontal velocity from the file's speed and heading.
fn velocity(s: &crate::format::Sample) -> Option<Vector3<f64>> {
    let (v, h) = (s.speed_mps?, s.heading_deg?.to_radians());
    Some(Vector3::new(v * h.sin(), v * h.cos(), 0.0))
}

/// The early stop's bookkeeping: a fit of the sweeps so far and how many
/// later sweeps it predicted in a row.
#[derive(Default)]
struct HeldOut {
    fit: Option<Calibration>,
    hits: usize,
    done: bool,
}

impl HeldOut {
    /// Judge the fit (made before this sweep) by this sweep's strongest beam.
    fn check(&mut self, cb: &Codebook, sweeps: &[(Vector3<f64>, Vec<f64>)], pos: Vector3<f64>, k: usize) {
        if self.fit.is_none() {
            let sw: Vec<Sweep> = sweeps.iter().map(|(p, w)| Sweep { pos_enu: *p, power: w }).collect();
            self.fit = calibrate(cb, &sw).ok();
            self.hits = 0;
        }
        let Some(c) = &self.fit else { return };
        let nb = crate::schemes::neighbours::Neighbours::new(&c.directions);
        let hit = c.geometry.uv(&pos).is_some_and(|uv| {
            let j = nb.nearest(uv);
            j == k || nb.step(j, true) == Some(k) || nb.step(j, false) == Some(k)
        });
        let peaks = sweeps.iter().map(|(_, w)| crate::calibrate::peak(w).0);
        let span = peaks.clone().max().unwrap_or(0) - peaks.min().unwrap_or(0);
        if hit {
            self.hits += 1;
            self.done = self.hits >= HELD_OUT_HITS && span >= MIN_EARLY_SPAN;
        } else {
            self.fit = None;
        }
    }
}

/// Whether a scheme that uses fixes must calibrate first.
pub fn needs_calibration(cb: &Codebook) -> bool {
    cb.mount.is_none() || cb.directions == Directions::Unknown
}

/// Run one scheme over the dataset.
pub fn run(data: &Dataset, cb: &Codebook, spec: SchemeSpec, opts: &ReplayOptions) -> Result<Run, ReplayError> {
    let mut fe = DatasetFrontEnd::new(data);
    let mut sc = Scorer::default();
    let order = order_dirs(cb);
    let n_cal = if spec.uses_fixes() && needs_calibration(cb) { opts.calibration_sweeps } else { 0 };
    let stride = opts.calibration_stride.max(1);
    let n_cal_samples = n_cal.saturating_sub(1) * stride + usize::from(n_cal > 0);
    let mut sweeps: Vec<(Vector3<f64>, Vec<f64>)> = Vec::with_capacity(n_cal);
    // Between calibration sweeps: a GPS-free local search from the last one.
    let mut warmup = LocalSearch::new(1, &order);
    let mut scheme: Option<Box<dyn SweepScheme>> = None;
    let mut calibration = None;
    let mut selected = Vec::with_capacity(data.samples.len());
    let mut cal_reads = 0u64;
    let early = opts.early_stop && matches!(spec, SchemeSpec::GpsTrack(_));
    let mut held_out = HeldOut::default();
    loop {
        let i = fe.index();
        let s = &data.samples[i];
        let pos = Vector3::from(s.pos_enu);
        let before = fe.reads();
        let sel = if i < n_cal_samples && !held_out.done {
            let k = if i.is_multiple_of(stride) {
                let (k, p) = full_sweep(&mut fe)?;
                warmup.follow(k, p[k]);
                if early && sweeps.len() >= MIN_EARLY_SWEEPS {
                    held_out.check(cb, &sweeps, pos, k);
                }
                sweeps.push((pos, p));
                k
            } else {
                warmup.select(&Step { index: i, t: s.t, pos_enu: pos, vel_enu: None }, &mut fe)?
            };
            cal_reads += fe.reads() - before;
            k
        } else {
            let sch = match scheme {
                Some(ref mut sch) => sch,
                None => {
                    let cal = if spec.uses_fixes() {
                        let sw: Vec<Sweep> = sweeps.iter().map(|(p, w)| Sweep { pos_enu: *p, power: w }).collect();
                        Some(calibrate(cb, &sw)?)
                    } else {
                        None
                    };
                    calibration = cal.clone();
                    scheme.insert(spec.build(cb, &order, cal))
                }
            };
            sch.select(&Step { index: i, t: s.t, pos_enu: pos, vel_enu: velocity(s) }, &mut fe)?
        };
        sc.push(&s.power, sel, (fe.reads() - before) as usize);
        selected.push(sel);
        if !fe.advance() {
            break;
        }
    }
    let name = scheme.as_ref().map_or_else(|| spec.family().to_string(), |s| s.name());
    let final_calibration = scheme.as_ref().and_then(|s| s.calibration()).or_else(|| calibration.clone());
    let mount_report = scheme.as_ref().and_then(|s| s.mount_report());
    Ok(Run { spec, score: sc.finish(name, cal_reads), calibration, final_calibration, mount_report, selected })
}

impl CalibrationSummary {
    pub fn of(c: &Calibration) -> Self {
        CalibrationSummary { sweeps: c.sweeps, axis_deg: c.geometry.axis_deg(), residual: c.residual, directions_u: c.directions.iter().map(|d| d[0]).collect() }
    }
}
