//! Tracker workers: OS threads that own a share of the vehicles and run a pilot block for each every T_p on a monotonic clock.
//!
//! Threads, not tasks: a block is CPU-bound (the GP fit) and its front-end
//! calls block on a short timeout, so it must not stall the tokio runtime.
//! Each vehicle lives on one worker (chosen by its key), so its tracker needs
//! no locking; workers receive the core's typed [`TrackerEvent`]s and send
//! reports back. Both queues are bounded: a full one drops (and counts)
//! rather than grow without limit or stall a block; a worker stops when its
//! queue's sender — the shutdown path of [`WorkerPool::stop`] — is dropped.
use super::options::ServiceOptions;
pub use super::options::Admission;
use crate::frontend::slot::{FrontEndCounts, SlotFrontEnd};
use anyhow::Context;
use std::collections::{BTreeMap, HashMap};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError, SyncSender, TrySendError};
use std::sync::Arc;
use tokio::sync::mpsc::error::TrySendError as ReportSendError;
use super::frames::SharedFrames;
use uavbeam_core::frontend::FrontEnd;
use uavbeam_core::schedule::{Allocation, AllowanceFrontEnd, Served};
use uavbeam_core::tracker::{BlockReport, Tracker, TrackerError, TrackerEvent, TrackerParams};
use uavbeam_core::vehicle::VehicleKey;
use std::time::{Duration, Instant};

/// Builds a vehicle's front end when the vehicle first appears.
pub type FrontEndFactory = Arc<dyn Fn(VehicleKey) -> anyhow::Result<Box<dyn FrontEnd + Send>> + Send + Sync>;

/// Events for a worker.
#[derive(Debug, Clone, Copy)]
pub enum WorkerMsg {
    /// An event for the vehicle's tracker.
    Event(VehicleKey, TrackerEvent),
    /// The link forgot the vehicle: drop its tracker.
    Evicted(VehicleKey),
}

impl WorkerMsg {
    pub fn key(&self) -> VehicleKey {
        match self {
            WorkerMsg::Event(k, _) | WorkerMsg::Evicted(k) => *k,
        }
    }
}

/// Events a worker's queue holds before further ones are dropped (counted):
/// ~2 s of one vehicle's telemetry at 70 msgs/s for each of 8 vehicles.
pub const WORKER_QUEUE: usize = 1024;
/// Reports the station's queue holds before workers drop (and count) them.
pub const REPORT_QUEUE: usize = 4096;

/// Where workers send their reports: the bounded queue to the station and
/// the count of reports dropped because it was full.
#[derive(Clone)]
pub struct ReportSink {
    tx: tokio::sync::mpsc::Sender<WorkerReport>,
    dropped: Arc<AtomicU64>,
    /// Deadline misses (late blocks and lost slots), counted here too: a
    /// dropped report must not hide a miss.
    misses: Arc<AtomicU64>,
}

impl ReportSink {
    pub fn new(tx: tokio::sync::mpsc::Sender<WorkerReport>) -> Self {
        ReportSink { tx, dropped: Arc::new(AtomicU64::new(0)), misses: Arc::new(AtomicU64::new(0)) }
    }

    /// Queue a report; `false` when the station is gone (the worker stops).
    fn send(&self, r: WorkerReport) -> bool {
        match self.tx.try_send(r) {
            Ok(()) => true,
            Err(ReportSendError::Full(_)) => {
                self.dropped.fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(ReportSendError::Closed(_)) => false,
        }
    }

    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    pub fn misses(&self) -> u64 {
        self.misses.load(Ordering::Relaxed)
    }

    fn missed(&self, n: u64) {
        self.misses.fetch_add(n, Ordering::Relaxed);
    }
}

/// The tracker worker threads and their queues.
pub struct WorkerPool {
    workers: Vec<(SyncSender<WorkerMsg>, std::thread::JoinHandle<()>)>,
    reports: ReportSink,
    events_dropped: u64,
}

/// A worker thread has ended (it panicked, or its front-end factory failed fatally).
#[derive(Debug, thiserror::Error)]
#[error("tracker worker {0} stopped")]
pub struct WorkerStopped(pub usize);

impl WorkerPool {
    /// Start `opts.workers` threads, each reporting to `reports`.
    pub fn start(opts: &ServiceOptions, epoch: Instant, factory: FrontEndFactory, reports: ReportSink, frames: SharedFrames) -> anyhow::Result<Self> {
        let n = opts.workers.max(1);
        let mut workers = Vec::with_capacity(n);
        for i in 0..n {
            let (tx, rx) = std::sync::mpsc::sync_channel(WORKER_QUEUE);
            let cfg = WorkerConfig {
                tracker: opts.tracker.clone(),
                scheme: opts.scheme.clone(),
                pilot_period: opts.pilot_period,
                epoch,
                factory: factory.clone(),
                admission: opts.admission,
                frames: frames.clone(),
            };
            let out = reports.clone();
            let join = std::thread::Builder::new()
                .name(format!("tracker-{i}"))
                .spawn(move || run(cfg, i, rx, out))
                .context("cannot start a tracker worker thread")?;
            workers.push((tx, join));
        }
        Ok(WorkerPool { workers, reports, events_dropped: 0 })
    }

