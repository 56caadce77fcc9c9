//! Telemetry validation and conversion to SI units.
//!
//! Everything the tracker consumes passes through here: a message is either
//! converted (degrees, metres, m/s NED, radians) or rejected with a
//! [`RejectReason`] naming the offending field. Timestamp checks (stale,
//! duplicate, reboot) need per-vehicle history and live in `vehicles.rs`.

use mavlink::dialects::common::{ATTITUDE_DATA, GLOBAL_POSITION_INT_DATA};
use serde::Serialize;
use std::f64::consts::{FRAC_PI_2, PI};

/// Why a datagram, frame or message was not used. Every rejection is counted
/// per reason (see `LinkCounters::rejected`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RejectReason {
    // Framing (one per bad region of a datagram).
    /// Bytes that are not MAVLink at all.
    Noise,
    /// A frame cut short by the end of the datagram.
    Truncated,
    /// Checksum mismatch.
    BadCrc,
    /// Message id not in the common dialect.
    UnknownMessage,
    /// MAVLink 2 incompatibility flags we do not implement.
    UnsupportedFlags,
    /// CRC-valid frame whose payload the dialect cannot decode (e.g. bad enum).
    ParseError,
    // Signing.
    /// Unsigned (or MAVLink 1) frame while signing is required.
    Unsigned,
    /// Signature or signing timestamp did not verify.
    BadSignature,
    // Content.
    /// NaN or infinite field.
    NonFinite,
    /// A field outside its physical / documented range.
    OutOfRange,
    /// GLOBAL_POSITION_INT with lat = lon = 0 (no GPS fix).
    NoFix,
    /// Same `time_boot_ms` as the previous message of that kind.
    Duplicate,
    /// `time_boot_ms` slightly behind the previous message (reordered).
    OutOfOrder,
    /// Arrived much later than the vehicle's clock says it was sent.
    Stale,
    // Bookkeeping.
    /// A new vehicle while the vehicle table is full of live vehicles.
    TableFull,
    // Plausibility (need per-vehicle history, see `vehicles.rs`).
    /// GLOBAL_POSITION_INT farther from the last accepted fix than any
    /// vehicle passing the speed range check could have moved (outlier gate).
    PositionJump,
    /// A known vehicle heard from a second source address while its
    /// established address is live (spoofing, or a redundant link).
    AddressConflict,
    /// `time_boot_ms` ahead of the vehicle's clock: transit delay more than
    /// `ahead_margin` below the stream's floor (a forged or glitched stamp;
    /// a clock that really stepped is re-based after a few such frames).
    ClockAhead,
}

impl RejectReason {
    /// All reasons, in declaration order.
    pub const ALL: [RejectReason; 18] = [
        Self::Noise,
        Self::Truncated,
        Self::BadCrc,
        Self::UnknownMessage,
        Self::UnsupportedFlags,
        Self::ParseError,
        Self::Unsigned,
        Self::BadSignature,
        Self::NonFinite,
        Self::OutOfRange,
        Self::NoFix,
        Self::Duplicate,
        Self::OutOfOrder,
        Self::Stale,
        Self::TableFull,
        Self::PositionJump,
        Self::AddressConflict,
        Self::ClockAhead,
    ];

    /// Stable snake_case name (used in the status line and logs).
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Noise => "noise",
            Self::Truncated => "truncated",
            Self::BadCrc => "bad_crc",
            Self::UnknownMessage => "unknown_message",
            Self::UnsupportedFlags => "unsupported_flags",
            Self::ParseError => "parse_error",
            Self::Unsigned => "unsigned",
            Self::BadSignature => "bad_signature",
            Self::NonFinite => "non_finite",
            Self::OutOfRange => "out_of_range",
            Self::NoFix => "no_fix",
            Self::Duplicate => "duplicate",
            Self::OutOfOrder => "out_of_order",
            Self::Stale => "stale",
            Self::TableFull => "table_full",
            Self::PositionJump => "position_jump",
            Self::AddressConflict => "address_conflict",
            Self::ClockAhead => "clock_ahead",
        }
    }

    pub(crate) fn index(self) -> usize {
        self as usize
    }
}

impl std::fmt::Display for RejectReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl From<super::codec::FrameError> for RejectReason {
    fn from(e: super::codec::FrameError) -> Self {
        use super::codec::FrameError as E;
        match e {
            E::Noise => Self::Noise,
            E::Truncated => Self::Truncated,
            E::BadCrc => Self::BadCrc,
            E::UnknownMessage => Self::UnknownMessage,
            E::UnsupportedFlags => Self::UnsupportedFlags,
        }
    }
}

