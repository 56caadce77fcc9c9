//! Reliability-test support (tests/rel_*.rs): a fault-injecting UDP proxy between a simulated vehicle and the GS, frame builders for bad input, and helpers over the published status lines and beams.
//!
//! The proxy sits where a radio modem would: the GS sees the proxy's GS-side
//! socket as the vehicle's address, so frames injected through it come from
//! the vehicle's own address (the worst case: nothing distinguishes them by
//! source), while the attacker socket models a second host.
#![allow(dead_code)]

use mavlink::dialects::common::{MavMessage, GLOBAL_POSITION_INT_DATA};
use mavlink::MavHeader;
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use tokio::net::UdpSocket;
use uavbeam_station::link::codec::{encode_v2, scan, Scanned};
use uavbeam_station::publish::{BeamCommand, StatusLine};

/// What the proxy does to vehicle → GS traffic.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Mode {
    Pass,
    /// Every datagram sent twice.
    Duplicate,
    /// Datagrams swapped in pairs (the second of a pair goes first).
    Reorder,
    /// Nothing forwarded, either direction.
    Blackout,
    /// Re-encode every frame with this sysid (a vehicle changing its id).
    RewriteSysid(u8),
    /// Forward requests, drop this fraction of the replies (seeded).
    DropReplies(f64),
    /// Forward requests, delay every reply by a seeded uniform time in
    /// [min, max] µs (a slow front end: replies may overtake each other).
    DelayReplies(u64, u64),
    /// Front-end replies with their request id changed (answers to nobody).
    WrongReplyId,
    /// Front-end measure replies with their first magnitude set to NaN.
    NanReplies,
    /// Re-stamp GLOBAL_POSITION_INT / ATTITUDE: `time_boot_ms` + the two
    /// shifts (ms) in turn, per message kind (equal shifts: a clock step).
    ShiftTime([i64; 2]),
}

#[derive(Debug, Default, Clone, Copy)]
pub struct ProxyStats {
    pub to_gs: u64,
    pub to_vehicle: u64,
    /// GLOBAL_POSITION_INT / ATTITUDE frames sent a second time (Duplicate).
    pub data_frames_duplicated: u64,
    /// Datagram pairs swapped (Reorder).
    pub swapped: u64,
    pub dropped: u64,
    /// Replies changed (WrongReplyId, NanReplies).
    pub mangled: u64,
}

struct Shared {
    mode: Mode,
    stats: ProxyStats,
    vehicle: Option<SocketAddr>,
    held: Option<Vec<u8>>,
    target: SocketAddr,
    rng: rand_chacha::ChaCha8Rng,
    /// The latest GLOBAL_POSITION_INT forwarded, per sysid (to forge plausible frames).
    last_gpi: BTreeMap<u8, (u8, GLOBAL_POSITION_INT_DATA)>,
    seq: u8,
    /// Frames re-stamped so far per message id (ShiftTime alternates on it).
    shifted: BTreeMap<u32, u64>,
}

pub struct Proxy {
    /// Give this to the vehicle as its GCS address.
    pub vehicle_side: SocketAddr,
    /// The vehicle's address as the GS sees it.
    pub gs_side: SocketAddr,
    gs_sock: Arc<UdpSocket>,
    gs: SocketAddr,
    shared: Arc<Mutex<Shared>>,
}

fn is_data(bytes: &[u8]) -> u64 {
    scan(bytes)
        .filter(|i| matches!(i, Scanned::Frame(f) if f.msg_id == 33 || f.msg_id == 30))
        .count() as u64
}

fn rewrite(bytes: &[u8], sysid: u8) -> Vec<u8> {
    let mut out = Vec::new();
    for item in scan(bytes) {
        if let Scanned::Frame(f) = item {
            if let Ok(m) = f.parse() {
                let h = MavHeader { system_id: u32::from(sysid), component_id: f.compid, sequence: f.seq };
                if let Ok(b) = encode_v2(h, &m, None) {
                    out.extend(b);
                }
            }
        }
    }
    out
}

