//! The replay proper: one tracker per scheme over the recorded flight.
//!
//! For block k at t_k = t_start + k·T_p (log receive clock), everything the
//! GS had received by t_k (fixes with their own timestamps, attitude,
//! reboots, link loss) is delivered first — as the live service's router
//! does — then the simulated front end is given the truth at t_k (the
//! interpolated trajectory) and the tracker runs the block.
use super::geometry::Installation;
use super::log::{FlightLog, LogEvent, LoggedFix};
use super::truth::{Knot, NoTruth, Trajectory};
use uavbeam_core::array::Beam;
use uavbeam_core::frames::{array_dir_from_uv, Attitude};
use uavbeam_core::frontend::geometry::{LinkGeometry, Precoder};
use uavbeam_core::frontend::sim::SimFrontEnd;
use uavbeam_core::frontend::FrontEnd;
use uavbeam_core::geodesy::LocalFrame;
use uavbeam_core::telemetry::Position;
use uavbeam_core::stats::{BlockSample, BlockStats, ErrorStats};
use uavbeam_core::tracker::{Tracker, TrackerError, TrackerEvent, TrackerParams};
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;
use std::time::Instant;

/// Settings of a replay run (the CLI fills these).
#[derive(Debug, Clone)]
pub struct RunSettings {
    pub tracker: TrackerParams,
    pub snr_db: f64,
    pub gps_noise_m: f64,
    pub seed: u64,
    pub pilot_period_s: f64,
    /// Blocks with the vehicle closer than this are skipped (m).
    pub min_range_m: f64,
    /// Half-angle of the array's field of view around its boresight (deg).
    pub fov_deg: f64,
    /// Longest fix interval the truth interpolates across (s).
    pub max_gap_s: f64,
    /// The UAV precoder's attitude noise σ_I (deg; SPEC default 0.01).
    pub egi_sigma_deg: f64,
    /// EGI period T_INS (s).
    pub egi_period_s: f64,
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            tracker: TrackerParams::default(),
            snr_db: 10.0,
            gps_noise_m: 0.0,
            seed: 1,
            pilot_period_s: 0.01,
            min_range_m: 3.0,
            fov_deg: 60.0,
            max_gap_s: 2.0,
            egi_sigma_deg: 0.01,
            egi_period_s: 0.02,
        }
    }
}

/// Blocks not run, by reason (identical for every scheme).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Skips {
    /// Between two fixes further apart than `max_gap_s` (radio dropout).
    pub truth_gap: u64,
    /// The vehicle was closer than `min_range_m`.
    pub too_close: u64,
    /// Below the tracker's minimum elevation (e.g. standing on the ground).
    pub below_min_elevation: u64,
    /// More than `fov_deg` off the boresight.
    pub outside_fov: u64,
    /// The tracker had no fix yet.
    pub no_fix: u64,
    /// The front end refused the block (should not happen in simulation).
    pub front_end: u64,
}

impl Skips {
    pub fn total(&self) -> u64 {
        self.truth_gap + self.too_close + self.below_min_elevation + self.outside_fov + self.no_fix + self.front_end
    }
}

/// What one block did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BlockOut {
    pub k: u64,
    pub t: f64,
    /// True position (ENU from the site, m) and direction.
    pub pos: [f64; 3],
    pub uv_true: [f64; 2],
    /// The predicted and the steered direction.
    pub uv_pred: [f64; 2],
    pub uv: [f64; 2],
    pub gain: f64,
    pub se: f64,
    pub err_deg: f64,
    pub pilots: usize,
    pub iterations: usize,
    /// The estimate was rejected and the beam fell back to the prediction.
    pub fallback: bool,
    /// What the beam rested on (the tracker's flag: `measured`,
    /// `inconsistent`, …).
    pub estimate: &'static str,
    pub compute_us: f64,
}

