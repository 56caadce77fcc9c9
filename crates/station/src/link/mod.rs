//! The MAVLink link layer of the ground station: frame codec, validation, vehicle table, the sans-I/O state machine, its tokio task and the tlog recorder.
//!
//! [`LinkState`] is a sans-I/O state machine: feed it datagrams with
//! [`LinkState::on_datagram`], call [`LinkState::tick`] for time-driven events
//! (link loss, eviction) and [`LinkState::poll`] for what to send
//! (heartbeats, stream requests and their retries). Time is passed in as a
//! monotonic [`Duration`] since an arbitrary origin, so the same code runs
//! live ([`task`]), in tlog replay and in unit tests without sockets.
//!
//! Links other than the first UDP socket (`udpout`, `tcp`, `tcpin`, serial,
//! GCS links to forward to) run in [`transport`] tasks; stream links go
//! through the sans-I/O [`framer`]; [`endpoint`] parses their connection
//! strings, [`peer`] names who a frame came from, [`routing`] decides where
//! a GCS's frames go.
//!
//! See `docs/mavlink.md` for the behaviour in protocol terms.

pub mod address;
pub mod codec;
pub mod config;
pub mod counters;
pub mod endpoint;
pub mod events;
pub mod framer;
pub mod line;
pub mod peer;
pub mod routing;
pub mod signing;
pub mod state;
pub mod task;
pub mod tlog;
pub mod to_tracker;
pub mod transport;
pub mod validate;
pub mod vehicles;

pub use address::HostPort;
pub use codec::{FrameError, RawFrame, Scanned};
pub use config::{GsType, LinkConfig};
pub use counters::LinkCounters;
pub use endpoint::Endpoint;
pub use line::LinkLine;
pub use peer::{Peer, PeerAddr};
pub use events::{LinkEvent, Outgoing, OutgoingKind, TelemetryData};
pub use signing::SigningKey;
pub use state::{LinkInStats, LinkState};
pub use to_tracker::{Heard, ToTracker};
pub use validate::{Attitude, Position, RejectReason};
pub use vehicles::{ClockRules, GatePoint, GateVerdict, JumpGate, Rejecting, Stream, TimeVerdict, Vehicle, VehicleKey, VehicleStatus};

/// GLOBAL_POSITION_INT message id.
pub const MSG_GLOBAL_POSITION_INT: u32 = 33;
/// ATTITUDE message id.
pub const MSG_ATTITUDE: u32 = 30;
/// MAV_CMD_SET_MESSAGE_INTERVAL.
pub const CMD_SET_MESSAGE_INTERVAL: u32 = 511;

