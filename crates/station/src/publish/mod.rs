//! Beam-steering command publisher: one JSON line per vehicle per pilot block, plus a status line per second, to UDP subscribers and optionally stdout.
//! The lines' schema is [`schema`] (documented in `docs/beam-command.md`),
//! the status lines' rates come from [`status`], and this file holds the
//! sinks and the [`Publisher`] that fans each line out to them.
//!
//! Every line is a JSON object with a `"type"` (`"beam"` | `"status"` |
//! `"block"`) and a `"schema"` version. Over UDP, one line per datagram
//! (newline-terminated). Sends never block the control loop: a full socket
//! buffer drops the line and counts it.
pub mod schema;
pub mod status;

pub use schema::*;
pub use status::{StatusBuilder, Totals};

use std::io::{self, Write};
use std::net::{SocketAddr, UdpSocket};
use std::sync::{Arc, Mutex};

/// Largest line we send in one datagram.
pub const MAX_DATAGRAM: usize = 65_000;

/// Somewhere lines go.
pub trait Sink: Send {
    /// Send one newline-terminated line.
    fn send_line(&mut self, line: &str) -> io::Result<()>;
    fn describe(&self) -> String;
    /// Send a line knowing what it is (a sink that routes by type or
    /// vehicle, like the bus's, overrides this).
    fn send(&mut self, _line: &Line, text: &str) -> io::Result<()> {
        self.send_line(text)
    }
}

/// One UDP subscriber (non-blocking socket; one datagram per line).
#[derive(Debug)]
pub struct UdpSink {
    socket: UdpSocket,
    target: SocketAddr,
}

impl UdpSink {
    /// A sink to a unicast `target` (a broadcast address is refused).
    pub fn new(target: SocketAddr) -> io::Result<Self> {
        Self::with_broadcast(target, false)
    }

    /// A sink to `target`; with `allow_broadcast` it may be a broadcast
    /// address (the socket gets SO_BROADCAST).
    pub fn with_broadcast(target: SocketAddr, allow_broadcast: bool) -> io::Result<Self> {
        let bind: SocketAddr = if target.is_ipv4() {
            ([0, 0, 0, 0], 0).into()
        } else {
            (std::net::Ipv6Addr::UNSPECIFIED, 0).into()
        };
        let socket = UdpSocket::bind(bind)?;
        if allow_broadcast {
            socket.set_broadcast(true)?;
        } else {
            // Only the kernel knows a subnet's broadcast address: connecting
            // a throwaway socket there fails (EACCES) without SO_BROADCAST,
            // where every send would fail later, counted and nothing else.
            // The sink itself stays unconnected so an absent subscriber's
            // ICMP errors are not reported as publish errors.
            let probe = UdpSocket::bind(bind)?;
            if let Err(e) = probe.connect(target) {
                if e.kind() == io::ErrorKind::PermissionDenied {
                    return Err(io::Error::new(
                        e.kind(),
                        format!("{target} is a broadcast address: set publish.allow_broadcast = true to publish to it"),
                    ));
                }
            }
        }
        socket.set_nonblocking(true)?;
        Ok(Self { socket, target })
    }
}

impl Sink for UdpSink {
    fn send_line(&mut self, line: &str) -> io::Result<()> {
        if line.len() > MAX_DATAGRAM {
            return Err(io::Error::new(
                io::ErrorKind::InvalidInput,
                "line too long for one datagram",
            ));
        }
        self.socket
            .send_to(line.as_bytes(), self.target)
            .map(|_| ())
    }
    fn describe(&self) -> String {
        format!("udp:{}", self.target)
    }
}

/// Standard output.
#[derive(Debug, Default)]
pub struct StdoutSink;

impl Sink for StdoutSink {
    fn send_line(&mut self, line: &str) -> io::Result<()> {
        let mut out = io::stdout().lock();
        out.write_all(line.as_bytes())?;
        out.flush()
    }
    fn describe(&self) -> String {
        "stdout".into()
    }
}

/// In-memory sink (tests, embedding).
#[derive(Debug, Clone, Default)]
pub struct MemorySink(pub Arc<Mutex<Vec<String>>>);

