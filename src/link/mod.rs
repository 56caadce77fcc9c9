//! MAVLink link layer of the ground station.
//!
//! [`LinkState`] is a sans-I/O state machine: feed it datagrams with
//! [`LinkState::on_datagram`], call [`LinkState::tick`] for time-driven events
//! (link loss, eviction) and [`LinkState::poll`] for what to send
//! (heartbeats, stream requests and their retries). Time is passed in as a
//! monotonic [`Duration`] since an arbitrary origin, so the same code runs
//! live ([`task`]), in tlog replay and in unit tests without sockets.
//!
//! See `docs/mavlink.md` for the behaviour in protocol terms.

pub mod codec;
pub mod counters;
pub mod signing;
pub mod task;
pub mod validate;
pub mod vehicles;

use mavlink::dialects::common::{
    MavAutopilot, MavCmd, MavMessage, MavModeFlag, MavResult, MavState, MavType, COMMAND_ACK_DATA,
    COMMAND_LONG_DATA, HEARTBEAT_DATA,
};
use mavlink::{MavHeader, MavlinkVersion, SigningConfig, SigningData};
use serde::Serialize;
use std::net::SocketAddr;
use std::time::Duration;

pub use codec::{FrameError, RawFrame, Scanned};
pub use counters::LinkCounters;
pub use signing::SigningKey;
pub use validate::{Attitude, Position, RejectReason};
pub use vehicles::{
    ClockRules, GatePoint, GateVerdict, JumpGate, Stream, TimeVerdict, Vehicle, VehicleKey,
    VehicleStatus,
};

use vehicles::{StreamRequest, VehicleTable};

/// GLOBAL_POSITION_INT message id.
pub const MSG_GLOBAL_POSITION_INT: u32 = 33;
/// ATTITUDE message id.
pub const MSG_ATTITUDE: u32 = 30;
/// MAV_CMD_SET_MESSAGE_INTERVAL.
pub const CMD_SET_MESSAGE_INTERVAL: u32 = 511;

/// How the ground station announces itself in its HEARTBEAT.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum GsType {
    /// MAV_TYPE_ANTENNA_TRACKER (5).
    AntennaTracker,
    /// MAV_TYPE_GCS (6).
    Gcs,
}

impl GsType {
    pub fn mav_type(self) -> MavType {
        match self {
            Self::AntennaTracker => MavType::MAV_TYPE_ANTENNA_TRACKER,
            Self::Gcs => MavType::MAV_TYPE_GCS,
        }
    }
}

/// Link-layer settings (built from the `[mavlink]` config section).
#[derive(Debug, Clone)]
pub struct LinkConfig {
    pub gs_sysid: u8,
    pub gs_compid: u8,
    pub gs_type: GsType,
    /// Requested GLOBAL_POSITION_INT interval.
    pub position_interval: Duration,
    /// Requested ATTITUDE interval.
    pub attitude_interval: Duration,
    pub heartbeat_period: Duration,
    /// Silent heartbeat periods before a vehicle's link counts as lost.
    pub link_loss_heartbeats: u32,
    /// Retransmission period of an unacknowledged stream request.
    pub command_retry: Duration,
    pub clock: ClockRules,
    /// Outlier gate on positions.
    pub gate: JumpGate,
    /// Vehicle table capacity.
    pub max_vehicles: usize,
    /// Forget a vehicle silent for this long.
    pub evict_after: Duration,
    /// MAVLink 2 signing secret: incoming signed frames are verified and
    /// outgoing frames signed.
    pub signing_key: Option<SigningKey>,
    /// Reject unsigned frames (needs `signing_key`).
    pub require_signed: bool,
    /// Signing link id for our outgoing frames.
    pub signing_link_id: u8,
}

impl Default for LinkConfig {
    fn default() -> Self {
        Self {
            gs_sysid: 250,
            gs_compid: 190,
            gs_type: GsType::AntennaTracker,
            position_interval: Duration::from_millis(50),
            attitude_interval: Duration::from_millis(20),
            heartbeat_period: Duration::from_secs(1),
            link_loss_heartbeats: 5,
            command_retry: Duration::from_secs(1),
            clock: ClockRules::default(),
            gate: JumpGate::default(),
            max_vehicles: 64,
            evict_after: Duration::from_secs(600),
            signing_key: None,
            require_signed: false,
            signing_link_id: 0,
        }
    }
}

