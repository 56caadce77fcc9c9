//! The transport tasks beside the link task, one per link: UDP (`udpin`, `udpout`), TCP client (reconnecting with backoff), TCP server (one peer per connection) and serial port; bytes in as whole frames, frames out.
//!
//! Each task owns its sockets (or port) and talks to the link task through
//! channels: [`Inbound`] messages in (data with its peer, peers coming and
//! going, the link's state), and a bounded queue of frames to send out.
//! Stream links run the received bytes through a [`Framer`], so the link
//! task sees whole frames as it does from a datagram.
use super::endpoint::Endpoint;
use super::framer::{Framer, Piece};
use super::peer::{Peer, PeerAddr};
use std::collections::HashMap;
use std::net::SocketAddr;
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream, UdpSocket};
use tokio::sync::{mpsc, watch};

/// Frames queued to one link's transport; a full queue drops (counted).
pub const OUT_QUEUE: usize = 1024;
/// Frames queued to one TCP connection's writer.
const CONN_QUEUE: usize = 256;
/// Reconnect backoff of `tcp:` clients and serial ports: doubling from the
/// first to the last value.
const BACKOFF: (Duration, Duration) = (Duration::from_millis(250), Duration::from_secs(2));
/// Connections a `tcpin:` link serves at once (more are refused, counted).
pub const MAX_CONNECTIONS: usize = 64;

/// The state of a link, as `links[].state` says it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkUp {
    /// Bound and serving (`udpin`, `udpout`, a connected `tcp`, an open serial port).
    Up,
    /// `tcp:` connecting, or a serial port being (re)opened.
    Connecting,
    /// Stopped, or failed for good.
    Down,
    /// `tcpin:` accepting connections.
    Listening,
}

impl LinkUp {
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Up => "up",
            Self::Connecting => "connecting",
            Self::Down => "down",
            Self::Listening => "listening",
        }
    }
}

/// What a transport tells the link task.
#[derive(Debug)]
pub enum Inbound {
    /// Bytes from `peer` (a datagram, or whole frames and junk of a stream).
    Data { peer: Peer, bytes: Vec<u8> },
    /// A peer appeared (a connection, the `udpout` target, the serial port).
    PeerUp { peer: Peer },
    /// A peer went away (connection closed).
    PeerDown { peer: Peer },
    /// The link's state changed.
    State { link: u16, state: LinkUp },
    /// An I/O error (send failure, refused connection, connect failure).
    Error { link: u16 },
    /// The bound local address (a `tcpin`/`udpin` on port 0 learns its port).
    Bound { link: u16, addr: SocketAddr },
}

/// One frame to send to `peer`.
#[derive(Debug)]
pub struct Outbound {
    pub peer: Peer,
    pub bytes: Vec<u8>,
}

/// The peer address the link task sends relay copies to on a bus link:
/// "publish on the bus" (the relay transport knows it).
pub const PUBLISH: u32 = u32::MAX;

/// One transport's channels to the link task.
pub struct TransportIo {
    pub link: u16,
    pub inbound: mpsc::Sender<Inbound>,
    pub outbound: mpsc::Receiver<Outbound>,
    pub stop: watch::Receiver<bool>,
}

/// A transport made outside the link layer and handed in by the caller
/// (the bus relay, for an [`Endpoint::Bus`] link): spawned on its channels,
/// it runs until `stop`.
pub type Injected = Box<dyn FnOnce(TransportIo) + Send>;

