//! The line schema: every JSON line the publisher sends (beam commands, status lines, block details), the one definition the ground station serialises and the monitor reads back.
//! Documented in `docs/beam-command.md`; [`SCHEMA_VERSION`] is bumped on any
//! incompatible change, and older senders' lines still parse (serde defaults).

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Version of the line schema; bumped on any incompatible change.
pub const SCHEMA_VERSION: u32 = 4;

/// One beam-steering command (per vehicle, per block).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BeamCommand {
    pub schema: u32,
    /// Block time, µs since the Unix epoch.
    pub t_us: u64,
    pub sysid: u8,
    pub compid: u8,
    /// Pilot-block index.
    pub k: u64,
    /// Scheme name (config names, e.g. "gpr-hybrid").
    pub scheme: String,
    /// Steered spatial frequencies in the array frame.
    pub u: f64,
    pub v: f64,
    /// The steered direction (u, v) in the array frame: azimuth from the
    /// array x-axis towards y, [0, 360), and elevation above the array plane
    /// (90° − off boresight), degrees.
    pub az_array_deg: f64,
    pub el_array_deg: f64,
    /// The estimated position seen from the site: compass bearing (from
    /// North, clockwise, [0, 360)) and elevation above the horizon, degrees.
    /// Schema 1's `az_deg`/`el_deg` were these, documented as the former.
    pub bearing_deg: f64,
    pub elevation_deg: f64,
    /// Phase code of every element, `0..2^phase_bits`, element order
    /// n = ix·ny + iy.
    pub phase_codes: Vec<u16>,
    /// Pilot measurements spent in this block.
    pub pilots: u32,
    /// Estimator iterations in this block.
    pub iterations: u32,
    /// Predicted normalised beamforming gain (0..1) and spectral efficiency (bit/s/Hz).
    pub gain_pred: Option<f64>,
    pub se_pred: Option<f64>,
    /// What the direction rests on: "measured", "prediction", "carried", "fit-failed",
    /// "at-edge" (the estimate failed and `gain_pred` is the flight data's,
    /// with the beam's offset from the prediction), or a fallback to the
    /// prediction: "blockage", "low-snr", "inconsistent", "outside-fov",
    /// "out-of-time" (docs/beam-command.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub estimate: Option<String>,
    /// Age of the newest GPS fix used, ms.
    pub gps_age_ms: Option<f64>,
    /// Estimated vehicle position, ENU metres from the site.
    pub enu_m: [f64; 3],
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// m above mean sea level.
    pub alt_m: f64,
    /// Reported by a (simulated) front end after steering, when available.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gain_achieved: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub se_achieved: Option<f64>,
    /// The ground station's compute time for this block (µs), front end included.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub compute_us: Option<f64>,
    /// Measurement rounds (batches to the front end) in this block.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rounds: Option<u32>,
    /// Pilot air time over the block period (0..), `[airtime]`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub overhead: Option<f64>,
    /// Predicted and achieved SE on the air time the pilots leave:
    /// (1 − overhead)·SE (bit/s/Hz).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub se_eff_pred: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub se_eff_achieved: Option<f64>,
    /// The site that serves this block (with a bus, docs/bus.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub site: Option<String>,
    /// The predicted position (ENU m from the site) the block started from:
    /// GPS/INS extrapolated to the block time (schema 4; absent before).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pred_enu_m: Option<[f64; 3]>,
    /// The vehicle's data share of the array's last frame (data symbols
    /// over the frame's symbols) and its throughput there, share × the
    /// expected SE (bit/s/Hz); absent before its first frame closes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub share: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub throughput: Option<f64>,
}