impl LinkConfig {
    /// Time without any valid frame after which a vehicle is lost.
    pub fn link_loss_after(&self) -> Duration {
        self.heartbeat_period * self.link_loss_heartbeats
    }
}

/// Accepted telemetry, in SI units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum TelemetryData {
    Position(Position),
    Attitude(Attitude),
}

impl TelemetryData {
    /// The message's own timestamp (vehicle clock).
    pub fn time_boot_ms(&self) -> u32 {
        match self {
            Self::Position(p) => p.time_boot_ms,
            Self::Attitude(a) => a.time_boot_ms,
        }
    }
}

/// What happened on the link.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkEvent {
    /// Validated telemetry; `rx` is the receive time (the `now` passed in),
    /// the message's own `time_boot_ms` is inside `data`.
    Telemetry {
        vehicle: VehicleKey,
        rx: Duration,
        data: TelemetryData,
    },
    /// First contact with a vehicle.
    VehicleNew {
        vehicle: VehicleKey,
        addr: SocketAddr,
    },
    /// `time_boot_ms` went backwards: the vehicle rebooted (new time base;
    /// streams are requested again).
    VehicleRebooted { vehicle: VehicleKey },
    /// No valid frame for `link_loss_heartbeats` heartbeat periods.
    LinkLost {
        vehicle: VehicleKey,
        silent_for: Duration,
    },
    /// A lost vehicle was heard again.
    LinkRestored {
        vehicle: VehicleKey,
        silent_for: Duration,
    },
    /// Silent for `evict_after` (or displaced from a full table): forgotten.
    VehicleEvicted { vehicle: VehicleKey },
    /// A stream request was answered (`accepted` = MAV_RESULT_ACCEPTED).
    StreamRequestAcked {
        vehicle: VehicleKey,
        msg_id: u32,
        result: MavResult,
        accepted: bool,
    },
    /// Something was not used; `field` names the offending field for content
    /// rejections.
    Rejected {
        vehicle: Option<VehicleKey>,
        reason: RejectReason,
        field: Option<&'static str>,
    },
}

/// What an outgoing datagram is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutgoingKind {
    Heartbeat,
    StreamRequest { msg_id: u32, attempt: u32 },
}

/// A datagram to send.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Outgoing {
    pub addr: SocketAddr,
    pub bytes: Vec<u8>,
    pub kind: OutgoingKind,
}

/// The link state machine (see the module docs).
pub struct LinkState {
    cfg: LinkConfig,
    vehicles: VehicleTable,
    counters: LinkCounters,
    seq: u8,
    next_heartbeat: Duration,
    signing: Option<SigningData>,
}

impl std::fmt::Debug for LinkState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LinkState")
            .field("cfg", &self.cfg)
            .field("vehicles", &self.vehicles.len())
            .field("counters", &self.counters)
            .finish_non_exhaustive()
    }
}

impl LinkState {
    pub fn new(cfg: LinkConfig) -> Self {
        let signing = cfg.signing_key.as_ref().map(|k| {
            SigningData::from_config(SigningConfig::new(
                *k.bytes(),
                cfg.signing_link_id,
                true,
                !cfg.require_signed,
            ))
        });
        Self {
            cfg,
            vehicles: VehicleTable::default(),
            counters: LinkCounters::new(),
            seq: 0,
            next_heartbeat: Duration::ZERO,
            signing,
        }
    }

    pub fn config(&self) -> &LinkConfig {
        &self.cfg
    }

    pub fn counters(&self) -> &LinkCounters {
        &self.counters
    }

    pub fn vehicle(&self, key: &VehicleKey) -> Option<&Vehicle> {
        self.vehicles.get(key)
    }

    pub fn vehicle_count(&self) -> usize {
        self.vehicles.len()
    }

