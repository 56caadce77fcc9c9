//! The service's statistics: per-vehicle accumulators, their summaries, the bounded list of finished vehicles and the run's summary.
use serde::Serialize;
use crate::metrics::snapshot::VehicleFigures;
use std::collections::{BTreeMap, VecDeque};
use std::time::{Duration, Instant};
use uavbeam_core::stats::{BlockSample, BlockStats, BlockSummary};
use uavbeam_core::tracker::calibration::CalibrationReport;
use uavbeam_core::tracker::{BlockReport, Estimate};
use uavbeam_core::vehicle::VehicleKey;

/// Per-vehicle results, for the operator summary at the end.
#[derive(Debug, Clone, Serialize)]
pub struct VehicleSummary {
    pub sysid: u8,
    pub compid: u8,
    pub scheme: String,
    /// Blocks, mean gain and SE (achieved, as acknowledged), pilots, rounds,
    /// overhead, iterations, compute time: the core's block summary, its
    /// fields inline in the JSON summary.
    #[serde(flatten)]
    pub block: BlockSummary,
    pub deadline_misses: u64,
    pub blocks_skipped: u64,
    pub msgs_in: u64,
    pub msgs_rejected: u64,
    /// Front-end requests that failed (timeouts, malformed or refused
    /// replies, I/O errors) and measurement rounds not sent because they
    /// would not have finished in the block's slot.
    pub frontend_errors: u64,
    pub rounds_out_of_time: u64,
    /// Mean data share of the array's frames and mean throughput there
    /// (share × expected SE, bit/s/Hz); pilot rounds not sent because they
    /// passed the frame's allowance.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub share: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub throughput: Option<f64>,
    pub rounds_out_of_air: u64,
    /// The tracker's calibration at the end (estimates of GPS offset,
    /// latency, mount and noise-floor error with σ; the model check).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub calibration: Option<CalibrationReport>,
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
    /// Vehicles refused (distinct) because the array had no room for their
    /// minimum data share (`[frame] min_share`).
    pub vehicles_refused_air: u64,
}

pub(crate) struct VehicleStats {
    pub(crate) scheme: String,
    /// Every block's figures (the core's one block-summary accumulator).
    pub(crate) block: BlockStats,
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
    /// The latest block's calibration report, and whether its model
    /// mismatch was logged (once per vehicle).
    pub(crate) calibration: Option<CalibrationReport>,
    pub(crate) mismatch_warned: bool,
    /// The latest block's GPS age (s) and what its beam rested on, and
    /// blocks by that, over the run (for /metrics).
    pub(crate) gps_age: Option<f64>,
    pub(crate) estimate: Option<Estimate>,
    pub(crate) by_estimate: BTreeMap<&'static str, u64>,
    pub(crate) pilots: u64,
    /// Its latest frame allocation, the sums of its shares and throughputs
    /// over the blocks that had one, and pilot rounds refused for want of
    /// air time (the frame's allowance).
    pub(crate) air: Option<uavbeam_core::schedule::Allocation<VehicleKey>>,
    pub(crate) air_sums: (f64, f64, u64),
    pub(crate) rounds_out_of_air: u64,
}

