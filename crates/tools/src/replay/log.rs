//! Reading a flight log for replay: every record of the tlog goes through the ground station's own link state machine ([`LinkState`]) with its tlog timestamp as receive time, exactly as the live service would have seen it arrive.
//! So the replay validates telemetry (no fix, out of range, stale, duplicates), detects
//! reboots and link loss, and maps vehicle clocks to the receive clock
//! ([`VehicleClock`]) with the very code the live run uses.
//!
//! What comes out is, for one vehicle, the time-ordered list of what the GS
//! learnt and when: fixes and attitude samples (each with its receive time
//! `rx` and its own timestamp `t` on the receive clock), reboots and link
//! loss. Times are seconds since the first record of the log.
use uavbeam_station::link::{LinkConfig, LinkEvent, LinkState, Position, RejectReason, TelemetryData, VehicleKey};
use uavbeam_core::vehicle::clock::VehicleClock;
use uavbeam_station::link::tlog::{TlogError, TlogReader, TlogStats};
use serde::Serialize;
use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::Path;
use std::time::Duration;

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

/// What the GS learnt from the log, in receive order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LogEvent {
    Fix(LoggedFix),
    Attitude(LoggedAttitude),
    Rebooted,
    LinkLost,
    LinkRestored,
}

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
    pub fn fixes(&self) -> impl Iterator<Item = &LoggedFix> + '_ {
        self.events.iter().filter_map(|(_, e)| match e {
            LogEvent::Fix(f) => Some(f),
            _ => None,
        })
    }

    /// The attitude samples, in receive order.
    pub fn attitudes(&self) -> impl Iterator<Item = &LoggedAttitude> + '_ {
        self.events.iter().filter_map(|(_, e)| match e {
            LogEvent::Attitude(a) => Some(a),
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
        let mut link = LinkState::new(LinkConfig::default());
        // The replay's stand-in for the vehicle's address.
        let src: SocketAddr = ([127, 0, 0, 1], 14_550).into();
        let mut t0: Option<u64> = None;
        let mut last_us = 0u64;
        let mut backwards = 0u64;
        let mut per: BTreeMap<VehicleKey, PerVehicle> = BTreeMap::new();
        let mut last_rx = 0.0;
        // Order by the tlog timestamps (a stable sort: file order among
        // equal stamps), not by the vehicles' own clocks, which restart at
        // a reboot. Appended recordings can leave a file out of order.
        let mut records = Vec::new();
        for rec in reader.by_ref() {
            let rec = rec?;
            if rec.t_us < last_us {
                backwards += 1;
            }
            last_us = last_us.max(rec.t_us);
            records.push(rec);
        }
        if records.is_empty() && reader.stats() == &TlogStats::default() {
            // Not a byte read: "no valid fix" would send the user looking for a GPS problem.
            return Err(LogError::Empty { path: name.to_string() });
        }
        records.sort_by_key(|r| r.t_us);
        for rec in records {
            let t0 = *t0.get_or_insert(rec.t_us);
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
                match ev {
                    LinkEvent::Telemetry { vehicle, data, .. } => {
                        let v = per.entry(vehicle).or_default();
                        let t = v.clock.map(data.time_boot_ms(), rx);
                        match data {
                            TelemetryData::Position(pos) => {
                                v.fixes += 1;
                                v.events.push((rx, LogEvent::Fix(LoggedFix { rx, t, pos })));
                            }
                            TelemetryData::Attitude(a) => v.events.push((
                                rx,
                                LogEvent::Attitude(LoggedAttitude { rx, t, rpy: [a.roll_rad, a.pitch_rad, a.yaw_rad] }),
                            )),
                        }
                    }
                    LinkEvent::VehicleRebooted { vehicle } => {
                        let v = per.entry(vehicle).or_default();
                        v.clock.reset();
                        v.reboots.push(rx);
                        v.events.push((rx, LogEvent::Rebooted));
                    }
                    LinkEvent::LinkLost { vehicle, .. } => {
                        let v = per.entry(vehicle).or_default();
                        v.losses.push((rx, None));
                        v.events.push((rx, LogEvent::LinkLost));
                    }
                    LinkEvent::LinkRestored { vehicle, .. } => {
                        let v = per.entry(vehicle).or_default();
                        if let Some(l) = v.losses.last_mut() {
                            l.1 = Some(rx);
                        }
                        v.events.push((rx, LogEvent::LinkRestored));
                    }
                    LinkEvent::Rejected { vehicle: Some(vehicle), reason, .. } if is_telemetry_reason(reason) => {
                        *per.entry(vehicle).or_default().rejected.entry(reason.as_str().to_string()).or_default() += 1;
                    }
                    _ => {}
                }
            }
        }
        let tlog = reader.stats().clone();
        let with_fix: Vec<(VehicleKey, u64)> = per.iter().filter(|(_, v)| v.fixes > 0).map(|(k, v)| (*k, v.fixes)).collect();
        let chosen = match sysid {
            Some(s) => with_fix.iter().filter(|(k, _)| k.sysid == s).max_by_key(|(_, n)| *n).map(|(k, _)| *k).ok_or_else(|| {
                LogError::NoSuchVehicle {
                    path: name.to_string(),
                    want: format!("sysid {s}"),
                    have: if with_fix.is_empty() { "none".into() } else { with_fix.iter().map(|(k, _)| k.to_string()).collect::<Vec<_>>().join(", ") },
                }
            })?,
            // Most fixes; ties to the lowest key (BTreeMap order, max_by_key keeps the last max: reverse).
            None => with_fix.iter().rev().max_by_key(|(_, n)| *n).map(|(k, _)| *k).ok_or_else(|| LogError::NoFix { path: name.to_string() })?,
        };
        let other_vehicles = with_fix.iter().filter(|(k, _)| *k != chosen).map(|(k, n)| (k.to_string(), *n)).collect();
        let v = per.remove(&chosen).unwrap_or_default();
        Ok(FlightLog {
            vehicle: chosen,
            t0_unix_us: t0.unwrap_or(0),
            duration_s: last_rx,
            events: v.events,
            reboots: v.reboots,
            link_losses: v.losses,
            tlog,
            backwards_records: backwards,
            position_msgs: v.position_msgs,
            attitude_msgs: v.attitude_msgs,
            rejected: v.rejected,
            other_vehicles,
        })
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
    clock: VehicleClock,
    events: Vec<(f64, LogEvent)>,
    fixes: u64,
    position_msgs: u64,
    attitude_msgs: u64,
    reboots: Vec<f64>,
    losses: Vec<(f64, Option<f64>)>,
    rejected: BTreeMap<String, u64>,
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
