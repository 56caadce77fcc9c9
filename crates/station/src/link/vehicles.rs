//! Per-vehicle link state: reply address, liveness, message clock (duplicate / out-of-order / stale / reboot detection) and the stream-request queue.

use serde::Serialize;
use std::collections::HashMap;
use std::time::Duration;

use super::peer::Peer;

use super::validate::RejectReason;

pub use uavbeam_core::vehicle::VehicleKey;

/// Which telemetry stream a timestamp belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    Position,
    Attitude,
}

impl std::fmt::Display for Stream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Stream::Position => "position",
            Stream::Attitude => "attitude",
        })
    }
}

/// Verdict of the message-clock check.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TimeVerdict {
    Accept,
    /// `time_boot_ms` jumped back: the vehicle rebooted; accept (new time base).
    Rebooted,
    /// Frames of one stream agreed on a new transit delay for long enough
    /// while none on the old one arrived: the vehicle's clock stepped (by
    /// `by_ms`, + = ahead); accept (new time base for that stream).
    Stepped { by_ms: i64 },
    Reject(RejectReason),
}

impl TimeVerdict {
    /// Whether the message is used.
    pub fn accepted(&self) -> bool {
        !matches!(self, Self::Reject(_))
    }
}

/// Tuning of the message-clock checks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockRules {
    /// A jump back larger than this is a reboot; smaller is reordering.
    pub reboot_backstep: Duration,
    /// A message whose transit delay exceeds the smallest delay seen by more
    /// than this is stale.
    pub stale_after: Duration,
    /// Allowed clock-rate mismatch between vehicle and GS (fraction), so the
    /// delay floor may creep up by this much per second of receive time.
    pub drift: f64,
    /// Transit-delay jitter tolerated below a stream's delay floor. A frame
    /// further below is stamped ahead of the vehicle's clock (`clock_ahead`):
    /// rejected without moving the floor or the stream's last time.
    pub ahead_margin: Duration,
    /// While a stream's floor is settling (until both this long and
    /// `settle_frames` frames after its first frame since boot or a step) the
    /// floor follows any lower delay: the first frames may have been queued
    /// (the real 3DR log delivers its first second of attitude 1.4 s late).
    pub settle: Duration,
    pub settle_frames: u32,
    /// A clock step is accepted as a new time base after this many rejected
    /// frames agreeing on the new delay (within `ahead_margin`) …
    pub step_frames: u32,
    /// … spanning at least this much receive time, with no frame of that
    /// stream accepted meanwhile (so frames injected between honest ones
    /// never take over the time base).
    pub step_span: Duration,
    /// A stream rejected (stale, out of order, ahead) for longer than this
    /// with no frame accepted raises the vehicle's `clock: "rejecting"` flag
    /// and a WARN.
    pub rejecting_after: Duration,
}

impl Default for ClockRules {
    fn default() -> Self {
        Self {
            reboot_backstep: Duration::from_secs(2),
            stale_after: Duration::from_secs(1),
            drift: 1e-3,
            // The real 3DR log has frames up to 160 ms below a settled floor.
            ahead_margin: Duration::from_millis(250),
            settle: Duration::from_secs(1),
            settle_frames: 10,
            step_frames: 5,
            step_span: Duration::from_millis(250),
            rejecting_after: Duration::from_secs(1),
        }
    }
}

/// Rejected frames agreeing on one transit delay: a clock step being confirmed.
#[derive(Debug, Clone, Copy, PartialEq)]
struct StepCandidate {
    /// Smallest transit delay among them, ms.
    delay: f64,
    first_rx: Duration,
    last_ms: u32,
    frames: u32,
}

/// A run of rejected frames on one stream with none accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rejecting {
    pub since: Duration,
    /// The latest rejected frame and why.
    pub last_rx: Duration,
    pub reason: RejectReason,
    /// WARNs logged for this run (they back off: 1 s, 2 s, 4 s … 64 s).
    pub warned: u32,
}

