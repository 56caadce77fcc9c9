//! The publisher's bus sink: beam commands on `uavbeam.<site>.beam.<sysid>.<compid>`, status lines on `uavbeam.<site>.status`, through a bounded queue to the publishing task (a full queue or a bus that is down drops, counted — never blocks a block).
use super::shared::Shared;
use super::subjects;
use crate::publish::{Line, Sink};
use std::io;
use tokio::sync::mpsc;
use uavbeam_core::vehicle::VehicleKey;

/// Messages queued to the bus before more are dropped (≈ 1 s of 40 vehicles' beam commands).
pub const QUEUE: usize = 4096;

/// A (subject, payload) on its way out.
pub type Outgoing = (String, bytes::Bytes);

/// The sink side.
pub struct BusSink {
    site: String,
    tx: mpsc::Sender<Outgoing>,
    shared: Shared,
}

impl BusSink {
    pub fn new(site: &str, tx: mpsc::Sender<Outgoing>, shared: Shared) -> Self {
        BusSink { site: site.to_string(), tx, shared }
    }
}

impl Sink for BusSink {
    fn send_line(&mut self, line: &str) -> io::Result<()> {
        self.push(subjects::line(&self.site, "line"), line)
    }

    fn describe(&self) -> String {
        format!("bus:{}", subjects::line(&self.site, ">"))
    }

    fn send(&mut self, line: &Line, text: &str) -> io::Result<()> {
        let subject = match line {
            Line::Beam(b) => subjects::beam(&self.site, VehicleKey { sysid: b.sysid, compid: b.compid }),
            Line::Status(_) => subjects::status(&self.site),
            Line::Block(b) => subjects::line(&self.site, &format!("block.{}.{}", b.sysid, b.compid)),
        };
        self.push(subject, text)
    }
}

impl BusSink {
    fn push(&mut self, subject: String, text: &str) -> io::Result<()> {
        let payload = bytes::Bytes::copy_from_slice(text.trim_end().as_bytes());
        self.tx.try_send((subject, payload)).map_err(|_| {
            self.shared.lock().counters.publish_dropped += 1;
            io::Error::new(io::ErrorKind::WouldBlock, "bus queue full or closed")
        })
    }
}

/// The publishing task: sends what the sink (and the relay) queue, until
/// the queue closes. A publish to a client that is reconnecting is buffered
/// by the client; one that fails is counted.
pub async fn run(client: async_nats::Client, mut rx: mpsc::Receiver<Outgoing>, shared: Shared) {
    while let Some((subject, payload)) = rx.recv().await {
        if client.publish(subject, payload).await.is_err() {
            shared.lock().counters.publish_dropped += 1;
        }
    }
    let _ = client.flush().await;
}
