//! The simulated vehicle as a sans-I/O state machine.
//!
//! [`SimVehicle`] owns the truth motion, the GPS and the EGI of one UAV
//! (SPEC §3, models from the `uavbeam` library) and produces MAVLink 2 frames:
//!
//! - to the ground station (the *telemetry link*): HEARTBEAT, GLOBAL_POSITION_INT
//!   (noisy GPS), ATTITUDE (EGI), COMMAND_ACK; it honours
//!   MAV_CMD_SET_MESSAGE_INTERVAL;
//! - to the front-end emulator (the *truth channel*, `docs/truth-channel.md`):
//!   SIM_STATE with the true state and NAMED_VALUE_FLOAT `UA_HAT`, the
//!   direction û_a its precoder uses (from its own EGI).
//!
//! Time is passed in as a [`Duration`] since the vehicle started; nothing here
//! reads a clock or touches a socket. [`SimVehicle::poll`] emits everything due
//! up to `now`, each message stamped with its own scheduled instant (so the
//! output does not depend on how often it is polled);
//! [`SimVehicle::on_datagram`] handles what the ground station sends.

use crate::world::{VehicleParams, WorldError};
use mavlink::dialects::common::{
    MavAutopilot, MavCmd, MavMessage, MavModeFlag, MavResult, MavState, ATTITUDE_DATA,
    COMMAND_ACK_DATA, COMMAND_LONG_DATA, GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA,
    NAMED_VALUE_FLOAT_DATA, SIM_STATE_DATA,
};
use mavlink::MavHeader;
use nalgebra::Vector3;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::time::Duration;
use uavbeam_core::frames::{departure_cosine_enu, wrap_360, Attitude};
use uavbeam_core::geodesy::{Geodetic, LocalFrame};
use uavbeam_station::link::codec::{self, Scanned};
use uavbeam_core::motion::{TruthMotion, TruthState};
use uavbeam_core::sensors::{EgiSample, EgiSensor, GpsSensor};

/// HEARTBEAT message id.
pub const MSG_HEARTBEAT: u32 = 0;
/// ATTITUDE message id.
pub const MSG_ATTITUDE: u32 = 30;
/// GLOBAL_POSITION_INT message id.
pub const MSG_GLOBAL_POSITION_INT: u32 = 33;
/// SIM_STATE message id.
pub const MSG_SIM_STATE: u32 = 108;
/// NAMED_VALUE_FLOAT message id.
pub const MSG_NAMED_VALUE_FLOAT: u32 = 251;
/// Name of the precoder-direction NAMED_VALUE_FLOAT on the truth channel.
pub use uavbeam_station::frontend::truth_channel::UA_HAT_NAME;

/// A GPS outage: no GLOBAL_POSITION_INT in `[start_s, start_s + duration_s)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Outage {
    pub start_s: f64,
    pub duration_s: f64,
}

impl Outage {
    /// Parse `START_S:DURATION_S`.
    pub fn parse(s: &str) -> Result<Self, String> {
        let (a, b) = s.split_once(':').ok_or("START_S:DURATION_S")?;
        let num = |x: &str| {
            x.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v >= 0.0)
        };
        match (num(a), num(b)) {
            (Some(start_s), Some(duration_s)) => Ok(Self {
                start_s,
                duration_s,
            }),
            _ => Err(format!(
                "START_S:DURATION_S with two non-negative numbers, found {s:?}"
            )),
        }
    }

    fn contains(&self, t: f64) -> bool {
        t >= self.start_s && t < self.start_s + self.duration_s
    }
}

/// Fault injection for tests.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Faults {
    /// GPS outage windows (GLOBAL_POSITION_INT suppressed; nothing else).
    pub gps_outages: Vec<Outage>,
    /// Fraction of telemetry-link datagrams lost, each direction independently
    /// (seeded). The truth channel is never lossy.
    pub loss: f64,
    /// Reboot instants [s since start]: time_boot_ms restarts at 0, the MAVLink
    /// sequence restarts, stream intervals return to their defaults.
    pub reboot_at: Vec<f64>,
}

/// Where an outgoing datagram goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Dest {
    /// The ground station (`--gcs`).
    Gcs,
    /// The truth channel (`--truth`).
    Truth,
}

/// What an outgoing datagram carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum OutKind {
    Heartbeat,
    Position,
    Attitude,
    CommandAck,
    /// SIM_STATE (+ NAMED_VALUE_FLOAT `UA_HAT` in the same datagram).
    Truth,
}