fn restamp(bytes: &[u8], shifts: [i64; 2], count: &mut BTreeMap<u32, u64>) -> Vec<u8> {
    let shift = |t: u32, id: u32, count: &mut BTreeMap<u32, u64>| {
        let k = count.entry(id).or_insert(0);
        *k += 1;
        (i64::from(t) + shifts[(*k % 2) as usize]).clamp(0, i64::from(u32::MAX)) as u32
    };
    let mut out = Vec::new();
    for item in scan(bytes) {
        if let Scanned::Frame(f) = item {
            let h = MavHeader { system_id: u32::from(f.sysid), component_id: f.compid, sequence: f.seq };
            let m = match f.parse() {
                Ok(MavMessage::GLOBAL_POSITION_INT(mut m)) => {
                    m.time_boot_ms = shift(m.time_boot_ms, 33, count);
                    MavMessage::GLOBAL_POSITION_INT(m)
                }
                Ok(MavMessage::ATTITUDE(mut m)) => {
                    m.time_boot_ms = shift(m.time_boot_ms, 30, count);
                    MavMessage::ATTITUDE(m)
                }
                Ok(m) => m,
                Err(_) => continue,
            };
            if let Ok(b) = encode_v2(h, &m, None) {
                out.extend(b);
            }
        }
    }
    out
}

