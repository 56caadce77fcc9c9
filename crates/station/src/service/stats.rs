//! The service's statistics: per-vehicle accumulators, their summaries, the bounded list of finished vehicles and the run's summary.
use serde::Serialize;
use std::collections::VecDeque;
use std::time::Instant;
use uavbeam_core::metrics::ErrorStats;
use uavbeam_core::vehicle::VehicleKey;

/// Per-vehicle results, for the operator summary at the end.
#[derive(Debug, Clone, Serialize)]
pub struct VehicleSummary {
    pub sysid: u8,
    pub compid: u8,
    pub scheme: String,
    pub blocks: u64,
    pub gain_mean: f64,
    pub gain_p5: f64,
    pub se_mean: f64,
    /// Mean achieved SE on the air time the pilots leave, (1 − overhead)·SE.
    pub se_eff_mean: f64,
    pub pilots_mean: f64,
    /// Mean measurement rounds and pilot air-time overhead per block.
    pub rounds_mean: f64,
    pub overhead_mean: f64,
    pub iterations_mean: f64,
    pub compute_us_median: f64,
    pub compute_us_p99: f64,
    pub deadline_misses: u64,
    pub blocks_skipped: u64,
    pub msgs_in: u64,
    pub msgs_rejected: u64,
    /// Front-end requests that failed (timeouts, malformed or refused
    /// replies, I/O errors) and measurement rounds not sent because they
    /// would not have finished in the block's slot.
    pub frontend_errors: u64,
    pub rounds_out_of_time: u64,
}

/// What a run ends with.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub uptime_s: f64,
    /// Vehicles forgotten during the run (the latest `MAX_FINISHED_SUMMARIES`),
    /// then the vehicles still known at the end.
    pub vehicles: Vec<VehicleSummary>,
    /// Forgotten vehicles whose summary was dropped to bound memory.
    pub vehicles_summary_dropped: u64,
    pub deadline_misses: u64,
    pub frames_in: u64,
    pub frames_rejected: u64,
    pub tlog_frames: u64,
    /// Failed tlog writes/flushes (e.g. disk full): frames may be missing.
    pub tlog_errors: u64,
    pub lines_published: u64,
    /// Tracker events dropped because a worker's queue was full (counted, logged).
    pub worker_events_dropped: u64,
    /// Worker reports (beam commands) dropped because the station's queue was full.
    pub worker_reports_dropped: u64,
    /// Vehicles refused (distinct) by admission control (the workers' load)
    /// and at the link's full vehicle table; telemetry of refused vehicles dropped.
    pub vehicles_refused: u64,
    pub vehicles_refused_table: u64,
    pub telemetry_dropped_refused: u64,
    /// Tracked vehicles dropped (then refused) because their worker kept missing deadlines.
    pub vehicles_shed: u64,
}

pub(crate) struct VehicleStats {
    pub(crate) scheme: String,
    pub(crate) gain: ErrorStats,
    pub(crate) se: ErrorStats,
    pub(crate) se_eff: ErrorStats,
    pub(crate) pilots: ErrorStats,
    pub(crate) rounds: ErrorStats,
    pub(crate) overhead: ErrorStats,
    pub(crate) iterations: ErrorStats,
    pub(crate) compute_us: ErrorStats,
    pub(crate) blocks: u64,
    pub(crate) misses: u64,
    pub(crate) skipped: u64,
    pub(crate) msgs_in: u64,
    pub(crate) rejected: u64,
    /// Last telemetry or rejection for this vehicle (for reconciliation).
    pub(crate) touched: Instant,
    pub(crate) fe_errors: u64,
    pub(crate) fe_out_of_time: u64,
    /// Since the last status line.
    pub(crate) period: PeriodStats,
    /// Front-end health in the last status line, and when trouble was last logged.
    pub(crate) fe_health: Health,
    pub(crate) fe_warned: Option<Instant>,
    /// Whether "block time above T_p" was logged (re-armed when it drops below).
    pub(crate) slow_warned: bool,
}

/// A vehicle's figures since the last status line.
#[derive(Debug, Default)]
pub(crate) struct PeriodStats {
    pub(crate) fe: crate::frontend::slot::FrontEndCounts,
    pub(crate) last_error: Option<String>,
    /// Block compute times (µs), for the median against T_p.
    pub(crate) compute_us: Vec<f64>,
}

