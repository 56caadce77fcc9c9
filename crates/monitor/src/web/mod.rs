//! `uavbeam monitor --web HOST:PORT`: the operator dashboard — an HTTP server (axum) with the embedded page, a JSON API and a WebSocket of the latest snapshot, fed by the monitor's line sources.
//!
//! One task owns [`MonitorState`] behind a mutex held only to ingest a line
//! or build a view: the sources feed it through a channel, and every
//! `snapshot_period` it builds the view, serialises it once and puts it in a
//! `watch` — the latest snapshot, which each WebSocket client takes at its own
//! pace ([`ws`]). No client can slow the state task.
pub mod api;
pub mod app;
pub mod ws;

pub use app::{App, Snapshot, WebCounters, WebOptions};

use crate::source::{self, Received};
use crate::state::{MonitorConfig, MonitorState};
use anyhow::Context;
use app::snapshot;
use axum::http::header;
use axum::response::IntoResponse;
use axum::routing::get;
use axum::Router;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use tokio::sync::{mpsc, watch};

macro_rules! asset {
    ($name:literal, $mime:literal) => {
        get(|| async { ([(header::CONTENT_TYPE, $mime), (header::CACHE_CONTROL, "no-cache")], include_bytes!(concat!("assets/", $name)).as_slice()).into_response() })
    };
}

/// The routes: the page and its files, the API, the WebSocket.
pub fn router(app: App) -> Router {
    Router::new()
        .route("/", asset!("index.html", "text/html; charset=utf-8"))
        .route("/app.js", asset!("app.js", "text/javascript; charset=utf-8"))
        .route("/style.css", asset!("style.css", "text/css; charset=utf-8"))
        .route("/vendor/uPlot.iife.min.js", asset!("vendor/uPlot.iife.min.js", "text/javascript; charset=utf-8"))
        .route("/vendor/uPlot.min.css", asset!("vendor/uPlot.min.css", "text/css; charset=utf-8"))
        .route("/vendor/uPlot.LICENSE", asset!("vendor/uPlot.LICENSE", "text/plain; charset=utf-8"))
        .route("/api/health", get(api::health))
        .route("/api/vehicles", get(api::vehicles))
        .route("/api/vehicles/{sysid}/{compid}", get(api::vehicle))
        .route("/api/alerts", get(api::alerts))
        .route("/ws", get(ws::upgrade))
        .with_state(app)
}

/// Where the dashboard's lines come from.
pub enum Source {
    /// The published UDP stream, on this bound socket.
    Udp(std::net::UdpSocket),
    /// The fleet on the bus at this url.
    Bus(String),
}

/// Serve the dashboard on `web` from `source` until `duration` or Ctrl-C.
pub fn run(source: Source, listen: String, web: SocketAddr, cfg: MonitorConfig, opts: WebOptions, duration: Option<Duration>) -> anyhow::Result<()> {
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().context("cannot start the runtime")?;
    rt.block_on(async move {
        let listener = tokio::net::TcpListener::bind(web).await.with_context(|| format!("cannot serve the dashboard on {web}"))?;
        let bound = listener.local_addr()?;
        eprintln!("monitor: listening on {listen}");
        eprintln!("monitor: dashboard on http://{bound}/");
        let (tx, rx) = mpsc::channel::<Received>(4096);
        let epoch = Instant::now();
        let state = Arc::new(Mutex::new(MonitorState::new(cfg)));
        let first = { state.lock().map_err(|_| anyhow::anyhow!("monitor state poisoned"))?.view(0.0) };
        let (latest_tx, latest) = watch::channel(Arc::new(snapshot(0, first)));
        let app = App { state: state.clone(), latest, counters: Arc::default(), opts, epoch, listen };
        match source {
            Source::Udp(sock) => {
                sock.set_nonblocking(true)?;
                let udp = tokio::net::UdpSocket::from_std(sock)?;
                tokio::spawn(async move {
                    if let Err(e) = source::udp_lines(udp, tx).await {
                        tracing::error!("monitor: the UDP source stopped: {e}");
                    }
                });
            }
            Source::Bus(url) => {
                tokio::spawn(async move {
                    if let Err(e) = source::bus_lines(url, tx).await {
                        tracing::error!("monitor: the bus source stopped: {e:#}");
                    }
                });
            }
        }
        tokio::spawn(state_task(state, rx, latest_tx, epoch, opts.snapshot_period));
        let server = axum::serve(listener, router(app).into_make_service_with_connect_info::<SocketAddr>());
        let stop = async move {
            match duration {
                Some(d) => tokio::time::sleep(d).await,
                None => {
                    let _ = tokio::signal::ctrl_c().await;
                }
            }
        };
        // Not a graceful shutdown: open WebSockets would hold it forever.
        tokio::select! {
            r = std::future::IntoFuture::into_future(server) => r.context("dashboard server"),
            _ = stop => Ok(()),
        }
    })
}

/// Ingest lines as they come; every `period` build and publish a snapshot.
async fn state_task(state: Arc<Mutex<MonitorState>>, mut rx: mpsc::Receiver<Received>, latest: watch::Sender<Arc<Snapshot>>, epoch: Instant, period: Duration) {
    let mut tick = tokio::time::interval(period);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut seq = 0u64;
    loop {
        tokio::select! {
            r = rx.recv() => {
                let Some(r) = r else { return };
                let t = r.at.saturating_duration_since(epoch).as_secs_f64();
                if let Ok(mut s) = state.lock() {
                    s.ingest_text_from(t, &r.text, r.site.as_deref());
                }
            }
            _ = tick.tick() => {
                let view = match state.lock() {
                    Ok(mut s) => s.view(epoch.elapsed().as_secs_f64()),
                    Err(_) => return,
                };
                seq += 1;
                // Serialised outside the lock, once for every client.
                latest.send_replace(Arc::new(snapshot(seq, view)));
            }
        }
    }
}