impl Rejecting {
    pub fn duration(&self) -> Duration {
        self.last_rx.saturating_sub(self.since)
    }
}

/// One stream's time base: its own delay floor (a single frame cannot lower
/// another stream's), last accepted time and pending step.
#[derive(Debug, Clone, Default)]
struct StreamClock {
    last_ms: Option<u32>,
    /// Smallest (receive time − message time) accepted, ms, and when.
    floor: Option<(f64, Duration)>,
    /// First accepted frame of this time base, and frames accepted on it
    /// (for `ClockRules::settle`).
    based_at: Option<Duration>,
    based_frames: u32,
    step: Option<StepCandidate>,
    rejecting: Option<Rejecting>,
}

/// The vehicle's message clock since its last boot.
#[derive(Debug, Clone, Default)]
pub struct MessageClock {
    /// Largest `time_boot_ms` accepted since boot (any stream).
    max_ms: Option<u32>,
    position: StreamClock,
    attitude: StreamClock,
}

impl MessageClock {
    fn stream(&mut self, s: Stream) -> &mut StreamClock {
        match s {
            Stream::Position => &mut self.position,
            Stream::Attitude => &mut self.attitude,
        }
    }

    /// The stream's current run of rejections, if any.
    pub fn rejecting(&self, s: Stream) -> Option<Rejecting> {
        match s {
            Stream::Position => self.position.rejecting,
            Stream::Attitude => self.attitude.rejecting,
        }
    }

    /// Record that a WARN was logged for the stream's rejection run.
    pub fn mark_warned(&mut self, s: Stream) {
        if let Some(r) = self.stream(s).rejecting.as_mut() {
            r.warned += 1;
        }
    }

    /// Check a message stamped `t_ms` received at `rx`; updates the clock when
    /// the message is accepted.
    pub fn check(
        &mut self,
        stream: Stream,
        t_ms: u32,
        rx: Duration,
        rules: &ClockRules,
    ) -> TimeVerdict {
        let back_ms = rules.reboot_backstep.as_secs_f64() * 1e3;
        let margin = rules.ahead_margin.as_secs_f64() * 1e3;
        let mut verdict = TimeVerdict::Accept;
        // A reboot is a stream's own clock jumping back (the newest of any
        // stream only for a stream not seen since boot). Comparing with the
        // newest of any stream always made a vehicle whose ATTITUDE clock is
        // stuck (MAVSDK's TelemetryServer sends time_boot_ms 0 unless the
        // caller stamps EulerAngle.timestamp_us) "reboot" on every attitude
        // once its positions were 2 s ahead: clock resets and stream
        // re-requests at the attitude rate. Now those are duplicates.
        let max_ms = self.max_ms;
        if let Some(prev) = self.stream(stream).last_ms.or(max_ms) {
            if f64::from(t_ms) + back_ms < f64::from(prev) {
                *self = MessageClock::default();
                verdict = TimeVerdict::Rebooted;
            }
        }
        let s = self.stream(stream);
        if s.last_ms == Some(t_ms) {
            return TimeVerdict::Reject(RejectReason::Duplicate);
        }
        // Transit delay relative to the best (smallest) seen; the floor may
        // creep up slowly to follow clock drift.
        let delay = rx.as_secs_f64() * 1e3 - f64::from(t_ms);
        let floor = s.floor.map(|(floor, at)| floor + rules.drift * rx.saturating_sub(at).as_secs_f64() * 1e3);
        let settling = s.based_frames < rules.settle_frames || s.based_at.is_none_or(|at| rx.saturating_sub(at) < rules.settle);
        let reason = if s.last_ms.is_some_and(|last| t_ms < last) {
            Some(RejectReason::OutOfOrder)
        } else if floor.is_some_and(|f| delay < f - margin) && !settling {
            // Stamped ahead of the vehicle's clock: one such frame used to
            // lower the floor (every honest frame after it `stale`) and
            // become `last` (every honest frame `out_of_order`).
            Some(RejectReason::ClockAhead)
        } else if floor.is_some_and(|f| delay - f > rules.stale_after.as_secs_f64() * 1e3) {
            Some(RejectReason::Stale)
        } else {
            None
        };
        let Some(reason) = reason else {
            s.floor = Some((floor.map_or(delay, |f| f.min(delay)), rx));
            s.based_at.get_or_insert(rx);
            s.based_frames = s.based_frames.saturating_add(1);
            s.last_ms = Some(t_ms);
            s.step = None;
            s.rejecting = None;
            self.max_ms = Some(self.max_ms.map_or(t_ms, |m| m.max(t_ms)));
            return verdict;
        };
        // A rejected frame may be the start of a clock step: frames that
        // agree on a new delay, while the old time base has gone quiet. A
        // step back shows in the stamps themselves (out of order first); a
        // run that is only stale is the link queueing, not the clock, and
        // stays stale.
        let step = match s.step {
            Some(c) if (delay - c.delay).abs() <= margin && t_ms > c.last_ms => Some(StepCandidate {
                delay: c.delay.min(delay),
                last_ms: t_ms,
                frames: c.frames + 1,
                ..c
            }),
            _ if reason == RejectReason::Stale => None,
            _ => Some(StepCandidate { delay, first_rx: rx, last_ms: t_ms, frames: 1 }),
        };
        if let Some(step) = step.filter(|c| c.frames >= rules.step_frames.max(1) && rx.saturating_sub(c.first_rx) >= rules.step_span) {
            let by_ms = floor.map_or(0.0, |f| f - step.delay).round() as i64;
            *s = StreamClock {
                last_ms: Some(t_ms),
                floor: Some((step.delay, rx)),
                based_at: Some(rx),
                based_frames: 1,
                ..StreamClock::default()
            };
            self.max_ms = self.position.last_ms.max(self.attitude.last_ms);
            return TimeVerdict::Stepped { by_ms };
        }
        s.step = step;
        let run = s.rejecting.get_or_insert(Rejecting { since: rx, last_rx: rx, reason, warned: 0 });
        run.last_rx = rx;
        run.reason = reason;
        TimeVerdict::Reject(reason)
    }
}

