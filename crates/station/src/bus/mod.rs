//! Sharing tracks between ground-station sites over NATS: the connection, the relay of telemetry, the track records and their ownership, and the publisher's bus sink (`docs/bus.md`).
//!
//! Files: [`subjects`] (names), [`relay`] (the MAVLink relay, a link
//! transport), [`owner`] (the ownership task: the JetStream key-value
//! bucket, compare-and-swap by the core's [`uavbeam_core::handover`] rule),
//! [`shared`] (what the station and the ownership task share), [`sink`]
//! (beam commands and status on per-site subjects). Without a bus none of
//! this runs: a single site, as before.
pub mod owner;
pub mod relay;
pub mod shared;
pub mod sink;
pub mod subjects;

use anyhow::Context;
use std::time::Duration;
use uavbeam_core::handover::HandoverParams;

/// What a site needs to join the bus.
#[derive(Debug, Clone, PartialEq)]
pub struct BusOptions {
    pub url: String,
    pub site: String,
    pub bucket: String,
    pub handover: HandoverParams,
}

impl BusOptions {
    pub fn from_config(b: &crate::config::BusConfig) -> Option<Self> {
        b.url.as_ref().map(|url| BusOptions { url: url.clone(), site: b.site_id.clone(), bucket: b.bucket.clone(), handover: b.handover })
    }
}

/// How long the first connection may take before the service refuses to start.
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(3);

/// Connect to the bus: the first connection must succeed (a typo'd url is
/// refused at start-up); afterwards the client reconnects by itself, and
/// the connection state is logged.
pub async fn connect(url: &str, name: &str) -> anyhow::Result<async_nats::Client> {
    let site = name.to_string();
    let opts = async_nats::ConnectOptions::new()
        .name(name)
        .connection_timeout(CONNECT_TIMEOUT)
        .request_timeout(Some(Duration::from_millis(500)))
        .retry_on_initial_connect()
        .max_reconnects(None)
        .reconnect_delay_callback(|n| Duration::from_millis((50u64 << n.min(5)).min(1000)))
        .event_callback(move |ev| {
            let site = site.clone();
            async move {
                match ev {
                    async_nats::Event::Connected => tracing::info!(client = %site, "bus connected"),
                    async_nats::Event::Disconnected => tracing::warn!(client = %site, "bus disconnected: reconnecting (owned vehicles are served until their leases lapse)"),
                    other => tracing::debug!(client = %site, event = %other, "bus event"),
                }
            }
        });
    // retry_on_initial_connect makes connect() return at once; wait for the
    // first connection ourselves so that "no server" is an error.
    let client = opts.connect(url).await.with_context(|| format!("bus {url}"))?;
    let t0 = std::time::Instant::now();
    while client.connection_state() != async_nats::connection::State::Connected {
        if t0.elapsed() > CONNECT_TIMEOUT {
            anyhow::bail!("no NATS server answers at {url} (start one with `nats-server -js`, see README)");
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    Ok(client)
}
