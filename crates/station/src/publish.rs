//! Beam-steering command publisher: one JSON line per vehicle per pilot block, plus a status line per second, to UDP subscribers and optionally stdout.
//! The schema is documented in `docs/beam-command.md`.
//!
//! Every line is a JSON object with a `"type"` (`"beam"` | `"status"`) and a
//! `"schema"` version. Over UDP, one line per datagram (newline-terminated).
//! Sends never block the control loop: a full socket buffer drops the line
//! and counts it.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::{self, Write};
use std::net::{SocketAddr, UdpSocket};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use crate::link::task::LinkStatus;
use crate::link::{LinkCounters, RejectReason, VehicleStatus};
use std::collections::HashMap;

/// Version of the line schema; bumped on any incompatible change.
pub const SCHEMA_VERSION: u32 = 4;
/// Largest line we send in one datagram.
pub const MAX_DATAGRAM: usize = 65_000;

/// One beam-steering command (per vehicle, per block).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BeamCommand {
    pub schema: u32,
    /// Block time, µs since the Unix epoch.
    pub t_us: u64,
    pub sysid: u8,
    pub compid: u8,
    /// Pilot-block index.
    pub k: u64,
    /// Scheme name (config names, e.g. "gpr-hybrid").
    pub scheme: String,
    /// Steered spatial frequencies in the array frame.
    pub u: f64,
    pub v: f64,
    /// The steered direction (u, v) in the array frame: azimuth from the
    /// array x-axis towards y, [0, 360), and elevation above the array plane
    /// (90° − off boresight), degrees.
    pub az_array_deg: f64,
    pub el_array_deg: f64,
    /// The estimated position seen from the site: compass bearing (from
    /// North, clockwise, [0, 360)) and elevation above the horizon, degrees.
    /// Schema 1's `az_deg`/`el_deg` were these, documented as the former.
    pub bearing_deg: f64,
    pub elevation_deg: f64,
    /// Phase code of every element, `0..2^phase_bits`, element order
    /// n = ix·ny + iy.
    pub phase_codes: Vec<u16>,
    /// Pilot measurements spent in this block.
    pub pilots: u32,
    /// Estimator iterations in this block.
    pub iterations: u32,
    /// Predicted normalised beamforming gain (0..1) and spectral efficiency (bit/s/Hz).
    pub gain_pred: Option<f64>,
    pub se_pred: Option<f64>,
    /// What the direction rests on: "measured", "prediction", "carried", "fit-failed",
    /// "at-edge" (the estimate failed and `gain_pred` is the flight data's,
    /// with the beam's offset from the prediction), or a fallback to the
    /// prediction: "blockage", "low-snr", "inconsistent", "outside-fov",
    /// "out-of-time" (docs/beam-command.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimate: Option<String>,
    /// Age of the newest GPS fix used, ms.
    pub gps_age_ms: Option<f64>,
    /// Estimated vehicle position, ENU metres from the site.
    pub enu_m: [f64; 3],
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// m above mean sea level.
    pub alt_m: f64,
    /// Reported by a (simulated) front end after steering, when available.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gain_achieved: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub se_achieved: Option<f64>,
    /// The ground station's compute time for this block (µs), front end included.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compute_us: Option<f64>,
    /// Measurement rounds (batches to the front end) in this block.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rounds: Option<u32>,
    /// Pilot air time over the block period (0..), `[airtime]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub overhead: Option<f64>,
    /// Predicted and achieved SE on the air time the pilots leave:
    /// (1 − overhead)·SE (bit/s/Hz).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub se_eff_pred: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub se_eff_achieved: Option<f64>,
    /// The site that serves this block (with a bus, docs/bus.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub site: Option<String>,
    /// The predicted position (ENU m from the site) the block started from:
    /// GPS/INS extrapolated to the block time (schema 4; absent before).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pred_enu_m: Option<[f64; 3]>,
}

/// Per-second rates over the last status period.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Rates {
    pub datagrams_per_s: f64,
    pub frames_per_s: f64,
    pub position_per_s: f64,
    pub attitude_per_s: f64,
    pub rejected_per_s: f64,
    /// Pilot blocks run, all vehicles together: one beam command each.
    pub blocks_per_s: f64,
    /// Pilot measurements per second, all vehicles together (schema 3; schema
    /// 2 called it `beams_per_s`, which is still read).
    #[serde(alias = "beams_per_s")]
    pub pilots_per_s: f64,
    /// Share of the array's air time spent on pilots over the period, all
    /// vehicles together: pilots_per_s × `[airtime] symbol_us` (1 = every
    /// symbol a pilot). Optional in schema 1 (0 from older senders).
    #[serde(default)]
    pub pilot_airtime: f64,
}