    pub fn len(&self) -> usize {
        self.workers.len()
    }

    pub fn is_empty(&self) -> bool {
        self.workers.is_empty()
    }

    /// Queue `msg` for worker `w`; a full queue drops it (counted).
    pub fn send(&mut self, w: usize, msg: WorkerMsg) -> Result<(), WorkerStopped> {
        match self.workers[w].0.try_send(msg) {
            Ok(()) => Ok(()),
            Err(TrySendError::Full(m)) => {
                self.events_dropped += 1;
                // Rate-limited: the 1st, 2nd, 4th, 8th, … drop.
                if self.events_dropped.is_power_of_two() {
                    tracing::warn!(vehicle = %m.key(), worker = w, dropped = self.events_dropped, "tracker worker queue full: events dropped");
                }
                Ok(())
            }
            Err(TrySendError::Disconnected(_)) => Err(WorkerStopped(w)),
        }
    }

    /// Events dropped at full worker queues so far.
    pub fn events_dropped(&self) -> u64 {
        self.events_dropped
    }

    /// Reports dropped at the full station queue so far.
    pub fn reports_dropped(&self) -> u64 {
        self.reports.dropped()
    }

    /// Deadline misses so far, as the workers counted them.
    pub fn misses(&self) -> u64 {
        self.reports.misses()
    }

    /// Stop every worker (their queues close; each finishes its current
    /// block and returns) and wait for them.
    pub fn stop(&mut self) {
        for (tx, join) in self.workers.drain(..) {
            drop(tx);
            let _ = join.join();
        }
    }
}

/// What a worker reports.
#[derive(Debug)]
pub enum WorkerReport {
    Block { key: VehicleKey, report: Box<BlockReport>, compute: Duration, missed: bool, fe: FrontEndReport, air: AirReport },
    /// Slots that passed without a block (the worker was behind).
    Missed { key: VehicleKey, slots: u64 },
    /// The block could not run (front end failed): skipped and counted.
    Skipped { key: VehicleKey, reason: String, fe: FrontEndReport },
    /// The vehicle's front end could not be created.
    FrontEndUnavailable { key: VehicleKey, reason: String },
    /// Admission control refused the vehicle: nothing was created for it and
    /// its events are dropped; `load` is the worker's utilisation of T_p
    /// (its vehicles' recent block times) that admitting it would exceed.
    /// `why`: which limit refused it.
    Refused { key: VehicleKey, worker: usize, vehicles: usize, load: f64, why: RefusedFor },
}

/// Why admission refused a vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RefusedFor {
    /// Its worker's load (the compute admission).
    Load,
    /// It was tracked, and dropped because its worker kept missing deadlines.
    Shed,
    /// The array had no room for its minimum data share (the frame schedule).
    AirTime,
}

/// A block's place in the frame schedule.
#[derive(Debug, Clone, Copy, Default)]
pub struct AirReport {
    /// Its share of the last closed frame (None before its first).
    pub allocation: Option<Allocation<VehicleKey>>,
    /// Rounds not sent because they would pass the block's pilot allowance.
    pub rounds_refused: usize,
}

/// What a block's front end did (for the status line's front-end health).
#[derive(Debug, Clone, Default)]
pub struct FrontEndReport {
    pub counts: FrontEndCounts,
    /// The latest failed request's error, if any.
    pub last_error: Option<String>,
}

