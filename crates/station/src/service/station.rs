//! The station: the service's state between events, with one handler per event source (link events, worker reports, the status tick) and the summary at the end.
use super::beam_command::beam_command;
use super::options::ServiceOptions;
use super::router::Router;
use super::stats::{Finished, Health, Summary, VehicleStats};
use super::worker::{RefusedFor, WorkerMsg, WorkerPool, WorkerReport, WorkerStopped};
use crate::link::task::LinkSnapshot;
use crate::link::{LinkEvent, TelemetryData, ToTracker};
use crate::frontend::slot::FrontEndCounts;
use crate::publish::{FrontendStatus, Publisher, StatusBuilder, Totals};
use crate::clock::unix_time_us;
use std::collections::{BTreeMap, HashMap, HashSet};
use std::time::{Duration, Instant};
use uavbeam_core::geodesy::LocalFrame;
use uavbeam_core::tracker::TrackerEvent;
use uavbeam_core::vehicle::VehicleKey;

/// A vehicle missing from the link's table and silent for this long is
/// treated as evicted even if its eviction event was lost.
const RECONCILE_AFTER: Duration = Duration::from_secs(2);

/// A vehicle refused by admission control is offered to the workers again
/// this often (capacity frees when a vehicle is evicted or blocks get cheaper);
/// its telemetry in between is dropped here, before any conversion.
const RETRY_REFUSED: Duration = Duration::from_secs(1);

/// The same operator warning (per vehicle, or service-wide) at most this often.
const WARN_EVERY: Duration = Duration::from_secs(10);

/// Deadline misses over a status period above this share of its blocks are logged.
const MISS_WARN_SHARE: f64 = 0.01;

/// Everything the service knows between events.
pub(super) struct Station {
    site: LocalFrame,
    epoch: Instant,
    epoch_unix_us: u64,
    /// The configured scheme (named in summaries of vehicles without a block).
    scheme: String,
    /// Every vehicle's clock (LinkEvent → TrackerEvent).
    to_tracker: ToTracker,
    stats: BTreeMap<VehicleKey, VehicleStats>,
    finished: Finished,
    router: Router,
    workers: WorkerPool,
    publisher: Publisher,
    status: StatusBuilder,
    blocks_total: u64,
    pilots_total: u64,
    misses_total: u64,
    pilot_period: Duration,
    /// Vehicles refused by admission control, and when (for the retry).
    refused: HashMap<VehicleKey, Instant>,
    /// Every vehicle refused at least once (bounded by the 65 536 keys).
    refused_ever: HashSet<VehicleKey>,
    telemetry_dropped_refused: u64,
    refusal_warned: Option<Instant>,
    vehicles_shed: u64,
    shed_warned: Option<Instant>,
    /// (blocks, misses) totals at the last status line.
    at_last_status: (u64, u64),
    miss_warned: Option<Instant>,
    /// With a bus: who serves what (`None`: a single site, every block served).
    sites: Option<super::sites::Sites>,
    /// The array's geometry, in every status line.
    array: crate::publish::ArrayLine,
    /// Block detail: the least interval per vehicle (None = off) and when each last had one.
    block_detail_every: Option<Duration>,
    block_detail_last: HashMap<VehicleKey, Instant>,
    /// With `[metrics] listen`: where each status tick's snapshot goes.
    pub(super) metrics: Option<crate::metrics::Shared>,
    /// The array's frame schedule (shared with the workers), and the
    /// vehicles it refused for want of air time (distinct).
    frames: super::frames::SharedFrames,
    refused_air: HashSet<VehicleKey>,
}

/// Whether a warning last logged at `at` may be logged again.
fn due(at: Option<Instant>) -> bool {
    at.is_none_or(|t| t.elapsed() >= WARN_EVERY)
}

