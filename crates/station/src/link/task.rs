//! The thin tokio shell around [`LinkState`]: owns the first UDP socket (so every datagram's source address is known and replies go to each vehicle's own address), the other links through their transport tasks, forwarding to GCS links, the tlog and the snapshot; forwards [`LinkEvent`]s.

use anyhow::Context;
use std::collections::{BTreeSet, HashMap};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::net::UdpSocket;
use tokio::sync::{mpsc, watch};
use tokio::task::JoinHandle;

use super::codec::{self, Scanned};
use super::endpoint::Endpoint;
use super::peer::{Peer, PeerAddr};
use super::routing::{self, SeqTracker};
use super::transport::{self, Inbound, LinkUp, Outbound};
use super::{LinkConfig, LinkCounters, LinkEvent, LinkState, VehicleStatus};
use super::address::HostPort;
use super::line::LinkLine;
use crate::clock::unix_time_us;
use crate::link::tlog::{Rotate, TlogRecorder};

/// Receive buffer requested for the MAVLink socket.
pub const RECV_BUFFER_BYTES: usize = 4 << 20;

/// Options of the link task.
#[derive(Debug, Clone)]
pub struct LinkTaskOptions {
    /// Record every received frame here (appended).
    pub tlog: Option<PathBuf>,
    /// Start a new tlog file by size or time (`--tlog-rotate`).
    pub tlog_rotate: Option<Rotate>,
    /// Period of `tick`/`poll`.
    pub tick: Duration,
    /// Capacity of the event channel; when full, events are dropped and counted.
    pub event_capacity: usize,
}

impl Default for LinkTaskOptions {
    fn default() -> Self {
        Self {
            tlog: None,
            tlog_rotate: None,
            tick: Duration::from_millis(10),
            event_capacity: 4096,
        }
    }
}

/// What a link is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// Vehicles (or a router in front of them): their frames feed the tracker.
    Vehicles,
    /// A ground-control station (`--forward`): it gets every vehicle frame
    /// and our heartbeat; its frames go to the vehicles they address and
    /// never make a vehicle.
    Gcs,
    /// Other sites' vehicles over the bus: their frames feed the tracker
    /// (once: a frame this site already has is dropped, counted), and every
    /// frame heard on a vehicle link is relayed to it.
    Bus,
}

impl Role {
    fn as_str(self) -> &'static str {
        match self {
            Self::Vehicles => "vehicles",
            Self::Gcs => "gcs",
            Self::Bus => "bus",
        }
    }
}

