//! What the dashboard's handlers share ([`App`]: the state, the latest [`Snapshot`], the counters) and how a snapshot is made.
use crate::state::{MonitorState, MonitorView};
use axum::extract::ws::Utf8Bytes;
use std::sync::atomic::AtomicU64;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::watch;

/// Dashboard tunables.
#[derive(Debug, Clone, Copy)]
pub struct WebOptions {
    /// How often a snapshot is built and offered to the clients.
    pub snapshot_period: Duration,
    /// A client that has not taken a snapshot for this long is disconnected.
    pub stall_timeout: Duration,
}

impl Default for WebOptions {
    fn default() -> Self {
        WebOptions { snapshot_period: Duration::from_millis(50), stall_timeout: Duration::from_secs(5) }
    }
}

/// One snapshot: the view and its JSON, serialised once for every client.
#[derive(Debug)]
pub struct Snapshot {
    pub seq: u64,
    pub view: MonitorView,
    pub json: Utf8Bytes,
}

/// Dashboard counters (in `/api/health`).
#[derive(Debug, Default)]
pub struct WebCounters {
    pub clients: AtomicU64,
    pub clients_total: AtomicU64,
    pub snapshots_sent: AtomicU64,
    /// Snapshots a client never saw because a newer one replaced them first.
    pub snapshots_superseded: AtomicU64,
    /// Clients disconnected for not keeping up within `stall_timeout`.
    pub stalled_disconnects: AtomicU64,
}

/// What the handlers share.
#[derive(Clone)]
pub struct App {
    pub state: Arc<Mutex<MonitorState>>,
    pub latest: watch::Receiver<Arc<Snapshot>>,
    pub counters: Arc<WebCounters>,
    pub opts: WebOptions,
    pub epoch: Instant,
    pub listen: String,
}

/// Wall-clock ms now (the page turns monitor times into wall times with it).
fn wall_ms() -> f64 {
    uavbeam_station::clock::unix_time_ms()
}

/// The snapshot message: `{"type":"snapshot","seq":…,"wall_ms":…,"view":{…}}`.
pub fn snapshot(seq: u64, view: MonitorView) -> Snapshot {
    let msg = serde_json::json!({ "type": "snapshot", "seq": seq, "wall_ms": wall_ms(), "view": &view });
    Snapshot { seq, view, json: Utf8Bytes::from(msg.to_string()) }
}
