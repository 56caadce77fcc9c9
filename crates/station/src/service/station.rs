//! The station: the service's state between events, with one handler per event source (link events, worker reports, the status tick) and the summary at the end.
use super::beam_command::beam_command;
use super::options::ServiceOptions;
use super::router::Router;
use super::stats::{Finished, Summary, VehicleStats};
use super::worker::{WorkerMsg, WorkerPool, WorkerReport, WorkerStopped};
use crate::link::task::LinkSnapshot;
use crate::link::{LinkEvent, TelemetryData};
use crate::publish::{Publisher, StatusBuilder, Totals};
use crate::link::tlog::unix_time_us;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::time::{Duration, Instant};
use uavbeam_core::geodesy::LocalFrame;
use uavbeam_core::telemetry::position_fix;
use uavbeam_core::tracker::TrackerEvent;
use uavbeam_core::vehicle::{VehicleClock, VehicleKey};

/// A vehicle missing from the link's table and silent for this long is
/// treated as evicted even if its eviction event was lost.
const RECONCILE_AFTER: Duration = Duration::from_secs(2);

/// Everything the service knows between events.
pub(super) struct Station {
    site: LocalFrame,
    epoch: Instant,
    epoch_unix_us: u64,
    /// The configured scheme (named in summaries of vehicles without a block).
    scheme: String,
    clocks: HashMap<VehicleKey, VehicleClock>,
    stats: BTreeMap<VehicleKey, VehicleStats>,
    finished: Finished,
    router: Router,
    workers: WorkerPool,
    publisher: Publisher,
    status: StatusBuilder,
    blocks_total: u64,
    beams_total: u64,
    misses_total: u64,
}

impl Station {
    pub(super) fn new(opts: &ServiceOptions, site: LocalFrame, epoch: Instant, epoch_unix_us: u64, workers: WorkerPool, publisher: Publisher) -> Self {
        Station {
            site,
            epoch,
            epoch_unix_us,
            scheme: opts.scheme.clone(),
            clocks: HashMap::new(),
            stats: BTreeMap::new(),
            finished: Finished::default(),
            router: Router::new(workers.len()),
            workers,
            publisher,
            status: StatusBuilder::new(&opts.tracker.airtime),
            blocks_total: 0,
            beams_total: 0,
            misses_total: 0,
        }
    }

    /// A link event: telemetry is re-timed onto the service clock and
    /// converted to the site frame, then handed to the vehicle's worker.
    pub(super) fn on_link_event(&mut self, ev: LinkEvent) -> Result<(), WorkerStopped> {
        let rx = self.epoch.elapsed().as_secs_f64();
        let msg = match ev {
            LinkEvent::Telemetry { vehicle, data, .. } => {
                let st = self.stats.entry(vehicle).or_default();
                st.msgs_in += 1;
                st.touched = Instant::now();
                let t = self.clocks.entry(vehicle).or_default().map(data.time_boot_ms(), rx);
                match data {
                    TelemetryData::Position(p) => match position_fix(&self.site, &p, t) {
                        Some(fix) => Some(WorkerMsg::Event(vehicle, TrackerEvent::Fix(fix))),
                        None => {
                            st.rejected += 1;
                            None
                        }
                    },
                    TelemetryData::Attitude(a) => {
                        Some(WorkerMsg::Event(vehicle, TrackerEvent::Attitude { t, rpy: [a.roll_rad, a.pitch_rad, a.yaw_rad] }))
                    }
                }
            }
            LinkEvent::VehicleNew { vehicle, addr } => {
                tracing::info!(%vehicle, %addr, "new vehicle");
                None
            }
            LinkEvent::VehicleRebooted { vehicle } => {
                tracing::warn!(%vehicle, "vehicle rebooted: new time base, track kept");
                self.clocks.entry(vehicle).or_default().reset();
                Some(WorkerMsg::Event(vehicle, TrackerEvent::Rebooted))
            }
            LinkEvent::LinkLost { vehicle, silent_for } => {
                tracing::warn!(%vehicle, silent_ms = silent_for.as_millis() as u64, "telemetry link lost: track coasting, search widened");
                Some(WorkerMsg::Event(vehicle, TrackerEvent::LinkLost))
            }
            LinkEvent::LinkRestored { vehicle, silent_for } => {
                tracing::info!(%vehicle, silent_ms = silent_for.as_millis() as u64, "telemetry link restored");
                Some(WorkerMsg::Event(vehicle, TrackerEvent::LinkRestored))
            }
            LinkEvent::VehicleEvicted { vehicle } => {
                self.forget(vehicle);
                Some(WorkerMsg::Evicted(vehicle))
            }
            LinkEvent::Rejected { vehicle: Some(v), .. } => {
                let st = self.stats.entry(v).or_default();
                st.rejected += 1;
                st.touched = Instant::now();
                None
            }
            _ => None,
        };
        match msg {
            Some(msg) => self.dispatch(msg),
            None => Ok(()),
        }
    }

    /// Send `msg` to the worker owning its vehicle; an eviction goes to the
    /// vehicle's worker only if it has one.
    fn dispatch(&mut self, msg: WorkerMsg) -> Result<(), WorkerStopped> {
        let key = msg.key();
        let w = match msg {
            WorkerMsg::Evicted(_) => self.router.release(key),
            WorkerMsg::Event(..) => Some(self.router.route(key)),
        };
        match w {
            Some(w) => self.workers.send(w, msg),
            None => Ok(()),
        }
    }