/// One scheme's results.
#[derive(Debug, Clone, Serialize)]
pub struct SchemeRow {
    pub scheme: String,
    pub gain_mean: f64,
    pub gain_p5: f64,
    pub se_mean: f64,
    /// (1 − pilot overhead)·SE, mean over blocks.
    pub se_eff_mean: f64,
    pub err_deg_mean: f64,
    pub pilots_mean: f64,
    /// Mean measurement rounds and pilot air-time overhead per block.
    pub rounds_mean: f64,
    pub overhead_mean: f64,
    pub iterations_mean: f64,
    pub blocks: u64,
    /// Blocks whose estimate was rejected (beam toward the prediction).
    pub fallbacks: u64,
    /// The same, by the tracker's rejection reason.
    pub fallback_reasons: std::collections::BTreeMap<String, u64>,
    /// Blocks by what their beam rested on (the tracker's estimate flag:
    /// `measured`, or an integrity fallback such as `inconsistent`).
    pub estimates: std::collections::BTreeMap<String, u64>,
    pub compute_us_median: f64,
}

/// A scheme's run: summary, skips, and (optionally) every block.
#[derive(Debug, Clone)]
pub struct SchemeRun {
    pub row: SchemeRow,
    pub skips: Skips,
    pub blocks: Vec<BlockOut>,
}

/// Everything every scheme shares: truth, the GS's event stream, the clock.
pub struct Prepared {
    pub installation: Installation,
    pub frame: LocalFrame,
    pub truth: Trajectory,
    /// The GS's events in receive order, fixes already in site ENU (and
    /// with the injected GPS noise).
    pub events: Vec<(f64, TrackerEvent)>,
    pub t_start: f64,
    pub t_end: f64,
    pub blocks: u64,
    /// Fixes dropped because their altitude datum was not established.
    pub fixes_without_altitude: u64,
}

/// A fix whose MSL altitude is off the log's home altitude (alt − relative
/// alt) by more than this has no altitude datum yet (real autopilots report
/// alt = relative_alt until the GPS altitude is established, and again
/// just after a reboot).
pub const ALT_DATUM_TOLERANCE_M: f64 = 50.0;

/// Fixes with an established altitude datum, and how many were dropped.
pub fn fixes_with_altitude(log: &FlightLog) -> (Vec<LoggedFix>, u64) {
    let mut homes: Vec<f64> = log.fixes().map(|f| f.pos.alt_msl_m - f.pos.rel_alt_m).collect();
    if homes.is_empty() {
        return (Vec::new(), 0);
    }
    homes.sort_by(f64::total_cmp);
    let median = homes[homes.len() / 2];
    let (keep, drop): (Vec<_>, Vec<_>) = log.fixes().partition(|f| (f.pos.alt_msl_m - f.pos.rel_alt_m - median).abs() <= ALT_DATUM_TOLERANCE_M);
    (keep, drop.len() as u64)
}

/// Positions of the valid fixes, for choosing the installation.
pub fn valid_positions(log: &FlightLog) -> Vec<Position> {
    fixes_with_altitude(log).0.iter().map(|f| f.pos).collect()
}

/// Build the truth and the GS's event stream for an installation.
pub fn prepare(log: &FlightLog, installation: Installation, s: &RunSettings) -> Result<Prepared, String> {
    let frame = LocalFrame::new(installation.site()).map_err(|e| format!("site: {e}"))?;
    let (fixes, dropped) = fixes_with_altitude(log);
    let mut knots = Vec::with_capacity(fixes.len());
    let mut noise_rng = ChaCha8Rng::seed_from_u64(sub_seed(s.seed, 0x0067_7073));
    let noise = Normal::new(0.0, s.gps_noise_m.max(0.0)).map_err(|e| e.to_string())?;
    let mut events: Vec<(f64, TrackerEvent)> = Vec::with_capacity(log.events.len());
    let mut fi = fixes.iter().peekable();
    for (rx, heard) in &log.events {
        if let LogEvent::Fix { t, pos } = *heard {
            // Only the fixes with an altitude datum (same order as the log).
            if fi.peek().is_some_and(|k| **k == LoggedFix { rx: *rx, t, pos }) {
                fi.next();
            } else {
                continue;
            }
        }
        // The live service's conversion (`Heard::to_tracker`).
        let gs = match heard.to_tracker(&frame) {
            Some(TrackerEvent::Fix(fix)) => {
                knots.push(Knot { t: fix.t, pos: fix.pos_enu, vel: fix.vel_enu });
                let mut seen = fix;
                if s.gps_noise_m > 0.0 {
                    seen.pos_enu += Vector3::new(noise.sample(&mut noise_rng), noise.sample(&mut noise_rng), 0.0);
                }
                TrackerEvent::Fix(seen)
            }
            Some(e) => e,
            None => continue,
        };
        events.push((*rx, gs));
    }
    let attitudes = log.attitudes().map(|a| (a.t, a.rpy)).collect();
    let truth = Trajectory::new(knots, attitudes, s.max_gap_s);
    let first_rx = events.iter().find(|(_, e)| matches!(e, TrackerEvent::Fix(_))).map(|(rx, _)| *rx).ok_or("no valid fix in the log")?;
    let (_, t_last) = truth.span().ok_or("no valid fix in the log")?;
    let t_start = first_rx;
    let t_end = t_last;
    let blocks = if t_end >= t_start { ((t_end - t_start) / s.pilot_period_s).floor() as u64 + 1 } else { 0 };
    Ok(Prepared { installation, frame, truth, events, t_start, t_end, blocks, fixes_without_altitude: dropped })
}