/// Per-second rates over the last status period.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Rates {
    pub datagrams_per_s: f64,
    pub frames_per_s: f64,
    pub position_per_s: f64,
    pub attitude_per_s: f64,
    pub rejected_per_s: f64,
    /// Pilot blocks run, all vehicles together: one beam command each.
    pub blocks_per_s: f64,
    /// Pilot measurements per second, all vehicles together (schema 3; schema
    /// 2 called it `beams_per_s`, which is still read).
    #[serde(alias = "beams_per_s")]
    pub pilots_per_s: f64,
    /// Share of the array's air time spent on pilots over the period, all
    /// vehicles together: pilots_per_s × `[airtime] symbol_us` (1 = every
    /// symbol a pilot). Optional in schema 1 (0 from older senders).
    #[serde(default)]
    pub pilot_airtime: f64,
}

/// Link state of one vehicle in a status line.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct VehicleLine {
    pub sysid: u8,
    pub compid: u8,
    pub addr: String,
    /// "up" | "lost".
    pub link: String,
    pub silent_ms: u64,
    pub streams_confirmed: u32,
    /// Front-end health over the last status period: "ok" | "degraded" |
    /// "failing" (see [`FrontendStatus`]); absent for a vehicle not tracked.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub frontend: Option<String>,
    /// "ok" | "rejecting": every frame of one of its telemetry streams
    /// rejected by the message clock (stale, out of order, clock ahead) for
    /// over a second. Added in schema 2 ("" from older senders).
    #[serde(default)]
    pub clock: String,
    /// Length of that run of rejections so far, ms (0 when accepting).
    #[serde(default)]
    pub rejecting_ms: u64,
    /// Why, while `clock` is "rejecting".
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rejecting_reason: Option<String>,
    /// The link it is heard on (its `links[].name`; "" from older senders).
    #[serde(default)]
    pub via: String,
    /// Frames missing from its MAVLink sequence numbers, cumulative, and
    /// the fraction lost over the last status period (lost / (lost + received)).
    #[serde(default)]
    pub seq_lost: u64,
    #[serde(default)]
    pub loss: f64,
    /// Telemetry accepted over the last status period, per second.
    #[serde(default)]
    pub position_per_s: f64,
    #[serde(default)]
    pub attitude_per_s: f64,
    /// With a bus: the site that owns (serves) the vehicle, whether this
    /// site serves it now, and how long ago the owner last renewed (ms).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub owner: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub serving: Option<bool>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lease_age_ms: Option<u64>,
    /// Seconds since the GS first heard this vehicle (absent from older senders).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub flight_time_s: Option<f64>,
    /// The tracker's calibration of this vehicle's world: GPS offset (with
    /// the site-survey error), telemetry latency, the array's mount error and
    /// the noise-floor error, each with its σ, and the model check (absent:
    /// no calibration, or from older senders).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub calibration: Option<CalibrationReport>,
    /// Conditions the operator should know: "model-mismatch" (the declared
    /// sensor model disagrees with the pilots).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub flags: Vec<String>,
    /// Its data share of the array's last frame and the throughput there
    /// (share × expected SE, bit/s/Hz); absent for a vehicle not tracked.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub share: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub throughput: Option<f64>,
}

pub use crate::link::line::LinkLine;
/// The tracker's calibration report, as the status line carries it.
pub use uavbeam_core::tracker::calibration::CalibrationReport;


/// Front-end health over the last status period, all vehicles together.
/// `state` is the worst vehicle's: "ok" (no failed request), "degraded"
/// (some failed), "failing" (half or more failed, or none answered).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct FrontendStatus {
    pub state: String,
    /// What the front ends did over the period (the same fields on the wire:
    /// ok, timeouts, malformed, refused, io, out_of_time).
    #[serde(flatten)]
    pub counts: crate::frontend::slot::FrontEndCounts,
}

