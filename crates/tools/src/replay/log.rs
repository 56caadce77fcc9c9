//! Reading a flight log for replay: every record of the tlog goes through the ground station's own link state machine ([`LinkState`]) with its tlog timestamp as receive time, exactly as the live service would have seen it arrive.
//! So the replay validates telemetry (no fix, out of range, stale, duplicates), detects
//! reboots and link loss, and maps vehicle clocks to the receive clock
//! ([`ToTracker`]) with the very code the live run uses.
//!
//! What comes out is, for one vehicle, the time-ordered list of what the GS
//! learnt and when: fixes and attitude samples (each with its receive time
//! `rx` and its own timestamp `t` on the receive clock), reboots and link
//! loss. Times are seconds since the first record of the log.
use serde::Serialize;
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::Path;
use std::time::Duration;
use uavbeam_station::link::tlog::{TlogError, TlogReader, TlogRecord, TlogStats};
use uavbeam_station::link::{Heard, LinkConfig, LinkEvent, LinkState, Position, RejectReason, ToTracker, VehicleKey};

/// A validated position fix as the GS received it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoggedFix {
    /// Receive time (tlog timestamp), s since the first record.
    pub rx: f64,
    /// The fix's own time (vehicle clock mapped to the receive clock), s.
    pub t: f64,
    pub pos: Position,
}

/// A validated attitude sample as the GS received it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoggedAttitude {
    pub rx: f64,
    pub t: f64,
    /// Roll, pitch, yaw (rad, NED, ZYX).
    pub rpy: [f64; 3],
}

/// What the GS learnt from the log, in receive order: what the live
/// service's trackers hear ([`Heard`]), times on the log's receive clock.
pub type LogEvent = Heard;

/// One vehicle's telemetry from a log.
#[derive(Debug, Clone)]
pub struct FlightLog {
    pub vehicle: VehicleKey,
    /// Unix time of the first record, µs.
    pub t0_unix_us: u64,
    /// Seconds from the first to the last record.
    pub duration_s: f64,
    /// Everything for this vehicle, ordered by receive time.
    pub events: Vec<(f64, LogEvent)>,
    /// Receive times of the reboots.
    pub reboots: Vec<f64>,
    /// (lost at, restored at) receive times; `None` = never restored.
    pub link_losses: Vec<(f64, Option<f64>)>,
    /// Tlog reader counters (corrupt frames, resyncs, truncated tail…).
    pub tlog: TlogStats,
    /// Records stamped earlier than their predecessor in the file (re-ordered).
    pub backwards_records: u64,
    /// GLOBAL_POSITION_INT / ATTITUDE messages of this vehicle in the log.
    pub position_msgs: u64,
    pub attitude_msgs: u64,
    /// Telemetry of this vehicle the link rejected, by reason.
    pub rejected: BTreeMap<String, u64>,
    /// Other vehicles that sent positions (sysid/compid → accepted fixes).
    pub other_vehicles: BTreeMap<String, u64>,
}

/// Why a log could not be used.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// (Displayed whole, without a source chain: the tlog error already
    /// says what went wrong, including any I/O error.)
    #[error("{0}")]
    Tlog(TlogError),
    #[error("{path}: empty file (no tlog records)")]
    Empty { path: String },
    #[error("{path}: no valid GLOBAL_POSITION_INT in the log (no vehicle with a GPS fix)")]
    NoFix { path: String },
    #[error("{path}: vehicle {want} sent no valid position (vehicles with fixes: {have})")]
    NoSuchVehicle { path: String, want: String, have: String },
}

impl From<TlogError> for LogError {
    fn from(e: TlogError) -> Self {
        LogError::Tlog(e)
    }
}