pub struct WorkerConfig {
    pub tracker: TrackerParams,
    pub scheme: String,
    pub pilot_period: Duration,
    pub epoch: Instant,
    pub factory: FrontEndFactory,
    pub admission: Admission,
    /// The array's frame schedule, shared by every worker.
    pub frames: SharedFrames,
}

struct Slot {
    tracker: Tracker,
    fe: SlotFrontEnd,
    /// Start of the next block's slot; `None` until the first fix.
    next: Option<Instant>,
    /// Recent block time (µs, front end included): an exponential average.
    cost_us: Option<f64>,
    /// Admission rank on this worker.
    admitted: u64,
}

/// Weight of the newest block in a vehicle's average block time (≈ the last 20 blocks).
const COST_WEIGHT: f64 = 0.1;

/// A refused vehicle's events are dropped without a new admission check for this long.
const REFUSED_HOLD: Duration = Duration::from_secs(1);

/// The worker's state besides its vehicles.
struct WorkerState {
    /// Index of this worker (for reports).
    index: usize,
    /// Earliest first block of the next newly tracked vehicle (see first_slot).
    admit_after: Instant,
    /// Vehicles refused recently, and when.
    refused: HashMap<VehicleKey, Instant>,
    /// The latest deadline miss on this worker.
    last_miss: Option<Instant>,
    /// Admissions so far (a slot's `admitted` is its rank: the newest is shed first).
    admissions: u64,
    /// The current shedding window: its start, blocks and misses.
    window: (Instant, u64, u64),
}

/// A worker whose misses over this window exceed [`SHED_SHARE`] of its
/// blocks drops its newest vehicle (refused, offered again later): the
/// machine got slower than when the vehicles were admitted (other work,
/// a slower front end), and the vehicles tracked longest keep their deadlines.
const SHED_WINDOW: Duration = Duration::from_secs(1);
const SHED_SHARE: f64 = 0.01;

/// The worker loop; returns when the sender side is dropped.
fn run(cfg: WorkerConfig, index: usize, rx: Receiver<WorkerMsg>, out: ReportSink) {
    raise_priority();
    let mut slots: BTreeMap<VehicleKey, Slot> = BTreeMap::new();
    let mut ws = WorkerState { index, admit_after: cfg.epoch, refused: HashMap::new(), last_miss: None, admissions: 0, window: (cfg.epoch, 0, 0) };
    let tp = cfg.pilot_period;
    let secs = |i: Instant| i.saturating_duration_since(cfg.epoch).as_secs_f64();
    loop {
        let now = Instant::now();
        let next_due = slots.values().filter_map(|s| s.next).min();
        let wait = next_due.map_or(Duration::from_millis(50), |d| d.saturating_duration_since(now));
        if !wait.is_zero() {
            match rx.recv_timeout(wait) {
                Ok(msg) => {
                    handle(&cfg, &mut slots, &mut ws, msg, &out);
                    // Drain whatever else is queued before looking at deadlines.
                    while let Ok(msg) = rx.try_recv() {
                        handle(&cfg, &mut slots, &mut ws, msg, &out);
                    }
                    continue;
                }
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => return,
            }
        }
        let now = Instant::now();
        let mut missed_any = false;
        let (mut ran, mut missed) = (0u64, 0u64);
        for (key, slot) in slots.iter_mut() {
            let Some(start) = slot.next else { continue };
            if start > now {
                continue;
            }
            // Fell a whole period (or more) behind: those slots are lost.
            let behind = now.duration_since(start);
            let lost = (behind.as_nanos() / tp.as_nanos().max(1)) as u64;
            let start = if lost > 0 {
                out.missed(lost);
                if !out.send(WorkerReport::Missed { key: *key, slots: lost }) {
                    return;
                }
                start + tp * lost as u32
            } else {
                start
            };
            // Rounds that cannot finish by the slot's end are not sent.
            if cfg.admission.slot_bound {
                slot.fe.arm(start + tp);
            }
            let t0 = Instant::now();
            let allowance = cfg.frames.allowance(*key, start);
            let mut held = AllowanceFrontEnd::new(&mut slot.fe, allowance);
            let result = slot.tracker.run_block(secs(t0), &mut held);
            let rounds_refused = held.refused_rounds;
            let finish = Instant::now();
            let fe = FrontEndReport { counts: slot.fe.take_counts(), last_error: slot.fe.last_error.take().map(|e| e.to_string()) };
            if finish > start + tp {
                out.missed(1);
            }
            ran += 1;
            if finish > start + tp || lost > 0 {
                missed_any = true;
                missed += 1;
                tracing::debug!(
                    vehicle = %key,
                    lost,
                    start_delay_us = (t0 - start).as_micros() as u64,
                    compute_us = (finish - t0).as_micros() as u64,
                    "deadline miss"
                );
            }
            slot.next = Some(start + tp);
            // A block cut short (rounds out of time: the worker or the front
            // end was late) says nothing of what the vehicle needs; counting
            // it would admit more exactly when there is less room. Nor does
            // a block that failed (no truth yet, a front-end error: µs): a
            // fleet powering up had every vehicle admitted on those.
            if fe.counts.out_of_time == 0 && result.is_ok() {
                let took = (finish - t0).as_secs_f64() * 1e6;
                slot.cost_us = Some(slot.cost_us.map_or(took, |c| c + COST_WEIGHT * (took - c)));
            }
            let Some(report) = block_report(&cfg, *key, start, result, (t0, finish, tp), fe, rounds_refused) else { continue };
            if !out.send(report) {
                return;
            }
        }
        if missed_any {
            ws.last_miss = Some(Instant::now());
        }
        if !shed_if_missing(&cfg, &mut slots, &mut ws, ran, missed, &out) {
            return;
        }
    }
}