/// Derive an independent stream seed.
pub fn sub_seed(seed: u64, stream: u64) -> u64 {
    // splitmix64 of (seed, stream).
    let mut z = seed ^ stream.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// A front end for the replay: the simulated one, or one wrapping it (the
/// tests record and play back measurements through this).
pub trait ReplayFrontEnd: FrontEnd {
    fn begin_block(&mut self, t: f64, u: f64, v: f64, u_a: f64, u_a_hat: f64);
    fn evaluate(&self, beam: &Beam) -> Option<(f64, f64)>;
}

impl ReplayFrontEnd for SimFrontEnd {
    fn begin_block(&mut self, t: f64, u: f64, v: f64, u_a: f64, u_a_hat: f64) {
        SimFrontEnd::begin_block(self, t, u, v, u_a, u_a_hat)
    }
    fn evaluate(&self, beam: &Beam) -> Option<(f64, f64)> {
        SimFrontEnd::evaluate(self, beam)
    }
}

/// The simulated front end a scheme's replay uses.
pub fn sim_front_end(s: &RunSettings) -> SimFrontEnd {
    SimFrontEnd::new(s.tracker.upa, s.tracker.nu, s.snr_db, sub_seed(s.seed, 0x6665))
}

/// Run one scheme over the prepared flight with the default front end.
pub fn run_scheme(p: &Prepared, scheme: &str, s: &RunSettings, keep_blocks: bool, progress: &(dyn Fn(u64) + Sync)) -> Result<SchemeRun, String> {
    let mut fe = sim_front_end(s);
    run_scheme_with(p, scheme, s, keep_blocks, &mut fe, progress)
}

/// Why a block is not scored (the same for every scheme).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Skip {
    TruthGap,
    TooClose,
    BelowMinElevation,
    OutsideFov,
}

impl Skips {
    fn count(&mut self, skip: Skip) {
        match skip {
            Skip::TruthGap => self.truth_gap += 1,
            Skip::TooClose => self.too_close += 1,
            Skip::BelowMinElevation => self.below_min_elevation += 1,
            Skip::OutsideFov => self.outside_fov += 1,
        }
    }
}

/// What decides whether a block is scored: the array, its field of view
/// (by the core's rule) and the minimum elevation.
struct View {
    array: uavbeam_core::frames::ArrayFrame,
    fov: uavbeam_core::fov::FieldOfView,
    sin_min_el: f64,
}

impl View {
    fn new(p: &Prepared, s: &RunSettings) -> Self {
        let array = p.installation.mount().frame();
        let fov = uavbeam_core::fov::FieldOfView { max_off_boresight_deg: s.fov_deg, ..s.tracker.fov };
        View { array, fov, sin_min_el: s.tracker.min_elevation_deg.to_radians().sin() }
    }
}