/// Shared, periodically refreshed view of the link for status reporting.
#[derive(Debug, Clone, Default)]
pub struct LinkSnapshot {
    pub counters: LinkCounters,
    pub vehicles: Vec<VehicleStatus>,
    /// Every link, in configuration order (vehicle links, then forward links).
    pub links: Vec<LinkLine>,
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
    /// The first UDP socket's bound address (useful with port 0;
    /// `0.0.0.0:0` when no link is served by one).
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

/// Spawn the link task on an already bound socket (one `udpin` link).
pub fn spawn_on(
    socket: UdpSocket,
    cfg: LinkConfig,
    opts: LinkTaskOptions,
) -> anyhow::Result<(LinkHandle, mpsc::Receiver<LinkEvent>)> {
    let local = socket.local_addr().context("MAVLink socket has no local address")?;
    let ep = Endpoint::UdpIn(HostPort { host: local.ip().to_string(), port: local.port() });
    spawn_task(Some((0, socket)), vec![(ep, Role::Vehicles)], None, cfg, opts)
}

/// Spawn the link task on several links: `socket`, if given, serves link
/// `index` of `links` (a `udpin` or `udpout` endpoint, bound by the caller);
/// every other link gets its transport task (started here: a `udpin` or
/// `tcpin` that cannot bind is an error), the one in `injected` under its
/// index if there is one (the bus relay).
pub async fn spawn_links(
    socket: Option<(u16, UdpSocket)>,
    links: Vec<(Endpoint, Role)>,
    mut injected: HashMap<usize, transport::Injected>,
    cfg: LinkConfig,
    opts: LinkTaskOptions,
) -> anyhow::Result<(LinkHandle, mpsc::Receiver<LinkEvent>)> {
    let (in_tx, in_rx) = mpsc::channel(4096);
    let (stop_tx, stop_rx) = watch::channel(false);
    let mut queues = Vec::with_capacity(links.len());
    for (i, (ep, _)) in links.iter().enumerate() {
        let i = u16::try_from(i).context("too many MAVLink links")?;
        if socket.as_ref().is_some_and(|(s, _)| *s == i) {
            queues.push(None);
            continue;
        }
        let own = injected.remove(&usize::from(i));
        queues.push(Some(transport::start(i, ep, own, in_tx.clone(), stop_rx.clone()).await?));
    }
    let transports = Transports { queues, inbound: in_rx, stop: stop_tx, _keep: in_tx };
    spawn_task(socket, links, Some(transports), cfg, opts)
}

/// The transports' side of the link task.
struct Transports {
    /// Per link, its out queue (`None`: the link task's own socket).
    queues: Vec<Option<mpsc::Sender<Outbound>>>,
    inbound: mpsc::Receiver<Inbound>,
    stop: watch::Sender<bool>,
    /// Keeps `inbound` open while no transport holds a sender.
    _keep: mpsc::Sender<Inbound>,
}

fn spawn_task(
    socket: Option<(u16, UdpSocket)>,
    links: Vec<(Endpoint, Role)>,
    transports: Option<Transports>,
    cfg: LinkConfig,
    opts: LinkTaskOptions,
) -> anyhow::Result<(LinkHandle, mpsc::Receiver<LinkEvent>)> {
    let mut local_addr: SocketAddr = ([0, 0, 0, 0], 0).into();
    if let Some((_, s)) = &socket {
        local_addr = s.local_addr().context("MAVLink socket has no local address")?;
        // The default receive buffer (~208 KiB on Linux) holds three maximal
        // datagrams or a few hundred small ones: a burst of junk, or a short
        // stall of this task, would make the kernel drop honest telemetry.
        // Ask for more (the kernel caps it at net.core.rmem_max).
        let sock = socket2::SockRef::from(s);
        if let Err(e) = sock.set_recv_buffer_size(RECV_BUFFER_BYTES) {
            tracing::warn!(error = %e, "cannot enlarge the MAVLink receive buffer");
        }
        tracing::debug!(bytes = sock.recv_buffer_size().ok(), "MAVLink receive buffer");
    }
    let recorder = match &opts.tlog {
        // The error names the file already (`cannot open tlog PATH: …`).
        Some(p) => Some(TlogRecorder::create(p, opts.tlog_rotate)?),
        None => None,
    };
    let (tx, rx) = mpsc::channel(opts.event_capacity.max(1));
    let (stop_tx, stop_rx) = watch::channel(false);
    let snapshot = Arc::new(Mutex::new(LinkSnapshot::default()));
    let state = LinkState::new(cfg);
    let mut table: Vec<LinkEntry> = links
        .iter()
        .map(|(ep, role)| LinkEntry {
            status: LinkLine {
                name: ep.to_string(),
                kind: ep.kind().to_string(),
                role: role.as_str().to_string(),
                state: LinkUp::Connecting.as_str().to_string(),
                ..LinkLine::default()
            },
            role: *role,
            endpoint: ep.clone(),
            peers: BTreeSet::new(),
        })
        .collect();
    let mut first = None;
    if let Some((i, s)) = socket {
        if let Some(e) = table.get_mut(usize::from(i)) {
            e.bound(local_addr);
            e.status.state = LinkUp::Up.as_str().to_string();
        }
        first = Some((i, s));
    }
    let names: Vec<&str> = table.iter().map(|e| e.status.name.as_str()).collect();
    // "MAVLink link listening": what scripts (and tests/examples_real.rs) wait for.
    tracing::info!(links = %names.join(" "), tlog = opts.tlog.as_ref().map(|p| tracing::field::display(p.display())), "MAVLink link listening");
    let join = tokio::spawn(run(
        Io { first, transports, table },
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

/// A link as the link task keeps it.
struct LinkEntry {
    status: LinkLine,
    role: Role,
    endpoint: Endpoint,
    /// Its peers now (for forwarding to a GCS link, and `peers`).
    peers: BTreeSet<Peer>,
}

impl LinkEntry {
    /// The bound address is known: a port 0 in the name becomes the real one.
    fn bound(&mut self, a: SocketAddr) {
        let hp = HostPort { host: a.ip().to_string(), port: a.port() };
        match &self.endpoint {
            Endpoint::UdpIn(h) if h.port == 0 => self.status.name = Endpoint::UdpIn(hp).to_string(),
            Endpoint::TcpServer(h) if h.port == 0 => self.status.name = Endpoint::TcpServer(hp).to_string(),
            _ => {}
        }
    }
}

/// Most UDP sources remembered as GCS peers of one forward `udpin` link.
const MAX_UDP_GCS_PEERS: usize = 16;

/// The link task's I/O: its own socket, the transports, the link table.
struct Io {
    first: Option<(u16, UdpSocket)>,
    transports: Option<Transports>,
    table: Vec<LinkEntry>,
}

impl Io {
    /// Send one frame to `peer`; counted on its link (errors too).
    fn send(&mut self, peer: Peer, bytes: Vec<u8>, snap: &mut LinkSnapshot) -> bool {
        let link = usize::from(peer.link);
        let ok = match (&self.first, peer.addr) {
            (Some((i, sock)), PeerAddr::Udp(a)) if *i == peer.link => match sock.try_send_to(&bytes, a) {
                Ok(_) => true,
                Err(e) => {
                    snap.send_errors += 1;
                    tracing::debug!(addr = %a, error = %e, "UDP send failed");
                    false
                }
            },
            _ => match self.transports.as_ref().and_then(|t| t.queues.get(link)).and_then(|q| q.as_ref()) {
                Some(q) => q.try_send(Outbound { peer, bytes }).is_ok(),
                None => false,
            },
        };
        if let Some(e) = self.table.get_mut(link) {
            if ok {
                e.status.frames_out += 1;
            } else {
                e.status.errors += 1;
            }
        }
        ok
    }

    fn role(&self, link: u16) -> Role {
        self.table.get(usize::from(link)).map_or(Role::Vehicles, |e| e.role)
    }

    /// The bus link, if there is one.
    fn bus_link(&self) -> Option<u16> {
        self.table.iter().position(|e| e.role == Role::Bus).and_then(|i| u16::try_from(i).ok())
    }

    fn has_gcs(&self) -> bool {
        self.table.iter().any(|e| e.role == Role::Gcs)
    }

    /// Every peer of every GCS link.
    fn gcs_peers(&self) -> Vec<Peer> {
        self.table.iter().filter(|e| e.role == Role::Gcs).flat_map(|e| e.peers.iter().copied()).collect()
    }
}

/// What the service knows of every link, merged from the link state's
/// counts and the transports' (the `via` of each vehicle filled in).
fn link_status(io: &Io, state: &LinkState, gcs_in: &[GcsIn]) -> Vec<LinkLine> {
    let stats = state.link_stats();
    io.table
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let mut s = e.status.clone();
            s.peers = e.peers.len() as u64;
            if let Some(st) = stats.get(i) {
                s.frames_in += st.frames_in;
                s.bytes_in += st.bytes_in;
                s.errors += st.errors;
                s.seq_lost += st.seq_lost;
            }
            if let Some(g) = gcs_in.get(i) {
                s.frames_in += g.frames_in;
                s.bytes_in += g.bytes_in;
                s.errors += g.errors;
                s.seq_lost += g.seq_lost;
            }
            s
        })
        .collect()
}

/// What arrived on a GCS link (its frames never reach `LinkState`).
#[derive(Debug, Clone, Copy, Default)]
struct GcsIn {
    frames_in: u64,
    bytes_in: u64,
    errors: u64,
    seq_lost: u64,
}

/// Log a tlog failure: the first at once, then at most one line per 10 s
/// (a full disk fails every write; the count is in the snapshot).
fn tlog_error(last: &mut Option<Instant>, count: u64, e: &std::io::Error, what: &str) {
    if last.is_none_or(|t| t.elapsed() >= Duration::from_secs(10)) {
        *last = Some(Instant::now());
        tracing::error!(error = %e, tlog_errors = count, "{what}");
    }
}

/// Receive on the link task's own socket, or never (no such socket).
async fn recv_first(first: &Option<(u16, UdpSocket)>, buf: &mut [u8]) -> std::io::Result<(usize, SocketAddr)> {
    match first {
        Some((_, s)) => s.recv_from(buf).await,
        None => std::future::pending().await,
    }
}

/// Next message of the transports, or never (none).
async fn recv_inbound(t: &mut Option<Transports>) -> Option<Inbound> {
    match t {
        Some(t) => t.inbound.recv().await,
        None => std::future::pending().await,
    }
}

/// The link task's state besides `LinkState`.
struct Core {
    io: Io,
    state: LinkState,
    recorder: Option<TlogRecorder>,
    snap: LinkSnapshot,
    last_tlog_log: Option<Instant>,
    gcs_in: Vec<GcsIn>,
    gcs_seq: SeqTracker,
    t0: Instant,
    /// Frames lately handed to the link state, for the bus link's duplicates.
    recent: RecentFrames,
}

/// The frames lately handed to the link state, by content (a relayed frame
/// is byte for byte the one its site heard): a bounded ring.
#[derive(Default)]
struct RecentFrames {
    ring: std::collections::VecDeque<u64>,
    set: std::collections::HashSet<u64>,
}

impl RecentFrames {
    /// ≈ 2 s of 100 vehicles' telemetry.
    const CAPACITY: usize = 16_384;

    fn hash(frame: &[u8]) -> u64 {
        use std::hash::{Hash, Hasher};
        let mut h = std::collections::hash_map::DefaultHasher::new();
        frame.hash(&mut h);
        h.finish()
    }

    /// Remember `frame`; whether it was new.
    fn insert(&mut self, frame: &[u8]) -> bool {
        let h = Self::hash(frame);
        if !self.set.insert(h) {
            return false;
        }
        self.ring.push_back(h);
        if self.ring.len() > Self::CAPACITY {
            if let Some(old) = self.ring.pop_front() {
                self.set.remove(&old);
            }
        }
        true
    }
}

impl Core {
    /// Bytes from a peer: a vehicle link's go through `LinkState` (and the
    /// tlog) and are copied to every GCS; a GCS link's are routed to the
    /// vehicles they address.
    fn on_data(&mut self, peer: Peer, bytes: &[u8]) -> Vec<LinkEvent> {
        let now = self.t0.elapsed();
        let role = self.io.role(peer.link);
        if role == Role::Gcs {
            self.on_gcs_data(peer, bytes);
            return Vec::new();
        }
        let deduped;
        let bytes = if role == Role::Bus {
            // A relayed frame this site already has (its own radio heard it,
            // or another site relayed it first) is dropped, counted.
            let mut keep = Vec::with_capacity(bytes.len());
            let mut dup = 0;
            for item in codec::scan(bytes) {
                match item {
                    Scanned::Frame(f) | Scanned::Unknown(f) => {
                        if self.recent.insert(f.bytes) {
                            keep.extend_from_slice(f.bytes);
                        } else {
                            dup += 1;
                        }
                    }
                    Scanned::Bad { .. } => {}
                }
            }
            if let Some(e) = self.io.table.get_mut(usize::from(peer.link)) {
                e.status.duplicates += dup;
            }
            if keep.is_empty() {
                return Vec::new();
            }
            deduped = keep;
            &deduped[..]
        } else {
            bytes
        };
        let relay = if role == Role::Bus { None } else { self.io.bus_link() };
        if let PeerAddr::Udp(_) = peer.addr {
            // A UDP link's peers: the sources heard (bounded like the table).
            if let Some(e) = self.io.table.get_mut(usize::from(peer.link)) {
                if e.peers.len() < 4096 {
                    e.peers.insert(peer);
                }
            }
        }
        let wall = unix_time_us();
        let mut rec_err = None;
        let forwarding = self.io.has_gcs();
        let mut frames: Vec<Vec<u8>> = Vec::new();
        let mut relayed: Vec<Vec<u8>> = Vec::new();
        let recorder = &mut self.recorder;
        let recent = &mut self.recent;
        let events = self.state.on_datagram_record(now, peer, bytes, |frame| {
            if let Some(w) = recorder.as_mut() {
                if let Err(e) = w.write_frame(wall, frame) {
                    rec_err = Some(e);
                }
            }
            if forwarding {
                frames.push(frame.to_vec());
            }
            if relay.is_some() {
                recent.insert(frame);
                relayed.push(frame.to_vec());
            }
        });
        if let Some(bus) = relay {
            let to = Peer::conn(bus, transport::PUBLISH);
            for f in relayed {
                self.io.send(to, f, &mut self.snap);
            }
        }
        if let Some(e) = rec_err {
            self.snap.tlog_errors += 1;
            tlog_error(&mut self.last_tlog_log, self.snap.tlog_errors, &e, "tlog write failed");
        }
        if forwarding && !frames.is_empty() {
            let gcs = self.io.gcs_peers();
            for f in frames {
                for g in &gcs {
                    if self.io.send(*g, f.clone(), &mut self.snap) {
                        if let Some(e) = self.io.table.get_mut(usize::from(g.link)) {
                            e.status.forwarded += 1;
                        }
                    }
                }
            }
        }
        events
    }

    fn on_gcs_data(&mut self, peer: Peer, bytes: &[u8]) {
        let li = usize::from(peer.link);
        if self.gcs_in.len() <= li {
            self.gcs_in.resize(li + 1, GcsIn::default());
        }
        self.gcs_in[li].bytes_in += bytes.len() as u64;
        if let PeerAddr::Udp(_) = peer.addr {
            // A GCS on a forward `udpin` link: it gets our heartbeat and the
            // vehicles' frames from now on.
            if let Some(e) = self.io.table.get_mut(li) {
                if !e.peers.contains(&peer) && e.peers.len() < MAX_UDP_GCS_PEERS {
                    e.peers.insert(peer);
                    self.state.add_standing_peer(peer);
                    tracing::info!(%peer, link = %e.status.name, "GCS heard on a forward link");
                }
            }
        }
        let (gs_sysid, gs_compid) = (self.state.config().gs_sysid, self.state.config().gs_compid);
        for item in codec::scan(bytes) {
            let (f, target) = match item {
                Scanned::Frame(f) => (f, routing::target_of(&f)),
                Scanned::Unknown(f) => (f, None),
                Scanned::Bad { .. } => {
                    self.gcs_in[li].errors += 1;
                    continue;
                }
            };
            self.gcs_in[li].frames_in += 1;
            self.gcs_in[li].seq_lost += self.gcs_seq.observe(peer.link, f.sysid, f.compid, f.seq);
            if target.is_some_and(|(s, c)| s == gs_sysid && (c == 0 || c == gs_compid)) {
                continue; // for us, not a vehicle: nothing here answers it
            }
            let dests = self.state.routes().destinations(target);
            if dests.is_empty() {
                if let Some(e) = self.io.table.get_mut(li) {
                    e.status.unroutable += 1;
                }
                continue;
            }
            for d in dests {
                if self.io.role(d.link) == Role::Gcs {
                    continue;
                }
                if self.io.send(d, f.bytes.to_vec(), &mut self.snap) {
                    if let Some(e) = self.io.table.get_mut(usize::from(d.link)) {
                        e.status.forwarded += 1;
                    }
                }
            }
        }
    }

    fn on_inbound(&mut self, msg: Inbound) -> Vec<LinkEvent> {
        match msg {
            Inbound::Data { peer, bytes } => return self.on_data(peer, &bytes),
            Inbound::PeerUp { peer } => {
                if let Some(e) = self.io.table.get_mut(usize::from(peer.link)) {
                    e.peers.insert(peer);
                }
                // Stream and `udpout` peers (and every GCS) get our heartbeat
                // at once: the far end may wait for it before it talks.
                self.state.add_standing_peer(peer);
            }
            Inbound::PeerDown { peer } => {
                if let Some(e) = self.io.table.get_mut(usize::from(peer.link)) {
                    e.peers.remove(&peer);
                }
                self.state.remove_peer(peer);
            }
            Inbound::State { link, state } => {
                if let Some(e) = self.io.table.get_mut(usize::from(link)) {
                    if e.status.state != state.as_str() {
                        tracing::debug!(link = %e.status.name, from = %e.status.state, to = state.as_str(), "link state");
                    }
                    e.status.state = state.as_str().to_string();
                }
            }
            Inbound::Error { link } => {
                if let Some(e) = self.io.table.get_mut(usize::from(link)) {
                    e.status.errors += 1;
                }
            }
            Inbound::Bound { link, addr } => {
                if let Some(e) = self.io.table.get_mut(usize::from(link)) {
                    e.bound(addr);
                }
            }
        }
        Vec::new()
    }

    fn refresh(&mut self, now: Duration) {
        self.snap.counters = self.state.counters().clone();
        let mut vehicles = self.state.vehicle_status(now);
        for v in vehicles.iter_mut() {
            if let Some(e) = self.io.table.get(usize::from(v.link_index)) {
                v.via = e.status.name.clone();
            }
        }
        self.snap.vehicles = vehicles;
        self.snap.links = link_status(&self.io, &self.state, &self.gcs_in);
        self.snap.tlog_frames = self.recorder.as_ref().map_or(0, |w| w.frames());
    }
}

/// Hand `events` to the consumer; a full channel drops (counted), a closed
/// one means the consumer is gone.
fn forward(tx: &mpsc::Sender<LinkEvent>, events: Vec<LinkEvent>, snap: &mut LinkSnapshot, gone: &mut bool) {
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
}

impl Core {
    /// The tick: time-driven events, what to send, the tlog's flush and a
    /// fresh snapshot.
    fn on_tick(&mut self, tx: &mpsc::Sender<LinkEvent>, shared: &Mutex<LinkSnapshot>, gone: &mut bool) {
        let now = self.t0.elapsed();
        let events = self.state.tick(now);
        forward(tx, events, &mut self.snap, gone);
        for out in self.state.poll(now) {
            self.io.send(out.addr, out.bytes, &mut self.snap);
        }
        if let Some(w) = self.recorder.as_mut() {
            if let Err(e) = w.flush_if_due(now) {
                self.snap.tlog_errors += 1;
                tlog_error(&mut self.last_tlog_log, self.snap.tlog_errors, &e, "tlog flush failed");
            }
        }
        self.refresh(now);
        if let Ok(mut s) = shared.lock() {
            *s = self.snap.clone();
        }
    }

    /// A datagram of `n` bytes in `buf` from `src` on the link task's own socket.
    fn on_first(&mut self, src: SocketAddr, buf: &[u8], tx: &mpsc::Sender<LinkEvent>, gone: &mut bool) {
        let link = self.io.first.as_ref().map_or(0, |(i, _)| *i);
        let events = self.on_data(Peer::udp(link, src), buf);
        forward(tx, events, &mut self.snap, gone);
    }

    /// Clean stop: what already sits in the socket buffer was received too.
    /// (`try_recv_from` would only see readiness the reactor has observed, so
    /// wait briefly instead: until 20 ms of quiet, at most 1 s.)
    async fn drain_first(&mut self, buf: &mut [u8], tx: &mpsc::Sender<LinkEvent>, gone: &mut bool) {
        let drain_until = tokio::time::Instant::now() + Duration::from_secs(1);
        while self.io.first.is_some() && tokio::time::Instant::now() < drain_until {
            let Ok(Ok((n, src))) = tokio::time::timeout(Duration::from_millis(20), recv_first(&self.io.first, buf)).await else {
                break;
            };
            self.on_first(src, &buf[..n], tx, gone);
        }
    }

    /// Stop the transports, finish the tlog and take the final snapshot.
    fn finish(mut self, shared: &Mutex<LinkSnapshot>) -> LinkSnapshot {
        if let Some(t) = self.io.transports.take() {
            let _ = t.stop.send(true);
        }
        if let Some(w) = self.recorder.take() {
            self.snap.tlog_frames = w.frames();
            // Reported, not fatal: the caller still gets its final snapshot.
            if let Err(e) = w.finish() {
                self.snap.tlog_errors += 1;
                tracing::error!(error = %e, tlog_errors = self.snap.tlog_errors, "flushing the tlog on shutdown failed: frames lost");
            }
        }
        let now = self.t0.elapsed();
        let frames = self.snap.tlog_frames;
        self.refresh(now);
        self.snap.tlog_frames = frames;
        if let Ok(mut s) = shared.lock() {
            *s = self.snap.clone();
        }
        self.snap
    }
}

async fn run(
    io: Io,
    state: LinkState,
    recorder: Option<TlogRecorder>,
    tx: mpsc::Sender<LinkEvent>,
    mut stop: watch::Receiver<bool>,
    shared: Arc<Mutex<LinkSnapshot>>,
    tick: Duration,
) -> anyhow::Result<LinkSnapshot> {
    let mut core = Core {
        io,
        state,
        recorder,
        snap: LinkSnapshot::default(),
        last_tlog_log: None,
        gcs_in: Vec::new(),
        gcs_seq: SeqTracker::default(),
        t0: Instant::now(),
        recent: RecentFrames::default(),
    };
    let mut buf = vec![0u8; 65_536];
    let mut timer = tokio::time::interval(tick);
    timer.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut consumer_gone = false;
    loop {
        tokio::select! {
            biased;
            changed = stop.changed() => {
                if changed.is_err() || *stop.borrow() {
                    break;
                }
            }
            // The tick before the sockets: a socket that is always readable
            // (hundreds of vehicles, a flood) must not starve heartbeats,
            // stream requests, link-loss detection and the snapshot.
            _ = timer.tick() => core.on_tick(&tx, &shared, &mut consumer_gone),
            // The transports before the first socket: their queue is bounded
            // by their own sockets, while a flooded UDP socket is always ready.
            msg = recv_inbound(&mut core.io.transports) => {
                if let Some(msg) = msg {
                    let events = core.on_inbound(msg);
                    forward(&tx, events, &mut core.snap, &mut consumer_gone);
                }
            }
            r = recv_first(&core.io.first, &mut buf) => match r {
                Ok((n, src)) => core.on_first(src, &buf[..n], &tx, &mut consumer_gone),
                Err(e) => {
                    // E.g. ICMP port unreachable reported on some platforms.
                    core.snap.recv_errors += 1;
                    tracing::debug!(error = %e, "UDP receive error");
                }
            },
        }
        if consumer_gone {
            tracing::info!("link event consumer gone; stopping link task");
            break;
        }
    }
    core.drain_first(&mut buf, &tx, &mut consumer_gone).await;
    Ok(core.finish(&shared))
}