impl FlightLog {
    /// The fixes, in receive order.
    pub fn fixes(&self) -> impl Iterator<Item = LoggedFix> + '_ {
        self.events.iter().filter_map(|(rx, e)| match *e {
            Heard::Fix { t, pos } => Some(LoggedFix { rx: *rx, t, pos }),
            _ => None,
        })
    }

    /// The attitude samples, in receive order.
    pub fn attitudes(&self) -> impl Iterator<Item = LoggedAttitude> + '_ {
        self.events.iter().filter_map(|(rx, e)| match *e {
            Heard::Attitude { t, rpy } => Some(LoggedAttitude { rx: *rx, t, rpy }),
            _ => None,
        })
    }

    /// Read a tlog file; `sysid` picks the vehicle (default: the one with the
    /// most valid fixes).
    pub fn read(path: &Path, sysid: Option<u8>) -> Result<Self, LogError> {
        let reader = TlogReader::open(path)?;
        Self::from_reader(reader, sysid, &path.display().to_string())
    }

    /// As [`Self::read`], from any tlog reader (`name` is for messages).
    pub fn from_reader<R: std::io::Read>(mut reader: TlogReader<R>, sysid: Option<u8>, name: &str) -> Result<Self, LogError> {
        let (records, backwards) = sorted_records(&mut reader)?;
        if records.is_empty() && reader.stats() == &TlogStats::default() {
            // Not a byte read: "no valid fix" would send the user looking for a GPS problem.
            return Err(LogError::Empty { path: name.to_string() });
        }
        let t0 = records.first().map(|r| r.t_us);
        let (mut per, last_rx) = through_link(records);
        let with_fix: Vec<(VehicleKey, u64)> = per.iter().filter(|(_, v)| v.fixes > 0).map(|(k, v)| (*k, v.fixes)).collect();
        let chosen = choose_vehicle(&with_fix, sysid, name)?;
        let other_vehicles = with_fix.iter().filter(|(k, _)| *k != chosen).map(|(k, n)| (k.to_string(), *n)).collect();
        let v = per.remove(&chosen).unwrap_or_default();
        Ok(FlightLog {
            vehicle: chosen,
            t0_unix_us: t0.unwrap_or(0),
            duration_s: last_rx,
            events: v.events,
            reboots: v.reboots,
            link_losses: v.losses,
            tlog: reader.stats().clone(),
            backwards_records: backwards,
            position_msgs: v.position_msgs,
            attitude_msgs: v.attitude_msgs,
            rejected: v.rejected,
            other_vehicles,
        })
    }
}

/// Every record, ordered by the tlog timestamps (a stable sort: file order
/// among equal stamps), not by the vehicles' own clocks, which restart at a
/// reboot — appended recordings can leave a file out of order; and how many
/// records were stamped earlier than their predecessor.
fn sorted_records<R: std::io::Read>(reader: &mut TlogReader<R>) -> Result<(Vec<TlogRecord>, u64), LogError> {
    let mut last_us = 0u64;
    let mut backwards = 0u64;
    let mut records = Vec::new();
    for rec in reader.by_ref() {
        let rec = rec?;
        if rec.t_us < last_us {
            backwards += 1;
        }
        last_us = last_us.max(rec.t_us);
        records.push(rec);
    }
    records.sort_by_key(|r| r.t_us);
    Ok((records, backwards))
}

/// The records through the GS's link state machine and clock mapping, each
/// at its tlog time since the first: per vehicle what its tracker would
/// have heard, and the last record's time (s).
fn through_link(records: Vec<TlogRecord>) -> (BTreeMap<VehicleKey, PerVehicle>, f64) {
    let mut link = LinkState::new(LinkConfig::default());
    let mut to_tracker = ToTracker::default();
    // The replay's stand-in for the vehicle's address.
    let src: SocketAddr = ([127, 0, 0, 1], 14_550).into();
    let mut per: BTreeMap<VehicleKey, PerVehicle> = BTreeMap::new();
    let t0 = records.first().map_or(0, |r| r.t_us);
    let mut last_rx = 0.0;
    for rec in records {
        let now = Duration::from_micros(rec.t_us.saturating_sub(t0));
        let rx = now.as_secs_f64();
        last_rx = rx;
        let key = VehicleKey { sysid: rec.header.system_id as u8, compid: rec.header.component_id };
        match rec.msg {
            mavlink::dialects::common::MavMessage::GLOBAL_POSITION_INT(_) => per.entry(key).or_default().position_msgs += 1,
            mavlink::dialects::common::MavMessage::ATTITUDE(_) => per.entry(key).or_default().attitude_msgs += 1,
            _ => {}
        }
        let mut events = link.on_datagram(now, src, &rec.raw);
        events.extend(link.tick(now));
        let _ = link.poll(now);
        for ev in events {
            if let LinkEvent::Rejected { vehicle: Some(vehicle), reason, .. } = &ev {
                if is_telemetry_reason(*reason) {
                    *per.entry(*vehicle).or_default().rejected.entry(reason.as_str().to_string()).or_default() += 1;
                }
            }
            if let Some((vehicle, heard)) = to_tracker.on_event(&ev, rx) {
                per.entry(vehicle).or_default().heard(rx, heard);
            }
        }
    }
    (per, last_rx)
}