/// A content check failed: why, which field, and its value as received
/// (wire units: `hdg=36000` is centidegrees).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Invalid {
    pub reason: RejectReason,
    pub field: &'static str,
    pub value: f64,
}

fn invalid(reason: RejectReason, field: &'static str, value: impl Into<f64>) -> Invalid {
    Invalid { reason, field, value: value.into() }
}

pub use uavbeam_core::telemetry::{Attitude, Position};

/// Altitude limits, m MSL (Dead Sea shore to far above any UAV).
pub const ALT_MSL_RANGE_M: (f64, f64) = (-1_000.0, 30_000.0);
/// Relative altitude limits, m.
pub const REL_ALT_RANGE_M: (f64, f64) = (-10_000.0, 30_000.0);
/// Largest plausible ground speed component, m/s.
pub const MAX_SPEED_MPS: f64 = 150.0;
/// Largest plausible body rate, rad/s.
pub const MAX_RATE_RPS: f64 = 50.0;
/// Slack on the Euler-angle ranges for float rounding, rad.
const ANGLE_SLACK: f64 = 1e-3;
/// GLOBAL_POSITION_INT `hdg` value meaning "unknown".
pub const HDG_UNKNOWN: u16 = u16::MAX;

/// Validate and convert GLOBAL_POSITION_INT.
pub fn position(m: &GLOBAL_POSITION_INT_DATA) -> Result<Position, Invalid> {
    use RejectReason::{NoFix, OutOfRange};
    if m.lat == 0 && m.lon == 0 {
        return Err(invalid(NoFix, "lat/lon", 0.0));
    }
    if !(-900_000_000..=900_000_000).contains(&m.lat) {
        return Err(invalid(OutOfRange, "lat", m.lat));
    }
    if !(-1_800_000_000..=1_800_000_000).contains(&m.lon) {
        return Err(invalid(OutOfRange, "lon", m.lon));
    }
    let alt = f64::from(m.alt) * 1e-3;
    if !(ALT_MSL_RANGE_M.0..=ALT_MSL_RANGE_M.1).contains(&alt) {
        return Err(invalid(OutOfRange, "alt", m.alt));
    }
    let rel = f64::from(m.relative_alt) * 1e-3;
    if !(REL_ALT_RANGE_M.0..=REL_ALT_RANGE_M.1).contains(&rel) {
        return Err(invalid(OutOfRange, "relative_alt", m.relative_alt));
    }
    let v = [m.vx, m.vy, m.vz].map(|c| f64::from(c) * 1e-2);
    for ((val, raw), name) in v.iter().zip([m.vx, m.vy, m.vz]).zip(["vx", "vy", "vz"]) {
        if val.abs() > MAX_SPEED_MPS {
            return Err(invalid(OutOfRange, name, raw));
        }
    }
    let heading_rad = match m.hdg {
        HDG_UNKNOWN => None,
        h if h < 36_000 => Some((f64::from(h) * 1e-2).to_radians()),
        h => return Err(invalid(OutOfRange, "hdg", h)),
    };
    Ok(Position {
        time_boot_ms: m.time_boot_ms,
        lat_deg: f64::from(m.lat) * 1e-7,
        lon_deg: f64::from(m.lon) * 1e-7,
        alt_msl_m: alt,
        rel_alt_m: rel,
        vel_ned_mps: v,
        heading_rad,
    })
}

