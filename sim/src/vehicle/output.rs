//! What the simulated vehicle emits: datagrams with their destination and content, and its counters.
use serde::Serialize;
use std::time::Duration;
use uavbeam_core::motion::TruthState;

/// Where an outgoing datagram goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Dest {
    /// The ground station (`--gcs`).
    Gcs,
    /// The truth channel (`--truth`).
    Truth,
}

/// What an outgoing datagram carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum OutKind {
    Heartbeat,
    Position,
    Attitude,
    CommandAck,
    /// SIM_STATE (+ NAMED_VALUE_FLOAT `UA_HAT` in the same datagram).
    Truth,
}

/// One datagram to send.
#[derive(Debug, Clone, PartialEq)]
pub struct Outgoing {
    pub dest: Dest,
    pub kind: OutKind,
    /// The instant the content describes (vehicle start clock).
    pub t: Duration,
    pub bytes: Vec<u8>,
    /// For truth datagrams: the true state that was encoded (for tests).
    pub truth: Option<TruthState>,
}

/// Counters of one vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct VehicleStats {
    pub heartbeats: u64,
    pub positions: u64,
    pub attitudes: u64,
    pub command_acks: u64,
    pub truth: u64,
    /// Telemetry datagrams lost on the way out (`--loss`).
    pub tx_lost: u64,
    /// GLOBAL_POSITION_INT not sent because of a GPS outage.
    pub positions_suppressed: u64,
    pub rx_datagrams: u64,
    /// Datagrams from the GS lost on the way in (`--loss`).
    pub rx_lost: u64,
    /// Bytes that formed no valid frame.
    pub rx_bad: u64,
    /// Datagrams that arrived while the vehicle was rebooting.
    pub rx_while_rebooting: u64,
    pub commands: u64,
    /// Commands addressed to another system or component.
    pub commands_not_for_us: u64,
    pub reboots: u64,
    pub encode_errors: u64,
}

/// For the log: what the counters mean, in one line.
impl std::fmt::Display for VehicleStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "sent {} heartbeats, {} positions ({} held back by GPS outages), {} attitudes, {} command acks, {} truth, {} lost on the way out; received {} datagrams ({} lost, {} bad, {} while rebooting), {} commands ({} not for us); {} reboots, {} encode errors",
            self.heartbeats,
            self.positions,
            self.positions_suppressed,
            self.attitudes,
            self.command_acks,
            self.truth,
            self.tx_lost,
            self.rx_datagrams,
            self.rx_lost,
            self.rx_bad,
            self.rx_while_rebooting,
            self.commands,
            self.commands_not_for_us,
            self.reboots,
            self.encode_errors
        )
    }
}