/// Outlier gate on GLOBAL_POSITION_INT: a fix is implausible when, on any
/// axis (north, east, up), it lies farther from the last accepted fix than
/// `slack_m + max_speed_mps × (Δt_rx + stale_after)`, where Δt_rx is the time
/// between their *receptions* (our clock: a forged `time_boot_ms` cannot open
/// the gate) and `stale_after` the transit-delay spread the clock rules admit.
/// `max_speed_mps` matches the per-axis velocity range check, so no vehicle
/// whose reported velocity is accepted can legitimately fail the gate.
/// A real discontinuity (EKF reset, GPS re-initialisation, or a bad *first*
/// fix) is accepted after `reanchor_after` consecutive gated fixes that are
/// mutually consistent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JumpGate {
    pub max_speed_mps: f64,
    pub slack_m: f64,
    pub reanchor_after: u32,
}

impl Default for JumpGate {
    fn default() -> Self {
        Self {
            max_speed_mps: super::validate::MAX_SPEED_MPS,
            slack_m: 50.0,
            reanchor_after: 5,
        }
    }
}

/// A position as the gate remembers it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GatePoint {
    pub lat_deg: f64,
    pub lon_deg: f64,
    pub alt_m: f64,
    pub rx: Duration,
}

impl GatePoint {
    /// Largest per-axis (N, E, U) separation in metres (local flat-earth
    /// approximation: plenty for a gate of hundreds of metres).
    fn max_axis_m(&self, other: &GatePoint) -> f64 {
        const R: f64 = 6_371_000.0;
        let dn = (other.lat_deg - self.lat_deg).to_radians() * R;
        let mut dlon = other.lon_deg - self.lon_deg;
        if dlon > 180.0 {
            dlon -= 360.0;
        } else if dlon < -180.0 {
            dlon += 360.0;
        }
        let de = dlon.to_radians() * R * self.lat_deg.to_radians().cos().abs();
        let du = other.alt_m - self.alt_m;
        dn.abs().max(de.abs()).max(du.abs())
    }

