//! Where the monitor's lines come from: a source delivers each received text (one or more published lines) with its receive time and, for a fleet source, the site that sent it.
//!
//! The UDP socket is one source; a bus subscriber (the multi-site fleet)
//! is another beside it, feeding the same channel.
use std::io;
use std::time::Instant;
use tokio::sync::mpsc;

/// Text received at `at`; `site` names the publishing site when the source
/// knows it (a line's own `"site"` field is read as well).
#[derive(Debug, Clone)]
pub struct Received {
    pub at: Instant,
    pub text: String,
    pub site: Option<String>,
}

/// The channel sources feed.
pub type LineTx = mpsc::Sender<Received>;

/// The published UDP stream: every datagram as it arrives. Ends when the
/// receiver is gone; transient errors (ICMP echoes) are skipped.
pub async fn udp_lines(sock: tokio::net::UdpSocket, tx: LineTx) -> io::Result<()> {
    let mut buf = vec![0u8; 65_536];
    loop {
        match sock.recv_from(&mut buf).await {
            Ok((n, _)) => {
                let r = Received { at: Instant::now(), text: String::from_utf8_lossy(&buf[..n]).into_owned(), site: None };
                if tx.send(r).await.is_err() {
                    return Ok(());
                }
            }
            Err(e) if matches!(e.kind(), io::ErrorKind::ConnectionRefused | io::ErrorKind::ConnectionReset | io::ErrorKind::Interrupted) => {}
            Err(e) => return Err(e),
        }
    }
}

/// The fleet on the bus: every site's beam commands, block details and
/// status lines (`uavbeam.<site>.…`, docs/bus.md), each with its site.
/// Reconnects by itself; ends when the receiver is gone.
pub async fn bus_lines(url: String, tx: LineTx) -> anyhow::Result<()> {
    use futures_util::StreamExt;
    use uavbeam_station::bus::subjects;
    let client = uavbeam_station::bus::connect(&url, "monitor").await?;
    let mut subs = futures_util::stream::select_all([
        client.subscribe(subjects::ALL_BEAMS).await?,
        client.subscribe(subjects::ALL_STATUS).await?,
        client.subscribe("uavbeam.*.block.>").await?,
    ]);
    while let Some(m) = subs.next().await {
        let site = subjects::site_of(m.subject.as_str()).map(str::to_string);
        let r = Received { at: Instant::now(), text: String::from_utf8_lossy(&m.payload).into_owned(), site };
        if tx.send(r).await.is_err() {
            return Ok(());
        }
    }
    Ok(())
}
