//! `--frontend sim`: the front-end emulator in process. Truth arrives as
//! MAVLink SIM_STATE (+ NAMED_VALUE_FLOAT `UA_HAT`) on its own UDP socket —
//! the same truth channel the `uavbeam-sim frontend` process reads — so the
//! ground station itself never sees the truth, only pilots.
use crate::array::Beam;
use crate::frontend::emulator::Emulator;
use crate::frontend::{FrontEnd, FrontEndError, Measurement, SteerAck};
use crate::link::codec::{scan, Scanned};
use mavlink::dialects::common::MavMessage;
use std::sync::{Arc, Mutex};
use std::time::Instant;
use tokio::net::UdpSocket;

/// One vehicle's view of the shared emulator.
pub struct EmulatorFrontEnd {
    pub emu: Arc<Mutex<Emulator>>,
    pub sysid: u8,
    pub epoch: Instant,
}

impl EmulatorFrontEnd {
    fn with<T>(&self, f: impl FnOnce(&mut Emulator, f64) -> Result<T, FrontEndError>) -> Result<T, FrontEndError> {
        let t = self.epoch.elapsed().as_secs_f64();
        let mut emu = self.emu.lock().map_err(|_| FrontEndError::Io("emulator lock poisoned".into()))?;
        f(&mut emu, t)
    }
}

impl FrontEnd for EmulatorFrontEnd {
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        let sysid = self.sysid;
        self.with(|e, t| e.measure(sysid, t, beams))
    }
    fn steer(&mut self, beam: &Beam) -> Result<SteerAck, FrontEndError> {
        let sysid = self.sysid;
        self.with(|e, t| e.steer(sysid, t, beam))
    }
}

/// Feed the emulator from the truth socket until the socket errors fatally.
pub async fn truth_listener(socket: UdpSocket, emu: Arc<Mutex<Emulator>>, epoch: Instant) {
    let mut buf = vec![0u8; 65_536];
    loop {
        let n = match socket.recv_from(&mut buf).await {
            Ok((n, _)) => n,
            Err(e) => {
                tracing::warn!(error = %e, "truth socket receive failed");
                continue;
            }
        };
        let t = epoch.elapsed().as_secs_f64();
        let Ok(mut emu) = emu.lock() else { return };
        for item in scan(&buf[..n]) {
            let Scanned::Frame(frame) = item else { continue };
            let sysid = frame.sysid;
            match frame.parse() {
                Ok(MavMessage::SIM_STATE(s)) => {
                    if let Err(e) = emu.on_sim_state(sysid, t, &s) {
                        tracing::debug!(sysid, error = %e, "truth rejected");
                    }
                }
                Ok(MavMessage::NAMED_VALUE_FLOAT(nv)) if nv.name.to_str().map(|s| s.trim_end_matches('\0')) == Ok("UA_HAT") => {
                    emu.on_precoder(sysid, nv.value as f64);
                }
                _ => {}
            }
        }
    }
}
