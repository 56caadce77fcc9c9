//! The HTTP server of `[metrics] listen` (axum): `GET /metrics` (OpenMetrics text) and `GET /healthz` (200, or 503 with the reasons; JSON), on the service's runtime until its stop signal.
use super::encode::GsCollector;
use super::health::{judge, HealthRules};
use super::snapshot::Shared;
use axum::extract::State;
use axum::http::{header, StatusCode};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use prometheus_client::registry::Registry;
use std::sync::Arc;
use std::time::Instant;
use tokio::net::TcpListener;
use tokio::sync::watch;

/// The `/metrics` content type (what prometheus-client's text encoder writes).
pub const CONTENT_TYPE: &str = "application/openmetrics-text; version=1.0.0; charset=utf-8";

struct App {
    registry: Registry,
    shared: Shared,
    rules: HealthRules,
}

/// The routes, reading `shared`.
pub fn router(shared: Shared, rules: HealthRules) -> axum::Router {
    let mut registry = Registry::default();
    registry.register_collector(Box::new(GsCollector::new(shared.clone(), rules)));
    let app = Arc::new(App { registry, shared, rules });
    axum::Router::new().route("/metrics", get(metrics)).route("/healthz", get(healthz)).with_state(app)
}

async fn metrics(State(app): State<Arc<App>>) -> Response {
    let mut body = String::new();
    match prometheus_client::encoding::text::encode(&mut body, &app.registry) {
        Ok(()) => ([(header::CONTENT_TYPE, CONTENT_TYPE)], body).into_response(),
        Err(e) => (StatusCode::INTERNAL_SERVER_ERROR, format!("encoding the metrics failed: {e}\n")).into_response(),
    }
}

async fn healthz(State(app): State<Arc<App>>) -> Response {
    let verdict = judge(app.shared.lock().as_ref(), app.shared.started, Instant::now(), &app.rules);
    let code = if verdict.healthy() { StatusCode::OK } else { StatusCode::SERVICE_UNAVAILABLE };
    (code, axum::Json(verdict)).into_response()
}

/// Serve on `listener` until `stop` turns true.
pub async fn serve(listener: TcpListener, shared: Shared, rules: HealthRules, mut stop: watch::Receiver<bool>) {
    match listener.local_addr() {
        Ok(a) if a.ip().is_loopback() => tracing::info!("metrics: http://{a}/metrics and /healthz"),
        Ok(a) => tracing::warn!("metrics: http://{a}/metrics and /healthz on a non-loopback address: whoever reaches it reads the fleet's state"),
        Err(e) => tracing::warn!(error = %e, "metrics: the listener has no address"),
    }
    let stopped = async move {
        let _ = stop.wait_for(|s| *s).await;
    };
    if let Err(e) = axum::serve(listener, router(shared, rules)).with_graceful_shutdown(stopped).await {
        tracing::error!(error = %e, "metrics server failed");
    }
}
