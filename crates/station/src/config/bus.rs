//! The `[bus]` section's value (its keys are in the table, `table.rs`) and the checks `--bus` and `--site-id` share with it: sharing tracks with other sites over NATS — absent url, a single site.
use super::error::{ConfigError, Result};
use uavbeam_core::handover::HandoverParams;

/// The validated `[bus]` section.
#[derive(Debug, Clone, Default, PartialEq)]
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
            crate::link::HostPort::parse(hp).is_ok()
        });
        if !ok {
            return Err(ConfigError::invalid(key, "\"nats://HOST:PORT\"", format!("{p:?}")));
        }
    }
    Ok(s.to_string())
}