/// Link state of one vehicle in a status line.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct VehicleLine {
    pub sysid: u8,
    pub compid: u8,
    pub addr: String,
    /// "up" | "lost".
    pub link: String,
    pub silent_ms: u64,
    pub streams_confirmed: u32,
    /// Front-end health over the last status period: "ok" | "degraded" |
    /// "failing" (see [`FrontendStatus`]); absent for a vehicle not tracked.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frontend: Option<String>,
    /// "ok" | "rejecting": every frame of one of its telemetry streams
    /// rejected by the message clock (stale, out of order, clock ahead) for
    /// over a second. Added in schema 2 ("" from older senders).
    #[serde(default)]
    pub clock: String,
    /// Length of that run of rejections so far, ms (0 when accepting).
    #[serde(default)]
    pub rejecting_ms: u64,
    /// Why, while `clock` is "rejecting".
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rejecting_reason: Option<String>,
    /// The link it is heard on (its `links[].name`; "" from older senders).
    #[serde(default)]
    pub via: String,
    /// Frames missing from its MAVLink sequence numbers, cumulative, and
    /// the fraction lost over the last status period (lost / (lost + received)).
    #[serde(default)]
    pub seq_lost: u64,
    #[serde(default)]
    pub loss: f64,
    /// Telemetry accepted over the last status period, per second.
    #[serde(default)]
    pub position_per_s: f64,
    #[serde(default)]
    pub attitude_per_s: f64,
    /// With a bus: the site that owns (serves) the vehicle, whether this
    /// site serves it now, and how long ago the owner last renewed (ms).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub owner: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub serving: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lease_age_ms: Option<u64>,
    /// Seconds since the GS first heard this vehicle (absent from older senders).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flight_time_s: Option<f64>,
}

/// One MAVLink link in a status line (`links`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkLine {
    /// The connection string, e.g. "tcpin:0.0.0.0:5760".
    pub name: String,
    /// "udpin" | "udpout" | "tcp" | "tcpin" | "serial".
    pub kind: String,
    /// "vehicles" | "gcs" (a `--forward` link).
    #[serde(default)]
    pub role: String,
    /// "up" | "connecting" | "down" | "listening".
    pub state: String,
    /// Peers now (UDP sources, connections, the serial port).
    pub peers: u64,
    /// Cumulative: frames received and sent, bytes received, errors.
    pub frames_in: u64,
    pub frames_out: u64,
    pub bytes_in: u64,
    pub errors: u64,
    /// Frames missing from the senders' sequence numbers, cumulative.
    pub seq_lost: u64,
    /// Fraction of frames lost over the last status period.
    pub loss: f64,
    /// Of `frames_out`, frames forwarded (vehicle → GCS on a forward link,
    /// GCS → vehicle on a vehicle link), cumulative.
    #[serde(default)]
    pub forwarded: u64,
    /// GCS frames for a target no vehicle link has heard of (dropped).
    #[serde(default)]
    pub unroutable: u64,
    /// The bus link: relayed frames this site already had (dropped).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub duplicates: u64,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}

/// Front-end health over the last status period, all vehicles together.
/// `state` is the worst vehicle's: "ok" (no failed request), "degraded"
/// (some failed), "failing" (half or more failed, or none answered).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FrontendStatus {
    pub state: String,
    /// What the front ends did over the period (the same fields on the wire:
    /// ok, timeouts, malformed, refused, io, out_of_time).
    #[serde(flatten)]
    pub counts: crate::frontend::slot::FrontEndCounts,
}