/// A vehicle's figures since the last status line.
#[derive(Debug, Default)]
pub(crate) struct PeriodStats {
    pub(crate) fe: crate::frontend::slot::FrontEndCounts,
    pub(crate) last_error: Option<String>,
    /// Block compute times (µs), for the median against T_p.
    pub(crate) compute_us: Vec<f64>,
    /// The period's blocks as the run's accumulator takes them (gain and SE
    /// as acknowledged), and with the predicted gain and SE instead.
    pub(crate) achieved: BlockStats,
    pub(crate) predicted: BlockStats,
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
            block: self.block.summary(),
            deadline_misses: self.misses,
            blocks_skipped: self.skipped,
            msgs_in: self.msgs_in,
            msgs_rejected: self.rejected,
            frontend_errors: self.fe_errors,
            rounds_out_of_time: self.fe_out_of_time,
            share: (self.air_sums.2 > 0).then(|| self.air_sums.0 / self.air_sums.2 as f64),
            throughput: (self.air_sums.2 > 0).then(|| self.air_sums.1 / self.air_sums.2 as f64),
            rounds_out_of_air: self.rounds_out_of_air,
            calibration: self.calibration,
        }
    }

    /// A block's place in the frame schedule.
    pub(crate) fn record_air(&mut self, air: &super::worker::AirReport) {
        self.rounds_out_of_air += air.rounds_refused as u64;
        if let Some(a) = air.allocation {
            self.air = Some(a);
            self.air_sums.0 += a.share;
            self.air_sums.1 += a.throughput;
            self.air_sums.2 += 1;
        }
    }

    /// A tracked block into the run's statistics (the gain and SE as the
    /// UAV acknowledged them, if it did).
    pub(crate) fn record(&mut self, r: &BlockReport, compute: Duration, missed: bool) {
        let ack = r.ack.as_ref();
        self.scheme = r.scheme.to_string();
        self.misses += u64::from(missed);
        let compute_us = compute.as_secs_f64() * 1e6;
        if self.period.compute_us.len() < 1024 {
            self.period.compute_us.push(compute_us);
        }
        let gain = ack.and_then(|a| a.gain_achieved);
        let se = ack.and_then(|a| a.se_achieved);
        let sample = BlockSample { gain, se, pilots: r.pilots, rounds: r.rounds, overhead: r.overhead, iterations: r.iterations, compute_us: Some(compute_us), fallback: r.rejection.is_some() };
        self.block.push(&sample);
        self.period.achieved.push(&sample);
        self.period.predicted.push(&BlockSample { gain: Some(r.gain_pred), se: Some(r.se_pred), ..sample });
        self.gps_age = r.gps_age;
        self.estimate = Some(r.estimate);
        *self.by_estimate.entry(r.estimate.as_str()).or_default() += 1;
        self.pilots += r.pilots as u64;
        if r.calibration.is_some() {
            self.calibration = r.calibration.clone();
        }
    }

    /// What /metrics shows of the vehicle: the period's means (before the
    /// status tick resets them) and the run's counts.
    pub(crate) fn figures(&self) -> VehicleFigures {
        let mean = |s: &uavbeam_core::stats::ErrorStats| (s.count() > 0).then(|| s.mean());
        let (a, p) = (&self.period.achieved, &self.period.predicted);
        VehicleFigures {
            period_blocks: a.blocks(),
            gain: mean(a.gain()),
            gain_pred: mean(p.gain()),
            se: mean(a.se()),
            se_pred: mean(p.se()),
            se_eff: mean(a.se_eff()),
            se_eff_pred: mean(p.se_eff()),
            pilots_per_block: mean(a.pilots()),
            gps_age_s: self.gps_age,
            beam: self.estimate.map(Estimate::as_str),
            blocks_by_estimate: self.by_estimate.clone(),
            pilots: self.pilots,
            deadline_misses: self.misses,
            blocks_skipped: self.skipped,
            frontend_errors: self.fe_errors,
        }
    }

    /// True once, the first time the tracker says the declared sensor model
    /// is wrong for this vehicle (the caller logs one WARN).
    pub(crate) fn mismatch_news(&mut self) -> bool {
        let now = self.calibration.as_ref().is_some_and(|c| c.model_mismatch);
        let news = now && !self.mismatch_warned;
        self.mismatch_warned |= now;
        news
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
            block: BlockStats::bounded(SUMMARY_SAMPLES),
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
            calibration: None,
            mismatch_warned: false,
            gps_age: None,
            estimate: None,
            by_estimate: BTreeMap::new(),
            pilots: 0,
            air: None,
            air_sums: (0.0, 0.0, 0),
            rounds_out_of_air: 0,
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
