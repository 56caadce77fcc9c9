//! MAVLink connection strings as pymavlink and MAVProxy write them (`udpin:`, `udp:`, `udpout:`, `tcp:`, `tcpin:`, serial `DEV,BAUD` / `serial:DEV:BAUD`): parsed with one-line errors.
use super::address::{Direction, HostPort, UdpPrefix};
use std::fmt;

/// Baud rate of a serial endpoint given without one (a SiK radio's default).
pub const DEFAULT_BAUD: u32 = 57_600;

/// One MAVLink link as configured.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Endpoint {
    /// Listen on a UDP port; replies go to each datagram's source (`udpin:`, `udp:`).
    UdpIn(HostPort),
    /// Send to a UDP address first (our heartbeat), take replies from it (`udpout:`).
    UdpOut(HostPort),
    /// TCP client: connect, reconnect with backoff when the connection drops (`tcp:`).
    TcpClient(HostPort),
    /// TCP server: every accepted connection is its own peer (`tcpin:`).
    TcpServer(HostPort),
    /// A serial port (telemetry radio) at a baud rate.
    Serial { path: String, baud: u32 },
    /// Other sites' vehicles over the NATS bus, and ours relayed to them
    /// (`--bus`; never parsed from a connection string).
    Bus { url: String, site: String },
}

impl Endpoint {
    /// What the status line's `links[].kind` says.
    pub fn kind(&self) -> &'static str {
        match self {
            Self::UdpIn(_) => "udpin",
            Self::UdpOut(_) => "udpout",
            Self::TcpClient(_) => "tcp",
            Self::TcpServer(_) => "tcpin",
            Self::Serial { .. } => "serial",
            Self::Bus { .. } => "nats",
        }
    }

    /// Parse a connection string; `Err` says what was expected (the caller
    /// names the flag or key).
    pub fn parse(s: &str) -> Result<Self, String> {
        const KINDS: &str = "udpin:HOST:PORT, udp:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT, DEVICE,BAUD or serial:DEVICE:BAUD";
        let s = s.trim();
        let host_port = |rest: &str, kind: &str| HostPort::parse(rest).map_err(|why| format!("\"{kind}:HOST:PORT\" with {why}"));
        if let Some((prefix, rest)) = UdpPrefix::split(s) {
            let hp = host_port(rest, prefix.as_str())?;
            return Ok(match prefix.direction() {
                Direction::In => Self::UdpIn(hp),
                Direction::Out => Self::UdpOut(hp),
            });
        }
        if let Some((kind, rest)) = s.split_once(':') {
            match kind {
                "tcp" => return host_port(rest, kind).map(Self::TcpClient),
                "tcpin" => return host_port(rest, kind).map(Self::TcpServer),
                "serial" => {
                    let (path, baud) = match rest.rsplit_once(':') {
                        Some((p, b)) => (p, Some(b)),
                        None => (rest, None),
                    };
                    return serial(path, baud);
                }
                _ if !s.starts_with('/') => return Err(format!("one of {KINDS}")),
                _ => {}
            }
        }
        if s.starts_with('/') {
            let (path, baud) = match s.split_once(',') {
                Some((p, b)) => (p, Some(b)),
                None => (s, None),
            };
            return serial(path, baud);
        }
        Err(format!("one of {KINDS}"))
    }
}

fn serial(path: &str, baud: Option<&str>) -> Result<Endpoint, String> {
    if path.is_empty() || path.contains(char::is_whitespace) || path.contains(',') {
        return Err("a serial device path, e.g. /dev/ttyUSB0,57600".into());
    }
    let baud = match baud {
        None => DEFAULT_BAUD,
        Some(b) => match b.trim().parse::<u32>() {
            Ok(b) if (50..=4_000_000).contains(&b) => b,
            _ => return Err(format!("a baud rate 50..=4000000 after the device (e.g. {path},57600)")),
        },
    };
    Ok(Endpoint::Serial { path: path.to_string(), baud })
}

/// The canonical connection string (what `links[].name` shows).
impl fmt::Display for Endpoint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::UdpIn(hp) => write!(f, "udpin:{hp}"),
            Self::UdpOut(hp) => write!(f, "udpout:{hp}"),
            Self::TcpClient(hp) => write!(f, "tcp:{hp}"),
            Self::TcpServer(hp) => write!(f, "tcpin:{hp}"),
            Self::Serial { path, baud } => write!(f, "{path},{baud}"),
            Self::Bus { url, site } => write!(f, "{url} ({site})"),
        }
    }
}

impl std::str::FromStr for Endpoint {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Self::parse(s)
    }
}
