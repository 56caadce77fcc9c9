//! The thin tokio shell around [`LinkState`]: owns the UDP socket (so every datagram's source address is known and replies go to each vehicle's own address), records received frames to a tlog, forwards [`LinkEvent`]s.

use anyhow::Context;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::net::UdpSocket;
use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;

use super::{LinkConfig, LinkCounters, LinkEvent, LinkState, VehicleStatus};
use crate::link::tlog::{unix_time_us, TlogWriter};

/// Receive buffer requested for the MAVLink socket.
pub const RECV_BUFFER_BYTES: usize = 4 << 20;

/// Options of the link task.
#[derive(Debug, Clone)]
pub struct LinkTaskOptions {
    /// Record every received frame here (appended).
    pub tlog: Option<PathBuf>,
    /// Period of `tick`/`poll`.
    pub tick: Duration,
    /// Capacity of the event channel; when full, events are dropped and counted.
    pub event_capacity: usize,
}

impl Default for LinkTaskOptions {
    fn default() -> Self {
        Self {
            tlog: None,
            tick: Duration::from_millis(10),
            event_capacity: 4096,
        }
    }
}

/// Shared, periodically refreshed view of the link for status reporting.
#[derive(Debug, Clone, Default)]
pub struct LinkSnapshot {
    pub counters: LinkCounters,
    pub vehicles: Vec<VehicleStatus>,
    /// Events dropped because the consumer was too slow.
    pub events_dropped: u64,
    pub send_errors: u64,
    pub recv_errors: u64,
    pub tlog_frames: u64,
    pub tlog_errors: u64,
}

/// Handle to a running link task.
#[derive(Debug)]
pub struct LinkHandle {
    /// The bound address (useful with port 0).
    pub local_addr: SocketAddr,
    snapshot: Arc<Mutex<LinkSnapshot>>,
    stop: watch::Sender<bool>,
    join: JoinHandle<anyhow::Result<LinkSnapshot>>,
}

impl LinkHandle {
    /// Latest snapshot (refreshed every tick).
    pub fn snapshot(&self) -> LinkSnapshot {
        match self.snapshot.lock() {
            Ok(s) => s.clone(),
            Err(poisoned) => poisoned.into_inner().clone(),
        }
    }

    /// Stop the task, flush the tlog and return the final snapshot.
    pub async fn stop(self) -> anyhow::Result<LinkSnapshot> {
        let _ = self.stop.send(true);
        self.join.await.context("link task panicked")?
    }
}

/// Bind `bind` and spawn the link task. Events arrive on the returned receiver.
pub async fn spawn(
    bind: SocketAddr,
    cfg: LinkConfig,
    opts: LinkTaskOptions,
) -> anyhow::Result<(LinkHandle, mpsc::Receiver<LinkEvent>)> {
    let socket = UdpSocket::bind(bind)
        .await
        .with_context(|| format!("cannot bind MAVLink UDP socket {bind}"))?;
    spawn_on(socket, cfg, opts)
}

/// Spawn the link task on an already bound socket.
pub fn spawn_on(
    socket: UdpSocket,
    cfg: LinkConfig,
    opts: LinkTaskOptions,
) -> anyhow::Result<(LinkHandle, mpsc::Receiver<LinkEvent>)> {
    let local_addr = socket
        .local_addr()
        .context("MAVLink socket has no local address")?;
    // The default receive buffer (~208 KiB on Linux) holds three maximal
    // datagrams or a few hundred small ones: a burst of junk, or a short
    // stall of this task, would make the kernel drop honest telemetry.
    // Ask for more (the kernel caps it at net.core.rmem_max).
    let sock = socket2::SockRef::from(&socket);
    if let Err(e) = sock.set_recv_buffer_size(RECV_BUFFER_BYTES) {
        tracing::warn!(error = %e, "cannot enlarge the MAVLink receive buffer");
    }
    tracing::debug!(bytes = sock.recv_buffer_size().ok(), "MAVLink receive buffer");
    let recorder = match &opts.tlog {
        Some(p) => Some(TlogWriter::create(p).with_context(|| format!("tlog {}", p.display()))?),
        None => None,
    };
    let (tx, rx) = mpsc::channel(opts.event_capacity.max(1));
    let (stop_tx, stop_rx) = watch::channel(false);
    let snapshot = Arc::new(Mutex::new(LinkSnapshot::default()));
    let state = LinkState::new(cfg);
    tracing::info!(%local_addr, tlog = opts.tlog.as_ref().map(|p| tracing::field::display(p.display())), "MAVLink link listening");
    let join = tokio::spawn(run(
        socket,
        state,
        recorder,
        tx,
        stop_rx,
        snapshot.clone(),
        opts.tick,
    ));
    Ok((
        LinkHandle {
            local_addr,
            snapshot,
            stop: stop_tx,
            join,
        },
        rx,
    ))
}

/// Log a tlog failure: the first at once, then at most one line per 10 s
/// (a full disk fails every write; the count is in the snapshot).
fn tlog_error(last: &mut Option<Instant>, count: u64, e: &std::io::Error, what: &str) {
    if last.is_none_or(|t| t.elapsed() >= Duration::from_secs(10)) {
        *last = Some(Instant::now());
        tracing::error!(error = %e, tlog_errors = count, "{what}");
    }
}