    /// Status snapshot of every vehicle, sorted by key.
    pub fn vehicle_status(&self, now: Duration) -> Vec<VehicleStatus> {
        self.vehicles
            .keys_sorted()
            .iter()
            .filter_map(|k| self.vehicles.get(k))
            .map(|v| VehicleStatus {
                sysid: v.key.sysid,
                compid: v.key.compid,
                addr: v.addr.to_string(),
                link: if v.lost { "lost" } else { "up" },
                silent_ms: now.saturating_sub(v.last_rx).as_millis() as u64,
                streams_confirmed: v.streams_confirmed,
                requests_pending: v.requests.len(),
            })
            .collect()
    }

    /// Process one received datagram.
    pub fn on_datagram(&mut self, now: Duration, src: SocketAddr, data: &[u8]) -> Vec<LinkEvent> {
        self.on_datagram_record(now, src, data, |_| {})
    }

    /// Like [`Self::on_datagram`], handing every complete frame (CRC-valid or of
    /// an unknown message id, before signing and content checks) to `record`,
    /// e.g. a tlog writer.
    pub fn on_datagram_record(
        &mut self,
        now: Duration,
        src: SocketAddr,
        data: &[u8],
        mut record: impl FnMut(&[u8]),
    ) -> Vec<LinkEvent> {
        let mut events = Vec::new();
        self.counters.datagrams += 1;
        self.counters.bytes += data.len() as u64;
        for item in codec::scan(data) {
            match item {
                Scanned::Bad { error, .. } => self.reject(&mut events, None, error.into(), None),
                Scanned::Unknown(f) => {
                    record(f.bytes);
                    let key = VehicleKey {
                        sysid: f.sysid,
                        compid: f.compid,
                    };
                    let known = self.vehicles.get(&key).map(|_| key);
                    self.reject(&mut events, known, RejectReason::UnknownMessage, None);
                }
                Scanned::Frame(f) => {
                    record(f.bytes);
                    self.on_frame(now, src, &f, &mut events);
                }
            }
        }
        events
    }

    fn reject(
        &mut self,
        events: &mut Vec<LinkEvent>,
        vehicle: Option<VehicleKey>,
        reason: RejectReason,
        field: Option<&'static str>,
    ) {
        self.counters.reject(reason);
        events.push(LinkEvent::Rejected {
            vehicle,
            reason,
            field,
        });
    }