/// A block's outcome as the worker reports it (its share of the frame
/// schedule with it); `None` for a vehicle with no fix yet (nothing to say).
fn block_report(
    cfg: &WorkerConfig,
    key: VehicleKey,
    start: Instant,
    result: Result<BlockReport, TrackerError>,
    (t0, finish, tp): (Instant, Instant, Duration),
    fe: FrontEndReport,
    rounds_refused: usize,
) -> Option<WorkerReport> {
    match result {
        Ok(r) => {
            let allocation = cfg.frames.served(start, Served { key, pilots: r.pilots, se: r.se_pred, uv: r.uv });
            Some(WorkerReport::Block { key, report: Box::new(r), compute: finish - t0, missed: finish > start + tp, fe, air: AirReport { allocation, rounds_refused } })
        }
        Err(TrackerError::NoFix) => None,
        Err(e) => Some(WorkerReport::Skipped { key, reason: e.to_string(), fe }),
    }
}

/// Count a pass's blocks and misses into the shedding window; at its end,
/// shed the newest vehicle if the worker missed too often. `false` when the
/// station is gone.
fn shed_if_missing(cfg: &WorkerConfig, slots: &mut BTreeMap<VehicleKey, Slot>, ws: &mut WorkerState, ran: u64, missed: u64, out: &ReportSink) -> bool {
    ws.window.1 += ran;
    ws.window.2 += missed;
    let now = Instant::now();
    if now.duration_since(ws.window.0) < SHED_WINDOW {
        return true;
    }
    let (_, blocks, misses) = std::mem::replace(&mut ws.window, (now, 0, 0));
    if !cfg.admission.utilisation.is_finite() || slots.len() < 2 || (misses as f64) <= SHED_SHARE * blocks.max(1) as f64 {
        return true;
    }
    let Some(newest) = slots.iter().max_by_key(|(_, s)| s.admitted).map(|(k, _)| *k) else { return true };
    slots.remove(&newest);
    cfg.frames.forget(newest);
    ws.refused.insert(newest, now);
    let load = load_with_one_more(cfg, slots);
    out.send(WorkerReport::Refused { key: newest, worker: ws.index, vehicles: slots.len(), load, why: RefusedFor::Shed })
}

/// Spacing of first blocks of vehicles that appear together: a first block
/// fits its GP from cold (measured 0.4–1 ms, against ~0.15 ms warm), so a
/// dozen of them at once would overrun T_p for everyone on the worker.
const ADMISSION_SPACING: Duration = Duration::from_millis(1);

/// The worker's utilisation of T_p with its vehicles and one more: the sum
/// of their recent block times (unmeasured ones at the mean of the measured,
/// or the prior when none is), over T_p.
fn load_with_one_more(cfg: &WorkerConfig, slots: &BTreeMap<VehicleKey, Slot>) -> f64 {
    let measured: Vec<f64> = slots.values().filter_map(|s| s.cost_us).collect();
    let prior = cfg.admission.prior_block.as_secs_f64() * 1e6;
    let each = if measured.is_empty() { prior } else { measured.iter().sum::<f64>() / measured.len() as f64 };
    let unmeasured = slots.len() - measured.len();
    let overhead = cfg.admission.per_vehicle.as_secs_f64() * 1e6 * (slots.len() + 1) as f64;
    let total = measured.iter().sum::<f64>() + each * (unmeasured + 1) as f64 + overhead;
    total / (cfg.pilot_period.as_secs_f64() * 1e6)
}

