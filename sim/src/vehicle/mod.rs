//! The simulated vehicle as a sans-I/O state machine.
//!
//! [`SimVehicle`] owns the truth motion (its mission's flight,
//! `uavbeam_core::mission`), the GPS and the EGI of one UAV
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

mod commands;
mod encoding;
mod faults;
mod output;
mod schedule;

pub use encoding::{body_rates, quaternion, sim_state};
use encoding::{e7, local_ned};
pub use faults::{Faults, Outage};
pub use output::{Dest, OutKind, Outgoing, VehicleStats};
pub use schedule::{flight_rng, vehicle_seed, MSG_ATTITUDE, MSG_GLOBAL_POSITION_INT, MSG_HEARTBEAT, MSG_NAMED_VALUE_FLOAT, MSG_SIM_STATE};
use schedule::{dur, rng, secs, Event, Stream, StreamId};

use crate::world::{VehicleParams, WorldError};
use mavlink::dialects::common::{
    MavAutopilot, MavMessage, MavModeFlag, MavState, ATTITUDE_DATA, GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA,
    NAMED_VALUE_FLOAT_DATA,
};
use mavlink::MavHeader;
use nalgebra::Vector3;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use std::time::Duration;
use uavbeam_core::frames::{departure_cosine_enu, wrap_360};
use uavbeam_core::geodesy::{Geodetic, LocalFrame};
use uavbeam_station::link::codec::{self, Scanned};
use uavbeam_core::mission::Flight;
use uavbeam_core::motion::TruthState;
use uavbeam_core::impairments::{ImpairedGps, Manoeuvres, TelemetryDelay};
use uavbeam_core::sensors::{EgiSample, EgiSensor, GpsSensor};

/// Name of the precoder-direction NAMED_VALUE_FLOAT on the truth channel.
pub use uavbeam_station::frontend::truth_channel::UA_HAT_NAME;

/// One simulated UAV (see the module docs).
pub struct SimVehicle {
    sysid: u8,
    params: VehicleParams,
    faults: Faults,
    frame: LocalFrame,
    /// Altitude of "home" (the ground under the array), m MSL.
    home_alt_m: f64,
    motion: Flight,
    gps: GpsSensor,
    /// The world's GPS error and telemetry delay (SPEC §9); `None`: ideal.
    gps_error: Option<ImpairedGps>,
    delay: TelemetryDelay,
    /// Telemetry sent but not yet arrived: (arrival, datagram), in order.
    in_flight: std::collections::VecDeque<(Duration, Outgoing)>,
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
        let mut rng_motion = flight_rng(seed);
        let imp = &params.impairments;
        let stream = u64::from(sysid);
        let motion = Flight::new(params.motion, &params.mission, &mut rng_motion)
            .map_err(|e| WorldError::Invalid(e.to_string()))?
            .with_manoeuvres(Manoeuvres::new(imp, stream));
        let gps_error = imp.touches_gps().then(|| ImpairedGps::new(params.gps, imp, stream));
        let delay = TelemetryDelay::new(imp, stream);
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
            gps_error,
            delay,
            in_flight: Default::default(),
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

    /// time_boot_ms at `t`: wraps to 0 after 2^32 ms (49.7 days) as an
    /// autopilot's millisecond counter does (it used to stick at u32::MAX).
    pub fn time_boot_ms(&self, t: Duration) -> u32 {
        (t.saturating_sub(self.boot_epoch).as_millis() % (1u128 << 32)) as u32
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
        if let Some((t, _)) = self.in_flight.front() {
            offer(*t, Event::Release);
        }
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
            Event::Release => {
                if let Some((_, o)) = self.in_flight.pop_front() {
                    out.push(o);
                }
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
        let fix = match &mut self.gps_error {
            Some(g) => g.measure(&truth, &mut self.rng_sensor),
            None => self.gps.measure(&truth, &mut self.rng_sensor),
        };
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
        let o = Outgoing {
            dest: Dest::Gcs,
            kind,
            t,
            bytes,
            truth: None,
        };
        // Position and attitude keep their sample time and arrive late
        // (SPEC §9); heartbeats and acks are not telemetry samples.
        if matches!(kind, OutKind::Position | OutKind::Attitude) && !self.delay.is_zero() {
            let arrival = dur(self.delay.arrival(secs(t)));
            self.in_flight.push_back((arrival, o));
        } else {
            out.push(o);
        }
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
}