    fn on_frame(
        &mut self,
        now: Duration,
        src: SocketAddr,
        f: &RawFrame<'_>,
        events: &mut Vec<LinkEvent>,
    ) {
        let c = &mut self.counters;
        c.frames += 1;
        match f.version {
            MavlinkVersion::V1 => c.frames_v1 += 1,
            MavlinkVersion::V2 => c.frames_v2 += 1,
        }
        if f.signed {
            c.frames_signed += 1;
        }
        c.msg(f.msg_id);
        let key = VehicleKey {
            sysid: f.sysid,
            compid: f.compid,
        };
        let known = self.vehicles.get(&key).map(|_| key);

        // Signing policy: nothing below (not even the reply address) is
        // learned from a frame that fails it.
        if let Some(sd) = &self.signing {
            if f.signed {
                if !f.signature_valid(sd) {
                    return self.reject(events, known, RejectReason::BadSignature, None);
                }
            } else if self.cfg.require_signed {
                return self.reject(events, known, RejectReason::Unsigned, None);
            }
        } else if self.cfg.require_signed {
            // No key to verify with: nothing can pass.
            return self.reject(events, known, RejectReason::Unsigned, None);
        }

        let msg = match f.parse() {
            Ok(m) => m,
            Err(e) => {
                tracing::debug!(msg_id = f.msg_id, error = %e, "undecodable MAVLink payload");
                return self.reject(events, known, RejectReason::ParseError, None);
            }
        };
        if key.sysid == self.cfg.gs_sysid && key.compid == self.cfg.gs_compid {
            self.counters.ignored += 1;
            return;
        }

        if known.is_none() {
            let makes_vehicle = match &msg {
                MavMessage::HEARTBEAT(h) => h.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID,
                MavMessage::GLOBAL_POSITION_INT(_) | MavMessage::ATTITUDE(_) => true,
                _ => false,
            };
            if !makes_vehicle {
                self.counters.ignored += 1;
                return;
            }
            if self.vehicles.len() >= self.cfg.max_vehicles {
                match self.vehicles.longest_lost() {
                    Some(old) => {
                        self.vehicles.remove(&old);
                        self.counters.vehicles_evicted += 1;
                        events.push(LinkEvent::VehicleEvicted { vehicle: old });
                    }
                    None => return self.reject(events, None, RejectReason::TableFull, None),
                }
            }
            let mut v = Vehicle::new(key, src, now);
            v.requests = self.stream_requests();
            self.vehicles.insert(v);
            self.counters.vehicles_new += 1;
            tracing::info!(vehicle = %key, %src, "new vehicle");
            events.push(LinkEvent::VehicleNew {
                vehicle: key,
                addr: src,
            });
        }

        let requests = self.stream_requests();
        let hold = self.cfg.heartbeat_period;
        let Some(v) = self.vehicles.get_mut(&key) else {
            return;
        };
        if v.addr != src {
            // One vehicle, two live sources: a spoofer (or a redundant link).
            // The established address keeps the vehicle; the other is blocked
            // while the established one is heard within a heartbeat period.
            let current_live = !v.lost && now.saturating_sub(v.last_rx) < hold;
            let flipped_back = v
                .prev_addr
                .is_some_and(|(prev, at)| prev == src && now.saturating_sub(at) < hold);
            if flipped_back && current_live {
                tracing::warn!(vehicle = %key, established = %src, other = %v.addr,
                    "two sources for one vehicle: keeping the established address, blocking the other");
                v.blocked_addr = Some(v.addr);
                v.addr = src;
                v.prev_addr = None;
                self.counters.address_conflicts += 1;
            } else if v.blocked_addr == Some(src) && current_live {
                return self.reject(events, Some(key), RejectReason::AddressConflict, None);
            } else {
                tracing::info!(vehicle = %key, old = %v.addr, new = %src, "vehicle address changed");
                v.prev_addr = Some((v.addr, now));
                if v.blocked_addr == Some(src) {
                    v.blocked_addr = None;
                }
                v.addr = src;
                self.counters.address_changes += 1;
            }
        }
        if v.lost {
            let silent_for = now.saturating_sub(v.last_rx);
            v.lost = false;
            // The vehicle may have rebooted unseen while we were cut off:
            // asking again is cheap and idempotent.
            v.requests = requests.clone();
            self.counters.links_restored += 1;
            tracing::info!(vehicle = %key, ?silent_for, "link restored");
            events.push(LinkEvent::LinkRestored {
                vehicle: key,
                silent_for,
            });
        }
        v.last_rx = v.last_rx.max(now);

        match msg {
            MavMessage::HEARTBEAT(h) => v.mav_type = Some(h.mavtype as u32),
            MavMessage::GLOBAL_POSITION_INT(m) => match validate::position(&m) {
                Ok(p) => self.telemetry(
                    events,
                    key,
                    now,
                    Stream::Position,
                    TelemetryData::Position(p),
                    requests,
                ),
                Err(bad) => self.reject(events, Some(key), bad.reason, Some(bad.field)),
            },
            MavMessage::ATTITUDE(m) => match validate::attitude(&m) {
                Ok(a) => self.telemetry(
                    events,
                    key,
                    now,
                    Stream::Attitude,
                    TelemetryData::Attitude(a),
                    requests,
                ),
                Err(bad) => self.reject(events, Some(key), bad.reason, Some(bad.field)),
            },
            MavMessage::COMMAND_ACK(ack) => self.on_command_ack(events, key, now, &ack),
            _ => {}
        }
    }