/// Validate and convert ATTITUDE. Yaw may arrive in [0, 2π) (some autopilots)
/// or (−π, π]; it is normalised to (−π, π].
pub fn attitude(m: &ATTITUDE_DATA) -> Result<Attitude, Invalid> {
    use RejectReason::{NonFinite, OutOfRange};
    let fields = [
        (m.roll, "roll"),
        (m.pitch, "pitch"),
        (m.yaw, "yaw"),
        (m.rollspeed, "rollspeed"),
        (m.pitchspeed, "pitchspeed"),
        (m.yawspeed, "yawspeed"),
    ];
    for (v, name) in fields {
        if !v.is_finite() {
            return Err(invalid(NonFinite, name, v));
        }
    }
    let (roll, pitch, yaw) = (f64::from(m.roll), f64::from(m.pitch), f64::from(m.yaw));
    if roll.abs() > PI + ANGLE_SLACK {
        return Err(invalid(OutOfRange, "roll", m.roll));
    }
    if pitch.abs() > FRAC_PI_2 + ANGLE_SLACK {
        return Err(invalid(OutOfRange, "pitch", m.pitch));
    }
    if !(-PI - ANGLE_SLACK..=2.0 * PI + ANGLE_SLACK).contains(&yaw) {
        return Err(invalid(OutOfRange, "yaw", m.yaw));
    }
    let rates = [m.rollspeed, m.pitchspeed, m.yawspeed].map(f64::from);
    for (r, name) in rates.iter().zip(["rollspeed", "pitchspeed", "yawspeed"]) {
        if r.abs() > MAX_RATE_RPS {
            return Err(invalid(OutOfRange, name, *r));
        }
    }
    let yaw = if yaw > PI { yaw - 2.0 * PI } else { yaw };
    Ok(Attitude {
        time_boot_ms: m.time_boot_ms,
        roll_rad: roll.clamp(-PI, PI),
        pitch_rad: pitch.clamp(-FRAC_PI_2, FRAC_PI_2),
        yaw_rad: yaw.max(-PI),
        rates_rps: rates,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gpi() -> GLOBAL_POSITION_INT_DATA {
        GLOBAL_POSITION_INT_DATA {
            time_boot_ms: 1000,
            lat: -353_632_610,
            lon: 1_491_652_300,
            alt: 584_000,
            relative_alt: 10_000,
            vx: 100,
            vy: -250,
            vz: 30,
            hdg: 9_000,
        }
    }

    #[test]
    fn position_si_conversion() {
        let p = position(&gpi()).expect("valid");
        assert!((p.lat_deg + 35.363261).abs() < 1e-9);
        assert!((p.lon_deg - 149.16523).abs() < 1e-9);
        assert_eq!(p.alt_msl_m, 584.0);
        assert_eq!(p.rel_alt_m, 10.0);
        assert_eq!(p.vel_ned_mps, [1.0, -2.5, 0.3]);
        assert!((p.heading_rad.expect("hdg") - FRAC_PI_2).abs() < 1e-12);
        let unknown = position(&GLOBAL_POSITION_INT_DATA {
            hdg: u16::MAX,
            ..gpi()
        })
        .expect("valid");
        assert_eq!(unknown.heading_rad, None);
    }

    #[test]
    fn position_rejections_name_the_field() {
        let cases = [
            (
                GLOBAL_POSITION_INT_DATA {
                    lat: 0,
                    lon: 0,
                    ..gpi()
                },
                RejectReason::NoFix,
                "lat/lon",
            ),
            (
                GLOBAL_POSITION_INT_DATA {
                    lat: 900_000_001,
                    ..gpi()
                },
                RejectReason::OutOfRange,
                "lat",
            ),
            (
                GLOBAL_POSITION_INT_DATA {
                    lon: -1_800_000_001,
                    ..gpi()
                },
                RejectReason::OutOfRange,
                "lon",
            ),
            (
                GLOBAL_POSITION_INT_DATA {
                    alt: 40_000_000,
                    ..gpi()
                },
                RejectReason::OutOfRange,
                "alt",
            ),
            (
                GLOBAL_POSITION_INT_DATA {
                    vz: 20_000,
                    ..gpi()
                },
                RejectReason::OutOfRange,
                "vz",
            ),
            (
                GLOBAL_POSITION_INT_DATA {
                    hdg: 36_000,
                    ..gpi()
                },
                RejectReason::OutOfRange,
                "hdg",
            ),
        ];
        for (m, reason, field) in cases {
            assert_eq!(position(&m).map_err(|e| (e.reason, e.field)), Err((reason, field)), "{m:?}");
        }
    }

    #[test]
    fn attitude_checks() {
        let ok = ATTITUDE_DATA {
            roll: 0.5,
            pitch: -0.2,
            yaw: 4.0,
            ..Default::default()
        };
        let a = attitude(&ok).expect("valid");
        assert!((a.yaw_rad - (4.0f32 as f64 - 2.0 * PI)).abs() < 1e-12);
        let nan = ATTITUDE_DATA {
            pitch: f32::NAN,
            ..ok
        };
        let e = attitude(&nan).expect_err("NaN pitch");
        assert_eq!((e.reason, e.field), (RejectReason::NonFinite, "pitch"));
        assert!(e.value.is_nan(), "the value as received: {}", e.value);
        let inf = ATTITUDE_DATA {
            yawspeed: f32::INFINITY,
            ..ok
        };
        assert_eq!(
            attitude(&inf).map_err(|e| e.reason),
            Err(RejectReason::NonFinite)
        );
        let big = ATTITUDE_DATA { pitch: 2.0, ..ok };
        assert_eq!(
            attitude(&big),
            Err(Invalid {
                reason: RejectReason::OutOfRange,
                field: "pitch",
                value: 2.0
            })
        );
    }

    #[test]
    fn reason_names_are_unique_and_indexed() {
        for (i, r) in RejectReason::ALL.iter().enumerate() {
            assert_eq!(r.index(), i);
        }
        let mut names: Vec<_> = RejectReason::ALL.iter().map(|r| r.as_str()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), RejectReason::ALL.len());
    }
}