impl Station {
    pub(super) fn new(
        opts: &ServiceOptions,
        site: LocalFrame,
        (epoch, epoch_unix_us): (Instant, u64),
        workers: WorkerPool,
        publisher: Publisher,
        sites: Option<super::sites::Sites>,
        frames: super::frames::SharedFrames,
    ) -> Self {
        Station {
            site,
            epoch,
            epoch_unix_us,
            scheme: opts.scheme.clone(),
            array: crate::publish::ArrayLine {
                nx: opts.tracker.upa.nx,
                ny: opts.tracker.upa.ny,
                yaw_deg: opts.tracker.mount.yaw_deg,
                tilt_deg: opts.tracker.mount.tilt_deg,
                fov_deg: opts.tracker.fov.max_off_boresight_deg,
            },
            block_detail_every: (opts.block_detail_hz > 0.0).then(|| Duration::from_secs_f64(1.0 / opts.block_detail_hz)),
            block_detail_last: HashMap::new(),
            to_tracker: ToTracker::default(),
            stats: BTreeMap::new(),
            finished: Finished::default(),
            router: Router::new(workers.len()),
            workers,
            publisher,
            status: StatusBuilder::new(&opts.tracker.airtime),
            blocks_total: 0,
            pilots_total: 0,
            misses_total: 0,
            pilot_period: opts.pilot_period,
            refused: HashMap::new(),
            refused_ever: HashSet::new(),
            telemetry_dropped_refused: 0,
            refusal_warned: None,
            vehicles_shed: 0,
            shed_warned: None,
            at_last_status: (0, 0),
            miss_warned: None,
            sites,
            metrics: None,
            frames,
            refused_air: HashSet::new(),
        }
    }

    /// A link event: telemetry is re-timed onto the service clock and
    /// converted to the site frame ([`ToTracker`], the replay's path too),
    /// then handed to the vehicle's worker.
    pub(super) fn on_link_event(&mut self, ev: LinkEvent) -> Result<(), WorkerStopped> {
        let rx = self.epoch.elapsed().as_secs_f64();
        match &ev {
            LinkEvent::Telemetry { vehicle, data, .. } => {
                if !self.admit_telemetry(*vehicle, data)? {
                    return Ok(());
                }
            }
            LinkEvent::VehicleNew { vehicle, addr } => {
                tracing::info!(%vehicle, %addr, "new vehicle");
                return Ok(());
            }
            LinkEvent::VehicleRebooted { vehicle } => tracing::warn!(%vehicle, "vehicle rebooted: new time base, track kept"),
            LinkEvent::LinkLost { vehicle, silent_for } => {
                tracing::warn!(%vehicle, silent_ms = silent_for.as_millis() as u64, "telemetry link lost: track coasting, search widened");
            }
            LinkEvent::LinkRestored { vehicle, silent_for } => {
                tracing::info!(%vehicle, silent_ms = silent_for.as_millis() as u64, "telemetry link restored");
            }
            LinkEvent::VehicleEvicted { vehicle } => {
                self.refused.remove(vehicle);
                self.forget(*vehicle);
                return self.dispatch(WorkerMsg::Evicted(*vehicle));
            }
            LinkEvent::Rejected { vehicle: Some(v), .. } => {
                let st = self.stats.entry(*v).or_default();
                st.rejected += 1;
                st.touched = Instant::now();
                return Ok(());
            }
            _ => return Ok(()),
        }
        let Some((vehicle, heard)) = self.to_tracker.on_event(&ev, rx) else { return Ok(()) };
        match heard.to_tracker(&self.site) {
            Some(event) => self.dispatch(WorkerMsg::Event(vehicle, event)),
            None => {
                // A position the site frame refuses.
                self.stats.entry(vehicle).or_default().rejected += 1;
                Ok(())
            }
        }
    }

