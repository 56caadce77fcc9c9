//! Counters for everything the link does (monotonic since start).

use serde::Serialize;
use std::collections::BTreeMap;

use super::validate::RejectReason;

/// Link counters. Memory is bounded: per-message counts are only kept for
/// ids the dialect knows (unknown ids are rejected before they are counted).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct LinkCounters {
    pub datagrams: u64,
    pub bytes: u64,
    /// CRC-valid frames (before signing and content checks).
    pub frames: u64,
    pub frames_v1: u64,
    pub frames_v2: u64,
    pub frames_signed: u64,
    /// CRC-valid frames per message id.
    pub per_msg_id: BTreeMap<u32, u64>,
    /// Rejections per reason (see [`RejectReason`]); every reason is present.
    pub rejected: BTreeMap<&'static str, u64>,
    /// Frames from senders that are not vehicles (other GCSs, our own echo).
    pub ignored: u64,
    /// Ground-control stations heard (distinct sysid/compid whose HEARTBEAT
    /// said MAV_TYPE_GCS or MAV_AUTOPILOT_INVALID): never vehicles.
    pub gcs_peers: u64,
    pub position_accepted: u64,
    pub attitude_accepted: u64,
    pub vehicles_new: u64,
    pub vehicles_evicted: u64,
    /// Vehicles (distinct) refused at the full vehicle table.
    pub vehicles_refused: u64,
    pub reboots: u64,
    pub links_lost: u64,
    pub links_restored: u64,
    pub address_changes: u64,
    /// Times a second live source for a known vehicle was detected (and blocked).
    pub address_conflicts: u64,
    /// Position jumps accepted as a new anchor after persisting (see `JumpGate`).
    pub gate_reanchors: u64,
    /// Vehicle clock steps accepted as a new time base (see `ClockRules::step_frames`).
    pub clock_steps: u64,
    pub heartbeats_sent: u64,
    pub commands_sent: u64,
    pub command_retries: u64,
    pub command_acks: u64,
    /// COMMAND_ACKs with a result other than ACCEPTED / IN_PROGRESS.
    pub command_failures: u64,
    pub encode_errors: u64,
    #[serde(skip)]
    by_reason: [u64; RejectReason::ALL.len()],
}

impl LinkCounters {
    pub fn new() -> Self {
        let mut c = Self::default();
        for r in RejectReason::ALL {
            c.rejected.insert(r.as_str(), 0);
        }
        c
    }

    pub fn reject(&mut self, r: RejectReason) {
        self.by_reason[r.index()] += 1;
        *self.rejected.entry(r.as_str()).or_insert(0) += 1;
    }

    /// Rejections for one reason.
    pub fn rejected_for(&self, r: RejectReason) -> u64 {
        self.by_reason[r.index()]
    }

    /// Total rejections.
    pub fn rejected_total(&self) -> u64 {
        self.by_reason.iter().sum()
    }

    pub fn msg(&mut self, id: u32) {
        *self.per_msg_id.entry(id).or_insert(0) += 1;
    }

    /// Count for one message id.
    pub fn msg_count(&self, id: u32) -> u64 {
        self.per_msg_id.get(&id).copied().unwrap_or(0)
    }
}