    /// Could a vehicle have gone from `self` to `next`?
    pub fn reaches(&self, next: &GatePoint, gate: &JumpGate, stale_after: Duration) -> bool {
        let dt = next.rx.saturating_sub(self.rx) + stale_after;
        let allowed = gate.slack_m + gate.max_speed_mps * dt.as_secs_f64();
        self.max_axis_m(next) <= allowed
    }
}

/// Per-vehicle state of the outlier gate.
#[derive(Debug, Clone, Default)]
pub struct GateState {
    /// Last accepted fix.
    pub last: Option<GatePoint>,
    /// The latest gated fix and how many consecutive, mutually consistent
    /// fixes were gated.
    pub candidate: Option<(GatePoint, u32)>,
}

/// Verdict of the outlier gate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GateVerdict {
    Accept,
    /// Accepted as a new anchor after consistent gated fixes.
    Reanchor,
    Reject,
}

impl GateState {
    /// Judge `p` (does not record it: call [`Self::accepted`] when the fix is
    /// finally used).
    pub fn check(&mut self, p: GatePoint, gate: &JumpGate, stale_after: Duration) -> GateVerdict {
        let Some(last) = self.last else {
            return GateVerdict::Accept;
        };
        if last.reaches(&p, gate, stale_after) {
            return GateVerdict::Accept;
        }
        let n = match self.candidate {
            Some((c, n)) if c.reaches(&p, gate, stale_after) => n + 1,
            _ => 1,
        };
        if n >= gate.reanchor_after.max(1) {
            return GateVerdict::Reanchor;
        }
        self.candidate = Some((p, n));
        GateVerdict::Reject
    }

    pub fn accepted(&mut self, p: GatePoint) {
        self.last = Some(p);
        self.candidate = None;
    }
}

/// One SET_MESSAGE_INTERVAL request waiting for its COMMAND_ACK.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StreamRequest {
    pub msg_id: u32,
    pub interval_us: u32,
    /// Transmissions so far.
    pub attempts: u32,
    /// When to (re)send; `None` = as soon as possible.
    pub next_send: Option<Duration>,
}

/// Link-level state of one vehicle.
#[derive(Debug, Clone)]
pub struct Vehicle {
    pub key: VehicleKey,
    /// Where replies go: the source of its latest accepted frame.
    pub addr: Peer,
    pub first_seen: Duration,
    pub last_rx: Duration,
    pub lost: bool,
    /// MAV_TYPE from its HEARTBEAT (numeric), if one was seen.
    pub mav_type: Option<u32>,
    pub clock: MessageClock,
    /// Pending stream requests, sent one at a time (COMMAND_ACK does not say
    /// which message a SET_MESSAGE_INTERVAL acknowledgement is for).
    pub requests: Vec<StreamRequest>,
    /// Stream requests acknowledged with MAV_RESULT_ACCEPTED since the last (re)boot.
    pub streams_confirmed: u32,
    /// Outlier gate on its positions.
    pub gate: GateState,
    /// The address it moved away from, and when (to detect two live sources).
    pub prev_addr: Option<(Peer, Duration)>,
    /// A second source found competing with `addr`: its frames are rejected
    /// (`AddressConflict`) while `addr` stays live.
    pub blocked_addr: Option<Peer>,
    /// Its frames received (any message) and those missing from its
    /// sequence numbers before them, cumulative.
    pub frames_in: u64,
    pub seq_lost: u64,
    /// Telemetry accepted, cumulative.
    pub position_accepted: u64,
    pub attitude_accepted: u64,
}

impl Vehicle {
    pub fn new(key: VehicleKey, addr: impl Into<Peer>, now: Duration) -> Self {
        let addr = addr.into();
        Self {
            key,
            addr,
            first_seen: now,
            last_rx: now,
            lost: false,
            mav_type: None,
            clock: MessageClock::default(),
            requests: Vec::new(),
            streams_confirmed: 0,
            gate: GateState::default(),
            prev_addr: None,
            blocked_addr: None,
            frames_in: 0,
            seq_lost: 0,
            position_accepted: 0,
            attitude_accepted: 0,
        }
    }
}