impl Proxy {
    /// A proxy forwarding to `gs` (the GS MAVLink address) — or any UDP peer.
    pub async fn start(gs: SocketAddr) -> Proxy {
        let vsock = Arc::new(UdpSocket::bind("127.0.0.1:0").await.unwrap());
        let gsock = Arc::new(UdpSocket::bind("127.0.0.1:0").await.unwrap());
        let shared = Arc::new(Mutex::new(Shared {
            mode: Mode::Pass,
            stats: ProxyStats::default(),
            vehicle: None,
            held: None,
            target: gs,
            rng: <rand_chacha::ChaCha8Rng as rand::SeedableRng>::seed_from_u64(99),
            last_gpi: BTreeMap::new(),
            seq: 0,
            shifted: BTreeMap::new(),
        }));
        let p = Proxy {
            vehicle_side: vsock.local_addr().unwrap(),
            gs_side: gsock.local_addr().unwrap(),
            gs_sock: gsock.clone(),
            gs,
            shared: shared.clone(),
        };
        // vehicle → GS
        let (v2, g2, s2) = (vsock.clone(), gsock.clone(), shared.clone());
        tokio::spawn(async move {
            let mut buf = vec![0u8; 65536];
            while let Ok((n, from)) = v2.recv_from(&mut buf).await {
                let data = buf[..n].to_vec();
                let sends: Vec<Vec<u8>> = {
                    let mut s = s2.lock().unwrap();
                    s.vehicle = Some(from);
                    for item in scan(&data) {
                        if let Scanned::Frame(f) = item {
                            if let Ok(MavMessage::GLOBAL_POSITION_INT(m)) = f.parse() {
                                s.last_gpi.insert(f.sysid, (f.compid, m));
                            }
                        }
                    }
                    match s.mode {
                        Mode::Pass | Mode::DropReplies(_) | Mode::DelayReplies(..) | Mode::WrongReplyId | Mode::NanReplies => vec![data],
                        Mode::Blackout => {
                            s.stats.dropped += 1;
                            vec![]
                        }
                        Mode::Duplicate => {
                            s.stats.data_frames_duplicated += is_data(&data);
                            vec![data.clone(), data]
                        }
                        Mode::Reorder => match s.held.take() {
                            None => {
                                s.held = Some(data);
                                vec![]
                            }
                            Some(first) => {
                                s.stats.swapped += 1;
                                vec![data, first]
                            }
                        },
                        Mode::RewriteSysid(id) => vec![rewrite(&data, id)],
                        Mode::ShiftTime(shifts) => vec![restamp(&data, shifts, &mut s.shifted)],
                    }
                };
                let target = s2.lock().unwrap().target;
                for d in sends {
                    if g2.send_to(&d, target).await.is_ok() {
                        s2.lock().unwrap().stats.to_gs += 1;
                    }
                }
            }
        });
        // GS → vehicle
        let (v3, g3, s3) = (vsock, gsock, shared);
        tokio::spawn(async move {
            let mut buf = vec![0u8; 65536];
            while let Ok((n, _)) = g3.recv_from(&mut buf).await {
                let (to, pass, delay) = {
                    let mut s = s3.lock().unwrap();
                    let pass = match s.mode {
                        Mode::Blackout => false,
                        Mode::DropReplies(f) => !rand::RngExt::random_bool(&mut s.rng, f),
                        _ => true,
                    };
                    if !pass {
                        s.stats.dropped += 1;
                    }
                    let delay = match s.mode {
                        Mode::DelayReplies(lo, hi) => Some(std::time::Duration::from_micros(rand::RngExt::random_range(&mut s.rng, lo..=hi))),
                        _ => None,
                    };
                    match s.mode {
                        // Header: magic(4) version kind flags(2) request_id(4) body_len(4).
                        Mode::WrongReplyId if n >= 16 => {
                            let id = u32::from_le_bytes([buf[8], buf[9], buf[10], buf[11]]).wrapping_add(1000);
                            buf[8..12].copy_from_slice(&id.to_le_bytes());
                            s.stats.mangled += 1;
                        }
                        // A measure reply (kind 2): sysid compid count(2) duration(4) t_meas(8), then f64 magnitudes.
                        Mode::NanReplies if n >= 40 && buf[5] == 2 => {
                            buf[32..40].copy_from_slice(&f64::NAN.to_le_bytes());
                            s.stats.mangled += 1;
                        }
                        _ => {}
                    }
                    (s.vehicle, pass, delay)
                };
                if let (Some(to), true, Some(d)) = (to, pass, delay) {
                    // Off the receive loop, so one slow reply does not hold up the next.
                    let (v4, s4, reply) = (v3.clone(), s3.clone(), buf[..n].to_vec());
                    tokio::spawn(async move {
                        let _ = tokio::task::spawn_blocking(move || std::thread::sleep(d)).await;
                        if v4.send_to(&reply, to).await.is_ok() {
                            s4.lock().unwrap().stats.to_vehicle += 1;
                        }
                    });
                    continue;
                }
                if let (Some(to), true) = (to, pass) {
                    if v3.send_to(&buf[..n], to).await.is_ok() {
                        s3.lock().unwrap().stats.to_vehicle += 1;
                    }
                }
            }
        });
        p
    }

    pub fn set_mode(&self, m: Mode) {
        let mut s = self.shared.lock().unwrap();
        if let Some(held) = s.held.take() {
            // Release a datagram held for reordering (late: counts as reordered).
            let sock = self.gs_sock.clone();
            let gs = self.gs;
            tokio::spawn(async move {
                let _ = sock.send_to(&held, gs).await;
            });
        }
        s.mode = m;
    }

    /// Forward to another peer from now on (a restarted GS).
    pub fn set_target(&self, to: SocketAddr) {
        self.shared.lock().unwrap().target = to;
    }

    pub fn stats(&self) -> ProxyStats {
        self.shared.lock().unwrap().stats
    }

    /// The latest real GLOBAL_POSITION_INT of `sysid` (compid, message).
    pub fn last_gpi(&self, sysid: u8) -> Option<(u8, GLOBAL_POSITION_INT_DATA)> {
        self.shared.lock().unwrap().last_gpi.get(&sysid).cloned()
    }

    /// Send raw bytes to the GS from the vehicle's address.
    pub async fn inject(&self, bytes: &[u8]) {
        let to = self.shared.lock().unwrap().target;
        let _ = self.gs_sock.send_to(bytes, to).await;
    }