fn handle(cfg: &WorkerConfig, slots: &mut BTreeMap<VehicleKey, Slot>, ws: &mut WorkerState, msg: WorkerMsg, out: &ReportSink) {
    let (key, event) = match msg {
        WorkerMsg::Evicted(key) => {
            slots.remove(&key);
            cfg.frames.forget(key);
            ws.refused.remove(&key);
            return;
        }
        WorkerMsg::Event(key, event) => (key, event),
    };
    if !slots.contains_key(&key) && !admit(cfg, slots, ws, key, &event, out) {
        return;
    }
    let Some(slot) = slots.get_mut(&key) else { return };
    // The first fix starts the block schedule (below).
    let unscheduled = matches!(event, TrackerEvent::Fix(_)) && slot.next.is_none();
    slot.tracker.apply(event);
    if unscheduled {
        let from = Instant::now().max(ws.admit_after);
        let start = first_slot(slots.values().filter_map(|s| s.next), from, cfg.epoch, cfg.pilot_period);
        ws.admit_after = start + ADMISSION_SPACING;
        if let Some(slot) = slots.get_mut(&key) {
            slot.next = Some(start);
        }
    }
}

/// A vehicle's first event: admit it (create its tracker and front end) if
/// its telemetry would fit the worker's load; whether it now has a slot.
fn admit(cfg: &WorkerConfig, slots: &mut BTreeMap<VehicleKey, Slot>, ws: &mut WorkerState, key: VehicleKey, event: &TrackerEvent, out: &ReportSink) -> bool {
    // Only telemetry creates a slot; a stray state change does not.
    if !event.is_telemetry() {
        return false;
    }
    // A vehicle refused a moment ago: dropped without another look.
    let now = Instant::now();
    if ws.refused.get(&key).is_some_and(|at| now.duration_since(*at) < REFUSED_HOLD) {
        return false;
    }
    let load = load_with_one_more(cfg, slots);
    let short = cfg.admission.utilisation.is_finite()
        && ws.last_miss.is_some_and(|t| now.duration_since(t) < cfg.admission.hold_after_miss) && !slots.is_empty();
    let compute_full = load > cfg.admission.utilisation || short;
    // The array's air time: a vehicle beyond rf_chains / min_share would
    // push every admitted one below its minimum share.
    if compute_full || !cfg.frames.admit(key) {
        if ws.refused.len() >= 4096 {
            ws.refused.retain(|_, at| now.duration_since(*at) < REFUSED_HOLD);
        }
        ws.refused.insert(key, now);
        out.send(WorkerReport::Refused { key, worker: ws.index, vehicles: slots.len(), load, why: if compute_full { RefusedFor::Load } else { RefusedFor::AirTime } });
        return false;
    }
    ws.refused.remove(&key);
    let fe = match (cfg.factory)(key) {
        Ok(fe) => fe,
        Err(err) => {
            cfg.frames.forget(key);
            out.send(WorkerReport::FrontEndUnavailable { key, reason: format!("{err:#}") });
            return false;
        }
    };
    let tracker = match Tracker::new(cfg.tracker.clone(), &cfg.scheme) {
        Ok(t) => t,
        Err(err) => {
            cfg.frames.forget(key);
            out.send(WorkerReport::FrontEndUnavailable { key, reason: err.to_string() });
            return false;
        }
    };
    ws.admissions += 1;
    slots.insert(key, Slot { tracker, fe: SlotFrontEnd::new(fe, cfg.admission.slot_reserve), next: None, cost_us: None, admitted: ws.admissions });
    true
}

