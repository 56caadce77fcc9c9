//! The `[bus]` section (and `--bus`, `--site-id`): sharing tracks with other sites over NATS, validated — absent url, a single site.
use super::error::{ConfigError, Result};
use serde::{Deserialize, Serialize};
use uavbeam_core::handover::HandoverParams;

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawBus {
    pub(super) url: String,
    pub(super) site_id: String,
    pub(super) bucket: String,
    pub(super) lease_ms: i64,
    pub(super) renew_ms: i64,
    pub(super) margin_db: f64,
    pub(super) hold_ms: i64,
    pub(super) switch_ms: i64,
    pub(super) grace_ms: i64,
}

/// The validated `[bus]` section.
#[derive(Debug, Clone, PartialEq)]
pub struct BusConfig {
    /// `nats://HOST:PORT` (a list of servers separated by commas); `None`: no bus.
    pub url: Option<String>,
    /// This site's name on the bus (subjects and the records' `owner`).
    pub site_id: String,
    /// The JetStream key-value bucket of the track records.
    pub bucket: String,
    pub handover: HandoverParams,
}

/// A site id: a NATS subject token and a KV-safe name.
pub fn site_id(key: &str, s: &str) -> Result<String> {
    let ok = !s.is_empty() && s.len() <= 64 && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if ok {
        Ok(s.to_string())
    } else {
        Err(ConfigError::invalid(key, "1–64 letters, digits, '-' or '_'", format!("{s:?}")))
    }
}

/// A bus url: `nats://HOST:PORT` (or `tls://`, several comma-separated).
pub fn bus_url(key: &str, s: &str) -> Result<String> {
    for part in s.split(',') {
        let p = part.trim();
        let rest = p.strip_prefix("nats://").or_else(|| p.strip_prefix("tls://"));
        let ok = rest.is_some_and(|r| {
            let hp = r.rsplit('@').next().unwrap_or(r);
            super::HostPort::parse(hp).is_ok()
        });
        if !ok {
            return Err(ConfigError::invalid(key, "\"nats://HOST:PORT\"", format!("{p:?}")));
        }
    }
    Ok(s.to_string())
}

fn ms(key: &str, v: i64, lo: i64, hi: i64) -> Result<u64> {
    if (lo..=hi).contains(&v) {
        Ok(v as u64 * 1000)
    } else {
        Err(ConfigError::invalid(key, format!("{lo}..={hi} ms"), v))
    }
}

pub(super) fn bus(b: &RawBus) -> Result<BusConfig> {
    let handover = HandoverParams {
        lease_us: ms("bus.lease_ms", b.lease_ms, 100, 60_000)?,
        renew_us: ms("bus.renew_ms", b.renew_ms, 10, 100)?,
        margin_db: b.margin_db,
        hold_us: ms("bus.hold_ms", b.hold_ms, 0, 60_000)?,
        switch_us: ms("bus.switch_ms", b.switch_ms, 1, 10_000)?,
        grace_us: ms("bus.grace_ms", b.grace_ms, 0, 10_000)?,
    };
    handover.validate().map_err(|why| ConfigError::invalid("bus", "timings that can work", why))?;
    let url = if b.url.trim().is_empty() { None } else { Some(bus_url("bus.url", b.url.trim())?) };
    let site = if url.is_some() || !b.site_id.is_empty() { site_id("bus.site_id", &b.site_id)? } else { String::new() };
    if b.bucket.is_empty() || !b.bucket.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') {
        return Err(ConfigError::invalid("bus.bucket", "letters, digits, '-' or '_'", format!("{:?}", b.bucket)));
    }
    Ok(BusConfig { url, site_id: site, bucket: b.bucket.clone(), handover })
}

/// The section as written (`config --print`).
pub(super) fn to_raw(b: &BusConfig) -> RawBus {
    let ms = |us: u64| (us / 1000) as i64;
    let h = &b.handover;
    RawBus {
        url: b.url.clone().unwrap_or_default(),
        site_id: b.site_id.clone(),
        bucket: b.bucket.clone(),
        lease_ms: ms(h.lease_us),
        renew_ms: ms(h.renew_us),
        margin_db: h.margin_db,
        hold_ms: ms(h.hold_us),
        switch_ms: ms(h.switch_us),
        grace_ms: ms(h.grace_us),
    }
}