/// Snapshot of one vehicle for status reporting.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct VehicleStatus {
    pub sysid: u8,
    pub compid: u8,
    pub addr: String,
    /// "up" or "lost".
    pub link: &'static str,
    pub silent_ms: u64,
    pub streams_confirmed: u32,
    pub requests_pending: usize,
    /// "ok", or "rejecting" while one of its streams has had every frame
    /// rejected by the message clock (stale, out of order, ahead) for over
    /// `ClockRules::rejecting_after`.
    pub clock: &'static str,
    /// Length of the current run of clock rejections (longest stream), ms.
    pub rejecting_ms: u64,
    /// The latest reason of a flagged run.
    pub rejecting_reason: Option<&'static str>,
    /// The link it is heard on (index into the service's links) and that
    /// link's name (filled in by the link task; empty from `LinkState`).
    pub link_index: u16,
    pub via: String,
    /// Frames received, lost (by sequence number) and telemetry accepted,
    /// cumulative (the status line makes period rates of them).
    pub frames_in: u64,
    pub seq_lost: u64,
    pub position_accepted: u64,
    pub attitude_accepted: u64,
    /// Time since the GS first heard it (this entry of the table), s.
    pub flight_time_s: f64,
}

/// Bounded table of vehicles.
#[derive(Debug, Clone, Default)]
pub struct VehicleTable {
    map: HashMap<VehicleKey, Vehicle>,
}