/// The vehicle to replay: `sysid`'s (its component with the most fixes), or
/// the one with the most fixes.
fn choose_vehicle(with_fix: &[(VehicleKey, u64)], sysid: Option<u8>, name: &str) -> Result<VehicleKey, LogError> {
    match sysid {
        Some(s) => with_fix.iter().filter(|(k, _)| k.sysid == s).max_by_key(|(_, n)| *n).map(|(k, _)| *k).ok_or_else(|| LogError::NoSuchVehicle {
            path: name.to_string(),
            want: format!("sysid {s}"),
            have: if with_fix.is_empty() { "none".into() } else { with_fix.iter().map(|(k, _)| k.to_string()).collect::<Vec<_>>().join(", ") },
        }),
        // Most fixes; ties to the lowest key (BTreeMap order, max_by_key keeps the last max: reverse).
        None => with_fix.iter().rev().max_by_key(|(_, n)| *n).map(|(k, _)| *k).ok_or_else(|| LogError::NoFix { path: name.to_string() }),
    }
}

/// Rejections of a known vehicle's telemetry content or timing (framing
/// errors are the tlog reader's business).
fn is_telemetry_reason(r: RejectReason) -> bool {
    use RejectReason::*;
    matches!(r, NonFinite | OutOfRange | NoFix | Duplicate | OutOfOrder | Stale | ClockAhead)
}

#[derive(Default)]
struct PerVehicle {
    events: Vec<(f64, LogEvent)>,
    fixes: u64,
    position_msgs: u64,
    attitude_msgs: u64,
    reboots: Vec<f64>,
    losses: Vec<(f64, Option<f64>)>,
    rejected: BTreeMap<String, u64>,
}

impl PerVehicle {
    /// What the vehicle's tracker hears at `rx`, with the fixes, reboots and
    /// link losses counted.
    fn heard(&mut self, rx: f64, heard: Heard) {
        match heard {
            Heard::Fix { .. } => self.fixes += 1,
            Heard::Rebooted => self.reboots.push(rx),
            Heard::LinkLost => self.losses.push((rx, None)),
            Heard::LinkRestored => {
                if let Some(l) = self.losses.last_mut() {
                    l.1 = Some(rx);
                }
            }
            Heard::Attitude { .. } => {}
        }
        self.events.push((rx, heard));
    }
}

/// A short, serialisable account of what the log held.
#[derive(Debug, Clone, Serialize)]
pub struct LogSummary {
    pub vehicle: String,
    pub start_unix_us: u64,
    pub duration_s: f64,
    pub position_msgs: u64,
    pub fixes: u64,
    pub attitude_msgs: u64,
    pub attitudes: u64,
    pub rejected: BTreeMap<String, u64>,
    pub corrupt_frames: u64,
    pub resyncs: u64,
    pub unknown_frames: u64,
    pub parse_errors: u64,
    pub skipped_bytes: u64,
    pub truncated_tail_bytes: u64,
    pub backwards_records: u64,
    pub reboots_at_s: Vec<f64>,
    pub link_lost: Vec<(f64, Option<f64>)>,
    pub other_vehicles: BTreeMap<String, u64>,
}

impl FlightLog {
    pub fn summary(&self) -> LogSummary {
        LogSummary {
            vehicle: self.vehicle.to_string(),
            start_unix_us: self.t0_unix_us,
            duration_s: self.duration_s,
            position_msgs: self.position_msgs,
            fixes: self.fixes().count() as u64,
            attitude_msgs: self.attitude_msgs,
            attitudes: self.attitudes().count() as u64,
            rejected: self.rejected.clone(),
            corrupt_frames: self.tlog.corrupt_frames,
            resyncs: self.tlog.resyncs,
            unknown_frames: self.tlog.unknown_frames,
            parse_errors: self.tlog.parse_errors,
            skipped_bytes: self.tlog.skipped_bytes,
            truncated_tail_bytes: self.tlog.truncated_tail_bytes,
            backwards_records: self.backwards_records,
            reboots_at_s: self.reboots.clone(),
            link_lost: self.link_losses.clone(),
            other_vehicles: self.other_vehicles.clone(),
        }
    }
}