/// Start the transport of link `link` on `endpoint` (or the `injected`
/// one); frames to send go to the returned queue. Binding failures of
/// listening links are returned (the service refuses to start); clients and
/// serial ports retry.
pub async fn start(
    link: u16,
    endpoint: &Endpoint,
    injected: Option<Injected>,
    inbound: mpsc::Sender<Inbound>,
    stop: watch::Receiver<bool>,
) -> anyhow::Result<mpsc::Sender<Outbound>> {
    use anyhow::Context;
    let (tx, rx) = mpsc::channel(OUT_QUEUE);
    if let Some(spawn) = injected {
        spawn(TransportIo { link, inbound, outbound: rx, stop });
        return Ok(tx);
    }
    match endpoint {
        Endpoint::UdpIn(hp) => {
            let a = hp.resolve().with_context(|| format!("udpin:{hp}"))?;
            let sock = UdpSocket::bind(a).await.with_context(|| format!("cannot bind MAVLink UDP socket udpin:{hp}"))?;
            tokio::spawn(udp(link, sock, None, inbound, rx, stop));
        }
        Endpoint::UdpOut(hp) => {
            let target = hp.resolve().with_context(|| format!("udpout:{hp}"))?;
            let bind: SocketAddr = if target.is_ipv4() { ([0, 0, 0, 0], 0).into() } else { (std::net::Ipv6Addr::UNSPECIFIED, 0).into() };
            let sock = UdpSocket::bind(bind).await.with_context(|| format!("cannot bind a UDP socket for udpout:{hp}"))?;
            tokio::spawn(udp(link, sock, Some(target), inbound, rx, stop));
        }
        Endpoint::TcpServer(hp) => {
            let a = hp.resolve().with_context(|| format!("tcpin:{hp}"))?;
            let l = TcpListener::bind(a).await.with_context(|| format!("cannot listen on tcpin:{hp}"))?;
            tokio::spawn(tcp_server(link, l, inbound, rx, stop));
        }
        Endpoint::TcpClient(hp) => {
            tokio::spawn(tcp_client(link, hp.to_string(), inbound, rx, stop));
        }
        Endpoint::Serial { path, baud } => {
            tokio::spawn(serial(link, path.clone(), *baud, inbound, rx, stop));
        }
        Endpoint::Bus { .. } => anyhow::bail!("{endpoint}: a bus link needs its relay transport handed in"),
    }
    Ok(tx)
}

async fn stopped(stop: &mut watch::Receiver<bool>) {
    let _ = stop.wait_for(|s| *s).await;
}

/// A UDP link: datagrams in with their source; out to the peer's address.
/// With `target` (`udpout`), the target is a peer from the start.
async fn udp(
    link: u16,
    sock: UdpSocket,
    target: Option<SocketAddr>,
    inbound: mpsc::Sender<Inbound>,
    mut rx: mpsc::Receiver<Outbound>,
    mut stop: watch::Receiver<bool>,
) {
    if let Ok(a) = sock.local_addr() {
        let _ = inbound.send(Inbound::Bound { link, addr: a }).await;
    }
    if let Some(t) = target {
        let _ = inbound.send(Inbound::PeerUp { peer: Peer::udp(link, t) }).await;
    }
    let _ = inbound.send(Inbound::State { link, state: LinkUp::Up }).await;
    let mut buf = vec![0u8; 65_536];
    loop {
        tokio::select! {
            _ = stopped(&mut stop) => break,
            r = sock.recv_from(&mut buf) => match r {
                Ok((n, src)) => {
                    if inbound.send(Inbound::Data { peer: Peer::udp(link, src), bytes: buf[..n].to_vec() }).await.is_err() {
                        break;
                    }
                }
                Err(e) => tracing::debug!(link, error = %e, "UDP receive error"),
            },
            out = rx.recv() => match out {
                Some(Outbound { peer: Peer { addr: PeerAddr::Udp(a), .. }, bytes }) => {
                    if let Err(e) = sock.try_send_to(&bytes, a) {
                        tracing::debug!(link, addr = %a, error = %e, "UDP send failed");
                        let _ = inbound.try_send(Inbound::Error { link });
                    }
                }
                Some(_) => {}
                None => break,
            },
        }
    }
    let _ = inbound.send(Inbound::State { link, state: LinkUp::Down }).await;
}

/// Read a byte stream into whole frames for the link task until it ends
/// (or the link task is gone); `false` when the link task is gone.
async fn read_frames<R: AsyncRead + Unpin>(peer: Peer, mut r: R, inbound: &mpsc::Sender<Inbound>) -> bool {
    let mut framer = Framer::new();
    let mut buf = vec![0u8; 4096];
    loop {
        let n = match r.read(&mut buf).await {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) => {
                tracing::debug!(%peer, error = %e, "stream read failed");
                break;
            }
        };
        let pieces = framer.push(&buf[..n]);
        if pieces.is_empty() {
            continue;
        }
        // In stream order, as one buffer: frames and junk are scanned and
        // counted as a datagram's would be.
        let mut bytes = Vec::with_capacity(n + framer.pending());
        for p in pieces {
            match p {
                Piece::Frame(f) | Piece::Junk(f) => bytes.extend_from_slice(&f),
            }
        }
        if inbound.send(Inbound::Data { peer, bytes }).await.is_err() {
            return false;
        }
    }
    let rest: Vec<u8> = framer.finish().into_iter().flat_map(|(Piece::Frame(f) | Piece::Junk(f))| f).collect();
    if !rest.is_empty() {
        let _ = inbound.send(Inbound::Data { peer, bytes: rest }).await;
    }
    true
}