/// One datagram to send.
#[derive(Debug, Clone, PartialEq)]
pub struct Outgoing {
    pub dest: Dest,
    pub kind: OutKind,
    /// The instant the content describes (vehicle start clock).
    pub t: Duration,
    pub bytes: Vec<u8>,
    /// For truth datagrams: the true state that was encoded (for tests).
    pub truth: Option<TruthState>,
}

/// Counters of one vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct VehicleStats {
    pub heartbeats: u64,
    pub positions: u64,
    pub attitudes: u64,
    pub command_acks: u64,
    pub truth: u64,
    /// Telemetry datagrams lost on the way out (`--loss`).
    pub tx_lost: u64,
    /// GLOBAL_POSITION_INT not sent because of a GPS outage.
    pub positions_suppressed: u64,
    pub rx_datagrams: u64,
    /// Datagrams from the GS lost on the way in (`--loss`).
    pub rx_lost: u64,
    /// Bytes that formed no valid frame.
    pub rx_bad: u64,
    /// Datagrams that arrived while the vehicle was rebooting.
    pub rx_while_rebooting: u64,
    pub commands: u64,
    /// Commands addressed to another system or component.
    pub commands_not_for_us: u64,
    pub reboots: u64,
    pub encode_errors: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum StreamId {
    Heartbeat,
    Position,
    Attitude,
}

impl StreamId {
    fn from_msg_id(id: u32) -> Option<Self> {
        match id {
            MSG_HEARTBEAT => Some(Self::Heartbeat),
            MSG_GLOBAL_POSITION_INT => Some(Self::Position),
            MSG_ATTITUDE => Some(Self::Attitude),
            _ => None,
        }
    }
}

#[derive(Debug, Clone, Copy)]
struct Stream {
    default: Duration,
    /// `None` = disabled.
    interval: Option<Duration>,
    next_due: Duration,
    last_sent: Option<Duration>,
}