/// Periodic status line.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StatusLine {
    pub schema: u32,
    pub t_us: u64,
    pub uptime_s: f64,
    pub rates: Rates,
    /// Cumulative rejections per reason (every reason present).
    pub rejections: BTreeMap<String, u64>,
    /// Cumulative pilot blocks that missed their deadline.
    pub deadline_misses: u64,
    pub vehicles: Vec<VehicleLine>,
    /// Cumulative lines that could not be published.
    pub publish_errors: u64,
    /// Vehicles refused so far (distinct): by admission control (the
    /// workers' load) or at the link's full vehicle table.
    #[serde(default)]
    pub vehicles_refused: u64,
    /// Vehicles refused by admission control now, waiting for capacity.
    #[serde(default)]
    pub vehicles_waiting: u64,
    #[serde(default)]
    pub frontend: FrontendStatus,
    /// Every MAVLink link (vehicle links, then forward links); absent from
    /// older senders.
    #[serde(default)]
    pub links: Vec<LinkLine>,
    /// Ground-control stations heard so far (never vehicles).
    #[serde(default)]
    pub gcs_peers: u64,
    /// With a bus: this site, the bus state and its counters (docs/bus.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bus: Option<BusLine>,
    /// The array's geometry, for plan views (schema 4; absent before).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub array: Option<ArrayLine>,
}

/// The bus part of a status line.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BusLine {
    pub site: String,
    /// Whether the track bucket is in view.
    pub connected: bool,
    /// Vehicles this site serves now, and tracks without serving.
    pub serving: u64,
    pub standby: u64,
    #[serde(flatten)]
    pub counters: crate::bus::shared::BusCounters,
}

/// The array in a status line: elements, orientation (`[array]` yaw of the
/// x-axis from east, counter-clockwise, and boresight tilt from zenith) and
/// field of view (largest angle off boresight), degrees.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ArrayLine {
    pub nx: usize,
    pub ny: usize,
    pub yaw_deg: f64,
    pub tilt_deg: f64,
    pub fov_deg: f64,
}

/// A block's pilots, for operator views (schema 4; at most
/// `[publish] block_detail_hz` per vehicle, off by default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlockDetail {
    pub schema: u32,
    /// Block time, µs since the Unix epoch (as its beam line's).
    pub t_us: u64,
    pub sysid: u8,
    pub compid: u8,
    pub k: u64,
    /// The pilot beams (u, v) in the array frame and their magnitudes, in
    /// measurement order.
    pub beams: Vec<[f64; 2]>,
    pub magnitudes: Vec<f64>,
    /// The estimated peak (the data beam's direction) and the prediction.
    pub peak_uv: [f64; 2],
    pub pred_uv: [f64; 2],
    pub estimate: String,
}

/// A published line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum Line {
    Beam(BeamCommand),
    Status(StatusLine),
    Block(BlockDetail),
}

impl Line {
    /// Parse one line (for subscribers and tests).
    pub fn parse(s: &str) -> serde_json::Result<Self> {
        serde_json::from_str(s.trim_end())
    }
}

/// Cumulative totals the status line computes rates from.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Totals {
    pub datagrams: u64,
    pub frames: u64,
    pub position: u64,
    pub attitude: u64,
    pub rejected: u64,
    pub blocks: u64,
    /// Pilot measurements.
    pub pilots: u64,
}

impl Totals {
    pub fn from_link(c: &LinkCounters, blocks: u64, pilots: u64) -> Self {
        Self {
            datagrams: c.datagrams,
            frames: c.frames,
            position: c.position_accepted,
            attitude: c.attitude_accepted,
            rejected: c.rejected_total(),
            blocks,
            pilots,
        }
    }
}

/// A vehicle's or link's cumulative counts at the last status line.
#[derive(Debug, Clone, Copy, Default)]
struct Seen {
    frames: u64,
    lost: u64,
    position: u64,
    attitude: u64,
}

/// Fraction lost between two counts: lost / (lost + received).
fn loss(now: Seen, before: Seen) -> f64 {
    let lost = now.lost.saturating_sub(before.lost) as f64;
    let got = now.frames.saturating_sub(before.frames) as f64;
    if lost + got > 0.0 {
        lost / (lost + got)
    } else {
        0.0
    }
}

/// Builds status lines, turning cumulative totals into rates.
#[derive(Debug, Clone)]
pub struct StatusBuilder {
    last: Option<(Duration, Totals)>,
    /// Per vehicle (sysid, compid) and per link name, at the last line.
    vehicles_seen: HashMap<(u8, u8), Seen>,
    links_seen: HashMap<String, Seen>,
    /// Air time of one pilot (s).
    symbol_s: f64,
}

impl Default for StatusBuilder {
    fn default() -> Self {
        Self::new(&uavbeam_core::airtime::Airtime::default())
    }
}

