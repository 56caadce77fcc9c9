//! The dashboard's WebSocket (`/ws`): each client gets the latest snapshot at its own pace — it sends `next` when it has taken one, snapshots it is too slow for are skipped (counted), and a client that takes none for the stall timeout is disconnected with a log line.
use super::app::App;
use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{ConnectInfo, State};
use axum::response::Response;
use std::net::SocketAddr;
use std::sync::atomic::Ordering;
use tokio::time::Instant;

pub async fn upgrade(ws: WebSocketUpgrade, State(app): State<App>, ConnectInfo(peer): ConnectInfo<SocketAddr>) -> Response {
    ws.on_upgrade(move |socket| client(socket, app, peer))
}

/// One snapshot in flight at a time: the newest is sent when the client has
/// said `next` for the previous one (so nothing queues in the browser, and
/// what it shows is never older than one snapshot period plus its own pace).
async fn client(mut socket: WebSocket, app: App, peer: SocketAddr) {
    let c = app.counters.clone();
    c.clients.fetch_add(1, Ordering::Relaxed);
    c.clients_total.fetch_add(1, Ordering::Relaxed);
    tracing::info!("dashboard: client {peer} connected");
    let stall = app.opts.stall_timeout;
    let mut latest = app.latest.clone();
    latest.mark_changed();
    let mut last_seq: Option<u64> = None;
    // Some(t): a snapshot sent at t is waiting for the client's `next`.
    let mut awaiting: Option<Instant> = None;
    let why = loop {
        match awaiting {
            None => tokio::select! {
                changed = latest.changed() => {
                    if changed.is_err() {
                        break "monitor stopping";
                    }
                    let snap = latest.borrow_and_update().clone();
                    if let Some(prev) = last_seq {
                        c.snapshots_superseded.fetch_add(snap.seq.saturating_sub(prev + 1), Ordering::Relaxed);
                    }
                    last_seq = Some(snap.seq);
                    match tokio::time::timeout(stall, socket.send(Message::Text(snap.json.clone()))).await {
                        Ok(Ok(())) => {
                            c.snapshots_sent.fetch_add(1, Ordering::Relaxed);
                            awaiting = Some(Instant::now());
                        }
                        Ok(Err(_)) => break "gone",
                        Err(_) => break stalled(&app, peer),
                    }
                }
                msg = socket.recv() => match msg {
                    None | Some(Err(_)) | Some(Ok(Message::Close(_))) => break "closed",
                    Some(Ok(_)) => {}
                },
            },
            Some(sent) => tokio::select! {
                msg = socket.recv() => match msg {
                    None | Some(Err(_)) | Some(Ok(Message::Close(_))) => break "closed",
                    Some(Ok(Message::Text(t))) if t.as_str().trim() == "next" => awaiting = None,
                    Some(Ok(_)) => {}
                },
                _ = tokio::time::sleep_until(sent + stall) => break stalled(&app, peer),
            },
        }
    };
    c.clients.fetch_sub(1, Ordering::Relaxed);
    tracing::info!("dashboard: client {peer} disconnected ({why})");
}

fn stalled(app: &App, peer: SocketAddr) -> &'static str {
    app.counters.stalled_disconnects.fetch_add(1, Ordering::Relaxed);
    tracing::warn!("dashboard: client {peer} took no snapshot for {:.1} s: disconnected", app.opts.stall_timeout.as_secs_f64());
    "stalled"
}
