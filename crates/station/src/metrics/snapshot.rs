//! What `/metrics` and `/healthz` read: the station's state at its latest status tick — the status line as published, each vehicle's block figures, the front end's counts over the run — shared between the station (writer) and the HTTP server (reader).
use crate::frontend::slot::FrontEndCounts;
use crate::publish::{StatusLine, Totals};
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};
use uavbeam_core::vehicle::VehicleKey;

/// One vehicle's block figures: means over the last status period (`None`
/// without a block that had the figure) and counts over the run.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct VehicleFigures {
    /// Blocks in the period.
    pub period_blocks: u64,
    /// Normalised gain, SE and effective SE as the front end acknowledged
    /// them after steering, and as the tracker predicted them.
    pub gain: Option<f64>,
    pub gain_pred: Option<f64>,
    pub se: Option<f64>,
    pub se_pred: Option<f64>,
    pub se_eff: Option<f64>,
    pub se_eff_pred: Option<f64>,
    pub pilots_per_block: Option<f64>,
    /// The latest block's: age of the newest GPS fix (s), what the beam rested on.
    pub gps_age_s: Option<f64>,
    pub beam: Option<&'static str>,
    /// Over the run: blocks by what the beam rested on, pilots, misses,
    /// skipped blocks, failed front-end requests.
    pub blocks_by_estimate: BTreeMap<&'static str, u64>,
    pub pilots: u64,
    pub deadline_misses: u64,
    pub blocks_skipped: u64,
    pub frontend_errors: u64,
}

/// The station at one status tick.
#[derive(Debug, Clone)]
pub struct Snapshot {
    /// When it was taken.
    pub at: Instant,
    /// The status line of that tick, as published.
    pub status: StatusLine,
    /// Block figures of every vehicle with statistics.
    pub vehicles: BTreeMap<VehicleKey, VehicleFigures>,
    /// The run's totals the status line's rates come from (blocks, pilots, frames…).
    pub totals: Totals,
    /// Front-end requests over the run (the periods' counts summed).
    pub frontend: FrontEndCounts,
    /// When a vehicle was last heard (`None`: never since the start).
    pub last_heard: Option<Instant>,
}

/// The latest snapshot, shared; the service's start for uptime and the
/// "never heard" rule.
#[derive(Debug, Clone)]
pub struct Shared {
    inner: Arc<Mutex<Option<Snapshot>>>,
    pub started: Instant,
}

impl Shared {
    pub fn new(started: Instant) -> Self {
        Shared { inner: Arc::default(), started }
    }

    /// The latest snapshot (a poisoned lock still holds a whole one: the
    /// writer replaces it in one assignment).
    pub fn lock(&self) -> MutexGuard<'_, Option<Snapshot>> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A status tick: `status` as published with the `totals` its rates
    /// came from, the vehicles' figures. The
    /// period's front-end counts are added to the run's, and the newest
    /// telemetry (the least `silent_ms`) is when a vehicle was last heard.
    pub fn update(&self, status: &StatusLine, totals: Totals, vehicles: BTreeMap<VehicleKey, VehicleFigures>) {
        let at = Instant::now();
        let heard = status.vehicles.iter().map(|v| v.silent_ms).min().map(|ms| at.checked_sub(Duration::from_millis(ms)).unwrap_or(self.started));
        let mut slot = self.lock();
        let (mut frontend, before) = slot.as_ref().map_or((FrontEndCounts::default(), None), |s| (s.frontend, s.last_heard));
        frontend.add(&status.frontend.counts);
        *slot = Some(Snapshot { at, status: status.clone(), vehicles, totals, frontend, last_heard: heard.or(before) });
    }
}