impl StatusBuilder {
    /// A builder that counts pilots at `airtime.symbol_us` each.
    pub fn new(airtime: &uavbeam_core::airtime::Airtime) -> Self {
        StatusBuilder {
            last: None,
            vehicles_seen: HashMap::new(),
            links_seen: HashMap::new(),
            symbol_s: airtime.symbol_us * 1e-6,
        }
    }

    /// `now`: monotonic time; `t_us`: wall clock for the line.
    #[allow(clippy::too_many_arguments)]
    pub fn build(
        &mut self,
        now: Duration,
        t_us: u64,
        uptime: Duration,
        link: &LinkCounters,
        vehicles: &[VehicleStatus],
        totals: Totals,
        deadline_misses: u64,
        publish_errors: u64,
    ) -> StatusLine {
        let dt = match self.last {
            Some((t, _)) if now > t => (now - t).as_secs_f64(),
            _ => 0.0,
        };
        let rates = match self.last {
            Some((t, prev)) if now > t => {
                let dt = (now - t).as_secs_f64();
                let r = |a: u64, b: u64| a.saturating_sub(b) as f64 / dt;
                Rates {
                    datagrams_per_s: r(totals.datagrams, prev.datagrams),
                    frames_per_s: r(totals.frames, prev.frames),
                    position_per_s: r(totals.position, prev.position),
                    attitude_per_s: r(totals.attitude, prev.attitude),
                    rejected_per_s: r(totals.rejected, prev.rejected),
                    blocks_per_s: r(totals.blocks, prev.blocks),
                    pilots_per_s: r(totals.pilots, prev.pilots),
                    pilot_airtime: r(totals.pilots, prev.pilots) * self.symbol_s,
                }
            }
            _ => Rates::default(),
        };
        self.last = Some((now, totals));
        StatusLine {
            schema: SCHEMA_VERSION,
            t_us,
            uptime_s: uptime.as_secs_f64(),
            rates,
            rejections: RejectReason::ALL
                .iter()
                .map(|r| (r.as_str().to_string(), link.rejected_for(*r)))
                .collect(),
            deadline_misses,
            vehicles: self.vehicle_lines(vehicles, dt),
            publish_errors,
            vehicles_refused: 0,
            vehicles_waiting: 0,
            frontend: FrontendStatus::default(),
            links: Vec::new(),
            gcs_peers: link.gcs_peers,
            bus: None,
            array: None,
        }
    }

    /// Vehicle lines with their period loss and message rates (0 on the
    /// first line, and for a vehicle's first line).
    fn vehicle_lines(&mut self, vehicles: &[VehicleStatus], dt: f64) -> Vec<VehicleLine> {
        let mut seen = HashMap::with_capacity(vehicles.len());
        let lines = vehicles
            .iter()
            .map(|v| {
                let now = Seen { frames: v.frames_in, lost: v.seq_lost, position: v.position_accepted, attitude: v.attitude_accepted };
                let before = self.vehicles_seen.get(&(v.sysid, v.compid)).copied();
                seen.insert((v.sysid, v.compid), now);
                let rate = |a: u64, b: u64| if dt > 0.0 { a.saturating_sub(b) as f64 / dt } else { 0.0 };
                let (loss, position_per_s, attitude_per_s) = match before {
                    Some(b) => (loss(now, b), rate(now.position, b.position), rate(now.attitude, b.attitude)),
                    None => (0.0, 0.0, 0.0),
                };
                VehicleLine {
                    sysid: v.sysid,
                    compid: v.compid,
                    addr: v.addr.clone(),
                    link: v.link.to_string(),
                    silent_ms: v.silent_ms,
                    streams_confirmed: v.streams_confirmed,
                    frontend: None,
                    clock: v.clock.to_string(),
                    rejecting_ms: v.rejecting_ms,
                    rejecting_reason: v.rejecting_reason.map(str::to_string),
                    via: v.via.clone(),
                    seq_lost: v.seq_lost,
                    loss,
                    position_per_s,
                    attitude_per_s,
                    flight_time_s: Some(v.flight_time_s),
                    ..VehicleLine::default()
                }
            })
            .collect();
        // Only vehicles still listed are remembered (bounded by the table).
        self.vehicles_seen = seen;
        lines
    }