/// When a newly tracked vehicle's first block runs: at the middle of the
/// widest gap between this worker's existing block phases (mod T_p), so the
/// blocks spread over the period instead of queueing behind each other —
/// vehicles that appear together (a fleet powering up) would otherwise all
/// be due at once, and their first blocks (cold GP fits) would overrun T_p.
/// Within one period of `now`; `now` itself if there are no other vehicles.
/// (The caller also spaces first blocks by `ADMISSION_SPACING`.)
pub fn first_slot(existing: impl Iterator<Item = Instant>, now: Instant, epoch: Instant, tp: Duration) -> Instant {
    let period = tp.as_nanos().max(1);
    let phase = |t: Instant| t.saturating_duration_since(epoch).as_nanos() % period;
    let mut phases: Vec<u128> = existing.map(phase).collect();
    if phases.is_empty() {
        return now;
    }
    phases.sort_unstable();
    let mut best = (0u128, 0u128); // (gap, its middle)
    for (i, &p) in phases.iter().enumerate() {
        let next = if i + 1 < phases.len() { phases[i + 1] } else { phases[0] + period };
        let gap = next - p;
        if gap > best.0 {
            best = (gap, (p + gap / 2) % period);
        }
    }
    let wait = (best.1 + period - phase(now)) % period;
    now + Duration::from_nanos(wait as u64)
}