/// Periodic status line.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct StatusLine {
    pub schema: u32,
    pub t_us: u64,
    pub uptime_s: f64,
    pub rates: Rates,
    /// Cumulative rejections per reason (every reason present).
    pub rejections: BTreeMap<String, u64>,
    /// Cumulative pilot blocks that missed their deadline.
    pub deadline_misses: u64,
    pub vehicles: Vec<VehicleLine>,
    /// Cumulative lines that could not be published.
    pub publish_errors: u64,
    /// Vehicles refused so far (distinct): by admission control (the
    /// workers' load) or at the link's full vehicle table.
    #[serde(default)]
    pub vehicles_refused: u64,
    /// Vehicles refused by admission control now, waiting for capacity.
    #[serde(default)]
    pub vehicles_waiting: u64,
    #[serde(default)]
    pub frontend: FrontendStatus,
    /// Every MAVLink link (vehicle links, then forward links); absent from
    /// older senders.
    #[serde(default)]
    pub links: Vec<LinkLine>,
    /// Ground-control stations heard so far (never vehicles).
    #[serde(default)]
    pub gcs_peers: u64,
    /// With a bus: this site, the bus state and its counters (docs/bus.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bus: Option<BusLine>,
    /// The array's geometry, for plan views (schema 4; absent before).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub array: Option<ArrayLine>,
    /// The array's air time in its last frame (absent from older senders).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub air: Option<AirLine>,
}

/// How the array's last frame was spent: RF chains and symbols a chain,
/// the fractions of its chain-symbols on pilots, data and idle, frames
/// closed, vehicles tracked on it, and vehicles refused (distinct, so far)
/// because the array had no room for their minimum share.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct AirLine {
    pub rf_chains: usize,
    pub symbols: usize,
    pub pilots: f64,
    pub data: f64,
    pub idle: f64,
    pub frames: u64,
    pub vehicles: usize,
    pub vehicles_refused: u64,
}

/// The bus part of a status line.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct BusLine {
    pub site: String,
    /// Whether the track bucket is in view.
    pub connected: bool,
    /// Vehicles this site serves now, and tracks without serving.
    pub serving: u64,
    pub standby: u64,
    #[serde(flatten)]
    pub counters: BusCounters,
}

/// The bus's counters in a status line (`bus`, flattened; docs/bus.md).
/// The bus keeps its live counts in this type (`bus::shared` re-exports it):
/// the schema owns it, so the publisher needs nothing from the bus.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct BusCounters {
    /// Records this site created (first claim of a vehicle).
    pub created: u64,
    pub renewals: u64,
    /// Vehicles this site took from a live owner, and lost to another site.
    pub handovers_in: u64,
    pub handovers_out: u64,
    /// Vehicles this site took after the owner's lease lapsed.
    pub takeovers: u64,
    /// Writes refused because the record had changed (a race lost: counted, no harm).
    pub cas_conflicts: u64,
    /// Writes that failed (bus down, timeouts).
    pub write_errors: u64,
    /// Frames relayed to other sites, and taken from them.
    pub relayed_out: u64,
    pub relayed_in: u64,
    /// Relayed frames dropped because this site already had them.
    pub relay_duplicates: u64,
    /// Bus messages that could not be sent (queue full, bus down).
    pub publish_dropped: u64,
    /// Blocks this site ran but did not serve (another site serves the vehicle).
    pub standby_blocks: u64,
}

/// The array in a status line: elements, orientation (`[array]` yaw of the
/// x-axis from east, counter-clockwise, and boresight tilt from zenith) and
/// field of view (largest angle off boresight), degrees.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct ArrayLine {
    pub nx: usize,
    pub ny: usize,
    pub yaw_deg: f64,
    pub tilt_deg: f64,
    pub fov_deg: f64,
}

/// A block's pilots, for operator views (schema 4; at most
/// `[publish] block_detail_hz` per vehicle, off by default).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlockDetail {
    pub schema: u32,
    /// Block time, µs since the Unix epoch (as its beam line's).
    pub t_us: u64,
    pub sysid: u8,
    pub compid: u8,
    pub k: u64,
    /// The pilot beams (u, v) in the array frame and their magnitudes, in
    /// measurement order.
    pub beams: Vec<[f64; 2]>,
    pub magnitudes: Vec<f64>,
    /// The estimated peak (the data beam's direction) and the prediction.
    pub peak_uv: [f64; 2],
    pub pred_uv: [f64; 2],
    pub estimate: String,
}