/// Write queued frames to a stream until the queue closes or a write fails.
async fn write_frames<W: AsyncWrite + Unpin>(link: u16, mut w: W, mut rx: mpsc::Receiver<Vec<u8>>, inbound: mpsc::Sender<Inbound>) {
    while let Some(b) = rx.recv().await {
        if let Err(e) = w.write_all(&b).await {
            tracing::debug!(link, error = %e, "stream write failed");
            let _ = inbound.try_send(Inbound::Error { link });
            break;
        }
    }
}

/// A `tcpin:` link: every accepted connection is a peer with its own reader
/// and writer.
async fn tcp_server(
    link: u16,
    listener: TcpListener,
    inbound: mpsc::Sender<Inbound>,
    mut rx: mpsc::Receiver<Outbound>,
    mut stop: watch::Receiver<bool>,
) {
    if let Ok(a) = listener.local_addr() {
        let _ = inbound.send(Inbound::Bound { link, addr: a }).await;
    }
    let _ = inbound.send(Inbound::State { link, state: LinkUp::Listening }).await;
    let mut writers: HashMap<u32, mpsc::Sender<Vec<u8>>> = HashMap::new();
    let (closed_tx, mut closed_rx) = mpsc::channel::<u32>(MAX_CONNECTIONS);
    let mut next_id: u32 = 0;
    loop {
        tokio::select! {
            _ = stopped(&mut stop) => break,
            acc = listener.accept() => match acc {
                Ok((stream, from)) if writers.len() < MAX_CONNECTIONS => {
                    let id = next_id;
                    next_id = next_id.wrapping_add(1);
                    let peer = Peer::conn(link, id);
                    tracing::info!(link, %from, conn = id, "MAVLink TCP connection accepted");
                    let _ = stream.set_nodelay(true);
                    let (r, w) = stream.into_split();
                    let (wtx, wrx) = mpsc::channel(CONN_QUEUE);
                    writers.insert(id, wtx);
                    tokio::spawn(write_frames(link, w, wrx, inbound.clone()));
                    let (inb, closed) = (inbound.clone(), closed_tx.clone());
                    let _ = inbound.send(Inbound::PeerUp { peer }).await;
                    tokio::spawn(async move {
                        read_frames(peer, r, &inb).await;
                        tracing::info!(link, %from, conn = id, "MAVLink TCP connection closed");
                        let _ = inb.send(Inbound::PeerDown { peer }).await;
                        let _ = closed.send(id).await;
                    });
                }
                Ok((_, from)) => {
                    tracing::warn!(link, %from, max = MAX_CONNECTIONS, "MAVLink TCP connection refused: too many connections");
                    let _ = inbound.try_send(Inbound::Error { link });
                }
                Err(e) => {
                    tracing::debug!(link, error = %e, "accept failed");
                    let _ = inbound.try_send(Inbound::Error { link });
                    tokio::time::sleep(Duration::from_millis(50)).await;
                }
            },
            Some(id) = closed_rx.recv() => {
                writers.remove(&id);
            }
            out = rx.recv() => match out {
                Some(Outbound { peer: Peer { addr: PeerAddr::Conn(id), .. }, bytes }) => {
                    if let Some(w) = writers.get(&id) {
                        if w.try_send(bytes).is_err() {
                            let _ = inbound.try_send(Inbound::Error { link });
                        }
                    }
                }
                Some(_) => {}
                None => break,
            },
        }
    }
    let _ = inbound.send(Inbound::State { link, state: LinkUp::Down }).await;
}

/// A `tcp:` client: connect, serve the connection, reconnect with backoff
/// when it drops; each connection a new peer.
async fn tcp_client(link: u16, target: String, inbound: mpsc::Sender<Inbound>, rx: mpsc::Receiver<Outbound>, stop: watch::Receiver<bool>) {
    let open = || async {
        let s = TcpStream::connect(&target).await?;
        let _ = s.set_nodelay(true);
        Ok(s)
    };
    let what = Reconnect { kind: "MAVLink TCP", target: &target, pause_after_close: false };
    reconnecting(link, what, open, inbound, rx, stop).await;
}

