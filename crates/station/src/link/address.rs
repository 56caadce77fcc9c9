//! Addresses as written: `HOST:PORT` ([`HostPort`], resolved when used) and pymavlink's UDP prefixes (`udpin:`, `udpout:`, `udp:`), parsed here once for the link's connection strings and the config's addresses alike.
use std::fmt;
use std::net::{IpAddr, SocketAddr, ToSocketAddrs};

/// `host:port` as written (resolved when used). IPv6 literals in brackets.
#[derive(Debug, Clone, Default, PartialEq, Eq, Hash)]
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
        let (rest, deprecated) = match UdpPrefix::split(s) {
            // pymavlink's `udpin:`; for an address we send to, the old spelling.
            Some((UdpPrefix::Udp, r)) => (r, dir == Direction::Out),
            Some((UdpPrefix::In, _)) if dir == Direction::Out => {
                return Err(format!("{canonical} (udpin: is an address this program binds; this one it sends to)"))
            }
            Some((UdpPrefix::Out, _)) if dir == Direction::In => {
                return Err(format!("{canonical} (udpout: is an address this program sends to; this one it binds)"))
            }
            Some((_, r)) => (r, false),
            None if looks_like_scheme(s) => return Err(format!("{canonical} (a UDP address)")),
            None if dir == Direction::In => (s, true),
            None => return Err(canonical),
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

/// pymavlink's UDP prefixes: `udpin:` (bound here), `udpout:` (sent to) and
/// `udp:`, pymavlink's alias of `udpin:` (which a caller sending to the
/// address may take as the old spelling of `udpout:`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UdpPrefix {
    In,
    Out,
    Udp,
}

impl UdpPrefix {
    /// The prefix without its colon.
    pub fn as_str(self) -> &'static str {
        match self {
            Self::In => "udpin",
            Self::Out => "udpout",
            Self::Udp => "udp",
        }
    }

    /// The direction pymavlink gives it (`udp:` binds).
    pub fn direction(self) -> Direction {
        match self {
            Self::In | Self::Udp => Direction::In,
            Self::Out => Direction::Out,
        }
    }

    /// The prefix of `s` and the rest after its colon, if `s` has one.
    pub fn split(s: &str) -> Option<(Self, &str)> {
        [Self::In, Self::Out, Self::Udp]
            .into_iter()
            .find_map(|p| s.strip_prefix(p.as_str()).and_then(|r| r.strip_prefix(':')).map(|r| (p, r)))
    }
}