async fn run(
    socket: UdpSocket,
    mut state: LinkState,
    mut recorder: Option<TlogWriter<std::io::BufWriter<std::fs::File>>>,
    tx: mpsc::Sender<LinkEvent>,
    mut stop: watch::Receiver<bool>,
    shared: Arc<Mutex<LinkSnapshot>>,
    tick: Duration,
) -> anyhow::Result<LinkSnapshot> {
    let t0 = Instant::now();
    let mut snap = LinkSnapshot::default();
    let mut buf = vec![0u8; 65_536];
    let mut timer = tokio::time::interval(tick);
    timer.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut consumer_gone = false;
    let mut last_tlog_log: Option<Instant> = None;

    let forward = |events: Vec<LinkEvent>, snap: &mut LinkSnapshot, gone: &mut bool| {
        for ev in events {
            if *gone {
                return;
            }
            match tx.try_send(ev) {
                Ok(()) => {}
                Err(mpsc::error::TrySendError::Full(_)) => snap.events_dropped += 1,
                Err(mpsc::error::TrySendError::Closed(_)) => *gone = true,
            }
        }
    };

    loop {
        tokio::select! {
            biased;
            changed = stop.changed() => {
                if changed.is_err() || *stop.borrow() {
                    break;
                }
            }
            // The tick before the socket: a socket that is always readable
            // (hundreds of vehicles, a flood) must not starve heartbeats,
            // stream requests, link-loss detection and the snapshot.
            _ = timer.tick() => {
                let now = t0.elapsed();
                let events = state.tick(now);
                forward(events, &mut snap, &mut consumer_gone);
                for out in state.poll(now) {
                    if let Err(e) = socket.try_send_to(&out.bytes, out.addr) {
                        snap.send_errors += 1;
                        tracing::debug!(addr = %out.addr, error = %e, "UDP send failed");
                    }
                }
                if let Some(w) = recorder.as_mut() {
                    if let Err(e) = w.flush_if_due(now) {
                        snap.tlog_errors += 1;
                        tlog_error(&mut last_tlog_log, snap.tlog_errors, &e, "tlog flush failed");
                    }
                }
                snap.counters = state.counters().clone();
                snap.vehicles = state.vehicle_status(now);
                snap.tlog_frames = recorder.as_ref().map_or(0, |w| w.frames());
                if let Ok(mut s) = shared.lock() {
                    *s = snap.clone();
                }
            }
            r = socket.recv_from(&mut buf) => match r {
                Ok((n, src)) => {
                    let now = t0.elapsed();
                    let wall = unix_time_us();
                    let mut rec_err = None;
                    let events = state.on_datagram_record(now, src, &buf[..n], |frame| {
                        if let Some(w) = recorder.as_mut() {
                            if let Err(e) = w.write_frame(wall, frame) {
                                rec_err = Some(e);
                            }
                        }
                    });
                    if let Some(e) = rec_err {
                        snap.tlog_errors += 1;
                        tlog_error(&mut last_tlog_log, snap.tlog_errors, &e, "tlog write failed");
                    }
                    forward(events, &mut snap, &mut consumer_gone);
                }
                Err(e) => {
                    // E.g. ICMP port unreachable reported on some platforms.
                    snap.recv_errors += 1;
                    tracing::debug!(error = %e, "UDP receive error");
                }
            },
        }
        if consumer_gone {
            tracing::info!("link event consumer gone; stopping link task");
            break;
        }
    }

    // Clean stop: what already sits in the socket buffer was received too.
    // (`try_recv_from` would only see readiness the reactor has observed, so
    // wait briefly instead: until 20 ms of quiet, at most 1 s.)
    let drain_until = tokio::time::Instant::now() + Duration::from_secs(1);
    while tokio::time::Instant::now() < drain_until {
        let Ok(Ok((n, src))) =
            tokio::time::timeout(Duration::from_millis(20), socket.recv_from(&mut buf)).await
        else {
            break;
        };
        let now = t0.elapsed();
        let wall = unix_time_us();
        let events = state.on_datagram_record(now, src, &buf[..n], |frame| {
            if let Some(w) = recorder.as_mut() {
                if w.write_frame(wall, frame).is_err() {
                    snap.tlog_errors += 1;
                }
            }
        });
        forward(events, &mut snap, &mut consumer_gone);
    }
    if let Some(w) = recorder.take() {
        snap.tlog_frames = w.frames();
        // Reported, not fatal: the caller still gets its final snapshot.
        if let Err(e) = w.finish() {
            snap.tlog_errors += 1;
            tracing::error!(error = %e, tlog_errors = snap.tlog_errors, "flushing the tlog on shutdown failed: frames lost");
        }
    }
    snap.counters = state.counters().clone();
    snap.vehicles = state.vehicle_status(t0.elapsed());
    if let Ok(mut s) = shared.lock() {
        *s = snap.clone();
    }
    Ok(snap)
}