/// A serial port (telemetry radio): opened, served, reopened with backoff
/// when it fails (unplugged); each opening a new peer.
async fn serial(link: u16, path: String, baud: u32, inbound: mpsc::Sender<Inbound>, rx: mpsc::Receiver<Outbound>, stop: watch::Receiver<bool>) {
    use tokio_serial::SerialPortBuilderExt;
    let target = format!("{path},{baud}");
    let open = || async { tokio_serial::new(&path, baud).timeout(Duration::from_millis(100)).open_native_async().map_err(std::io::Error::from) };
    // A port that closes at once (unplugged) would be reopened in a spin.
    let what = Reconnect { kind: "serial port", target: &target, pause_after_close: true };
    reconnecting(link, what, open, inbound, rx, stop).await;
}

/// What a reconnecting link is, for its log lines and pacing.
struct Reconnect<'a> {
    kind: &'static str,
    target: &'a str,
    /// Wait the backoff after a connection closes too, not only after a failure.
    pause_after_close: bool,
}

/// The client side of a stream link, TCP or serial: open, serve, and on a
/// failure or a close open again with doubling backoff; each connection a
/// new peer. Ends when the service stops or the link task is gone.
async fn reconnecting<S, F, Fut>(
    link: u16,
    what: Reconnect<'_>,
    mut open: F,
    inbound: mpsc::Sender<Inbound>,
    mut rx: mpsc::Receiver<Outbound>,
    mut stop: watch::Receiver<bool>,
) where
    S: AsyncRead + AsyncWrite + Unpin,
    F: FnMut() -> Fut,
    Fut: std::future::Future<Output = std::io::Result<S>>,
{
    let Reconnect { kind, target, pause_after_close } = what;
    let mut backoff = BACKOFF.0;
    let mut id: u32 = 0;
    let mut failures = 0u32;
    loop {
        let _ = inbound.send(Inbound::State { link, state: LinkUp::Connecting }).await;
        let conn = tokio::select! {
            _ = stopped(&mut stop) => break,
            c = open() => c,
        };
        let stream = match conn {
            Ok(s) => s,
            Err(e) => {
                failures += 1;
                // The first failure and then every 16th: a vehicle still
                // powering up should not flood the log.
                if failures == 1 || failures.is_multiple_of(16) {
                    tracing::warn!(link, %target, error = %e, failures, retry_ms = backoff.as_millis() as u64, "{kind}: cannot connect; retrying");
                }
                let _ = inbound.try_send(Inbound::Error { link });
                tokio::select! {
                    _ = stopped(&mut stop) => break,
                    _ = tokio::time::sleep(backoff) => {}
                }
                backoff = (backoff * 2).min(BACKOFF.1);
                continue;
            }
        };
        failures = 0;
        backoff = BACKOFF.0;
        let peer = Peer::conn(link, id);
        id = id.wrapping_add(1);
        tracing::info!(link, %target, "{kind} connected");
        let _ = inbound.send(Inbound::State { link, state: LinkUp::Up }).await;
        let _ = inbound.send(Inbound::PeerUp { peer }).await;
        let (r, w) = tokio::io::split(stream);
        let gone = serve_stream(link, peer, r, w, &inbound, &mut rx, &mut stop).await;
        let _ = inbound.send(Inbound::PeerDown { peer }).await;
        if gone {
            break;
        }
        tracing::warn!(link, %target, "{kind} connection lost; reconnecting");
        if pause_after_close {
            tokio::select! {
                _ = stopped(&mut stop) => break,
                _ = tokio::time::sleep(backoff) => {}
            }
        }
    }
    let _ = inbound.send(Inbound::State { link, state: LinkUp::Down }).await;
}

/// Serve one stream connection (reader and the link's out queue) until it
/// ends; `true` when the service is stopping (or the link task is gone).
async fn serve_stream<R, W>(
    link: u16,
    peer: Peer,
    r: R,
    mut w: W,
    inbound: &mpsc::Sender<Inbound>,
    rx: &mut mpsc::Receiver<Outbound>,
    stop: &mut watch::Receiver<bool>,
) -> bool
where
    R: AsyncRead + Unpin,
    W: AsyncWrite + Unpin,
{
    let reader = read_frames(peer, r, inbound);
    tokio::pin!(reader);
    loop {
        tokio::select! {
            _ = stopped(stop) => return true,
            alive = &mut reader => return !alive,
            out = rx.recv() => match out {
                Some(o) if o.peer == peer => {
                    if let Err(e) = w.write_all(&o.bytes).await {
                        tracing::debug!(link, error = %e, "stream write failed");
                        let _ = inbound.try_send(Inbound::Error { link });
                        return false;
                    }
                }
                Some(_) => {} // for an earlier connection
                None => return true,
            },
        }
    }
}