    /// The vehicle is gone: its clock goes, its statistics become a finished summary.
    fn forget(&mut self, key: VehicleKey) {
        self.clocks.remove(&key);
        if let Some(st) = self.stats.remove(&key) {
            self.finished.push(st.summary(key, &self.scheme));
        }
    }

    /// A worker's report: statistics, and a beam command for every block.
    pub(super) fn on_report(&mut self, rep: WorkerReport) {
        match rep {
            WorkerReport::Block { key, report, compute, missed } => {
                self.blocks_total += 1;
                self.beams_total += report.pilots as u64;
                let s = self.stats.entry(key).or_default();
                s.scheme = report.scheme.to_string();
                s.blocks += 1;
                if missed {
                    s.misses += 1;
                    self.misses_total += 1;
                }
                s.pilots.push(report.pilots as f64);
                s.rounds.push(report.rounds as f64);
                s.overhead.push(report.overhead);
                s.iterations.push(report.iterations as f64);
                s.compute_us.push(compute.as_secs_f64() * 1e6);
                if let Some(ack) = report.ack {
                    if let Some(g) = ack.gain_achieved {
                        s.gain.push(g);
                    }
                    if let Some(se) = ack.se_achieved {
                        s.se.push(se);
                        s.se_eff.push(uavbeam_core::airtime::effective_se(se, report.overhead));
                    }
                }
                let cmd = beam_command(&self.site, key, &report, self.epoch_unix_us, Some(compute));
                self.publisher.beam(cmd);
            }
            WorkerReport::Missed { key, slots } => {
                self.stats.entry(key).or_default().misses += slots;
                self.misses_total += slots;
            }
            WorkerReport::Skipped { key, reason } => {
                tracing::debug!(%key, %reason, "block skipped");
                self.stats.entry(key).or_default().skipped += 1;
            }
            WorkerReport::FrontEndUnavailable { key, reason } => {
                tracing::error!(%key, %reason, "no front end for vehicle");
            }
        }
    }

    /// The status period: reconcile with the link's table, publish a status line.
    pub(super) fn on_status_tick(&mut self, snap: &LinkSnapshot) {
        // Vehicles the link forgot whose eviction event never arrived
        // (dropped from a full event channel): free their state too.
        let known: HashSet<(u8, u8)> = snap.vehicles.iter().map(|v| (v.sysid, v.compid)).collect();
        let gone: Vec<VehicleKey> = self
            .stats
            .iter()
            .filter(|(k, st)| !known.contains(&(k.sysid, k.compid)) && st.touched.elapsed() > RECONCILE_AFTER)
            .map(|(k, _)| *k)
            .collect();
        for key in gone {
            self.forget(key);
            // Best effort: a full or stopped worker queue is counted/handled at the next event.
            let _ = self.dispatch(WorkerMsg::Evicted(key));
        }
        let now = self.epoch.elapsed();
        let totals = Totals::from_link(&snap.counters, self.blocks_total, self.beams_total);
        let errors = self.publisher.errors();
        let line = self.status.build(now, unix_time_us(), now, &snap.counters, &snap.vehicles, totals, self.misses_total, errors);
        self.publisher.status(line);
    }

    /// Stop the workers and wait for them (no more reports after this).
    pub(super) fn stop_workers(&mut self) -> (u64, u64) {
        self.workers.stop();
        (self.workers.events_dropped(), self.workers.reports_dropped())
    }

    /// The run's summary, given the link's final snapshot and the dropped
    /// (events, reports) counts of the stopped workers.
    pub(super) fn summary(mut self, snap: &LinkSnapshot, dropped: (u64, u64)) -> Summary {
        // Vehicles the link has already forgotten (their eviction events may
        // still have been in flight) are finished ones: they go through the same
        // bounded list, so the summary stays ≤ max_vehicles + MAX_FINISHED_SUMMARIES.
        let live: HashSet<(u8, u8)> = snap.vehicles.iter().map(|v| (v.sysid, v.compid)).collect();
        let stats = std::mem::take(&mut self.stats);
        let (current, gone): (Vec<_>, Vec<_>) = stats.into_iter().partition(|(k, _)| live.contains(&(k.sysid, k.compid)));
        for (k, st) in gone {
            self.finished.push(st.summary(k, &self.scheme));
        }
        let mut vehicles: Vec<_> = std::mem::take(&mut self.finished.list).into_iter().collect();
        vehicles.extend(current.into_iter().map(|(k, st)| st.summary(k, &self.scheme)));
        Summary {
            uptime_s: self.epoch.elapsed().as_secs_f64(),
            vehicles,
            vehicles_summary_dropped: self.finished.dropped,
            deadline_misses: self.misses_total,
            frames_in: snap.counters.frames,
            frames_rejected: snap.counters.rejected_total(),
            tlog_frames: snap.tlog_frames,
            tlog_errors: snap.tlog_errors,
            lines_published: self.publisher.lines(),
            worker_events_dropped: dropped.0,
            worker_reports_dropped: dropped.1,
        }
    }
}
