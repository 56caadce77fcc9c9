//! Link-layer settings: how the ground station announces itself, the stream rates it requests, liveness, clock and gate rules, capacity and signing.
use super::signing::SigningKey;
use super::vehicles::{ClockRules, JumpGate};
use mavlink::dialects::common::MavType;
use serde::Serialize;
use std::time::Duration;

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
#[derive(Debug, Clone, PartialEq)]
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