impl Sink for MemorySink {
    fn send_line(&mut self, line: &str) -> io::Result<()> {
        self.0
            .lock()
            .map_err(|_| io::Error::other("memory sink poisoned"))?
            .push(line.to_string());
        Ok(())
    }
    fn describe(&self) -> String {
        "memory".into()
    }
}

/// Fans lines out to every sink.
#[derive(Default)]
pub struct Publisher {
    sinks: Vec<Box<dyn Sink>>,
    lines: u64,
    errors: u64,
    buf: String,
}

impl std::fmt::Debug for Publisher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let sinks: Vec<String> = self.sinks.iter().map(|s| s.describe()).collect();
        f.debug_struct("Publisher")
            .field("sinks", &sinks)
            .field("lines", &self.lines)
            .field("errors", &self.errors)
            .finish()
    }
}

impl Publisher {
    pub fn new() -> Self {
        Self::default()
    }

    /// Sinks for the `[publish]` section (targets resolved now).
    pub fn from_config(cfg: &crate::config::PublishConfig) -> io::Result<Self> {
        let mut p = Self::new();
        for t in &cfg.targets {
            let addr = t.resolve()?;
            p.add(Box::new(UdpSink::with_broadcast(addr, cfg.allow_broadcast)?));
        }
        if cfg.stdout {
            p.add(Box::new(StdoutSink));
        }
        Ok(p)
    }

    pub fn add(&mut self, sink: Box<dyn Sink>) {
        self.sinks.push(sink);
    }

    /// Serialise once, send to every sink; returns the sinks that took it.
    pub fn publish(&mut self, line: &Line) -> usize {
        self.buf.clear();
        match serde_json::to_string(line) {
            Ok(s) => self.buf.push_str(&s),
            Err(e) => {
                self.errors += 1;
                tracing::error!(error = %e, "cannot serialise published line");
                return 0;
            }
        }
        self.buf.push('\n');
        let mut ok = 0;
        for sink in &mut self.sinks {
            match sink.send(line, &self.buf) {
                Ok(()) => ok += 1,
                Err(e) => {
                    self.errors += 1;
                    tracing::debug!(sink = %sink.describe(), error = %e, "publish failed");
                }
            }
        }
        self.lines += 1;
        ok
    }

    pub fn beam(&mut self, cmd: BeamCommand) -> usize {
        self.publish(&Line::Beam(cmd))
    }

    pub fn block(&mut self, detail: BlockDetail) -> usize {
        self.publish(&Line::Block(detail))
    }

    pub fn status(&mut self, status: StatusLine) -> usize {
        self.publish(&Line::Status(status))
    }

    /// Lines published (to any number of sinks).
    pub fn lines(&self) -> u64 {
        self.lines
    }

    /// Failed sends (per sink).
    pub fn errors(&self) -> u64 {
        self.errors
    }
}

#[cfg(test)]
mod tests {
    use super::schema::tests::sample;
    use super::*;
    use std::time::Duration;

    #[test]
    fn publisher_fans_out_over_udp_and_memory() {
        let rx = UdpSocket::bind("127.0.0.1:0").expect("bind");
        rx.set_read_timeout(Some(Duration::from_secs(2)))
            .expect("timeout");
        let mem = MemorySink::default();
        let mut p = Publisher::new();
        p.add(Box::new(
            UdpSink::new(rx.local_addr().expect("addr")).expect("sink"),
        ));
        p.add(Box::new(mem.clone()));
        assert_eq!(p.beam(sample()), 2);
        let mut buf = [0u8; 65_536];
        let n = rx.recv(&mut buf).expect("datagram");
        let text = std::str::from_utf8(&buf[..n]).expect("utf8");
        assert!(text.ends_with('\n') && text.matches('\n').count() == 1);
        assert_eq!(Line::parse(text).expect("parse"), Line::Beam(sample()));
        assert_eq!(mem.0.lock().expect("lock")[0], text);
        assert_eq!((p.lines(), p.errors()), (1, 0));
    }
}