impl Stream {
    fn new(default: Duration, start: Duration) -> Self {
        Self {
            default,
            interval: Some(default),
            next_due: start,
            last_sent: None,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Event {
    // Declaration order = order of events due at the same instant.
    Reboot,
    Egi,
    Truth,
    Stream(u8),
}

/// Per-vehicle seed derived from the run seed and the sysid (SplitMix64), so
/// that every vehicle of a fleet flies its own reproducible trajectory.
pub fn vehicle_seed(seed: u64, sysid: u8) -> u64 {
    let mut z = seed ^ (u64::from(sysid) << 56) ^ 0x9E37_79B9_7F4A_7C15;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

fn secs(d: Duration) -> f64 {
    d.as_secs_f64()
}

fn dur(s: f64) -> Duration {
    Duration::try_from_secs_f64(s.max(0.0)).unwrap_or(Duration::MAX)
}

/// Quaternion (w, x, y, z) of the ZYX Euler attitude (MAVLink convention).
pub fn quaternion(att: &Attitude) -> [f64; 4] {
    let (sr, cr) = (att.roll / 2.0).sin_cos();
    let (sp, cp) = (att.pitch / 2.0).sin_cos();
    let (sy, cy) = (att.yaw / 2.0).sin_cos();
    [
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    ]
}

/// Body angular rates (p, q, r) [rad/s] of a truth state. The motion model
/// turns at its heading rate; its coordinated-turn roll is white from step to
/// step (see `uavbeam_core::motion`), which is not a rotation a body performs, so
/// the Euler rates used are ψ̇ = −φ̇_v and φ̇ = θ̇ = 0.
pub fn body_rates(s: &TruthState) -> [f64; 3] {
    let psi_dot = -s.heading_rate;
    let (sphi, cphi) = s.roll.sin_cos();
    let (sth, cth) = s.pitch.sin_cos();
    [-psi_dot * sth, psi_dot * sphi * cth, psi_dot * cphi * cth]
}

/// Velocity of a site-ENU state in the local-level NED frame at its position.
fn local_ned(frame: &LocalFrame, pos_enu: &Vector3<f64>, vel_enu: &Vector3<f64>) -> Vector3<f64> {
    let v = frame.local_to_site_rotation(pos_enu).transpose() * vel_enu;
    Vector3::new(v.y, v.x, -v.z)
}

/// degE7, rounded.
fn e7(deg: f64) -> i32 {
    (deg * 1e7).round() as i32
}

/// The SIM_STATE message of a true state (site frame `frame`).
pub fn sim_state(frame: &LocalFrame, s: &TruthState, gravity: f64) -> SIM_STATE_DATA {
    let g = frame.to_geodetic(&s.pos_enu);
    let att = s.attitude();
    let q = quaternion(&att);
    let rates = body_rates(s);
    // Specific force of level flight, (0, 0, −g) NED, in body axes.
    let f = att.dcm() * Vector3::new(0.0, 0.0, -gravity);
    let v = local_ned(frame, &s.pos_enu, &s.vel_enu);
    SIM_STATE_DATA {
        q1: q[0] as f32,
        q2: q[1] as f32,
        q3: q[2] as f32,
        q4: q[3] as f32,
        roll: s.roll as f32,
        pitch: s.pitch as f32,
        yaw: s.yaw as f32,
        xacc: f.x as f32,
        yacc: f.y as f32,
        zacc: f.z as f32,
        xgyro: rates[0] as f32,
        ygyro: rates[1] as f32,
        zgyro: rates[2] as f32,
        lat: g.lat_deg as f32,
        lon: g.lon_deg as f32,
        alt: g.alt_m as f32,
        std_dev_horz: 0.0,
        std_dev_vert: 0.0,
        vn: v.x as f32,
        ve: v.y as f32,
        vd: v.z as f32,
        lat_int: e7(g.lat_deg),
        lon_int: e7(g.lon_deg),
    }
}

/// One simulated UAV (see the module docs).
pub struct SimVehicle {
    sysid: u8,
    params: VehicleParams,
    faults: Faults,
    frame: LocalFrame,
    /// Altitude of "home" (the ground under the array), m MSL.
    home_alt_m: f64,
    motion: TruthMotion,
    gps: GpsSensor,
    egi: EgiSensor,
    rng_motion: ChaCha8Rng,
    rng_sensor: ChaCha8Rng,
    rng_loss: ChaCha8Rng,
    streams: [Stream; 3],
    next_egi: Duration,
    next_truth: Duration,
    /// Pending reboots, ascending.
    reboots: Vec<Duration>,
    boot_epoch: Duration,
    /// End of the current reboot downtime.
    up_at: Duration,
    seq: u8,
    truth_seq: u8,
    last_egi: Option<EgiSample>,
    ua_hat: Option<f64>,
    now: Duration,
    stats: VehicleStats,
}

impl std::fmt::Debug for SimVehicle {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimVehicle")
            .field("sysid", &self.sysid)
            .field("now", &self.now)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

impl SimVehicle {
    /// A vehicle `sysid` flying relative to the array element at `site`, its
    /// trajectory and noise drawn from `seed` (use [`vehicle_seed`] to derive
    /// per-vehicle seeds).
    pub fn new(
        site: Geodetic,
        sysid: u8,
        params: VehicleParams,
        faults: Faults,
        seed: u64,
    ) -> Result<Self, WorldError> {
        params.validate()?;
        if !(faults.loss.is_finite() && (0.0..=1.0).contains(&faults.loss)) {
            return Err(WorldError::Invalid(format!(
                "loss: expected a fraction in [0, 1], found {}",
                faults.loss
            )));
        }
        if let Some(r) = faults
            .reboot_at
            .iter()
            .find(|r| !(r.is_finite() && **r >= 0.0))
        {
            return Err(WorldError::Invalid(format!(
                "reboot-at: expected a time ≥ 0 s, found {r}"
            )));
        }
        let frame = LocalFrame::new(site).map_err(|e| WorldError::Invalid(format!("site: {e}")))?;
        let mut rng_motion = rng(seed, 0);
        let motion = TruthMotion::new(params.motion, &mut rng_motion)
            .map_err(|e| WorldError::Invalid(e.to_string()))?;
        let gps =
            GpsSensor::new(params.gps).map_err(|e| WorldError::Invalid(format!("gps: {e}")))?;
        let egi =
            EgiSensor::new(params.egi).map_err(|e| WorldError::Invalid(format!("egi: {e}")))?;
        let start = Duration::ZERO;
        let streams = [
            Stream::new(params.heartbeat_period, start),
            Stream::new(dur(params.gps.period_s), dur(params.gps.phase_s)),
            Stream::new(dur(params.egi.period_s), dur(params.egi.phase_s)),
        ];
        let mut reboots: Vec<Duration> = faults.reboot_at.iter().map(|&s| dur(s)).collect();
        reboots.sort();
        Ok(Self {
            sysid,
            home_alt_m: site.alt_m - params.motion.gs_array_height_m,
            next_egi: dur(params.egi.phase_s),
            next_truth: start,
            params,
            faults,
            frame,
            motion,
            gps,
            egi,
            rng_motion,
            rng_sensor: rng(seed, 1),
            rng_loss: rng(seed, 2),
            streams,
            reboots,
            boot_epoch: start,
            up_at: start,
            seq: 0,
            truth_seq: 0,
            last_egi: None,
            ua_hat: None,
            now: start,
            stats: VehicleStats::default(),
        })
    }

    pub fn sysid(&self) -> u8 {
        self.sysid
    }

    pub fn compid(&self) -> u8 {
        self.params.compid
    }

    pub fn params(&self) -> &VehicleParams {
        &self.params
    }

    pub fn stats(&self) -> &VehicleStats {
        &self.stats
    }

    /// The site frame the vehicle flies in.
    pub fn frame(&self) -> &LocalFrame {
        &self.frame
    }

    /// The newest true state computed (at or after the last poll).
    pub fn truth(&self) -> &TruthState {
        self.motion.state()
    }

    /// The precoder direction û_a in use (from the last EGI sample).
    pub fn ua_hat(&self) -> Option<f64> {
        self.ua_hat
    }

    /// Current interval of a stream by message id (`None`: disabled or not a
    /// stream of this vehicle).
    pub fn interval(&self, msg_id: u32) -> Option<Duration> {
        StreamId::from_msg_id(msg_id).and_then(|s| self.streams[s as usize].interval)
    }

    /// time_boot_ms at `t`.
    pub fn time_boot_ms(&self, t: Duration) -> u32 {
        u32::try_from(t.saturating_sub(self.boot_epoch).as_millis()).unwrap_or(u32::MAX)
    }

    /// Is the telemetry link down for a reboot at `t`?
    pub fn rebooting(&self, t: Duration) -> bool {
        t < self.up_at
    }

    fn next_event(&self) -> Option<(Duration, Event)> {
        let mut best: Option<(Duration, Event)> = None;
        let mut offer = |t: Duration, e: Event| {
            if best.is_none_or(|b| (t, e) < b) {
                best = Some((t, e));
            }
        };
        if let Some(&r) = self.reboots.first() {
            offer(r, Event::Reboot);
        }
        offer(self.next_egi, Event::Egi);
        offer(self.next_truth, Event::Truth);
        for (i, s) in self.streams.iter().enumerate() {
            if s.interval.is_some() {
                offer(s.next_due, Event::Stream(i as u8));
            }
        }
        best
    }

    /// When [`SimVehicle::poll`] next has something to do.
    pub fn next_deadline(&self) -> Duration {
        self.next_event().map_or(Duration::MAX, |(t, _)| t)
    }

    /// Emit everything due in (last poll, `now`], in time order.
    pub fn poll(&mut self, now: Duration) -> Vec<Outgoing> {
        let mut out = Vec::new();
        while let Some((t, ev)) = self.next_event() {
            if t > now {
                break;
            }
            self.handle(t, ev, &mut out);
        }
        self.now = self.now.max(now);
        out
    }

    fn truth_at(&mut self, t: Duration) -> TruthState {
        let ts = secs(t);
        self.motion.advance_to(ts, &mut self.rng_motion);
        self.motion.sample_at(ts).unwrap_or(*self.motion.state())
    }

    fn handle(&mut self, t: Duration, ev: Event, out: &mut Vec<Outgoing>) {
        match ev {
            Event::Reboot => {
                self.reboots.remove(0);
                self.boot_epoch = t;
                self.up_at = t + self.params.reboot_downtime;
                self.seq = 0;
                for s in &mut self.streams {
                    s.interval = Some(s.default);
                    s.next_due = self.up_at;
                    s.last_sent = None;
                }
                self.stats.reboots += 1;
                tracing::info!(sysid = self.sysid, t = secs(t), "vehicle rebooting");
            }
            Event::Egi => {
                let truth = self.truth_at(t);
                let e = self.egi.measure(&truth, &mut self.rng_sensor);
                if let Some(u) = departure_cosine_enu(&Vector3::zeros(), &e.pos_enu, &e.attitude())
                {
                    self.ua_hat = Some(u);
                }
                self.last_egi = Some(e);
                self.next_egi = t + dur(self.params.egi.period_s);
            }
            Event::Truth => {
                let truth = self.truth_at(t);
                self.next_truth = t + self.params.truth_period;
                if let Some(bytes) = self.truth_datagram(t, &truth) {
                    self.stats.truth += 1;
                    out.push(Outgoing {
                        dest: Dest::Truth,
                        kind: OutKind::Truth,
                        t,
                        bytes,
                        truth: Some(truth),
                    });
                }
            }
            Event::Stream(i) => {
                let s = &mut self.streams[usize::from(i)];
                let Some(iv) = s.interval else { return };
                s.next_due = t + iv;
                s.last_sent = Some(t);
                let (kind, msg) = match i {
                    0 => (OutKind::Heartbeat, Some(self.heartbeat())),
                    1 => (OutKind::Position, self.position(t)),
                    _ => (OutKind::Attitude, Some(self.attitude(t))),
                };
                if let Some(msg) = msg {
                    self.send_gcs(t, kind, &msg, out);
                }
            }
        }
    }

    fn heartbeat(&self) -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: self.params.vehicle_type.mav_type(),
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
                | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    fn position(&mut self, t: Duration) -> Option<MavMessage> {
        let ts = secs(t);
        if self.faults.gps_outages.iter().any(|o| o.contains(ts)) {
            self.stats.positions_suppressed += 1;
            return None;
        }
        let truth = self.truth_at(t);
        let fix = self.gps.measure(&truth, &mut self.rng_sensor);
        let g = self.frame.to_geodetic(&fix.pos_enu);
        let v = local_ned(&self.frame, &fix.pos_enu, &fix.vel_enu);
        let cms = |x: f64| {
            (x * 100.0)
                .round()
                .clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
        };
        let yaw = self.last_egi.map_or(truth.yaw, |e| e.yaw);
        let hdg = (wrap_360(yaw.to_degrees()) * 100.0).round() as u32 % 36_000;
        Some(MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: self.time_boot_ms(t),
            lat: e7(g.lat_deg),
            lon: e7(g.lon_deg),
            alt: (g.alt_m * 1e3).round() as i32,
            relative_alt: ((g.alt_m - self.home_alt_m) * 1e3).round() as i32,
            vx: cms(v.x),
            vy: cms(v.y),
            vz: cms(v.z),
            hdg: hdg as u16,
        }))
    }

    fn attitude(&mut self, t: Duration) -> MavMessage {
        let truth = self.truth_at(t);
        let ts = secs(t);
        // The EGI sample of this instant if the EGI sampled now, else a fresh one.
        let e = match self.last_egi {
            Some(e) if (e.t - ts).abs() < 1e-9 => e,
            _ => self.egi.measure(&truth, &mut self.rng_sensor),
        };
        let rates = body_rates(&truth);
        MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: self.time_boot_ms(t),
            roll: e.roll as f32,
            pitch: e.pitch as f32,
            yaw: e.yaw as f32,
            rollspeed: rates[0] as f32,
            pitchspeed: rates[1] as f32,
            yawspeed: rates[2] as f32,
        })
    }

    fn truth_datagram(&mut self, t: Duration, truth: &TruthState) -> Option<Vec<u8>> {
        let mut bytes = self.encode_truth(&MavMessage::SIM_STATE(sim_state(
            &self.frame,
            truth,
            self.params.motion.gravity_mps2,
        )))?;
        if let Some(u) = self.ua_hat {
            let nvf = MavMessage::NAMED_VALUE_FLOAT(NAMED_VALUE_FLOAT_DATA {
                time_boot_ms: self.time_boot_ms(t),
                value: u as f32,
                name: UA_HAT_NAME.into(),
            });
            bytes.extend(self.encode_truth(&nvf)?);
        }
        Some(bytes)
    }

    fn header(&self, seq: u8) -> MavHeader {
        MavHeader {
            system_id: u32::from(self.sysid),
            component_id: self.params.compid,
            sequence: seq,
        }
    }

    fn encode_truth(&mut self, msg: &MavMessage) -> Option<Vec<u8>> {
        match codec::encode_v2(self.header(self.truth_seq), msg, None) {
            Ok(b) => {
                self.truth_seq = self.truth_seq.wrapping_add(1);
                Some(b)
            }
            Err(e) => {
                self.stats.encode_errors += 1;
                tracing::error!(error = %e, "cannot encode truth message");
                None
            }
        }
    }

    /// Encode for the telemetry link (consuming a sequence number even when the
    /// datagram is then lost, as on a real radio) and apply the loss model.
    fn send_gcs(&mut self, t: Duration, kind: OutKind, msg: &MavMessage, out: &mut Vec<Outgoing>) {
        let bytes = match codec::encode_v2(self.header(self.seq), msg, None) {
            Ok(b) => b,
            Err(e) => {
                self.stats.encode_errors += 1;
                tracing::error!(error = %e, "cannot encode telemetry");
                return;
            }
        };
        self.seq = self.seq.wrapping_add(1);
        if self.faults.loss > 0.0 && self.rng_loss.random_bool(self.faults.loss) {
            self.stats.tx_lost += 1;
            return;
        }
        match kind {
            OutKind::Heartbeat => self.stats.heartbeats += 1,
            OutKind::Position => self.stats.positions += 1,
            OutKind::Attitude => self.stats.attitudes += 1,
            OutKind::CommandAck => self.stats.command_acks += 1,
            OutKind::Truth => {}
        }
        out.push(Outgoing {
            dest: Dest::Gcs,
            kind,
            t,
            bytes,
            truth: None,
        });
    }

    /// Handle a datagram from the ground station received at `now` (call
    /// [`SimVehicle::poll`]`(now)` first). Returns the replies (COMMAND_ACKs).
    pub fn on_datagram(&mut self, now: Duration, data: &[u8]) -> Vec<Outgoing> {
        let mut out = Vec::new();
        self.stats.rx_datagrams += 1;
        if self.faults.loss > 0.0 && self.rng_loss.random_bool(self.faults.loss) {
            self.stats.rx_lost += 1;
            return out;
        }
        if self.rebooting(now) {
            self.stats.rx_while_rebooting += 1;
            return out;
        }
        for item in codec::scan(data) {
            let f = match item {
                Scanned::Frame(f) => f,
                Scanned::Unknown(_) => continue,
                Scanned::Bad { .. } => {
                    self.stats.rx_bad += 1;
                    continue;
                }
            };
            if let Ok(MavMessage::COMMAND_LONG(c)) = f.parse() {
                if let Some(ack) = self.on_command(now, f.sysid, f.compid, &c) {
                    self.send_gcs(now, OutKind::CommandAck, &ack, &mut out);
                }
            }
        }
        out
    }

    fn on_command(
        &mut self,
        now: Duration,
        src_sys: u8,
        src_comp: u8,
        c: &COMMAND_LONG_DATA,
    ) -> Option<MavMessage> {
        self.stats.commands += 1;
        let for_sys = c.target_system == 0 || c.target_system == self.sysid;
        let for_comp = c.target_component == 0 || c.target_component == self.params.compid;
        if !(for_sys && for_comp) {
            self.stats.commands_not_for_us += 1;
            return None;
        }
        let result = match c.command {
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => {
                self.set_message_interval(now, c.param1, c.param2)
            }
            _ => MavResult::MAV_RESULT_UNSUPPORTED,
        };
        tracing::debug!(sysid = self.sysid, command = ?c.command, ?result, "command");
        Some(MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
            command: c.command,
            result,
            progress: 0,
            result_param2: 0,
            target_system: src_sys,
            target_component: src_comp,
        }))
    }

    /// MAV_CMD_SET_MESSAGE_INTERVAL: param1 = message id, param2 = interval
    /// µs (−1 disables, 0 restores the default).
    fn set_message_interval(&mut self, now: Duration, param1: f32, param2: f32) -> MavResult {
        let id = f64::from(param1);
        if !(id.is_finite() && id >= 0.0 && id.fract() == 0.0 && id < f64::from(1u32 << 24)) {
            return MavResult::MAV_RESULT_DENIED;
        }
        let Some(sid) = StreamId::from_msg_id(id as u32) else {
            return MavResult::MAV_RESULT_DENIED;
        };
        let us = f64::from(param2);
        let s = &mut self.streams[sid as usize];
        let interval = if us == -1.0 {
            None
        } else if us == 0.0 {
            Some(s.default)
        } else if us.is_finite() && us > 0.0 {
            Some(Duration::from_micros(us.min(3.6e9) as u64).max(self.params.min_interval))
        } else {
            return MavResult::MAV_RESULT_DENIED;
        };
        s.interval = interval;
        if let Some(iv) = interval {
            s.next_due = s.last_sent.map_or(now, |ls| (ls + iv).max(now));
        }
        MavResult::MAV_RESULT_ACCEPTED
    }
}
