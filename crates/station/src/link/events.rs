//! What the link reports (accepted telemetry, vehicle life cycle, rejections) and what it asks to send.
use super::validate::{Attitude, Position, RejectReason};
use mavlink::dialects::common::MavResult;
use super::peer::Peer;
use serde::Serialize;
use std::time::Duration;
use uavbeam_core::vehicle::VehicleKey;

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
        addr: Peer,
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
    /// rejections, `value` its value as received (wire units; the message
    /// id for unknown and undecodable messages).
    Rejected {
        vehicle: Option<VehicleKey>,
        reason: RejectReason,
        field: Option<&'static str>,
        value: Option<f64>,
    },
}

/// What an outgoing datagram is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutgoingKind {
    Heartbeat,
    StreamRequest { msg_id: u32, attempt: u32 },
}

/// A datagram (or, on a stream link, a frame) to send.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Outgoing {
    pub addr: Peer,
    pub bytes: Vec<u8>,
    pub kind: OutgoingKind,
}