/// Front-end health of one status period.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Health {
    #[default]
    Ok,
    Degraded,
    Failing,
}

impl Health {
    /// From a period's counts: any failed request degrades, half or more
    /// (or failures with nothing answered) is failing.
    pub(crate) fn of(c: &crate::frontend::slot::FrontEndCounts) -> Health {
        let errors = c.errors();
        if errors == 0 {
            Health::Ok
        } else if c.ok == 0 || 2 * errors >= errors + c.ok {
            Health::Failing
        } else {
            Health::Degraded
        }
    }

    pub(crate) fn as_str(self) -> &'static str {
        match self {
            Health::Ok => "ok",
            Health::Degraded => "degraded",
            Health::Failing => "failing",
        }
    }
}

/// Summaries of forgotten (evicted) vehicles kept for the final summary; older
/// ones are dropped (and counted) so memory stays bounded however many
/// vehicles come and go.
pub const MAX_FINISHED_SUMMARIES: usize = 256;

impl VehicleStats {
    pub(crate) fn summary(self, key: VehicleKey, default_scheme: &str) -> VehicleSummary {
        VehicleSummary {
            sysid: key.sysid,
            compid: key.compid,
            scheme: if self.scheme.is_empty() { default_scheme.to_string() } else { self.scheme },
            blocks: self.blocks,
            gain_mean: self.gain.mean(),
            gain_p5: self.gain.percentile(5.0).unwrap_or(f64::NAN),
            se_mean: self.se.mean(),
            se_eff_mean: self.se_eff.mean(),
            pilots_mean: self.pilots.mean(),
            rounds_mean: self.rounds.mean(),
            overhead_mean: self.overhead.mean(),
            iterations_mean: self.iterations.mean(),
            compute_us_median: self.compute_us.percentile(50.0).unwrap_or(f64::NAN),
            compute_us_p99: self.compute_us.percentile(99.0).unwrap_or(f64::NAN),
            deadline_misses: self.misses,
            blocks_skipped: self.skipped,
            msgs_in: self.msgs_in,
            msgs_rejected: self.rejected,
            frontend_errors: self.fe_errors,
            rounds_out_of_time: self.fe_out_of_time,
        }
    }
}

impl VehicleStats {
    /// A block's front-end counts, into the period and the run's totals.
    pub(crate) fn count_frontend(&mut self, c: &crate::frontend::slot::FrontEndCounts, last_error: Option<String>) {
        self.period.fe.add(c);
        self.fe_errors += c.errors();
        self.fe_out_of_time += c.out_of_time;
        if c.errors() > 0 && last_error.is_some() {
            self.period.last_error = last_error;
        }
    }
}

/// Samples kept per vehicle for the summary's percentiles: a reservoir, so a
/// vehicle tracked for days costs the same memory as one tracked for a minute.
const SUMMARY_SAMPLES: usize = 8192;

impl Default for VehicleStats {
    /// Gains and compute times keep samples (for percentiles), capped.
    fn default() -> Self {
        VehicleStats {
            scheme: String::new(),
            gain: ErrorStats::bounded(SUMMARY_SAMPLES),
            se: ErrorStats::new(),
            se_eff: ErrorStats::new(),
            pilots: ErrorStats::new(),
            rounds: ErrorStats::new(),
            overhead: ErrorStats::new(),
            iterations: ErrorStats::new(),
            compute_us: ErrorStats::bounded(SUMMARY_SAMPLES),
            blocks: 0,
            misses: 0,
            skipped: 0,
            msgs_in: 0,
            rejected: 0,
            touched: Instant::now(),
            fe_errors: 0,
            fe_out_of_time: 0,
            period: PeriodStats::default(),
            fe_health: Health::Ok,
            fe_warned: None,
            slow_warned: false,
        }
    }
}


/// Summaries of forgotten vehicles, bounded to [`MAX_FINISHED_SUMMARIES`]
/// (the oldest dropped, and counted).
#[derive(Debug, Default)]
pub(crate) struct Finished {
    pub(crate) list: VecDeque<VehicleSummary>,
    pub(crate) dropped: u64,
}

impl Finished {
    pub(crate) fn push(&mut self, s: VehicleSummary) {
        if self.list.len() >= MAX_FINISHED_SUMMARIES {
            self.list.pop_front();
            self.dropped += 1;
        }
        self.list.push_back(s);
    }
}