    /// The status line's `links`, with each link's loss over the period
    /// since the last call.
    pub fn links(&mut self, links: &[LinkStatus]) -> Vec<LinkLine> {
        let mut seen = HashMap::with_capacity(links.len());
        let lines = links
            .iter()
            .map(|l| {
                let cur = Seen { frames: l.frames_in, lost: l.seq_lost, ..Seen::default() };
                let before = self.links_seen.get(&l.name).copied();
                seen.insert(l.name.clone(), cur);
                LinkLine {
                    name: l.name.clone(),
                    kind: l.kind.to_string(),
                    role: l.role.to_string(),
                    state: l.state.to_string(),
                    peers: l.peers,
                    frames_in: l.frames_in,
                    frames_out: l.frames_out,
                    bytes_in: l.bytes_in,
                    errors: l.errors,
                    seq_lost: l.seq_lost,
                    loss: before.map_or(0.0, |b| loss(cur, b)),
                    forwarded: l.forwarded,
                    unroutable: l.unroutable,
                    duplicates: l.duplicates,
                }
            })
            .collect();
        self.links_seen = seen;
        lines
    }
}

// --------------------------------------------------------------- sinks --

/// Somewhere lines go.
pub trait Sink: Send {
    /// Send one newline-terminated line.
    fn send_line(&mut self, line: &str) -> io::Result<()>;
    fn describe(&self) -> String;
    /// Send a line knowing what it is (a sink that routes by type or
    /// vehicle, like the bus's, overrides this).
    fn send(&mut self, _line: &Line, text: &str) -> io::Result<()> {
        self.send_line(text)
    }
}

/// One UDP subscriber (non-blocking socket; one datagram per line).
#[derive(Debug)]
pub struct UdpSink {
    socket: UdpSocket,
    target: SocketAddr,
}

impl UdpSink {
    /// A sink to a unicast `target` (a broadcast address is refused).
    pub fn new(target: SocketAddr) -> io::Result<Self> {
        Self::with_broadcast(target, false)
    }

    /// A sink to `target`; with `allow_broadcast` it may be a broadcast
    /// address (the socket gets SO_BROADCAST).
    pub fn with_broadcast(target: SocketAddr, allow_broadcast: bool) -> io::Result<Self> {
        let bind: SocketAddr = if target.is_ipv4() {
            ([0, 0, 0, 0], 0).into()
        } else {
            (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
        };
        let socket = UdpSocket::bind(bind)?;
        if allow_broadcast {
            socket.set_broadcast(true)?;
        } else {
            // Only the kernel knows a subnet's broadcast address: connecting
            // a throwaway socket there fails (EACCES) without SO_BROADCAST,
            // where every send would fail later, counted and nothing else.
            // The sink itself stays unconnected so an absent subscriber's
            // ICMP errors are not reported as publish errors.
            let probe = UdpSocket::bind(bind)?;
            if let Err(e) = probe.connect(target) {
                if e.kind() == io::ErrorKind::PermissionDenied {
                    return Err(io::Error::new(
                        e.kind(),
                        format!("{target} is a broadcast address: set publish.allow_broadcast = true to publish to it"),
                    ));
                }
            }
        }
        socket.set_nonblocking(true)?;
        Ok(Self { socket, target })
    }
}

impl Sink for UdpSink {
    fn send_line(&mut self, line: &str) -> io::Result<()> {
        if line.len() > MAX_DATAGRAM {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "line too long for one datagram",
            ));
        }
        self.socket
            .send_to(line.as_bytes(), self.target)
            .map(|_| ())
    }
    fn describe(&self) -> String {
        format!("udp:{}", self.target)
    }
}

/// Standard output.
#[derive(Debug, Default)]
pub struct StdoutSink;

impl Sink for StdoutSink {
    fn send_line(&mut self, line: &str) -> io::Result<()> {
        let mut out = io::stdout().lock();
        out.write_all(line.as_bytes())?;
        out.flush()
    }
    fn describe(&self) -> String {
        "stdout".into()
    }
}

/// In-memory sink (tests, embedding).
#[derive(Debug, Clone, Default)]
pub struct MemorySink(pub Arc<Mutex<Vec<String>>>);

impl Sink for MemorySink {
    fn send_line(&mut self, line: &str) -> io::Result<()> {
        self.0
            .lock()
            .map_err(|_| io::Error::other("memory sink poisoned"))?
            .push(line.to_string());
        Ok(())
    }
    fn describe(&self) -> String {
        "memory".into()
    }
}