    fn telemetry(
        &mut self,
        events: &mut Vec<LinkEvent>,
        key: VehicleKey,
        now: Duration,
        stream: Stream,
        data: TelemetryData,
        requests: Vec<StreamRequest>,
    ) {
        let rules = self.cfg.clock;
        let gate = self.cfg.gate;
        let Some(v) = self.vehicles.get_mut(&key) else {
            return;
        };
        // Outlier gate before the clock: a gated fix teaches the clock nothing.
        let point = match data {
            TelemetryData::Position(p) => Some(GatePoint {
                lat_deg: p.lat_deg,
                lon_deg: p.lon_deg,
                alt_m: p.alt_msl_m,
                rx: now,
            }),
            TelemetryData::Attitude(_) => None,
        };
        let mut reanchor = false;
        if let Some(p) = point {
            match v.gate.check(p, &gate, rules.stale_after) {
                GateVerdict::Accept => {}
                GateVerdict::Reanchor => reanchor = true,
                GateVerdict::Reject => {
                    return self.reject(events, Some(key), RejectReason::PositionJump, Some("lat/lon/alt"))
                }
            }
        }
        let verdict = v.clock.check(stream, data.time_boot_ms(), now, &rules);
        if let (Some(p), false) = (point, matches!(verdict, TimeVerdict::Reject(_))) {
            v.gate.accepted(p);
            if reanchor {
                self.counters.gate_reanchors += 1;
                tracing::warn!(vehicle = %key, "position jump persisted: accepted as the new track anchor");
            }
        }
        match verdict {
            TimeVerdict::Reject(reason) => {
                return self.reject(events, Some(key), reason, Some("time_boot_ms"))
            }
            TimeVerdict::Rebooted => {
                v.requests = requests;
                v.streams_confirmed = 0;
                self.counters.reboots += 1;
                tracing::warn!(vehicle = %key, "vehicle rebooted (time_boot_ms went backwards)");
                events.push(LinkEvent::VehicleRebooted { vehicle: key });
            }
            TimeVerdict::Accept => {}
        }
        match stream {
            Stream::Position => self.counters.position_accepted += 1,
            Stream::Attitude => self.counters.attitude_accepted += 1,
        }
        events.push(LinkEvent::Telemetry {
            vehicle: key,
            rx: now,
            data,
        });
    }

    fn on_command_ack(
        &mut self,
        events: &mut Vec<LinkEvent>,
        key: VehicleKey,
        now: Duration,
        ack: &COMMAND_ACK_DATA,
    ) {
        if ack.command != MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL {
            return;
        }
        // MAVLink 1 acks carry no target (parsed as 0).
        if ack.target_system != 0 && ack.target_system != self.cfg.gs_sysid {
            return;
        }
        self.counters.command_acks += 1;
        let retry = self.cfg.command_retry;
        let Some(v) = self.vehicles.get_mut(&key) else {
            return;
        };
        let Some(head) = v.requests.first_mut() else {
            return; // a late duplicate
        };
        if head.attempts == 0 {
            return; // not sent yet: this ack is not for it
        }
        let msg_id = head.msg_id;
        match ack.result {
            MavResult::MAV_RESULT_IN_PROGRESS | MavResult::MAV_RESULT_TEMPORARILY_REJECTED => {
                head.next_send = Some(now + retry);
                return;
            }
            MavResult::MAV_RESULT_ACCEPTED => v.streams_confirmed += 1,
            other => {
                self.counters.command_failures += 1;
                tracing::warn!(vehicle = %key, msg_id, result = ?other, "stream request refused");
            }
        }
        v.requests.remove(0);
        events.push(LinkEvent::StreamRequestAcked {
            vehicle: key,
            msg_id,
            result: ack.result,
            accepted: ack.result == MavResult::MAV_RESULT_ACCEPTED,
        });
    }

    fn stream_requests(&self) -> Vec<StreamRequest> {
        let us = |d: Duration| u32::try_from(d.as_micros()).unwrap_or(u32::MAX);
        vec![
            StreamRequest {
                msg_id: MSG_GLOBAL_POSITION_INT,
                interval_us: us(self.cfg.position_interval),
                attempts: 0,
                next_send: None,
            },
            StreamRequest {
                msg_id: MSG_ATTITUDE,
                interval_us: us(self.cfg.attitude_interval),
                attempts: 0,
                next_send: None,
            },
        ]
    }