    /// Encode `msg` as MAVLink 2 from `sysid`/`compid` and inject it.
    pub async fn inject_msg(&self, sysid: u8, compid: u8, msg: &MavMessage) {
        let b = frame(sysid, compid, self.next_seq(), msg);
        self.inject(&b).await;
    }

    fn next_seq(&self) -> u8 {
        let mut s = self.shared.lock().unwrap();
        s.seq = s.seq.wrapping_add(1);
        s.seq
    }
}

/// A MAVLink 2 frame.
pub fn frame(sysid: u8, compid: u8, seq: u8, msg: &MavMessage) -> Vec<u8> {
    encode_v2(MavHeader { system_id: u32::from(sysid), component_id: compid, sequence: seq }, msg, None).unwrap()
}

/// A MAVLink 1 frame.
pub fn frame_v1(sysid: u8, compid: u8, seq: u8, msg: &MavMessage) -> Vec<u8> {
    let mut out = Vec::new();
    mavlink::write_versioned_msg(
        &mut out,
        mavlink::MavlinkVersion::V1,
        MavHeader { system_id: u32::from(sysid), component_id: compid, sequence: seq },
        msg,
    )
    .unwrap();
    out
}

/// A MAVLink 2 frame with an arbitrary message id and a correct-looking layout
/// (its CRC cannot be checked without the id's CRC_EXTRA).
pub fn raw_v2(sysid: u8, msg_id: u32, payload: &[u8]) -> Vec<u8> {
    let mut f = vec![0xFD, payload.len() as u8, 0, 0, 0, sysid, 1];
    f.extend_from_slice(&msg_id.to_le_bytes()[..3]);
    f.extend_from_slice(payload);
    f.extend_from_slice(&[0x12, 0x34]);
    f
}

/// Cumulative rejections per reason in the newest status line.
pub fn rejections(status: &Arc<Mutex<Vec<StatusLine>>>) -> BTreeMap<String, u64> {
    status.lock().unwrap().last().map(|s| s.rejections.clone()).unwrap_or_default()
}

/// `after − before`, per reason, non-zero entries only.
pub fn delta(before: &BTreeMap<String, u64>, after: &BTreeMap<String, u64>) -> BTreeMap<String, u64> {
    after
        .iter()
        .filter_map(|(k, v)| {
            let d = v - before.get(k).copied().unwrap_or(0);
            (d > 0).then(|| (k.clone(), d))
        })
        .collect()
}

/// Mean achieved gain and count of `sysid`'s beams in [from, to] µs.
pub fn window_gain(beams: &[BeamCommand], sysid: u8, from_us: u64, to_us: u64) -> (f64, usize) {
    let g: Vec<f64> = beams
        .iter()
        .filter(|b| b.sysid == sysid && b.t_us >= from_us && b.t_us <= to_us)
        .filter_map(|b| b.gain_achieved)
        .collect();
    if g.is_empty() {
        (f64::NAN, 0)
    } else {
        (g.iter().sum::<f64>() / g.len() as f64, g.len())
    }
}

/// Min achieved gain of `sysid`'s beams in [from, to] µs.
pub fn window_min_gain(beams: &[BeamCommand], sysid: u8, from_us: u64, to_us: u64) -> f64 {
    beams
        .iter()
        .filter(|b| b.sysid == sysid && b.t_us >= from_us && b.t_us <= to_us)
        .filter_map(|b| b.gain_achieved)
        .fold(f64::INFINITY, f64::min)
}

/// One measured row for docs/RELIABILITY.md (printed by the tests as
/// `ROW | ...` so a run's output can be pasted into the table).
pub fn row(test: &str, injected: &str, amount: &str, did: &str, figure: &str) {
    eprintln!("ROW | {test} | {injected} | {amount} | {did} | {figure} |");
}
