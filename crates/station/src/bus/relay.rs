//! The MAVLink relay, a link transport: the vehicle frames this site hears go out raw on `uavbeam.<site>.mavlink.<sysid>.<compid>`, and other sites' come in as frames of a `bus` link — so a site that does not hear a vehicle's radio still tracks it, through the same link state as a radio's frames.
use super::subjects;
use crate::link::peer::{Peer, PeerAddr};
use crate::link::transport::{Inbound, Injected, LinkUp, Outbound, TransportIo};
use futures_util::StreamExt;
use std::collections::HashMap;
use tokio::sync::{mpsc, watch};

/// The peer the link task addresses relay copies to: "publish on the bus".
pub use crate::link::transport::PUBLISH;

/// The relay as the bus link's transport, for the link task to start.
pub fn transport(url: String, site: String) -> Injected {
    Box::new(move |io: TransportIo| {
        tokio::spawn(run(io.link, url, site, io.inbound, io.outbound, io.stop));
    })
}

/// (sysid, compid) of a whole MAVLink frame.
fn sender(frame: &[u8]) -> Option<(u8, u8)> {
    match frame.first()? {
        0xFD => Some((*frame.get(5)?, *frame.get(6)?)),
        0xFE => Some((*frame.get(3)?, *frame.get(4)?)),
        _ => None,
    }
}

async fn stopped(stop: &mut watch::Receiver<bool>) {
    let _ = stop.wait_for(|s| *s).await;
}

/// Run the relay of link `link` for site `site` until `stop`.
pub async fn run(link: u16, url: String, site: String, inbound: mpsc::Sender<Inbound>, mut rx: mpsc::Receiver<Outbound>, mut stop: watch::Receiver<bool>) {
    let _ = inbound.send(Inbound::State { link, state: LinkUp::Connecting }).await;
    let name = format!("{site}-relay");
    let client = tokio::select! {
        _ = stopped(&mut stop) => return,
        c = super::connect(&url, &name) => c,
    };
    let client = match client {
        Ok(c) => c,
        Err(e) => {
            tracing::error!(error = %format!("{e:#}"), "bus relay: cannot connect; other sites' vehicles are not relayed");
            let _ = inbound.send(Inbound::State { link, state: LinkUp::Down }).await;
            return;
        }
    };
    let mut sub = match client.subscribe(subjects::ALL_MAVLINK).await {
        Ok(s) => s,
        Err(e) => {
            tracing::error!(error = %e, "bus relay: cannot subscribe");
            let _ = inbound.send(Inbound::State { link, state: LinkUp::Down }).await;
            return;
        }
    };
    let _ = inbound.send(Inbound::State { link, state: LinkUp::Up }).await;
    // Each other site is a peer of the bus link (numbered as first heard).
    let mut sites: HashMap<String, u32> = HashMap::new();
    loop {
        tokio::select! {
            _ = stopped(&mut stop) => break,
            msg = sub.next() => {
                let Some(msg) = msg else { break };
                let Some(from) = subjects::site_of(msg.subject.as_str()) else { continue };
                if from == site {
                    continue;
                }
                let n = sites.len() as u32;
                let id = match sites.get(from) {
                    Some(id) => *id,
                    None if n < 4096 => {
                        sites.insert(from.to_string(), n);
                        let _ = inbound.send(Inbound::PeerUp { peer: Peer::conn(link, n) }).await;
                        tracing::info!(site = %from, "bus relay: hearing another site's vehicles");
                        n
                    }
                    None => continue,
                };
                if inbound.send(Inbound::Data { peer: Peer::conn(link, id), bytes: msg.payload.to_vec() }).await.is_err() {
                    break;
                }
            }
            out = rx.recv() => match out {
                // Frames this site heard: relayed. Anything addressed to a
                // vehicle heard over the bus (our heartbeat, stream requests)
                // is not ours to send: its own site's radio answers it.
                Some(Outbound { peer: Peer { addr: PeerAddr::Conn(PUBLISH), .. }, bytes }) => {
                    let Some((sysid, compid)) = sender(&bytes) else { continue };
                    if client.publish(subjects::mavlink(&site, sysid, compid), bytes.into()).await.is_err() {
                        let _ = inbound.try_send(Inbound::Error { link });
                    }
                }
                Some(_) => {}
                None => break,
            },
        }
    }
    let _ = client.flush().await;
    let _ = inbound.send(Inbound::State { link, state: LinkUp::Down }).await;
}

#[cfg(test)]
mod tests {
    #[test]
    fn sender_of_v1_and_v2_frames() {
        assert_eq!(super::sender(&[0xFD, 9, 0, 0, 7, 42, 191, 0, 0, 0]), Some((42, 191)));
        assert_eq!(super::sender(&[0xFE, 9, 7, 42, 191, 0]), Some((42, 191)));
        assert_eq!(super::sender(&[0x00]), None);
    }
}