    /// Telemetry of `vehicle` before it goes to the tracker: dropped
    /// (`false`) while the vehicle waits after a refusal; otherwise counted,
    /// shared with the bus, and a new vehicle warm-started from the owner's
    /// estimate when another site has one.
    fn admit_telemetry(&mut self, vehicle: VehicleKey, data: &TelemetryData) -> Result<bool, WorkerStopped> {
        if let Some(at) = self.refused.get(&vehicle) {
            if at.elapsed() < RETRY_REFUSED {
                self.telemetry_dropped_refused += 1;
                return Ok(false);
            }
            // Time to offer it again: this message goes to a worker.
            self.refused.remove(&vehicle);
        }
        let new = !self.stats.contains_key(&vehicle);
        let mut warm = None;
        if let Some(sites) = self.sites.as_mut() {
            if let TelemetryData::Position(p) = data {
                sites.on_position(vehicle, p);
            }
            // New here: start from the owner's estimate, if it has one.
            if new {
                warm = sites.warm_fix(&self.site, vehicle, unix_time_us(), self.epoch_unix_us);
            }
        }
        if let Some(fix) = warm {
            tracing::info!(%vehicle, "warm start from the owner's track record");
            self.dispatch(WorkerMsg::Event(vehicle, TrackerEvent::Fix(fix)))?;
        }
        let st = self.stats.entry(vehicle).or_default();
        st.msgs_in += 1;
        st.touched = Instant::now();
        Ok(true)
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
        self.to_tracker.forget(key);
        if let Some(s) = self.sites.as_mut() {
            s.forget(key);
        }
        if let Some(st) = self.stats.remove(&key) {
            self.finished.push(st.summary(key, &self.scheme));
        }
    }

    /// A worker's report: statistics, and a beam command for every block.
    pub(super) fn on_report(&mut self, rep: WorkerReport) {
        match rep {
            WorkerReport::Block { key, report, compute, missed, fe, air } => {
                self.blocks_total += 1;
                self.pilots_total += report.pilots as u64;
                let s = self.stats.entry(key).or_default();
                s.count_frontend(&fe.counts, fe.last_error);
                s.record(&report, compute, missed);
                s.record_air(&air);
                if s.mismatch_news() {
                    if let Some(c) = &s.calibration {
                        tracing::warn!(
                            vehicle = %key,
                            nis = (c.nis * 100.0).round() / 100.0,
                            gps_sigma_m = (c.gps_sigma_m * 100.0).round() / 100.0,
                            offset_enu_m = ?c.offset_enu_m.map(|x| (x * 100.0).round() / 100.0),
                            latency_ms = c.latency_ms.round(),
                            mount_deg = ?c.mount_deg.map(|x| (x * 100.0).round() / 100.0),
                            "model-mismatch: the pilots disagree with the declared sensor model ([tracker] gps_sigma_m, the site, the mount); the tracker now trusts its pilots and its own estimates (status line `calibration`)"
                        );
                    }
                }
                self.misses_total += u64::from(missed);
                let mut cmd = beam_command(&self.site, key, &report, self.epoch_unix_us, Some(compute));
                cmd.share = air.allocation.map(|a| a.share);
                cmd.throughput = air.allocation.map(|a| a.throughput);
                let t_us = cmd.t_us;
                // With a bus only the site serving the vehicle publishes (the
                // others keep tracking it, warm for a handover).
                let serves = self.sites.as_mut().is_none_or(|s| s.on_block(key, &report, &mut cmd));
                if serves {
                    self.publisher.beam(cmd);
                }
                // A block without pilots (carried, outside the FOV) has no detail to show.
                if let Some(every) = self.block_detail_every.filter(|_| serves && !report.measured.is_empty()) {
                    let now = Instant::now();
                    if self.block_detail_last.get(&key).is_none_or(|t| now.duration_since(*t) >= every) {
                        self.block_detail_last.insert(key, now);
                        self.publisher.block(crate::service::beam_command::block_detail(key, &report, t_us));
                    }
                }
            }
            WorkerReport::Missed { key, slots } => {
                self.stats.entry(key).or_default().misses += slots;
                self.misses_total += slots;
            }
            WorkerReport::Skipped { key, reason, fe } => {
                tracing::debug!(%key, %reason, "block skipped");
                let s = self.stats.entry(key).or_default();
                s.skipped += 1;
                s.count_frontend(&fe.counts, fe.last_error.or(Some(reason)));
            }
            WorkerReport::FrontEndUnavailable { key, reason } => {
                tracing::error!(%key, %reason, "no front end for vehicle");
            }
            WorkerReport::Refused { key, worker, vehicles, load, why } => self.on_refused(key, worker, vehicles, load, why),
        }
    }