/// Blocks have a 10 ms deadline; telemetry, publishing and logging do not.
/// Ask the OS to prefer this thread (nice −10) so a burst elsewhere in the
/// process or on the machine does not preempt a block; without the
/// privilege the thread runs at normal priority (logged, not an error).
fn raise_priority() {
    #[cfg(target_os = "linux")]
    {
        // First choice: the lowest real-time priority (SCHED_RR 1), so a
        // due block preempts every ordinary thread of the machine at once —
        // under load a nice −10 thread still woke 10–16 ms late (a whole
        // block) behind a saturated run queue. A block runs µs to ms and
        // sleeps until the next slot, and the kernel's RT throttling leaves
        // the rest of the machine its share; without the privilege (no
        // CAP_SYS_NICE, or a container's RT budget of 0) fall back to nice.
        // SAFETY: sched_setscheduler(0, …) with a valid sched_param changes
        // only the calling thread; gettid/setpriority have no memory-safety
        // preconditions (PRIO_PROCESS with a thread id changes that thread).
        let rt = unsafe {
            let param = libc::sched_param { sched_priority: 1 };
            libc::sched_setscheduler(0, libc::SCHED_RR, &param)
        };
        if rt == 0 {
            return;
        }
        let rt_error = std::io::Error::last_os_error();
        let rc = unsafe {
            let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
            libc::setpriority(libc::PRIO_PROCESS, tid, -10)
        };
        if rc != 0 {
            tracing::info!(error = %std::io::Error::last_os_error(), "tracker worker keeps normal priority");
        } else {
            tracing::info!(error = %rt_error, "tracker worker at nice -10 (no real-time priority)");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    fn config() -> WorkerConfig {
        let factory: FrontEndFactory = Arc::new(|_| {
            Ok(Box::new(uavbeam_core::frontend::sim::SimFrontEnd::new(Default::default(), 8, 10.0, 1)) as Box<dyn FrontEnd + Send>)
        });
        let epoch = Instant::now();
        let frames = SharedFrames::new(Default::default(), Default::default(), 1120, epoch, TP);
        WorkerConfig { tracker: TrackerParams::default(), scheme: "gps-only".into(), pilot_period: TP, epoch, factory, admission: Admission::default(), frames }
    }

    #[test]
    fn admission_stops_at_the_utilisation_bound_and_resumes_when_a_vehicle_leaves() {
        let cfg = config();
        let (tx, mut rx) = tokio::sync::mpsc::channel(64);
        let out = ReportSink::new(tx);
        let mut slots = BTreeMap::new();
        let mut ws = WorkerState { index: 0, admit_after: cfg.epoch, refused: HashMap::new(), last_miss: None, admissions: 0, window: (cfg.epoch, 0, 0) };
        let attitude = TrackerEvent::Attitude { t: 0.0, rpy: [0.0; 3] };
        let key = |s: u8| VehicleKey { sysid: s, compid: 1 };
        // Nothing timed yet: each at the prior (0.8 ms) + 50 µs, bound 50 % of 10 ms → 5.
        let admitted = (1..=20).filter(|&s| admit(&cfg, &mut slots, &mut ws, key(s), &attitude, &out)).count();
        assert_eq!(admitted, 5);
        assert!(matches!(rx.try_recv(), Ok(WorkerReport::Refused { vehicles: 5, .. })));
        // Timed at 200 µs each: n·250 µs ≤ 5 ms admits up to 20 in all,
        // but refused vehicles wait REFUSED_HOLD before another look.
        for s in slots.values_mut() {
            s.cost_us = Some(200.0);
        }
        assert!(!admit(&cfg, &mut slots, &mut ws, key(6), &attitude, &out), "held");
        assert!(admit(&cfg, &mut slots, &mut ws, key(30), &attitude, &out));
        // A deadline miss stops admission for a while.
        ws.last_miss = Some(Instant::now());
        assert!(!admit(&cfg, &mut slots, &mut ws, key(31), &attitude, &out));
        // Later, with the worker full, a refused vehicle is admitted once one leaves.
        ws.last_miss = None;
        for s in 100.. {
            if !admit(&cfg, &mut slots, &mut ws, key(s), &attitude, &out) {
                break;
            }
            for v in slots.values_mut() {
                v.cost_us.get_or_insert(200.0);
            }
        }
        assert_eq!(slots.len(), 20);
        let back = Instant::now() - REFUSED_HOLD;
        ws.refused.insert(key(6), back);
        assert!(!admit(&cfg, &mut slots, &mut ws, key(6), &attitude, &out), "still full");
        ws.refused.insert(key(6), back);
        handle(&cfg, &mut slots, &mut ws, WorkerMsg::Evicted(key(1)), &out);
        assert!(admit(&cfg, &mut slots, &mut ws, key(6), &attitude, &out), "room again after an eviction");
        // Misses over a window shed the newest vehicle, not the oldest.
        ws.window = (Instant::now() - SHED_WINDOW, 0, 0);
        while rx.try_recv().is_ok() {}
        assert!(shed_if_missing(&cfg, &mut slots, &mut ws, 100, 5, &out));
        assert!(matches!(rx.try_recv(), Ok(WorkerReport::Refused { key: k, why: RefusedFor::Shed, .. }) if k == key(6)));
        assert!(!slots.contains_key(&key(6)) && slots.contains_key(&key(2)));
        ws.window = (Instant::now() - SHED_WINDOW, 0, 0);
        assert!(shed_if_missing(&cfg, &mut slots, &mut ws, 100, 1, &out));
        assert!(rx.try_recv().is_err(), "1 % of blocks is within the bound");
    }

    const TP: Duration = Duration::from_millis(10);

    fn phase(t: Instant, epoch: Instant) -> u128 {
        (t - epoch).as_nanos() % TP.as_nanos()
    }

    #[test]
    fn the_first_vehicle_starts_now() {
        let epoch = Instant::now();
        let now = epoch + Duration::from_micros(12_345);
        assert_eq!(first_slot(std::iter::empty(), now, epoch, TP), now);
    }

    #[test]
    fn a_new_vehicle_takes_the_middle_of_the_widest_gap_within_a_period() {
        let epoch = Instant::now();
        // Phases 0 and 4 ms: gaps 4 ms and 6 ms; the middle of the 6 ms gap is 7 ms.
        let existing = [epoch + Duration::from_millis(20), epoch + Duration::from_millis(34)];
        let now = epoch + Duration::from_micros(41_500); // phase 1.5 ms
        let s = first_slot(existing.into_iter(), now, epoch, TP);
        assert!(s >= now && s < now + TP);
        assert_eq!(phase(s, epoch), Duration::from_millis(7).as_nanos());
    }

    #[test]
    fn vehicles_appearing_together_spread_over_the_period() {
        let epoch = Instant::now();
        let now = epoch + Duration::from_millis(100);
        let mut slots: Vec<Instant> = Vec::new();
        for _ in 0..16 {
            let s = first_slot(slots.iter().copied(), now, epoch, TP);
            assert!(s >= now && s < now + TP);
            slots.push(s);
        }
        let mut ph: Vec<u128> = slots.iter().map(|&s| phase(s, epoch)).collect();
        ph.sort_unstable();
        let p = TP.as_nanos();
        let min_gap = (0..ph.len()).map(|i| if i + 1 < ph.len() { ph[i + 1] - ph[i] } else { ph[0] + p - ph[i] }).min().unwrap();
        // Bisection of the widest gap: 16 = 2⁴ vehicles end exactly T_p/16 apart.
        assert!(min_gap + 1 >= p / 16, "min gap {min_gap} ns");
    }
}
