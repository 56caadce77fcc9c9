//! The simulated vehicle's schedule: its telemetry streams and their intervals, the events due, and the seeds and time conversions they use.
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::time::Duration;

// The message ids of the vehicle's streams and events (here, below the
// vehicle that sends them, so the schedule needs nothing from it).
/// HEARTBEAT message id.
pub const MSG_HEARTBEAT: u32 = 0;
/// ATTITUDE message id.
pub const MSG_ATTITUDE: u32 = 30;
/// GLOBAL_POSITION_INT message id.
pub const MSG_GLOBAL_POSITION_INT: u32 = 33;
/// SIM_STATE message id.
pub const MSG_SIM_STATE: u32 = 108;
/// NAMED_VALUE_FLOAT message id.
pub const MSG_NAMED_VALUE_FLOAT: u32 = 251;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum StreamId {
    Heartbeat,
    Position,
    Attitude,
}

/// The random stream a vehicle's flight draws from (its mission's
/// Gauss–Markov noise): `uavbeam-sim mission` tables use it to give the same
/// trajectory as the vehicle with this seed.
pub fn flight_rng(vehicle_seed: u64) -> ChaCha8Rng {
    rng(vehicle_seed, 0)
}

impl StreamId {
    pub(super) fn from_msg_id(id: u32) -> Option<Self> {
        match id {
            MSG_HEARTBEAT => Some(Self::Heartbeat),
            MSG_GLOBAL_POSITION_INT => Some(Self::Position),
            MSG_ATTITUDE => Some(Self::Attitude),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, Copy)]
pub(super) struct Stream {
    pub(super) default: Duration,
    /// `None` = disabled.
    pub(super) interval: Option<Duration>,
    pub(super) next_due: Duration,
    pub(super) last_sent: Option<Duration>,
}

impl Stream {
    pub(super) fn new(default: Duration, start: Duration) -> Self {
        Self {
            default,
            interval: Some(default),
            next_due: start,
            last_sent: None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub(super) enum Event {
    // Declaration order = order of events due at the same instant.
    Reboot,
    Egi,
    Truth,
    Stream(u8),
    /// A delayed telemetry message arrives (SPEC §9 latency).
    Release,
}

/// Per-vehicle seed derived from the run seed and the sysid (SplitMix64), so
/// that every vehicle of a fleet flies its own reproducible trajectory.
pub fn vehicle_seed(seed: u64, sysid: u8) -> u64 {
    let mut z = seed ^ (u64::from(sysid) << 56) ^ 0x9E37_79B9_7F4A_7C15;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

pub(super) fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

pub(super) fn secs(d: Duration) -> f64 {
    d.as_secs_f64()
}

pub(super) fn dur(s: f64) -> Duration {
    Duration::try_from_secs_f64(s.max(0.0)).unwrap_or(Duration::MAX)
}