    /// Admission control refused `key`: it keeps no worker, no statistics and
    /// no clock, and its telemetry is dropped until the next retry.
    fn on_refused(&mut self, key: VehicleKey, worker: usize, vehicles: usize, load: f64, why: RefusedFor) {
        self.router.release(key);
        if self.stats.get(&key).is_some_and(|s| s.block.blocks() == 0) {
            self.stats.remove(&key);
            self.to_tracker.forget(key);
        }
        self.refused.insert(key, Instant::now());
        let first = self.refused_ever.insert(key);
        if why == RefusedFor::Shed {
            self.vehicles_shed += 1;
            if due(self.shed_warned) {
                self.shed_warned = Some(Instant::now());
                tracing::warn!(vehicle = %key, worker, worker_vehicles = vehicles, shed = self.vehicles_shed,
                    "load shedding: the worker kept missing deadlines, its newest vehicle is no longer tracked (offered again every second)");
            }
        } else if why == RefusedFor::AirTime {
            if self.refused_air.insert(key) && due(self.refusal_warned) {
                self.refusal_warned = Some(Instant::now());
                let p = self.frames.params;
                tracing::warn!(
                    vehicle = %key,
                    tracked = self.frames.status().tracked,
                    rf_chains = p.rf_chains,
                    min_share = p.min_share,
                    refused = self.refused_air.len(),
                    "frame schedule: vehicle refused, the array has no room for its minimum data share (at most rf_chains / min_share vehicles; retried every second; count in the status line's air.vehicles_refused)"
                );
            }
        } else if first && due(self.refusal_warned) {
            self.refusal_warned = Some(Instant::now());
            tracing::warn!(
                vehicle = %key,
                worker,
                worker_vehicles = vehicles,
                load_pct = (100.0 * load).round(),
                refused = self.refused_ever.len(),
                "admission control: vehicle refused, tracking it would overrun the pilot period of the vehicles already tracked (retried every second; count in the status line's vehicles_refused)"
            );
        }
    }

    /// Per vehicle, the period's front-end health (logged when not ok, and
    /// on recovery) and block time against T_p; overall, the worst health
    /// and the summed counts. Resets the period.
    fn frontend_period(&mut self) -> (FrontendStatus, HashMap<VehicleKey, Health>) {
        let tp_us = self.pilot_period.as_secs_f64() * 1e6;
        let mut total = FrontEndCounts::default();
        let mut worst = Health::Ok;
        let mut per = HashMap::new();
        for (key, st) in self.stats.iter_mut() {
            let p = std::mem::take(&mut st.period);
            let health = Health::of(&p.fe);
            total.add(&p.fe);
            worst = worst.max(health);
            let c = &p.fe;
            if health != Health::Ok && (health != st.fe_health || due(st.fe_warned)) {
                st.fe_warned = Some(Instant::now());
                tracing::warn!(
                    vehicle = %key,
                    state = health.as_str(),
                    answered = c.ok,
                    timeouts = c.timeouts,
                    malformed = c.malformed,
                    refused = c.refused,
                    io = c.io,
                    last_error = p.last_error.as_deref().unwrap_or(""),
                    "front end trouble: requests failing, beams rest on the prediction or stop"
                );
            } else if health == Health::Ok && st.fe_health != Health::Ok {
                tracing::info!(vehicle = %key, answered = c.ok, "front end ok again");
            }
            st.fe_health = health;
            if !p.compute_us.is_empty() {
                let mut v = p.compute_us;
                v.sort_unstable_by(f64::total_cmp);
                let median = v[v.len() / 2];
                if median > tp_us && !st.slow_warned {
                    st.slow_warned = true;
                    tracing::warn!(vehicle = %key, median_us = median.round(), pilot_period_us = tp_us.round(), scheme = %st.scheme,
                        "median block time above the pilot period T_p: every block misses; lengthen T_p or use a cheaper scheme");
                } else if median <= tp_us {
                    st.slow_warned = false;
                }
            }
            per.insert(*key, health);
        }
        let status = FrontendStatus { state: worst.as_str().to_string(), counts: total };
        (status, per)
    }

