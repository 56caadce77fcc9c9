//! The link state machine: datagrams and time in, link events and datagrams to send out (sans-I/O).
use super::codec::{self, RawFrame, Scanned};
use super::peer::Peer;
use super::routing::{Routes, SeqTracker};
use super::config::LinkConfig;
use super::counters::LinkCounters;
use super::events::{LinkEvent, Outgoing, OutgoingKind, TelemetryData};
use super::validate::{self, RejectReason};
use super::vehicles::{ClockRules, GateVerdict, GatePoint, Rejecting, Stream, StreamRequest, TimeVerdict, Vehicle, VehicleStatus, VehicleTable};
use super::{MSG_ATTITUDE, MSG_GLOBAL_POSITION_INT};
use mavlink::dialects::common::{
    MavAutopilot, MavCmd, MavMessage, MavModeFlag, MavResult, MavState, MavType, COMMAND_ACK_DATA, COMMAND_LONG_DATA, HEARTBEAT_DATA,
};
use mavlink::{MavHeader, MavlinkVersion, SigningConfig, SigningData};
use std::collections::BTreeSet;
use std::time::Duration;
use uavbeam_core::vehicle::VehicleKey;

/// The link state machine (see the module docs).
pub struct LinkState {
    cfg: LinkConfig,
    vehicles: VehicleTable,
    counters: LinkCounters,
    seq: u8,
    next_heartbeat: Duration,
    signing: Option<SigningData>,
    /// One bit per (sysid, compid): refused at the full table at least once.
    refused_keys: Box<[u64; 1024]>,
    /// One bit per (sysid, compid): a ground-control station (its HEARTBEAT
    /// said MAV_TYPE_GCS or MAV_AUTOPILOT_INVALID), never a vehicle.
    gcs_keys: Box<[u64; 1024]>,
    /// Per link (by index): what arrived on it.
    links: Vec<LinkInStats>,
    seq_in: SeqTracker,
    routes: Routes,
    /// Peers that get our HEARTBEAT without being a vehicle's address
    /// (a `udpout` or `tcp` link's far end, a GCS on a forward link).
    standing: BTreeSet<Peer>,
    /// The latest `now` passed in (for the rejection log's rate limit).
    now: Duration,
    reject_log: RejectLog,
}

/// What arrived on one link, as the link layer saw it (the transport adds
/// what it sent and its connection state).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize)]
pub struct LinkInStats {
    /// CRC-valid frames (and complete frames of unknown message ids).
    pub frames_in: u64,
    pub bytes_in: u64,
    /// Bad regions (noise, bad CRC, truncated frames).
    pub errors: u64,
    /// Frames missing from the senders' sequence numbers (cumulative).
    pub seq_lost: u64,
}

/// Rate limit of the DEBUG line per rejected frame: at most
/// [`REJECT_LOG_PER_S`] per reason per second, the rest counted and
/// reported with the next line of that reason.
const REJECT_LOG_PER_S: u32 = 5;

#[derive(Debug, Clone, Copy, Default)]
struct ReasonLog {
    window: Duration,
    logged: u32,
    suppressed: u64,
}

#[derive(Debug, Clone, Default)]
struct RejectLog {
    by_reason: [ReasonLog; RejectReason::ALL.len()],
}

impl RejectLog {
    /// Whether to log now, and how many were suppressed since the last line.
    fn admit(&mut self, reason: RejectReason, now: Duration) -> Option<u64> {
        let r = &mut self.by_reason[reason.index()];
        if now >= r.window + Duration::from_secs(1) || (r.window.is_zero() && r.logged == 0) {
            r.window = now;
            r.logged = 0;
        }
        if r.logged < REJECT_LOG_PER_S {
            r.logged += 1;
            Some(std::mem::take(&mut r.suppressed))
        } else {
            r.suppressed += 1;
            None
        }
    }
}

fn key_bit(key: VehicleKey) -> (usize, u64) {
    let i = (usize::from(key.sysid) << 8) | usize::from(key.compid);
    (i / 64, 1u64 << (i % 64))
}