/// A published line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum Line {
    Beam(BeamCommand),
    Status(StatusLine),
    Block(BlockDetail),
}

impl Line {
    /// Parse one line (for subscribers and tests).
    pub fn parse(s: &str) -> serde_json::Result<Self> {
        serde_json::from_str(s.trim_end())
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn sample() -> BeamCommand {
        BeamCommand {
            schema: SCHEMA_VERSION,
            t_us: 1_700_000_000_123_456,
            sysid: 1,
            compid: 1,
            k: 42,
            scheme: "gpr-hybrid".into(),
            u: 0.1504,
            v: 0.0868,
            az_array_deg: 30.0,
            el_array_deg: 80.0,
            bearing_deg: 26.57,
            elevation_deg: 82.7,
            phase_codes: (0..64).map(|i| (i * 5 % 64) as u16).collect(),
            pilots: 292,
            iterations: 3,
            gain_pred: Some(0.97),
            se_pred: Some(11.2),
            estimate: Some("measured".into()),
            rounds: Some(4),
            overhead: Some(0.26),
            se_eff_pred: Some(8.29),
            se_eff_achieved: None,
            pred_enu_m: None,
            share: None,
            throughput: None,
            site: None,
            gps_age_ms: Some(20.0),
            enu_m: [10.0, 20.0, 175.0],
            lat_deg: -35.36,
            lon_deg: 149.16,
            alt_m: 784.0,
            gain_achieved: None,
            se_achieved: None,
            compute_us: None,
        }
    }

    #[test]
    fn beam_line_has_type_schema_and_round_trips() {
        let line = Line::Beam(sample());
        let s = serde_json::to_string(&line).expect("json");
        assert!(s.starts_with(&format!("{{\"type\":\"beam\",\"schema\":{SCHEMA_VERSION},")), "{s}");
        assert!(
            !s.contains("gain_achieved"),
            "absent optional fields are omitted"
        );
        assert_eq!(Line::parse(&s).expect("parse"), line);
        let mut with = sample();
        with.gain_achieved = Some(0.95);
        with.gain_pred = None;
        let s = serde_json::to_string(&Line::Beam(with.clone())).expect("json");
        assert!(s.contains("\"gain_achieved\":0.95") && s.contains("\"gain_pred\":null"));
        assert_eq!(Line::parse(&s).expect("parse"), Line::Beam(with));
    }

    #[test]
    fn a_schema_2_status_line_still_reads_and_pilots_keep_their_name() {
        // Schema 2 called pilots per second `beams_per_s` and had no link
        // fields: read as pilots, the new fields empty.
        let old = r#"{"type":"status","schema":2,"t_us":1,"uptime_s":2.0,"rates":{"datagrams_per_s":1.0,"frames_per_s":2.0,"position_per_s":3.0,"attitude_per_s":4.0,"rejected_per_s":0.0,"blocks_per_s":100.0,"beams_per_s":48.0},"rejections":{},"deadline_misses":0,"vehicles":[{"sysid":1,"compid":1,"addr":"a","link":"up","silent_ms":1,"streams_confirmed":2}],"publish_errors":0}"#;
        let Ok(Line::Status(s)) = Line::parse(old) else { panic!("schema 2 line does not parse") };
        assert_eq!(s.rates.pilots_per_s, 48.0);
        assert!(s.links.is_empty());
        let v = &s.vehicles[0];
        assert_eq!((v.via.as_str(), v.seq_lost, v.loss, v.position_per_s, v.attitude_per_s), ("", 0, 0.0, 0.0, 0.0));
        let text = serde_json::to_string(&Line::Status(s)).expect("json");
        assert!(text.contains("\"pilots_per_s\":48.0") && !text.contains("beams_per_s"), "{text}");
        assert!(text.contains("\"links\":[]") && text.contains("\"via\":\"\""), "{text}");
    }
}