/// The truth at block time `t`, or why the block is not scored.
fn scored_truth(p: &Prepared, s: &RunSettings, view: &View, t: f64) -> Result<super::truth::TruthPoint, Skip> {
    let truth = p.truth.at(t).map_err(|e| match e {
        NoTruth::Gap | NoTruth::OutsideLog => Skip::TruthGap,
    })?;
    let d = truth.pos;
    let range = d.norm();
    if range.is_nan() || range < s.min_range_m {
        return Err(Skip::TooClose);
    }
    if d.z / range <= view.sin_min_el {
        return Err(Skip::BelowMinElevation);
    }
    if view.fov.coverage(&view.array.enu_to_array(&d)) != uavbeam_core::fov::Coverage::Inside {
        return Err(Skip::OutsideFov);
    }
    Ok(truth)
}

/// Blocks a scheme's run scores (the others are skipped for every scheme
/// alike, before any tracker work): what a progress bar counts.
pub fn scored_blocks(p: &Prepared, s: &RunSettings) -> u64 {
    let view = View::new(p, s);
    (0..p.blocks).filter(|&k| scored_truth(p, s, &view, p.t_start + k as f64 * s.pilot_period_s).is_ok()).count() as u64
}

/// The UAV's own EGI (T_INS, σ_I), which feeds its precoder: a noisy
/// attitude sample every T_INS.
struct Egi {
    rng: ChaCha8Rng,
    noise: Normal<f64>,
    period_s: f64,
    last: Option<(f64, Attitude)>,
}

impl Egi {
    fn new(s: &RunSettings) -> Result<Self, String> {
        Ok(Egi {
            rng: ChaCha8Rng::seed_from_u64(sub_seed(s.seed, 0x0065_6769)),
            noise: Normal::new(0.0, s.egi_sigma_deg.max(0.0).to_radians()).map_err(|e| e.to_string())?,
            period_s: s.egi_period_s,
            last: None,
        })
    }

    /// The precoder at block time `t` for the true position `d` and attitude
    /// `att`. The replay's EGI errs in attitude only (the position is the
    /// truth's).
    fn precoder(&mut self, t: f64, d: Vector3<f64>, att: &Attitude) -> Precoder {
        if self.last.is_none_or(|(te, _)| t - te >= self.period_s - 1e-9) {
            let (noise, rng) = (&self.noise, &mut self.rng);
            let mut n = || noise.sample(rng);
            self.last = Some((t, Attitude::new(att.roll + n(), att.pitch + n(), att.yaw + n())));
        }
        match self.last {
            Some((_, attitude)) => Precoder::Egi { pos_enu: d, attitude },
            None => Precoder::Aligned,
        }
    }
}

/// One scheme's running scores over its blocks: the core's block summary
/// plus what only a replay knows (pointing error against the truth, the
/// fallback reasons and estimate flags by name).
struct Scores {
    block: BlockStats,
    err: ErrorStats,
    reasons: std::collections::BTreeMap<String, u64>,
    estimates: std::collections::BTreeMap<String, u64>,
}

impl Scores {
    fn new(blocks: usize) -> Self {
        Scores { block: BlockStats::with_samples(blocks), err: ErrorStats::new(), reasons: Default::default(), estimates: Default::default() }
    }

    fn push(&mut self, report: &uavbeam_core::tracker::BlockReport, gain: f64, se: f64, err_deg: f64, compute_us: f64) {
        self.block.push(&BlockSample {
            gain: Some(gain),
            se: Some(se),
            pilots: report.pilots,
            rounds: report.rounds,
            overhead: report.overhead,
            iterations: report.iterations,
            compute_us: Some(compute_us),
            fallback: report.rejection.is_some(),
        });
        self.err.push(err_deg);
        if let Some(r) = report.rejection {
            *self.reasons.entry(r.as_str().to_string()).or_default() += 1;
        }
        *self.estimates.entry(report.estimate.as_str().to_string()).or_default() += 1;
    }

    fn row(self, scheme: &str) -> SchemeRow {
        let s = self.block.summary();
        SchemeRow {
            scheme: scheme.to_string(),
            gain_mean: s.gain_mean,
            gain_p5: s.gain_p5,
            se_mean: s.se_mean,
            se_eff_mean: s.se_eff_mean,
            err_deg_mean: self.err.mean(),
            pilots_mean: s.pilots_mean,
            rounds_mean: s.rounds_mean,
            overhead_mean: s.overhead_mean,
            iterations_mean: s.iterations_mean,
            blocks: s.blocks,
            fallbacks: self.block.fallbacks(),
            fallback_reasons: self.reasons,
            estimates: self.estimates,
            compute_us_median: s.compute_us_median,
        }
    }
}

