//! Who a frame came from and where a reply goes: a link index plus the UDP source address, or plus a connection id on a stream link (TCP, serial).
use std::fmt;
use std::net::SocketAddr;

/// The far end of a link, as the link layer addresses it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum PeerAddr {
    /// A datagram source / destination on a UDP link.
    Udp(SocketAddr),
    /// One connection of a stream link (a TCP connection, the serial port),
    /// numbered by its link task from 0 (a reconnect gets a new id).
    Conn(u32),
}

/// A peer: which link (index into the service's link list) and which end of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Peer {
    pub link: u16,
    pub addr: PeerAddr,
}

impl Peer {
    pub fn udp(link: u16, addr: SocketAddr) -> Self {
        Peer { link, addr: PeerAddr::Udp(addr) }
    }

    pub fn conn(link: u16, id: u32) -> Self {
        Peer { link, addr: PeerAddr::Conn(id) }
    }
}

/// The first link's UDP peer: what a bare socket address meant before there
/// were several links (tests and tools feed `LinkState` with these).
impl From<SocketAddr> for Peer {
    fn from(a: SocketAddr) -> Self {
        Peer::udp(0, a)
    }
}

impl PartialEq<SocketAddr> for Peer {
    fn eq(&self, other: &SocketAddr) -> bool {
        self.link == 0 && self.addr == PeerAddr::Udp(*other)
    }
}

/// `10.0.0.1:14550` on the first link (as before), `link2/10.0.0.1:14550`
/// or `link1/conn3` elsewhere; the link's name is in the status line's `via`.
impl fmt::Display for Peer {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.link, self.addr) {
            (0, PeerAddr::Udp(a)) => write!(f, "{a}"),
            (l, PeerAddr::Udp(a)) => write!(f, "link{l}/{a}"),
            (l, PeerAddr::Conn(c)) => write!(f, "link{l}/conn{c}"),
        }
    }
}