/// Fans lines out to every sink.
#[derive(Default)]
pub struct Publisher {
    sinks: Vec<Box<dyn Sink>>,
    lines: u64,
    errors: u64,
    buf: String,
}

impl std::fmt::Debug for Publisher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let sinks: Vec<String> = self.sinks.iter().map(|s| s.describe()).collect();
        f.debug_struct("Publisher")
            .field("sinks", &sinks)
            .field("lines", &self.lines)
            .field("errors", &self.errors)
            .finish()
    }
}

impl Publisher {
    pub fn new() -> Self {
        Self::default()
    }

    /// Sinks for the `[publish]` section (targets resolved now).
    pub fn from_config(cfg: &crate::config::PublishConfig) -> io::Result<Self> {
        let mut p = Self::new();
        for t in &cfg.targets {
            let addr = t.resolve()?;
            p.add(Box::new(UdpSink::with_broadcast(addr, cfg.allow_broadcast)?));
        }
        if cfg.stdout {
            p.add(Box::new(StdoutSink));
        }
        Ok(p)
    }

    pub fn add(&mut self, sink: Box<dyn Sink>) {
        self.sinks.push(sink);
    }

    /// Serialise once, send to every sink; returns the sinks that took it.
    pub fn publish(&mut self, line: &Line) -> usize {
        self.buf.clear();
        match serde_json::to_string(line) {
            Ok(s) => self.buf.push_str(&s),
            Err(e) => {
                self.errors += 1;
                tracing::error!(error = %e, "cannot serialise published line");
                return 0;
            }
        }
        self.buf.push('\n');
        let mut ok = 0;
        for sink in &mut self.sinks {
            match sink.send(line, &self.buf) {
                Ok(()) => ok += 1,
                Err(e) => {
                    self.errors += 1;
                    tracing::debug!(sink = %sink.describe(), error = %e, "publish failed");
                }
            }
        }
        self.lines += 1;
        ok
    }

    pub fn beam(&mut self, cmd: BeamCommand) -> usize {
        self.publish(&Line::Beam(cmd))
    }

    pub fn block(&mut self, detail: BlockDetail) -> usize {
        self.publish(&Line::Block(detail))
    }

    pub fn status(&mut self, status: StatusLine) -> usize {
        self.publish(&Line::Status(status))
    }

    /// Lines published (to any number of sinks).
    pub fn lines(&self) -> u64 {
        self.lines
    }

