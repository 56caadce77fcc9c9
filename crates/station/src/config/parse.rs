//! Value parsers and range checks shared by the file and the flags; every error names its key.
use super::error::{ConfigError, Result};
use super::values::{Direction, Interval, FrontendKind, HostPort, Scheme};
use std::time::Duration;

/// Parse `udp:HOST:PORT`-style endpoints.
pub fn parse_endpoint(key: &str, scheme: &str, s: &str) -> Result<HostPort> {
    let expected = format!("\"{scheme}:HOST:PORT\"");
    let rest = s
        .strip_prefix(scheme)
        .and_then(|r| r.strip_prefix(':'))
        .ok_or_else(|| ConfigError::invalid(key, expected.clone(), format!("{s:?}")))?;
    HostPort::parse(rest).map_err(|why| {
        ConfigError::invalid(key, format!("{expected} with {why}"), format!("{s:?}"))
    })
}

/// A UDP address in pymavlink's connection-string style (`udpin:` bound
/// here, `udpout:` sent to; [`HostPort::parse_udp`]). An old spelling is
/// accepted with one warning line naming the canonical form.
pub fn udp_endpoint(key: &str, dir: Direction, s: &str) -> Result<HostPort> {
    let (hp, deprecated) =
        HostPort::parse_udp(s, dir).map_err(|expected| ConfigError::invalid(key, expected, format!("{s:?}")))?;
    if deprecated {
        let why = match dir {
            Direction::Out => "pymavlink's udp: means udpin, an address bound here",
            Direction::In => "a bare HOST:PORT says neither bound nor sent to",
        };
        tracing::warn!("{key} {s}: deprecated spelling, write {} ({why})", hp.canonical(dir));
    }
    Ok(hp)
}

/// The metrics server's TCP address, `HOST:PORT`; empty: no server. Any
/// address written is taken (loopback or not: the operator chose it).
pub(super) fn metrics_listen(key: &str, s: &str) -> Result<Option<HostPort>> {
    let s = s.trim();
    if s.is_empty() {
        return Ok(None);
    }
    let expected = "\"HOST:PORT\" (e.g. \"127.0.0.1:9184\"; \"\" for no server)";
    let hp = HostPort::parse(s).map_err(|why| ConfigError::invalid(key, format!("{expected} with {why}"), format!("{s:?}")))?;
    if hp.port == 0 {
        return Err(ConfigError::invalid(key, format!("{expected} with a port 1..=65535"), format!("{s:?}")));
    }
    Ok(Some(hp))
}

/// Parse a MAVLink connection string (`udpin:`, `udp:`, `udpout:`, `tcp:`,
/// `tcpin:`, serial `DEV,BAUD` or `serial:DEV:BAUD`).
pub fn parse_link(key: &str, s: &str) -> Result<crate::link::Endpoint> {
    crate::link::Endpoint::parse(s).map_err(|why| ConfigError::invalid(key, why, format!("{s:?}")))
}

/// The address `listen` keeps: the first `udpin` link's, else unused.
pub(super) fn first_udpin(links: &[crate::link::Endpoint]) -> HostPort {
    links
        .iter()
        .find_map(|l| match l {
            crate::link::Endpoint::UdpIn(hp) => Some(hp.clone()),
            _ => None,
        })
        .unwrap_or(HostPort { host: "127.0.0.1".into(), port: 0 })
}

/// A publish target must be a unicast address with a port: every line to
/// port 0, a multicast group or (without `publish.allow_broadcast`) the
/// broadcast address used to fail at send time, counted and nothing else.
/// Host names are checked again once resolved (`check_publish_addr`); a
/// subnet-directed broadcast address is caught when the sink is opened.
pub(super) fn publish_target(key: &str, s: &str, allow_broadcast: bool) -> Result<HostPort> {
    let hp = udp_endpoint(key, Direction::Out, s)?;
    let ip = hp.ip();
    check_target(key, ip, hp.port, allow_broadcast).map_err(|why| ConfigError::invalid(key, why, format!("{s:?}")))?;
    Ok(hp)
}

/// [`publish_target`]'s check on a resolved address; `Err` says what was expected.
pub fn check_publish_addr(addr: std::net::SocketAddr, allow_broadcast: bool) -> std::result::Result<(), String> {
    check_target("", Some(addr.ip()), addr.port(), allow_broadcast)
}

fn check_target(_key: &str, ip: Option<std::net::IpAddr>, port: u16, allow_broadcast: bool) -> std::result::Result<(), String> {
    use std::net::IpAddr;
    if port == 0 {
        return Err("a port 1..=65535 (port 0 cannot be sent to)".into());
    }
    match ip {
        Some(ip) if ip.is_multicast() => Err("a unicast address (multicast publishing is not supported)".into()),
        Some(ip) if ip.is_unspecified() => Err("a unicast address (not the unspecified address)".into()),
        Some(IpAddr::V4(v4)) if v4.is_broadcast() && !allow_broadcast => {
            Err("a unicast address (broadcast needs publish.allow_broadcast = true)".into())
        }
        _ => Ok(()),
    }
}

pub(super) fn float_in(key: &str, v: f64, lo: f64, hi: f64) -> Result<f64> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(ConfigError::invalid(
            key,
            format!("a number in [{lo}, {hi}]"),
            v,
        ))
    }
}

pub(super) fn positive(key: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ConfigError::invalid(key, "a finite number > 0", v))
    }
}

pub(super) fn int_in(key: &str, v: i64, lo: i64, hi: i64) -> Result<i64> {
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(ConfigError::invalid(
            key,
            format!("an integer in {lo}..={hi}"),
            v,
        ))
    }
}

pub(super) fn millis(key: &str, v: i64, lo: i64, hi: i64) -> Result<Duration> {
    int_in(key, v, lo, hi).map(|v| Duration::from_millis(v as u64))
}

pub(super) fn bounds(key: &str, b: [f64; 2]) -> Result<Interval> {
    let [lo, hi] = b;
    if lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi {
        Ok(Interval { lo, hi })
    } else {
        Err(ConfigError::invalid(
            key,
            "[lower, upper] with 0 < lower < upper",
            format!("[{lo}, {hi}]"),
        ))
    }
}

pub(super) fn parse_scheme(key: &str, s: &str) -> Result<Scheme> {
    s.parse()
        .map_err(|expected| ConfigError::invalid(key, expected, format!("{s:?}")))
}

pub(super) fn parse_frontend(key: &str, s: &str) -> Result<FrontendKind> {
    if s == "sim" {
        return Ok(FrontendKind::Sim);
    }
    HostPort::parse_udp(s, Direction::Out)
        .map_err(|why| ConfigError::invalid(key, format!("\"sim\" or {why}"), format!("{s:?}")))?;
    udp_endpoint(key, Direction::Out, s).map(FrontendKind::Udp)
}
