//! The dashboard's JSON API: `/api/health`, `/api/vehicles`, `/api/vehicles/{sysid}/{compid}` (with its plot history), `/api/alerts` — views of the latest snapshot (docs/dashboard.md).
use super::app::App;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde_json::json;
use std::sync::atomic::Ordering;

/// The GS header and the dashboard's own counters.
pub async fn health(State(app): State<App>) -> Json<serde_json::Value> {
    let snap = app.latest.borrow().clone();
    let c = &app.counters;
    Json(json!({
        "listen": app.listen,
        "monitor_uptime_s": app.epoch.elapsed().as_secs_f64(),
        "snapshot_seq": snap.seq,
        "snapshot_period_ms": app.opts.snapshot_period.as_secs_f64() * 1e3,
        "gs": snap.view.gs,
        "vehicles": snap.view.vehicles.len(),
        "vehicles_live": snap.view.vehicles.iter().filter(|v| v.data.is_some()).count(),
        "alerts": snap.view.alerts.len(),
        "web": {
            "clients": c.clients.load(Ordering::Relaxed),
            "clients_total": c.clients_total.load(Ordering::Relaxed),
            "snapshots_sent": c.snapshots_sent.load(Ordering::Relaxed),
            "snapshots_superseded": c.snapshots_superseded.load(Ordering::Relaxed),
            "stalled_disconnects": c.stalled_disconnects.load(Ordering::Relaxed),
            "stall_timeout_s": app.opts.stall_timeout.as_secs_f64(),
        },
    }))
}

/// Every vehicle's row.
pub async fn vehicles(State(app): State<App>) -> Json<serde_json::Value> {
    let snap = app.latest.borrow().clone();
    Json(json!({ "now": snap.view.now, "vehicles": snap.view.vehicles }))
}

/// One vehicle's row and its plot samples (`history`, oldest first).
pub async fn vehicle(State(app): State<App>, Path((sysid, compid)): Path<(u8, u8)>) -> Response {
    let snap = app.latest.borrow().clone();
    let Some(row) = snap.view.vehicles.iter().find(|v| v.sysid == sysid && v.compid == compid) else {
        return (StatusCode::NOT_FOUND, Json(json!({ "error": format!("no vehicle {sysid}/{compid}") }))).into_response();
    };
    let history = app.state.lock().ok().and_then(|s| s.history(sysid, compid)).unwrap_or_default();
    Json(json!({ "now": snap.view.now, "vehicle": row, "history": history })).into_response()
}

/// Raised alerts and the latest cleared ones.
pub async fn alerts(State(app): State<App>) -> Json<serde_json::Value> {
    let snap = app.latest.borrow().clone();
    Json(json!({ "now": snap.view.now, "active": snap.view.alerts, "cleared": snap.view.alerts_cleared }))
}