    /// Time-driven events: link loss and eviction.
    pub fn tick(&mut self, now: Duration) -> Vec<LinkEvent> {
        let mut events = Vec::new();
        let loss_after = self.cfg.link_loss_after();
        for key in self.vehicles.keys_sorted() {
            let Some(v) = self.vehicles.get_mut(&key) else {
                continue;
            };
            let silent_for = now.saturating_sub(v.last_rx);
            if silent_for >= self.cfg.evict_after {
                self.vehicles.remove(&key);
                self.counters.vehicles_evicted += 1;
                tracing::info!(vehicle = %key, ?silent_for, "vehicle forgotten");
                events.push(LinkEvent::VehicleEvicted { vehicle: key });
            } else if !v.lost && silent_for >= loss_after {
                v.lost = true;
                self.counters.links_lost += 1;
                tracing::warn!(vehicle = %key, ?silent_for, "link lost");
                events.push(LinkEvent::LinkLost {
                    vehicle: key,
                    silent_for,
                });
            }
        }
        events
    }

    /// Datagrams due at `now`: a HEARTBEAT to every distinct vehicle address
    /// once per heartbeat period, and the head stream request of each live
    /// vehicle (first transmission or retry).
    pub fn poll(&mut self, now: Duration) -> Vec<Outgoing> {
        let mut out = Vec::new();
        if !self.vehicles.is_empty() && now >= self.next_heartbeat {
            let mut addrs: Vec<SocketAddr> = self.vehicles.iter().map(|v| v.addr).collect();
            addrs.sort();
            addrs.dedup();
            let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                custom_mode: 0,
                mavtype: self.cfg.gs_type.mav_type(),
                autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
                base_mode: MavModeFlag::empty(),
                system_status: MavState::MAV_STATE_ACTIVE,
                mavlink_version: 3,
            });
            for addr in addrs {
                if let Some(bytes) = self.encode(&hb) {
                    self.counters.heartbeats_sent += 1;
                    out.push(Outgoing {
                        addr,
                        bytes,
                        kind: OutgoingKind::Heartbeat,
                    });
                }
            }
            // Stay on the grid unless we fell behind by more than a period.
            let next = self.next_heartbeat + self.cfg.heartbeat_period;
            self.next_heartbeat = if next > now {
                next
            } else {
                now + self.cfg.heartbeat_period
            };
        }
        let retry = self.cfg.command_retry;
        for key in self.vehicles.keys_sorted() {
            let Some(v) = self.vehicles.get(&key) else {
                continue;
            };
            if v.lost {
                continue;
            }
            let Some(r) = v.requests.first().copied() else {
                continue;
            };
            if r.next_send.is_some_and(|t| now < t) {
                continue;
            }
            let addr = v.addr;
            let cmd = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                param1: r.msg_id as f32,
                param2: r.interval_us as f32,
                param3: 0.0,
                param4: 0.0,
                param5: 0.0,
                param6: 0.0,
                param7: 0.0, // 0 = stream to the flight stack's default address
                command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                target_system: key.sysid,
                target_component: key.compid,
                confirmation: u8::try_from(r.attempts).unwrap_or(u8::MAX),
            });
            let Some(bytes) = self.encode(&cmd) else {
                continue;
            };
            self.counters.commands_sent += 1;
            if r.attempts > 0 {
                self.counters.command_retries += 1;
            }
            if let Some(head) = self
                .vehicles
                .get_mut(&key)
                .and_then(|v| v.requests.first_mut())
            {
                head.attempts += 1;
                head.next_send = Some(now + retry);
            }
            out.push(Outgoing {
                addr,
                bytes,
                kind: OutgoingKind::StreamRequest {
                    msg_id: r.msg_id,
                    attempt: r.attempts + 1,
                },
            });
        }
        out
    }

    fn encode(&mut self, msg: &MavMessage) -> Option<Vec<u8>> {
        let header = MavHeader {
            system_id: u32::from(self.cfg.gs_sysid),
            component_id: self.cfg.gs_compid,
            sequence: self.seq,
        };
        match codec::encode_v2(header, msg, self.signing.as_ref()) {
            Ok(b) => {
                self.seq = self.seq.wrapping_add(1);
                Some(b)
            }
            Err(e) => {
                self.counters.encode_errors += 1;
                tracing::error!(error = %e, "cannot encode MAVLink message");
                None
            }
        }
    }
}