/// A HEARTBEAT from a ground-control station (QGroundControl, MAVProxy,
/// Mission Planner, another GS): MAV_TYPE_GCS, or no autopilot.
fn is_gcs_heartbeat(h: &HEARTBEAT_DATA) -> bool {
    h.mavtype == MavType::MAV_TYPE_GCS || h.autopilot == MavAutopilot::MAV_AUTOPILOT_INVALID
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
            refused_keys: Box::new([0; 1024]),
            gcs_keys: Box::new([0; 1024]),
            links: Vec::new(),
            seq_in: SeqTracker::default(),
            routes: Routes::default(),
            standing: BTreeSet::new(),
            now: Duration::ZERO,
            reject_log: RejectLog::default(),
        }
    }

    /// What arrived on each link so far (index = link; links never heard
    /// from may be missing at the end).
    pub fn link_stats(&self) -> &[LinkInStats] {
        &self.links
    }

    fn link_mut(&mut self, link: u16) -> &mut LinkInStats {
        let i = usize::from(link);
        if self.links.len() <= i {
            self.links.resize(i + 1, LinkInStats::default());
        }
        &mut self.links[i]
    }

    /// Where each (sysid, compid) was last heard (for routing a GCS's frames).
    pub fn routes(&self) -> &Routes {
        &self.routes
    }

    /// `peer` gets our HEARTBEAT every period from now on, vehicle or not
    /// (the far end of a `udpout` or `tcp` link, a GCS).
    pub fn add_standing_peer(&mut self, peer: Peer) {
        self.standing.insert(peer);
    }

    /// `peer` is gone (its connection closed): no more heartbeats, no routes to it.
    pub fn remove_peer(&mut self, peer: Peer) {
        self.standing.remove(&peer);
        self.routes.forget_peer(peer);
    }

    /// Whether `key` announced itself as a ground-control station.
    pub fn is_gcs(&self, key: &VehicleKey) -> bool {
        let (w, b) = key_bit(*key);
        self.gcs_keys[w] & b != 0
    }

    /// Count and log (once per station) a ground-control station; `false`
    /// when it was already known.
    fn mark_gcs(&mut self, key: VehicleKey, src: Peer) -> bool {
        let (w, b) = key_bit(key);
        if self.gcs_keys[w] & b != 0 {
            return false;
        }
        self.gcs_keys[w] |= b;
        self.counters.gcs_peers += 1;
        tracing::info!(sysid = key.sysid, compid = key.compid, %src, "ground-control station heard (not a vehicle: no stream requests, no track)");
        true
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
                link_index: v.addr.link,
                frames_in: v.frames_in,
                seq_lost: v.seq_lost,
                position_accepted: v.position_accepted,
                attitude_accepted: v.attitude_accepted,
                flight_time_s: now.saturating_sub(v.first_seen).as_secs_f64(),
                ..clock_status(v, now, &self.cfg.clock)
            })
            .collect()
    }

    /// Process one received datagram (or a run of whole frames from a
    /// stream link's framer). A bare `SocketAddr` is a peer of link 0.
    pub fn on_datagram(&mut self, now: Duration, src: impl Into<Peer>, data: &[u8]) -> Vec<LinkEvent> {
        self.on_datagram_record(now, src, data, |_| {})
    }

    /// Like [`Self::on_datagram`], handing every complete frame (CRC-valid or of
    /// an unknown message id, before signing and content checks) to `record`,
    /// e.g. a tlog writer.
    pub fn on_datagram_record(
        &mut self,
        now: Duration,
        src: impl Into<Peer>,
        data: &[u8],
        mut record: impl FnMut(&[u8]),
    ) -> Vec<LinkEvent> {
        let src = src.into();
        let mut events = Vec::new();
        self.now = self.now.max(now);
        self.counters.datagrams += 1;
        self.counters.bytes += data.len() as u64;
        self.link_mut(src.link).bytes_in += data.len() as u64;
        for item in codec::scan(data) {
            match item {
                Scanned::Bad { error, .. } => {
                    self.link_mut(src.link).errors += 1;
                    self.reject(&mut events, None, error.into(), None, None);
                }
                Scanned::Unknown(f) => {
                    record(f.bytes);
                    self.count_seq(src, &f);
                    let key = VehicleKey {
                        sysid: f.sysid,
                        compid: f.compid,
                    };
                    let known = self.vehicles.get(&key).map(|_| key);
                    self.reject(&mut events, known, RejectReason::UnknownMessage, None, Some(f64::from(f.msg_id)));
                }
                Scanned::Frame(f) => {
                    record(f.bytes);
                    self.count_seq(src, &f);
                    self.on_frame(now, src, &f, &mut events);
                }
            }
        }
        events
    }

    /// Count a complete frame on its link, learn its route, and count the
    /// frames its sequence number says were lost before it (for the link
    /// and, if it is one, the vehicle).
    fn count_seq(&mut self, src: Peer, f: &RawFrame<'_>) {
        if f.sysid == self.cfg.gs_sysid && f.compid == self.cfg.gs_compid {
            return; // our own frames echoed back: not a sender's stream
        }
        self.routes.learn(f.sysid, f.compid, src);
        let lost = self.seq_in.observe(src.link, f.sysid, f.compid, f.seq);
        let l = self.link_mut(src.link);
        l.frames_in += 1;
        l.seq_lost += lost;
        let key = VehicleKey { sysid: f.sysid, compid: f.compid };
        if let Some(v) = self.vehicles.get_mut(&key) {
            v.frames_in += 1;
            v.seq_lost += lost;
        }
    }

    fn reject(
        &mut self,
        events: &mut Vec<LinkEvent>,
        vehicle: Option<VehicleKey>,
        reason: RejectReason,
        field: Option<&'static str>,
        value: Option<f64>,
    ) {
        self.counters.reject(reason);
        if tracing::enabled!(tracing::Level::DEBUG) {
            if let Some(suppressed) = self.reject_log.admit(reason, self.now) {
                let who = vehicle.map_or_else(|| "-".to_string(), |k| k.to_string());
                let what = match (field, value) {
                    (Some(f), Some(v)) => format!("{f}={v}"),
                    (Some(f), None) => f.to_string(),
                    (None, Some(v)) => format!("msg_id={v}"),
                    (None, None) => String::new(),
                };
                tracing::debug!(vehicle = %who, %reason, field = %what, suppressed, "frame rejected");
            }
        }
        events.push(LinkEvent::Rejected {
            vehicle,
            reason,
            field,
            value,
        });
    }

    /// One complete, CRC-valid frame: count it, apply the signing policy,
    /// decode it, admit or follow its vehicle, then act on the message.
    fn on_frame(&mut self, now: Duration, src: Peer, f: &RawFrame<'_>, events: &mut Vec<LinkEvent>) {
        self.count_frame(f);
        let key = VehicleKey { sysid: f.sysid, compid: f.compid };
        let known = self.vehicles.get(&key).map(|_| key);
        // Signing policy: nothing below (not even the reply address) is
        // learned from a frame that fails it.
        if let Err(reason) = self.signing_verdict(f) {
            return self.reject(events, known, reason, None, None);
        }
        let msg = match f.parse() {
            Ok(m) => m,
            Err(e) => {
                tracing::debug!(msg_id = f.msg_id, error = %e, "undecodable MAVLink payload");
                return self.reject(events, known, RejectReason::ParseError, None, Some(f64::from(f.msg_id)));
            }
        };
        if key.sysid == self.cfg.gs_sysid && key.compid == self.cfg.gs_compid {
            self.counters.ignored += 1;
            return;
        }
        // Ground-control stations are peers, not vehicles: no track, no
        // stream requests, not in the vehicle list (nor as lost).
        if self.is_gcs(&key) {
            self.counters.ignored += 1;
            return;
        }
        if let MavMessage::HEARTBEAT(h) = &msg {
            if is_gcs_heartbeat(h) {
                self.mark_gcs(key, src);
                self.counters.ignored += 1;
                if known.is_some() {
                    // It sent telemetry before it said what it is.
                    self.vehicles.remove(&key);
                    self.counters.vehicles_evicted += 1;
                    events.push(LinkEvent::VehicleEvicted { vehicle: key });
                }
                return;
            }
        }
        if known.is_none() && !self.admit(now, src, key, &msg, events) {
            return;
        }
        if !self.follow_source(now, src, key, events) {
            return;
        }
        let requests = self.stream_requests();
        self.restore_if_lost(now, key, &requests, events);
        self.on_message(now, key, msg, requests, events);
    }

    fn count_frame(&mut self, f: &RawFrame<'_>) {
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
    }

    /// Whether the frame passes the signing policy.
    fn signing_verdict(&self, f: &RawFrame<'_>) -> Result<(), RejectReason> {
        match &self.signing {
            Some(sd) if f.signed && !f.signature_valid(sd) => Err(RejectReason::BadSignature),
            Some(_) if !f.signed && self.cfg.require_signed => Err(RejectReason::Unsigned),
            Some(_) => Ok(()),
            // No key to verify with: nothing can pass when signing is required.
            None if self.cfg.require_signed => Err(RejectReason::Unsigned),
            None => Ok(()),
        }
    }

    /// First frame of an unknown vehicle: admit it if the message makes a
    /// vehicle (an autopilot heartbeat or telemetry), making room in a full
    /// table by evicting the longest-lost one. Whether it is now known.
    fn admit(&mut self, now: Duration, src: Peer, key: VehicleKey, msg: &MavMessage, events: &mut Vec<LinkEvent>) -> bool {
        let makes_vehicle = match msg {
            MavMessage::HEARTBEAT(h) => !is_gcs_heartbeat(h),
            MavMessage::GLOBAL_POSITION_INT(_) | MavMessage::ATTITUDE(_) => true,
            _ => false,
        };
        if !makes_vehicle {
            self.counters.ignored += 1;
            return false;
        }
        if self.vehicles.len() >= self.cfg.max_vehicles {
            match self.vehicles.longest_lost() {
                Some(old) => {
                    self.vehicles.remove(&old);
                    self.counters.vehicles_evicted += 1;
                    events.push(LinkEvent::VehicleEvicted { vehicle: old });
                }
                None => {
                    self.refuse_at_full_table(key);
                    self.reject(events, None, RejectReason::TableFull, None, None);
                    return false;
                }
            }
        }
        let mut v = Vehicle::new(key, src, now);
        v.requests = self.stream_requests();
        self.vehicles.insert(v);
        self.counters.vehicles_new += 1;
        tracing::info!(vehicle = %key, %src, "new vehicle");
        events.push(LinkEvent::VehicleNew { vehicle: key, addr: src });
        true
    }

    /// Count a vehicle refused at the full table (once per vehicle) and say
    /// so, rate-limited: the 1st, 2nd, 4th, 8th, … vehicle refused.
    fn refuse_at_full_table(&mut self, key: VehicleKey) {
        let (word, bit) = key_bit(key);
        if self.refused_keys[word] & bit != 0 {
            return;
        }
        self.refused_keys[word] |= bit;
        self.counters.vehicles_refused += 1;
        if self.counters.vehicles_refused.is_power_of_two() {
            tracing::warn!(vehicle = %key, max_vehicles = self.cfg.max_vehicles, refused = self.counters.vehicles_refused,
                "vehicle table full (no lost vehicle to displace): new vehicle refused, its frames dropped");
        }
    }

    /// A known vehicle's frame from `src`: follow an address change, or
    /// block a second live source. Whether the frame may be used.
    fn follow_source(&mut self, now: Duration, src: Peer, key: VehicleKey, events: &mut Vec<LinkEvent>) -> bool {
        let hold = self.cfg.heartbeat_period;
        let Some(v) = self.vehicles.get_mut(&key) else {
            return false;
        };
        if v.addr == src {
            return true;
        }
        // One vehicle, two live sources: a spoofer (or a redundant link).
        // The established address keeps the vehicle; the other is blocked
        // while the established one is heard within a heartbeat period.
        let current_live = !v.lost && now.saturating_sub(v.last_rx) < hold;
        let flipped_back = v.prev_addr.is_some_and(|(prev, at)| prev == src && now.saturating_sub(at) < hold);
        if flipped_back && current_live {
            tracing::warn!(vehicle = %key, established = %src, other = %v.addr,
                "two sources for one vehicle: keeping the established address, blocking the other");
            v.blocked_addr = Some(v.addr);
            v.addr = src;
            v.prev_addr = None;
            self.counters.address_conflicts += 1;
        } else if v.blocked_addr == Some(src) && current_live {
            self.reject(events, Some(key), RejectReason::AddressConflict, None, None);
            return false;
        } else {
            tracing::info!(vehicle = %key, old = %v.addr, new = %src, "vehicle address changed");
            v.prev_addr = Some((v.addr, now));
            if v.blocked_addr == Some(src) {
                v.blocked_addr = None;
            }
            v.addr = src;
            self.counters.address_changes += 1;
        }
        true
    }

    /// A frame from a lost vehicle restores its link; a frame of any known
    /// vehicle refreshes its last-heard time.
    fn restore_if_lost(&mut self, now: Duration, key: VehicleKey, requests: &[StreamRequest], events: &mut Vec<LinkEvent>) {
        let Some(v) = self.vehicles.get_mut(&key) else {
            return;
        };
        if v.lost {
            let silent_for = now.saturating_sub(v.last_rx);
            v.lost = false;
            // The vehicle may have rebooted unseen while we were cut off:
            // asking again is cheap and idempotent.
            v.requests = requests.to_vec();
            self.counters.links_restored += 1;
            tracing::info!(vehicle = %key, silent_ms = silent_for.as_millis() as u64, "link restored");
            events.push(LinkEvent::LinkRestored { vehicle: key, silent_for });
        }
        v.last_rx = v.last_rx.max(now);
    }

    /// Act on a decoded message of a known vehicle.
    fn on_message(&mut self, now: Duration, key: VehicleKey, msg: MavMessage, requests: Vec<StreamRequest>, events: &mut Vec<LinkEvent>) {
        match msg {
            MavMessage::HEARTBEAT(h) => {
                if let Some(v) = self.vehicles.get_mut(&key) {
                    v.mav_type = Some(h.mavtype as u32);
                }
            }
            MavMessage::GLOBAL_POSITION_INT(m) => match validate::position(&m) {
                Ok(p) => self.telemetry(events, key, now, Stream::Position, TelemetryData::Position(p), requests),
                Err(bad) => self.reject(events, Some(key), bad.reason, Some(bad.field), Some(bad.value)),
            },
            MavMessage::ATTITUDE(m) => match validate::attitude(&m) {
                Ok(a) => self.telemetry(events, key, now, Stream::Attitude, TelemetryData::Attitude(a), requests),
                Err(bad) => self.reject(events, Some(key), bad.reason, Some(bad.field), Some(bad.value)),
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
                    return self.reject(events, Some(key), RejectReason::PositionJump, Some("lat/lon/alt"), None)
                }
            }
        }
        let run_before = v.clock.rejecting(stream);
        let verdict = v.clock.check(stream, data.time_boot_ms(), now, &rules);
        clock_alarm(v, stream, run_before, verdict, now, &rules);
        if let (Some(p), true) = (point, verdict.accepted()) {
            v.gate.accepted(p);
            if reanchor {
                self.counters.gate_reanchors += 1;
                tracing::warn!(vehicle = %key, "position jump persisted: accepted as the new track anchor");
            }
        }
        match verdict {
            TimeVerdict::Reject(reason) => {
                return self.reject(events, Some(key), reason, Some("time_boot_ms"), Some(f64::from(data.time_boot_ms())))
            }
            TimeVerdict::Rebooted => {
                v.requests = requests;
                v.streams_confirmed = 0;
                self.counters.reboots += 1;
                tracing::warn!(vehicle = %key, "vehicle rebooted (time_boot_ms went backwards)");
                events.push(LinkEvent::VehicleRebooted { vehicle: key });
            }
            TimeVerdict::Stepped { by_ms } => {
                // A new time base like a reboot's (the service re-times on
                // the same event), but the vehicle did not restart: its
                // streams stay as requested.
                self.counters.clock_steps += 1;
                tracing::warn!(vehicle = %key, %stream, step_ms = by_ms, "vehicle clock stepped: frames agreeing on a new transit delay accepted as a new time base");
                events.push(LinkEvent::VehicleRebooted { vehicle: key });
            }
            TimeVerdict::Accept => {}
        }
        match stream {
            Stream::Position => {
                self.counters.position_accepted += 1;
                v.position_accepted += 1;
            }
            Stream::Attitude => {
                self.counters.attitude_accepted += 1;
                v.attitude_accepted += 1;
            }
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
        self.now = self.now.max(now);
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
                tracing::info!(vehicle = %key, silent_ms = silent_for.as_millis() as u64, "vehicle forgotten");
                events.push(LinkEvent::VehicleEvicted { vehicle: key });
            } else if !v.lost && silent_for >= loss_after {
                v.lost = true;
                self.counters.links_lost += 1;
                tracing::warn!(vehicle = %key, silent_ms = silent_for.as_millis() as u64, "link lost");
                events.push(LinkEvent::LinkLost {
                    vehicle: key,
                    silent_for,
                });
            }
        }
        events
    }

    /// Datagrams due at `now`: a HEARTBEAT to every distinct vehicle address
    /// and standing peer once per heartbeat period, and the head stream
    /// request of each live vehicle (first transmission or retry).
    pub fn poll(&mut self, now: Duration) -> Vec<Outgoing> {
        let mut out = Vec::new();
        if !(self.vehicles.is_empty() && self.standing.is_empty()) && now >= self.next_heartbeat {
            let mut addrs: Vec<Peer> = self.vehicles.iter().map(|v| v.addr).chain(self.standing.iter().copied()).collect();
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

/// The rate-limited WARN while a stream's frames are all rejected by the
/// clock (stale, out of order, ahead) for over `rejecting_after`, and the INFO
/// when one is accepted again.
fn clock_alarm(v: &mut Vehicle, stream: Stream, before: Option<Rejecting>, verdict: TimeVerdict, now: Duration, rules: &ClockRules) {
    let key = v.key;
    match (before, v.clock.rejecting(stream)) {
        (Some(run), None) if verdict.accepted() && run.warned > 0 => {
            let rejected_ms = now.saturating_sub(run.since).as_millis() as u64;
            tracing::info!(vehicle = %key, %stream, rejected_ms, "telemetry accepted again after its clock rejected it");
        }
        (_, Some(run)) => {
            // WARNs at 1, 2, 4 … 64 s, then every 64 s.
            let due = rules.rejecting_after.mul_f64(f64::from(1u32 << run.warned.min(6)));
            let due = if run.warned > 6 { due * (run.warned - 5) } else { due };
            if run.duration() > due {
                tracing::warn!(vehicle = %key, %stream, reason = %run.reason, rejected_ms = run.duration().as_millis() as u64,
                    "every frame of this stream rejected by the message clock: the tracker is blind to it");
                v.clock.mark_warned(stream);
            }
        }
        _ => {}
    }
}

/// The clock fields of a vehicle's status: `"rejecting"` while a stream's
/// run of rejections is longer than `rejecting_after` and still going (a
/// rejected frame within `rejecting_after`).
fn clock_status(v: &Vehicle, now: Duration, rules: &ClockRules) -> VehicleStatus {
    let worst = [Stream::Position, Stream::Attitude]
        .into_iter()
        .filter_map(|s| v.clock.rejecting(s))
        .filter(|r| now.saturating_sub(r.last_rx) <= rules.rejecting_after)
        .max_by_key(|r| r.duration());
    let flagged = worst.filter(|r| r.duration() > rules.rejecting_after);
    VehicleStatus {
        clock: if flagged.is_some() { "rejecting" } else { "ok" },
        rejecting_ms: worst.map_or(0, |r| r.duration().as_millis() as u64),
        rejecting_reason: flagged.map(|r| r.reason.as_str()),
        ..VehicleStatus::default()
    }
}