    /// Deadline misses over the period above [`MISS_WARN_SHARE`] of its blocks: logged (rate-limited).
    fn warn_misses(&mut self) {
        let (b0, m0) = self.at_last_status;
        let (blocks, misses) = (self.blocks_total - b0, self.misses_total - m0);
        self.at_last_status = (self.blocks_total, self.misses_total);
        if misses > 0 && misses as f64 > MISS_WARN_SHARE * (blocks + misses) as f64 && due(self.miss_warned) {
            self.miss_warned = Some(Instant::now());
            tracing::warn!(
                misses,
                blocks,
                share_pct = (1000.0 * misses as f64 / (blocks + misses) as f64).round() / 10.0,
                vehicles = self.stats.len(),
                "deadline misses over the last status period: blocks finish after their slot (overload, or a slow front end)"
            );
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
        let totals = Totals::from_link(&snap.counters, self.blocks_total, self.pilots_total);
        let errors = self.publisher.errors();
        // The workers' count: a miss whose report was dropped still counts.
        self.misses_total = self.misses_total.max(self.workers.misses());
        let mut line = self.status.build(now, unix_time_us(), now, &snap.counters, &snap.vehicles, totals, self.misses_total, errors);
        // The period's block figures, read before the period resets.
        let figures = self.metrics.is_some().then(|| self.stats.iter().map(|(k, s)| (*k, s.figures())).collect());
        let (frontend, per) = self.frontend_period();
        for v in line.vehicles.iter_mut() {
            let key = VehicleKey { sysid: v.sysid, compid: v.compid };
            v.frontend = per.get(&key).map(|h| h.as_str().to_string());
            v.calibration = self.stats.get(&key).and_then(|s| s.calibration.clone());
            if v.calibration.as_ref().is_some_and(|c| c.model_mismatch) {
                v.flags.push("model-mismatch".to_string());
            }
            if let Some(a) = self.stats.get(&key).and_then(|s| s.air) {
                v.share = Some(a.share);
                v.throughput = Some(a.throughput);
            }
        }
        line.frontend = frontend;
        line.links = self.status.links(&snap.links);
        line.vehicles_refused = self.refused_ever.len() as u64 + snap.counters.vehicles_refused;
        line.vehicles_waiting = self.refused.len() as u64;
        if let Some(s) = &self.sites {
            line.bus = Some(s.status(&mut line.vehicles, unix_time_us()));
        }
        line.array = Some(self.array);
        let air = self.frames.status();
        let [pilots, data, idle] = air.split.fractions();
        line.air = Some(crate::publish::AirLine {
            rf_chains: self.frames.params.rf_chains,
            symbols: self.frames.symbols,
            pilots,
            data,
            idle,
            frames: air.frames,
            vehicles: air.tracked,
            vehicles_refused: self.refused_air.len() as u64,
        });
        self.warn_misses();
        if let (Some(m), Some(figures)) = (&self.metrics, figures) {
            m.update(&line, totals, figures);
        }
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
            deadline_misses: self.misses_total.max(self.workers.misses()),
            frames_in: snap.counters.frames,
            frames_rejected: snap.counters.rejected_total(),
            tlog_frames: snap.tlog_frames,
            tlog_errors: snap.tlog_errors,
            lines_published: self.publisher.lines(),
            worker_events_dropped: dropped.0,
            worker_reports_dropped: dropped.1,
            vehicles_refused: self.refused_ever.len() as u64,
            vehicles_refused_table: snap.counters.vehicles_refused,
            telemetry_dropped_refused: self.telemetry_dropped_refused,
            vehicles_shed: self.vehicles_shed,
            vehicles_refused_air: self.refused_air.len() as u64,
        }
    }
}