/// Angle between the steered and the true direction (deg; NaN outside the
/// visible region).
fn pointing_error_deg(uv: [f64; 2], u: f64, v: f64) -> f64 {
    match (array_dir_from_uv(uv[0], uv[1]), array_dir_from_uv(u, v)) {
        (Some(a), Some(b)) => a.dot(&b).clamp(-1.0, 1.0).acos().to_degrees(),
        _ => f64::NAN,
    }
}

/// Run one scheme against a given front end. `progress` is told how many
/// scored blocks (those [`scored_blocks`] counts) passed, now and then.
pub fn run_scheme_with(
    p: &Prepared,
    scheme: &str,
    s: &RunSettings,
    keep_blocks: bool,
    fe: &mut dyn ReplayFrontEnd,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<SchemeRun, String> {
    let mut params = s.tracker.clone();
    params.mount = p.installation.mount();
    let mut tracker = Tracker::new(params.clone(), scheme).map_err(|e| e.to_string())?;
    let array = params.mount.frame();
    let view = View::new(p, s);
    let mut egi = Egi::new(s)?;
    let mut skips = Skips::default();
    let mut scores = Scores::new(p.blocks as usize);
    let mut blocks = Vec::new();
    let mut ev = 0usize;
    let (mut scored, mut reported) = (0u64, 0u64);
    for k in 0..p.blocks {
        let t = p.t_start + k as f64 * s.pilot_period_s;
        // Everything the GS had received by t, first.
        while let Some((rx, e)) = p.events.get(ev) {
            if *rx > t {
                break;
            }
            tracker.apply(*e);
            ev += 1;
        }
        let truth = match scored_truth(p, s, &view, t) {
            Ok(x) => x,
            Err(skip) => {
                skips.count(skip);
                continue;
            }
        };
        scored += 1;
        if scored - reported >= 512 {
            progress(scored - reported);
            reported = scored;
        }
        let d = truth.pos;
        let att = p.truth.attitude(t).unwrap_or_else(|| level_attitude(&truth.vel));
        let precoder = egi.precoder(t, d, &att);
        let Some(LinkGeometry { u, v, u_a, u_a_hat }) = LinkGeometry::from_truth(&array, &d, &att, precoder) else {
            skips.too_close += 1;
            continue;
        };
        fe.begin_block(t, u, v, u_a, u_a_hat);
        let t0 = Instant::now();
        let report = match tracker.run_block(t, fe) {
            Ok(r) => r,
            Err(TrackerError::NoFix) => {
                skips.no_fix += 1;
                continue;
            }
            Err(TrackerError::FrontEnd(_)) => {
                skips.front_end += 1;
                continue;
            }
        };
        let us = t0.elapsed().as_secs_f64() * 1e6;
        let (g, e_se) = fe.evaluate(&report.data_beam).unwrap_or((f64::NAN, f64::NAN));
        let err_deg = pointing_error_deg(report.uv, u, v);
        scores.push(&report, g, e_se, err_deg, us);
        if keep_blocks {
            blocks.push(BlockOut {
                k,
                t,
                pos: [d.x, d.y, d.z],
                uv_true: [u, v],
                uv_pred: report.pred_uv,
                uv: report.uv,
                gain: g,
                se: e_se,
                err_deg,
                pilots: report.pilots,
                iterations: report.iterations,
                fallback: report.rejection.is_some(),
                estimate: report.estimate.as_str(),
                compute_us: us,
            });
        }
    }
    progress(scored - reported);
    Ok(SchemeRun { row: scores.row(scheme), skips, blocks })
}

/// Attitude when the log has none near: level, nose along the velocity.
fn level_attitude(vel_enu: &Vector3<f64>) -> Attitude {
    let yaw = if vel_enu.xy().norm() > 0.1 { vel_enu.x.atan2(vel_enu.y) } else { 0.0 };
    Attitude::new(0.0, 0.0, yaw)
}