    /// Failed sends (per sink).
    pub fn errors(&self) -> u64 {
        self.errors
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn sample() -> BeamCommand {
        BeamCommand {
            schema: SCHEMA_VERSION,
            t_us: 1_700_000_000_123_456,
            sysid: 1,
            compid: 1,
            k: 42,
            scheme: "gpr-hybrid".into(),
            u: 0.1504,
            v: 0.0868,
            az_array_deg: 30.0,
            el_array_deg: 80.0,
            bearing_deg: 26.57,
            elevation_deg: 82.7,
            phase_codes: (0..64).map(|i| (i * 5 % 64) as u16).collect(),
            pilots: 292,
            iterations: 3,
            gain_pred: Some(0.97),
            se_pred: Some(11.2),
            estimate: Some("measured".into()),
            rounds: Some(4),
            overhead: Some(0.26),
            se_eff_pred: Some(8.29),
            se_eff_achieved: None,
            pred_enu_m: None,
            site: None,
            gps_age_ms: Some(20.0),
            enu_m: [10.0, 20.0, 175.0],
            lat_deg: -35.36,
            lon_deg: 149.16,
            alt_m: 784.0,
            gain_achieved: None,
            se_achieved: None,
            compute_us: None,
        }
    }

    #[test]
    fn beam_line_has_type_schema_and_round_trips() {
        let line = Line::Beam(sample());
        let s = serde_json::to_string(&line).expect("json");
        assert!(s.starts_with(&format!("{{\"type\":\"beam\",\"schema\":{SCHEMA_VERSION},")), "{s}");
        assert!(
            !s.contains("gain_achieved"),
            "absent optional fields are omitted"
        );
        assert_eq!(Line::parse(&s).expect("parse"), line);
        let mut with = sample();
        with.gain_achieved = Some(0.95);
        with.gain_pred = None;
        let s = serde_json::to_string(&Line::Beam(with.clone())).expect("json");
        assert!(s.contains("\"gain_achieved\":0.95") && s.contains("\"gain_pred\":null"));
        assert_eq!(Line::parse(&s).expect("parse"), Line::Beam(with));
    }

    #[test]
    fn status_rates_and_rejections() {
        let mut b = StatusBuilder::default();
        let mut c = LinkCounters::new();
        let s0 = b.build(
            Duration::ZERO,
            1,
            Duration::ZERO,
            &c,
            &[],
            Totals::from_link(&c, 0, 0),
            0,
            0,
        );
        assert_eq!(s0.rates, Rates::default());
        c.frames = 500;
        c.reject(RejectReason::BadCrc);
        c.reject(RejectReason::BadCrc);
        let s1 = b.build(
            Duration::from_secs(2),
            2,
            Duration::from_secs(2),
            &c,
            &[],
            Totals::from_link(&c, 200, 200),
            3,
            0,
        );
        assert_eq!(s1.rates.frames_per_s, 250.0);
        assert_eq!(s1.rates.blocks_per_s, 100.0);
        // 200 pilots in 2 s at 125/14 µs each: 0.089 % of the air.
        assert_eq!(s1.rates.pilots_per_s, 100.0);
        assert!((s1.rates.pilot_airtime - 100.0 * 125e-6 / 14.0).abs() < 1e-15, "{}", s1.rates.pilot_airtime);
        assert_eq!(s1.rates.rejected_per_s, 1.0);
        assert_eq!(s1.rejections["bad_crc"], 2);
        assert_eq!(s1.rejections.len(), RejectReason::ALL.len());
        let text = serde_json::to_string(&Line::Status(s1.clone())).expect("json");
        assert!(text.starts_with(&format!("{{\"type\":\"status\",\"schema\":{SCHEMA_VERSION},")), "{text}");
        assert_eq!(Line::parse(&text).expect("parse"), Line::Status(s1));
    }

    #[test]
    fn a_schema_2_status_line_still_reads_and_pilots_keep_their_name() {
        // Schema 2 called pilots per second `beams_per_s` and had no link
        // fields: read as pilots, the new fields empty.
        let old = r#"{"type":"status","schema":2,"t_us":1,"uptime_s":2.0,"rates":{"datagrams_per_s":1.0,"frames_per_s":2.0,"position_per_s":3.0,"attitude_per_s":4.0,"rejected_per_s":0.0,"blocks_per_s":100.0,"beams_per_s":48.0},"rejections":{},"deadline_misses":0,"vehicles":[{"sysid":1,"compid":1,"addr":"a","link":"up","silent_ms":1,"streams_confirmed":2}],"publish_errors":0}"#;
        let Ok(Line::Status(s)) = Line::parse(old) else { panic!("schema 2 line does not parse") };
        assert_eq!(s.rates.pilots_per_s, 48.0);
        assert!(s.links.is_empty());
        let v = &s.vehicles[0];
        assert_eq!((v.via.as_str(), v.seq_lost, v.loss, v.position_per_s, v.attitude_per_s), ("", 0, 0.0, 0.0, 0.0));
        let text = serde_json::to_string(&Line::Status(s)).expect("json");
        assert!(text.contains("\"pilots_per_s\":48.0") && !text.contains("beams_per_s"), "{text}");
        assert!(text.contains("\"links\":[]") && text.contains("\"via\":\"\""), "{text}");
    }

    #[test]
    fn publisher_fans_out_over_udp_and_memory() {
        let rx = UdpSocket::bind("127.0.0.1:0").expect("bind");
        rx.set_read_timeout(Some(Duration::from_secs(2)))
            .expect("timeout");
        let mem = MemorySink::default();
        let mut p = Publisher::new();
        p.add(Box::new(
            UdpSink::new(rx.local_addr().expect("addr")).expect("sink"),
        ));
        p.add(Box::new(mem.clone()));
        assert_eq!(p.beam(sample()), 2);
        let mut buf = [0u8; 65_536];
        let n = rx.recv(&mut buf).expect("datagram");
        let text = std::str::from_utf8(&buf[..n]).expect("utf8");
        assert!(text.ends_with('\n') && text.matches('\n').count() == 1);
        assert_eq!(Line::parse(text).expect("parse"), Line::Beam(sample()));
        assert_eq!(mem.0.lock().expect("lock")[0], text);
        assert_eq!((p.lines(), p.errors()), (1, 0));
    }
}
