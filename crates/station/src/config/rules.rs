//! The value rules of the config table: how one key's TOML value is checked into its typed value (an error names the key) and written back for `config --print`.
use super::error::{ConfigError, Result};
use super::parse::{bounds, float_in, int_in, millis, parse_frontend, parse_link, parse_scheme, positive, udp_endpoint};
use super::raw::OneOrMany;
use super::values::{Direction, FrontendKind, HostPort, Interval, Scheme};
use crate::link::tlog::Rotate;
use crate::link::Endpoint;
use std::fmt::Display;
use std::time::Duration;

/// One key's rule: its TOML value `Raw` checked into the config's `Value`,
/// and the value written back.
pub(super) trait Rule<Raw, Value> {
    fn check(&self, key: &str, raw: &Raw) -> Result<Value>;
    fn print(&self, key: &str, value: &Value) -> Result<Raw>;
}

/// Taken as written (booleans, optional paths, unchecked numbers).
pub(super) struct Plain;

impl<T: Clone> Rule<T, T> for Plain {
    fn check(&self, _: &str, raw: &T) -> Result<T> {
        Ok(raw.clone())
    }
    fn print(&self, _: &str, value: &T) -> Result<T> {
        Ok(value.clone())
    }
}

/// An integer in `lo..=hi`.
pub(super) struct Int(pub i64, pub i64);

impl<T: TryFrom<i64> + Copy + Display> Rule<i64, T> for Int
where
    i64: TryFrom<T>,
{
    fn check(&self, key: &str, raw: &i64) -> Result<T> {
        let v = int_in(key, *raw, self.0, self.1)?;
        T::try_from(v).map_err(|_| ConfigError::invalid(key, format!("an integer in {}..={}", self.0, self.1), v))
    }
    fn print(&self, key: &str, value: &T) -> Result<i64> {
        i64::try_from(*value).map_err(|_| ConfigError::invalid(key, "at most 2^63 − 1", value))
    }
}

/// A finite number in `[lo, hi]`.
pub(super) struct Float(pub f64, pub f64);

impl Rule<f64, f64> for Float {
    fn check(&self, key: &str, raw: &f64) -> Result<f64> {
        float_in(key, *raw, self.0, self.1)
    }
    fn print(&self, _: &str, value: &f64) -> Result<f64> {
        Ok(*value)
    }
}

/// A finite number > 0.
pub(super) struct Positive;

impl Rule<f64, f64> for Positive {
    fn check(&self, key: &str, raw: &f64) -> Result<f64> {
        positive(key, *raw)
    }
    fn print(&self, _: &str, value: &f64) -> Result<f64> {
        Ok(*value)
    }
}

/// Milliseconds in `lo..=hi` (a `…_ms` key).
pub(super) struct Millis(pub i64, pub i64);

impl Rule<i64, Duration> for Millis {
    fn check(&self, key: &str, raw: &i64) -> Result<Duration> {
        millis(key, *raw, self.0, self.1)
    }
    fn print(&self, _: &str, value: &Duration) -> Result<i64> {
        Ok(i64::try_from(value.as_millis()).unwrap_or(i64::MAX))
    }
}

/// Seconds in `lo..=hi` (a `…_s` key).
pub(super) struct Secs(pub i64, pub i64);

impl Rule<i64, Duration> for Secs {
    fn check(&self, key: &str, raw: &i64) -> Result<Duration> {
        Ok(Duration::from_secs(int_in(key, *raw, self.0, self.1)? as u64))
    }
    fn print(&self, _: &str, value: &Duration) -> Result<i64> {
        Ok(i64::try_from(value.as_secs()).unwrap_or(i64::MAX))
    }
}

/// Milliseconds in `lo..=hi`, kept in µs (the bus's handover timings).
pub(super) struct MillisAsMicros(pub i64, pub i64);

impl Rule<i64, u64> for MillisAsMicros {
    fn check(&self, key: &str, raw: &i64) -> Result<u64> {
        if (self.0..=self.1).contains(raw) {
            Ok(*raw as u64 * 1000)
        } else {
            Err(ConfigError::invalid(key, format!("{}..={} ms", self.0, self.1), raw))
        }
    }
    fn print(&self, _: &str, value: &u64) -> Result<i64> {
        Ok((value / 1000) as i64)
    }
}

