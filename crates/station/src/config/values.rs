//! The validated configuration's types: what the rest of the program reads.
use crate::link::{LinkConfig, SigningKey};
use std::fmt;
use std::net::{IpAddr, SocketAddr, ToSocketAddrs};
use std::path::PathBuf;
use std::str::FromStr;
use std::time::Duration;

/// A tracking scheme's name (CLI/config names as in SPEC §5), validated
/// against the scheme registry ([`uavbeam_core::schemes::REGISTRY`]) — the one list
/// of schemes, so adding a scheme does not touch the config.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(transparent)]
pub struct Scheme(&'static str);

impl Scheme {
    pub fn as_str(self) -> &'static str {
        self.0
    }
}

impl fmt::Display for Scheme {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.0)
    }
}

impl FromStr for Scheme {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        uavbeam_core::schemes::names()
            .find(|n| *n == s)
            .map(Scheme)
            .ok_or_else(|| format!("one of {}", uavbeam_core::schemes::names().collect::<Vec<_>>().join(", ")))
    }
}

/// Position predictor between GPS fixes: the tracker's own type.
pub use uavbeam_core::tracker::PredictorKind as Predictor;

/// `host:port` as written (resolved when used). IPv6 literals in brackets.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct HostPort {
    pub host: String,
    pub port: u16,
}

impl fmt::Display for HostPort {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.host.contains(':') {
            write!(f, "[{}]:{}", self.host, self.port)
        } else {
            write!(f, "{}:{}", self.host, self.port)
        }
    }
}

impl HostPort {
    /// Parse `HOST:PORT` (`[V6]:PORT` for IPv6).
    pub fn parse(s: &str) -> std::result::Result<Self, String> {
        let (host, port) = if let Some(rest) = s.strip_prefix('[') {
            let (h, p) = rest.split_once("]:").ok_or("[IPV6]:PORT")?;
            h.parse::<std::net::Ipv6Addr>()
                .map_err(|_| "a valid IPv6 address in brackets")?;
            (h, p)
        } else {
            let (h, p) = s.rsplit_once(':').ok_or("a :PORT after the host")?;
            if h.contains(':') {
                return Err("IPv6 addresses in brackets, [V6]:PORT".into());
            }
            (h, p)
        };
        let valid_host = !host.is_empty()
            && host
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_' | ':'));
        if !valid_host {
            return Err("a host name or IP address before the port".into());
        }
        let port: u16 = port
            .parse()
            .map_err(|_| "a port number 0..=65535 after the host")?;
        Ok(Self {
            host: host.to_string(),
            port,
        })
    }

    /// Parse a UDP connection string in pymavlink's style for an address
    /// used in direction `dir`: `udpin:HOST:PORT` for one this program binds,
    /// `udpout:HOST:PORT` for one it sends to. `udp:` is pymavlink's
    /// `udpin:` — accepted as such for a bound address; for one we send to
    /// it is the old spelling (`--publish udp:…`), and a bare `HOST:PORT` the
    /// old one of a bound address (`--listen H:P`): both still parse, with
    /// `true` so the caller can warn, naming [`HostPort::canonical`].
    /// `Err` says what was expected.
    pub fn parse_udp(s: &str, dir: Direction) -> std::result::Result<(Self, bool), String> {
        let canonical = format!("{}:HOST:PORT", dir.prefix());
        let (rest, deprecated) = if let Some(r) = s.strip_prefix("udpin:") {
            if dir == Direction::Out {
                return Err(format!("{canonical} (udpin: is an address this program binds; this one it sends to)"));
            }
            (r, false)
        } else if let Some(r) = s.strip_prefix("udpout:") {
            if dir == Direction::In {
                return Err(format!("{canonical} (udpout: is an address this program sends to; this one it binds)"));
            }
            (r, false)
        } else if let Some(r) = s.strip_prefix("udp:") {
            (r, dir == Direction::Out)
        } else if looks_like_scheme(s) {
            return Err(format!("{canonical} (a UDP address)"));
        } else if dir == Direction::In {
            (s, true)
        } else {
            return Err(canonical);
        };
        let hp = Self::parse(rest).map_err(|why| format!("{canonical} with {why}"))?;
        Ok((hp, deprecated))
    }

    /// The canonical connection string of this address used in direction `dir`.
    pub fn canonical(&self, dir: Direction) -> String {
        format!("{}:{self}", dir.prefix())
    }

    /// The IP address, if the host is a literal.
    pub fn ip(&self) -> Option<IpAddr> {
        self.host.parse().ok()
    }

    /// Resolve to the first socket address.
    pub fn resolve(&self) -> std::io::Result<SocketAddr> {
        if let Some(ip) = self.ip() {
            return Ok(SocketAddr::new(ip, self.port));
        }
        (self.host.as_str(), self.port)
            .to_socket_addrs()?
            .next()
            .ok_or_else(|| {
                std::io::Error::new(std::io::ErrorKind::NotFound, format!("{self}: no address"))
            })
    }
}

/// `tcp:…`, `serial:…` and the like: a word, a colon and more after it
/// (a bare `HOST:PORT` has one colon, `[V6]:PORT` starts with a bracket).
fn looks_like_scheme(s: &str) -> bool {
    match s.split_once(':') {
        Some((word, rest)) => !word.is_empty() && word.chars().all(|c| c.is_ascii_alphabetic()) && rest.contains(':'),
        None => false,
    }
}