impl VehicleTable {
    pub fn len(&self) -> usize {
        self.map.len()
    }
    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }
    pub fn get(&self, key: &VehicleKey) -> Option<&Vehicle> {
        self.map.get(key)
    }
    pub fn get_mut(&mut self, key: &VehicleKey) -> Option<&mut Vehicle> {
        self.map.get_mut(key)
    }
    pub fn iter(&self) -> impl Iterator<Item = &Vehicle> {
        self.map.values()
    }
    pub fn iter_mut(&mut self) -> impl Iterator<Item = &mut Vehicle> {
        self.map.values_mut()
    }
    pub fn insert(&mut self, v: Vehicle) {
        self.map.insert(v.key, v);
    }
    pub fn remove(&mut self, key: &VehicleKey) -> Option<Vehicle> {
        self.map.remove(key)
    }
    /// The lost vehicle silent for longest, if any (eviction candidate when full).
    pub fn longest_lost(&self) -> Option<VehicleKey> {
        self.map
            .values()
            .filter(|v| v.lost)
            .min_by_key(|v| v.last_rx)
            .map(|v| v.key)
    }
    /// Keys in a deterministic order.
    pub fn keys_sorted(&self) -> Vec<VehicleKey> {
        let mut k: Vec<_> = self.map.keys().copied().collect();
        k.sort();
        k
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ms(v: u64) -> Duration {
        Duration::from_millis(v)
    }

    #[test]
    fn clock_accepts_monotonic_and_rejects_duplicates_reorders() {
        let r = ClockRules::default();
        let mut c = MessageClock::default();
        assert_eq!(
            c.check(Stream::Position, 1000, ms(5000), &r),
            TimeVerdict::Accept
        );
        assert_eq!(
            c.check(Stream::Position, 1000, ms(5001), &r),
            TimeVerdict::Reject(RejectReason::Duplicate)
        );
        assert_eq!(
            c.check(Stream::Position, 1050, ms(5050), &r),
            TimeVerdict::Accept
        );
        assert_eq!(
            c.check(Stream::Position, 1020, ms(5060), &r),
            TimeVerdict::Reject(RejectReason::OutOfOrder)
        );
        // Other stream has its own history.
        assert_eq!(
            c.check(Stream::Attitude, 1020, ms(5060), &r),
            TimeVerdict::Accept
        );
    }

    #[test]
    fn clock_detects_reboot_and_stale() {
        let r = ClockRules::default();
        let mut c = MessageClock::default();
        assert_eq!(
            c.check(Stream::Attitude, 600_000, ms(10_000), &r),
            TimeVerdict::Accept
        );
        // 1.5 s late relative to the best delay: stale.
        assert_eq!(
            c.check(Stream::Attitude, 600_100, ms(11_600), &r),
            TimeVerdict::Reject(RejectReason::Stale)
        );
        assert_eq!(
            c.check(Stream::Attitude, 601_700, ms(11_700), &r),
            TimeVerdict::Accept
        );
        // Back to 3 s: reboot, new time base, the old delay floor is forgotten.
        assert_eq!(
            c.check(Stream::Attitude, 3_000, ms(20_000), &r),
            TimeVerdict::Rebooted
        );
        assert_eq!(
            c.check(Stream::Attitude, 3_020, ms(20_020), &r),
            TimeVerdict::Accept
        );
        assert_eq!(
            c.check(Stream::Position, 3_000, ms(20_020), &r),
            TimeVerdict::Accept
        );
    }

    /// time_boot_ms is a u32 of milliseconds: after 49.7 days of uptime it
    /// wraps to 0. The wrap reads as a reboot (a new time base, the frame
    /// accepted), and the stream goes on being accepted after it.
    #[test]
    fn time_boot_ms_wrap_after_49_days_is_a_new_time_base() {
        let r = ClockRules::default();
        let mut c = MessageClock::default();
        let t0 = ms(4_294_000_000);
        let mut t_ms = u32::MAX - 1000;
        assert_eq!(c.check(Stream::Attitude, t_ms, t0, &r), TimeVerdict::Accept);
        let mut verdicts = Vec::new();
        for i in 1..=100u64 {
            t_ms = t_ms.wrapping_add(20);
            verdicts.push(c.check(Stream::Attitude, t_ms, t0 + ms(20 * i), &r));
        }
        assert_eq!(verdicts.iter().filter(|v| **v == TimeVerdict::Rebooted).count(), 1, "{verdicts:?}");
        assert!(verdicts.iter().all(|v| matches!(v, TimeVerdict::Accept | TimeVerdict::Rebooted)), "{verdicts:?}");
    }

    #[test]
    fn stuck_attitude_clock_is_duplicates_not_reboots() {
        let r = ClockRules::default();
        let mut c = MessageClock::default();
        let (mut reboots, mut duplicates, mut positions) = (0, 0, 0);
        for i in 0..500u64 {
            // Positions advance (20 ms apart), attitudes always say 0.
            let rx = ms(1000 + i * 20);
            if c.check(Stream::Position, (i * 20) as u32, rx, &r) == TimeVerdict::Accept {
                positions += 1;
            }
            match c.check(Stream::Attitude, 0, rx, &r) {
                TimeVerdict::Rebooted => reboots += 1,
                TimeVerdict::Reject(RejectReason::Duplicate) => duplicates += 1,
                _ => {}
            }
        }
        assert_eq!((reboots, duplicates, positions), (0, 499, 500));
        // A real reboot (the position clock itself goes back) is still one.
        assert_eq!(c.check(Stream::Position, 500, ms(20_000), &r), TimeVerdict::Rebooted);
        assert_eq!(c.check(Stream::Attitude, 510, ms(20_010), &r), TimeVerdict::Accept);
    }

    #[test]
    fn delay_floor_follows_slow_drift() {
        let r = ClockRules::default();
        let mut c = MessageClock::default();
        // Vehicle clock 500 ppm slow over an hour: 1.8 s of accumulated drift.
        let mut accepted = 0;
        for i in 0..3600u64 {
            let rx = ms(i * 1000);
            let t = (i as f64 * 1000.0 * (1.0 - 500e-6)) as u32 + 1;
            if c.check(Stream::Position, t, rx, &r) == TimeVerdict::Accept {
                accepted += 1;
            }
        }
        assert_eq!(accepted, 3600);
    }
}
