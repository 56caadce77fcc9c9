//! UDP client of a front-end process (`docs/frontend-protocol.md`).
//!
//! Blocking by design: the tracker's block runs synchronously on a worker
//! thread, and each request must come back well inside one pilot block, so a
//! short socket timeout bounds every call (a lost reply costs one timeout and
//! the block is skipped and counted, never a hang). Replies are matched by
//! request id; stale replies to earlier, timed-out requests are discarded.
use super::protocol::{self, Body, MeasureRequest, Packet, Phase, SteerRequest};
use uavbeam_core::frontend::{FrontEnd, FrontEndError, Measurement, SteerAck};
use uavbeam_core::array::{Beam, Phases};
use uavbeam_core::vehicle::VehicleKey;
use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

pub struct UdpFrontEnd {
    socket: UdpSocket,
    vehicle: VehicleKey,
    timeout: Duration,
    next_id: u32,
    /// Block index sent with requests (informational for the front end).
    pub k: u64,
    /// Clock origin: measurement times are reported relative to it (s).
    epoch_unix_us: u64,
    epoch: Instant,
    buf: Vec<u8>,
    /// Replies discarded as stale or for another request id.
    pub stale_replies: u64,
}

impl UdpFrontEnd {
    /// Connect to the front end at `addr` for one vehicle. `epoch` is the
    /// tracker's clock origin (its `t = 0`) and `epoch_unix_us` the same
    /// instant on the Unix clock, to convert reply timestamps.
    pub fn connect(addr: SocketAddr, vehicle: VehicleKey, timeout: Duration, epoch: Instant, epoch_unix_us: u64) -> std::io::Result<Self> {
        let bind: SocketAddr = if addr.is_ipv4() { "0.0.0.0:0".parse().expect("literal") } else { "[::]:0".parse().expect("literal") };
        let socket = UdpSocket::bind(bind)?;
        socket.connect(addr)?;
        Ok(UdpFrontEnd {
            socket,
            vehicle,
            timeout,
            next_id: 1,
            k: 0,
            epoch_unix_us,
            epoch,
            buf: vec![0u8; protocol::MAX_DATAGRAM + 1],
            stale_replies: 0,
        })
    }

    fn phase_of(b: &Beam) -> Phase {
        match b.phases {
            Phases::Exact => Phase::Ideal,
            Phases::Rounded(bits) => Phase::Quantised { bits },
            Phases::PerAxis(bits) => Phase::PerAxis { bits },
        }
    }

    /// Send a request and wait for the reply with the same id.
    fn transact(&mut self, body: Body) -> Result<Body, FrontEndError> {
        let id = self.next_id;
        self.next_id = self.next_id.wrapping_add(1).max(1);
        let bytes = protocol::encode(&Packet { request_id: id, body }).map_err(|e| FrontEndError::Malformed(format!("encode: {e}")))?;
        self.socket.send(&bytes).map_err(|e| FrontEndError::Io(e.to_string()))?;
        let deadline = Instant::now() + self.timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(FrontEndError::Timeout(self.timeout.as_millis() as u64));
            }
            self.socket.set_read_timeout(Some(left)).map_err(|e| FrontEndError::Io(e.to_string()))?;
            let n = match self.socket.recv(&mut self.buf) {
                Ok(n) => n,
                Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {
                    return Err(FrontEndError::Timeout(self.timeout.as_millis() as u64));
                }
                // ICMP port unreachable surfaces as ConnectionRefused on a
                // connected socket: the front end is not (yet) there.
                Err(e) => return Err(FrontEndError::Io(e.to_string())),
            };
            match protocol::decode(&self.buf[..n]) {
                Ok(p) if p.request_id == id => {
                    return match p.body {
                        Body::Error(e) => Err(FrontEndError::Refused(format!("{:?}: {}", e.code, e.message))),
                        body => Ok(body),
                    }
                }
                Ok(_) => self.stale_replies += 1,
                Err(e) => return Err(FrontEndError::Malformed(e.to_string())),
            }
        }
    }

    fn to_tracker_time(&self, unix_us: u64) -> f64 {
        (unix_us as f64 - self.epoch_unix_us as f64) * 1e-6
    }
}

/// The protocol carries spatial frequencies in [−1, 1], but a scheme's search
/// region around a direction near the edge of the visible region can reach
/// past it (e.g. v = 1.03). With half-wavelength spacing the element phases
/// −π·n·v repeat with period 2 in v, so v and v − 2 are the same beam: send
/// the alias in [−1, 1] (non-finite values stay invalid and are refused).
pub fn principal_alias(x: f64) -> f64 {
    if x.abs() <= 1.0 {
        x
    } else {
        (x - 2.0 * (x / 2.0).round()).clamp(-1.0, 1.0)
    }
}

impl FrontEnd for UdpFrontEnd {
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        let mut magnitudes = Vec::with_capacity(beams.len());
        let mut t = None;
        // One request per run of beams realised the same way.
        let mut start = 0;
        while start < beams.len() {
            let phases = beams[start].phases;
            let end = beams[start..].iter().position(|b| b.phases != phases).map_or(beams.len(), |i| start + i);
            let req = MeasureRequest {
                vehicle: self.vehicle,
                k: self.k,
                phase: Self::phase_of(&beams[start]),
                beams: beams[start..end].iter().map(|b| protocol::Direction { u: principal_alias(b.u), v: principal_alias(b.v) }).collect(),
            };
            match self.transact(Body::Measure(req))? {
                Body::MeasureReply(r) => {
                    if r.magnitudes.len() != end - start {
                        return Err(FrontEndError::Malformed(format!("{} magnitudes for {} beams", r.magnitudes.len(), end - start)));
                    }
                    t.get_or_insert(self.to_tracker_time(r.t_meas_us));
                    magnitudes.extend(r.magnitudes);
                }
                other => return Err(FrontEndError::Malformed(format!("unexpected reply {other:?}"))),
            }
            start = end;
        }
        let t = t.unwrap_or_else(|| self.epoch.elapsed().as_secs_f64());
        Ok(Measurement { t, magnitudes, noise_var: None })
    }

    fn steer(&mut self, beam: &Beam) -> Result<SteerAck, FrontEndError> {
        let req = SteerRequest { vehicle: self.vehicle, k: self.k, phase: Self::phase_of(beam), beam: protocol::Direction { u: principal_alias(beam.u), v: principal_alias(beam.v) } };
        match self.transact(Body::Steer(req))? {
            Body::SteerAck(a) => Ok(SteerAck { t: self.to_tracker_time(a.t_us), gain_achieved: a.gain, se_achieved: a.se }),
            other => Err(FrontEndError::Malformed(format!("unexpected reply {other:?}"))),
        }
    }
}