/// Which way a UDP address is used, named as pymavlink's connection strings
/// name it: bound here (`udpin:`) or sent to (`udpout:`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    In,
    Out,
}

impl Direction {
    pub fn prefix(self) -> &'static str {
        match self {
            Direction::In => "udpin",
            Direction::Out => "udpout",
        }
    }
}

/// Geodetic position of the array's reference element.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Site {
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// m above mean sea level.
    pub alt_m: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArrayConfig {
    pub nx: usize,
    pub ny: usize,
    pub phase_bits: u8,
    pub yaw_deg: f64,
    pub tilt_deg: f64,
    /// Largest off-boresight angle served (deg) and the element pattern
    /// exponent q of cosᵠθ.
    pub fov_deg: f64,
    pub element_exponent: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UavConfig {
    pub nu: usize,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerConfig {
    pub scheme: Scheme,
    pub predictor: Predictor,
    pub pilot_period: Duration,
    /// Share of T_p a tracker worker may fill before it refuses new
    /// vehicles (admission control).
    pub max_worker_load: f64,
    pub eta: f64,
    pub epsilon: f64,
    pub max_iterations: u32,
    /// Candidate-grid points per main-lobe half-width 2/N.
    pub points_per_beamwidth: f64,
    /// Half-width of D_s in units of 2/N.
    pub search_half_width: f64,
    /// `nr-beam-mgmt`: P1 beams per 2/N, per axis.
    pub nr_p1_points_per_beamwidth: f64,
    /// `nr-beam-mgmt`: P3 fine-grid steps either side of the serving beam.
    pub nr_p3_half_points: u32,
    /// `nr-beam-mgmt`: a beam-failure instance is the serving beam this far
    /// below its reference (dB).
    pub nr_failure_threshold_db: f64,
    /// `nr-beam-mgmt`: consecutive failure instances before a P1 sweep.
    pub nr_failure_count: u32,
}

/// Closed interval `[lo, hi]`, 0 < lo < hi.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GprConfig {
    pub sigma_s: Interval,
    pub length_u: Interval,
    pub length_v: Interval,
    pub sigma_n: Interval,
    /// What the GP is fitted to (pilot magnitudes or powers).
    pub target: uavbeam_core::schemes::GpTarget,
}

/// The `[mavlink]` section: the links, the link settings, the signing
/// key file (read when the service starts, not when the config is
/// validated) and the tlog.
#[derive(Debug, Clone, PartialEq)]
pub struct MavlinkConfig {
    /// The first `udpin` link's address (`udpin:` stripped), or
    /// `127.0.0.1:0` when no link is `udpin` (then unused).
    pub listen: HostPort,
    /// The links to vehicles (`listen`, `--mavlink`), in order.
    pub links: Vec<crate::link::Endpoint>,
    /// Ground-control stations to forward to (`forward`, `--forward`).
    pub forward: Vec<crate::link::Endpoint>,
    /// The link settings; `signing_key` stays `None` here (see [`MavlinkConfig::link_config`]).
    pub link: LinkConfig,
    pub signing_key_file: Option<PathBuf>,
    pub tlog: Option<PathBuf>,
    /// Start a new tlog file by size or time (`tlog_rotate`, `--tlog-rotate`).
    pub tlog_rotate: Option<crate::link::tlog::Rotate>,
}

impl MavlinkConfig {
    /// The link settings with the signing key read from its file, if configured.
    pub fn link_config(&self) -> std::result::Result<LinkConfig, crate::link::signing::SigningKeyError> {
        let signing_key = self.signing_key_file.as_deref().map(SigningKey::from_file).transpose()?;
        Ok(LinkConfig { signing_key, ..self.link.clone() })
    }
}

/// Which front end drives the array.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FrontendKind {
    /// The in-process simulator.
    Sim,
    /// A front-end process speaking `docs/frontend-protocol.md`.
    Udp(HostPort),
}

#[derive(Debug, Clone, PartialEq)]
pub struct FrontendConfig {
    pub kind: FrontendKind,
    pub timeout: Duration,
    /// `sim` only: where SIM_STATE truth arrives (bound; `udpin:` stripped).
    pub truth: HostPort,
    /// `sim` only: per-element pilot SNR (dB).
    pub snr_db: f64,
    /// `sim` only: seed of the pilot noise.
    pub seed: u64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct PublishConfig {
    pub targets: Vec<HostPort>,
    /// Targets may be broadcast addresses (the sockets get SO_BROADCAST).
    pub allow_broadcast: bool,
    pub stdout: bool,
    pub status_period: Duration,
    /// Block detail lines per second per vehicle (0 = off).
    pub block_detail_hz: f64,
}

/// The validated configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    pub site: Site,
    pub array: ArrayConfig,
    pub uav: UavConfig,
    pub tracker: TrackerConfig,
    /// What a pilot and a measurement round cost on the air.
    pub airtime: uavbeam_core::airtime::Airtime,
    pub gpr: GprConfig,
    pub mavlink: MavlinkConfig,
    pub frontend: FrontendConfig,
    pub publish: PublishConfig,
    pub bus: super::BusConfig,
}
