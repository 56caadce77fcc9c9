//! One MAVLink link's state and traffic ([`LinkLine`]): the link task's snapshot of it and, as is, its entry in a status line's `links`.
use serde::{Deserialize, Serialize};

/// One MAVLink link: what the link task keeps of it, and its line in a status line (`links`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkLine {
    /// The connection string, e.g. "tcpin:0.0.0.0:5760".
    pub name: String,
    /// "udpin" | "udpout" | "tcp" | "tcpin" | "serial".
    pub kind: String,
    /// "vehicles" | "gcs" (a `--forward` link) | "bus".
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
    /// Fraction of frames lost over the last status period (0 in the link
    /// task's snapshot: the status builder computes it per period).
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