/// `[lower, upper]` with 0 < lower < upper.
pub(super) struct Bounds;

impl Rule<[f64; 2], Interval> for Bounds {
    fn check(&self, key: &str, raw: &[f64; 2]) -> Result<Interval> {
        bounds(key, *raw)
    }
    fn print(&self, _: &str, value: &Interval) -> Result<[f64; 2]> {
        Ok([value.lo, value.hi])
    }
}

/// One of a few names, each standing for a value.
pub(super) struct Named<T: 'static>(pub &'static [(&'static str, T)]);

impl<T: Copy + PartialEq> Rule<String, T> for Named<T> {
    fn check(&self, key: &str, raw: &String) -> Result<T> {
        self.0.iter().find(|(n, _)| n == raw).map(|(_, v)| *v).ok_or_else(|| {
            let names: Vec<String> = self.0.iter().map(|(n, _)| format!("{n:?}")).collect();
            ConfigError::invalid(key, names.join(" or "), format!("{raw:?}"))
        })
    }
    fn print(&self, key: &str, value: &T) -> Result<String> {
        self.0
            .iter()
            .find(|(_, v)| v == value)
            .map(|(n, _)| n.to_string())
            .ok_or_else(|| ConfigError::invalid(key, "a named value", "an unnamed one"))
    }
}

/// A scheme of the registry.
pub(super) struct SchemeName;

impl Rule<String, Scheme> for SchemeName {
    fn check(&self, key: &str, raw: &String) -> Result<Scheme> {
        parse_scheme(key, raw)
    }
    fn print(&self, _: &str, value: &Scheme) -> Result<String> {
        Ok(value.as_str().to_string())
    }
}

/// A UDP address used in direction `.0` (written back canonical).
pub(super) struct Udp(pub Direction);

impl Rule<String, HostPort> for Udp {
    fn check(&self, key: &str, raw: &String) -> Result<HostPort> {
        udp_endpoint(key, self.0, raw)
    }
    fn print(&self, _: &str, value: &HostPort) -> Result<String> {
        Ok(value.canonical(self.0))
    }
}

/// A list of addresses sent to, each a unicast address with a port
/// (keys `key[i]`); broadcast addresses are the section's check, which
/// knows `allow_broadcast`.
pub(super) struct Targets;

impl Rule<Vec<String>, Vec<HostPort>> for Targets {
    fn check(&self, key: &str, raw: &Vec<String>) -> Result<Vec<HostPort>> {
        raw.iter().enumerate().map(|(i, s)| super::parse::publish_target(&format!("{key}[{i}]"), s, true)).collect()
    }
    fn print(&self, _: &str, value: &Vec<HostPort>) -> Result<Vec<String>> {
        Ok(value.iter().map(|t| t.canonical(Direction::Out)).collect())
    }
}

/// `sim` or the address of a front-end process.
pub(super) struct Frontend;

impl Rule<String, FrontendKind> for Frontend {
    fn check(&self, key: &str, raw: &String) -> Result<FrontendKind> {
        parse_frontend(key, raw)
    }
    fn print(&self, _: &str, value: &FrontendKind) -> Result<String> {
        Ok(match value {
            FrontendKind::Sim => "sim".to_string(),
            FrontendKind::Udp(hp) => hp.canonical(Direction::Out),
        })
    }
}

/// An impairments profile name or file (`--impairments` of the simulator).
pub(super) struct ImpairmentsRule;

impl Rule<String, super::values::ImpairmentsSpec> for ImpairmentsRule {
    fn check(&self, key: &str, raw: &String) -> Result<super::values::ImpairmentsSpec> {
        let value = super::impairments::impairments_arg(raw).map_err(|e| ConfigError::invalid(key, "a profile name or an impairments file", e))?;
        Ok(super::values::ImpairmentsSpec { spec: raw.clone(), value })
    }
    fn print(&self, _: &str, value: &super::values::ImpairmentsSpec) -> Result<String> {
        Ok(value.spec.clone())
    }
}

/// One MAVLink connection string or a list of them (keys `key[i]` for a
/// list), at least one.
pub(super) struct Links;

impl Rule<OneOrMany, Vec<Endpoint>> for Links {
    fn check(&self, key: &str, raw: &OneOrMany) -> Result<Vec<Endpoint>> {
        let items = raw.items();
        let many = items.len() > 1;
        let links = items
            .iter()
            .enumerate()
            .map(|(i, s)| parse_link(&if many { format!("{key}[{i}]") } else { key.to_string() }, s))
            .collect::<Result<Vec<_>>>()?;
        if links.is_empty() {
            return Err(ConfigError::invalid(key, "at least one MAVLink link", "[]"));
        }
        Ok(links)
    }
    fn print(&self, _: &str, value: &Vec<Endpoint>) -> Result<OneOrMany> {
        Ok(match value.as_slice() {
            [one] => OneOrMany::One(one.to_string()),
            many => OneOrMany::Many(many.iter().map(ToString::to_string).collect()),
        })
    }
}

/// A list of MAVLink connection strings (keys `key[i]`), maybe empty.
pub(super) struct LinkList;

impl Rule<Vec<String>, Vec<Endpoint>> for LinkList {
    fn check(&self, key: &str, raw: &Vec<String>) -> Result<Vec<Endpoint>> {
        raw.iter().enumerate().map(|(i, s)| parse_link(&format!("{key}[{i}]"), s)).collect()
    }
    fn print(&self, _: &str, value: &Vec<Endpoint>) -> Result<Vec<String>> {
        Ok(value.iter().map(ToString::to_string).collect())
    }
}

/// An optional tlog rotation (`100MB`, `1h`).
pub(super) struct Rotation;

impl Rule<Option<String>, Option<Rotate>> for Rotation {
    fn check(&self, key: &str, raw: &Option<String>) -> Result<Option<Rotate>> {
        raw.as_deref()
            .map(|s| Rotate::parse(s).map_err(|_| ConfigError::invalid(key, Rotate::EXPECTED, format!("{s:?}"))))
            .transpose()
    }
    fn print(&self, _: &str, value: &Option<Rotate>) -> Result<Option<String>> {
        Ok(value.map(|r| r.to_string()))
    }
}

/// The metrics server's address, empty for none.
pub(super) struct MetricsListen;

impl Rule<String, Option<HostPort>> for MetricsListen {
    fn check(&self, key: &str, raw: &String) -> Result<Option<HostPort>> {
        super::parse::metrics_listen(key, raw)
    }
    fn print(&self, _: &str, value: &Option<HostPort>) -> Result<String> {
        Ok(value.as_ref().map(ToString::to_string).unwrap_or_default())
    }
}

/// A bus url, empty for none.
pub(super) struct BusUrl;

impl Rule<String, Option<String>> for BusUrl {
    fn check(&self, key: &str, raw: &String) -> Result<Option<String>> {
        let url = raw.trim();
        if url.is_empty() {
            Ok(None)
        } else {
            super::bus::bus_url(key, url).map(Some)
        }
    }
    fn print(&self, _: &str, value: &Option<String>) -> Result<String> {
        Ok(value.clone().unwrap_or_default())
    }
}

/// A JetStream bucket name: letters, digits, '-' or '_'.
pub(super) struct Bucket;

impl Rule<String, String> for Bucket {
    fn check(&self, key: &str, raw: &String) -> Result<String> {
        if raw.is_empty() || !raw.chars().all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_') {
            return Err(ConfigError::invalid(key, "letters, digits, '-' or '_'", format!("{raw:?}")));
        }
        Ok(raw.clone())
    }
    fn print(&self, _: &str, value: &String) -> Result<String> {
        Ok(value.clone())
    }
}

/// A config value as the core's tracker parameters take it.
pub(super) trait IntoCore<T> {
    fn into_core(self) -> T;
}

impl IntoCore<f64> for f64 {
    fn into_core(self) -> f64 {
        self
    }
}

impl IntoCore<u8> for u8 {
    fn into_core(self) -> u8 {
        self
    }
}

impl IntoCore<u32> for u32 {
    fn into_core(self) -> u32 {
        self
    }
}

impl IntoCore<usize> for u32 {
    fn into_core(self) -> usize {
        self as usize
    }
}

impl IntoCore<usize> for usize {
    fn into_core(self) -> usize {
        self
    }
}
