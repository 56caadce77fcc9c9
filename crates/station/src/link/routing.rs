//! Routing between vehicles and ground-control stations (sans-I/O): which peer each (sysid, compid) was heard on, where a GCS's frame goes by its target, and MAVLink sequence-loss counting.
//!
//! The rule is mavlink-router's: a message without a target, or with
//! `target_system` 0, goes to every vehicle peer; `target_system` S with
//! `target_component` 0 to every peer S was heard on; (S, C) to the peer C
//! of S was heard on, else to S's peers; a target never heard of goes
//! nowhere (counted by the caller).
use super::codec::RawFrame;
use super::peer::Peer;
use mavlink::Message;
use std::collections::{BTreeSet, HashMap};

/// Most distinct (sysid, compid) routes kept: every key there is.
const MAX_ROUTES: usize = 1 << 16;

/// Learned routes: the latest peer each (sysid, compid) was heard on.
#[derive(Debug, Clone, Default)]
pub struct Routes {
    by_key: HashMap<(u8, u8), Peer>,
}

impl Routes {
    /// A frame from `(sysid, compid)` arrived from `peer` on a vehicle link.
    pub fn learn(&mut self, sysid: u8, compid: u8, peer: Peer) {
        if self.by_key.len() < MAX_ROUTES || self.by_key.contains_key(&(sysid, compid)) {
            self.by_key.insert((sysid, compid), peer);
        }
    }

    /// A connection closed: nothing is routed to it any more.
    pub fn forget_peer(&mut self, peer: Peer) {
        self.by_key.retain(|_, p| *p != peer);
    }

    /// Where a frame addressed to `target` (`None`: no target field) goes,
    /// each peer once, in order.
    pub fn destinations(&self, target: Option<(u8, u8)>) -> Vec<Peer> {
        let peers: BTreeSet<Peer> = match target {
            None | Some((0, _)) => self.by_key.values().copied().collect(),
            Some((s, c)) => match self.by_key.get(&(s, c)) {
                Some(p) if c != 0 => [*p].into(),
                _ => self.by_key.iter().filter(|((ks, _), _)| *ks == s).map(|(_, p)| *p).collect(),
            },
        };
        peers.into_iter().collect()
    }

    pub fn len(&self) -> usize {
        self.by_key.len()
    }

    pub fn is_empty(&self) -> bool {
        self.by_key.is_empty()
    }
}

/// The (target_system, target_component) a frame is addressed to; `None`
/// for messages without a target and for message ids the dialect does not
/// know (broadcast, as mavlink-router does).
pub fn target_of(frame: &RawFrame<'_>) -> Option<(u8, u8)> {
    let msg = frame.parse().ok()?;
    let s = msg.target_system_id()?;
    Some((s, msg.target_component_id().unwrap_or(0)))
}

/// Frames missing from each sender's MAVLink sequence numbers, counted as
/// pymavlink's `mavutil` counts them (`mav_loss`): per (link, sysid,
/// compid), the gap between the expected and the received sequence number.
#[derive(Debug, Clone, Default)]
pub struct SeqTracker {
    last: HashMap<(u16, u8, u8), u8>,
}

impl SeqTracker {
    /// A frame with sequence number `seq`: how many frames were lost before it.
    pub fn observe(&mut self, link: u16, sysid: u8, compid: u8, seq: u8) -> u64 {
        let key = (link, sysid, compid);
        let lost = match self.last.get(&key) {
            Some(&last) => u64::from(seq.wrapping_sub(last.wrapping_add(1))),
            None if self.last.len() >= MAX_ROUTES * 4 => return 0,
            None => 0,
        };
        self.last.insert(key, seq);
        lost
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seq_gaps_wrap_like_pymavlink() {
        let mut t = SeqTracker::default();
        assert_eq!(t.observe(0, 1, 1, 250), 0);
        assert_eq!(t.observe(0, 1, 1, 251), 0);
        assert_eq!(t.observe(0, 1, 1, 3), 7); // 252..=255, 0, 1, 2
        assert_eq!(t.observe(0, 2, 1, 9), 0, "another sender: its own stream");
        assert_eq!(t.observe(1, 1, 1, 200), 0, "another link: its own stream");
    }
}
