//! `--frontend sim`: the front-end emulator in process.
//! Truth arrives as MAVLink SIM_STATE (+ NAMED_VALUE_FLOAT `UA_HAT`) on its own UDP
//! socket — the same truth channel the `uavbeam-sim frontend` process reads — so the
//! ground station itself never sees the truth, only pilots.
use uavbeam_core::array::Beam;
use uavbeam_core::frontend::emulator::{self, Emulator};
use uavbeam_core::frontend::{FrontEnd, FrontEndError, Measurement, SteerAck};
use super::truth_channel::{self, TruthItem};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::sync::{Arc, RwLock};
use std::time::Instant;
use tokio::net::UdpSocket;

/// One vehicle's view of the shared emulator.
///
/// The emulator is shared by every worker and the truth listener behind a
/// read–write lock: a block takes the read lock only to look up the truth
/// geometry, then draws its pilots (the costly part) from this vehicle's own
/// noise stream outside the lock — so vehicles on different workers never
/// wait for each other, and a vehicle's noise does not depend on how the
/// others' blocks interleave.
pub struct EmulatorFrontEnd {
    emu: Arc<RwLock<Emulator>>,
    sysid: u8,
    epoch: Instant,
    rng: ChaCha8Rng,
}

impl EmulatorFrontEnd {
    /// The front end of vehicle `sysid`; its noise stream is seeded by
    /// (`seed`, `sysid`).
    pub fn new(emu: Arc<RwLock<Emulator>>, sysid: u8, epoch: Instant, seed: u64) -> Self {
        let rng = ChaCha8Rng::seed_from_u64(seed ^ (u64::from(sysid) << 56) ^ 0x5eed_f00d);
        EmulatorFrontEnd { emu, sysid, epoch, rng }
    }
}

/// The read lock (the guard is dropped at the end of the caller's statement).
fn read(emu: &RwLock<Emulator>) -> Result<std::sync::RwLockReadGuard<'_, Emulator>, FrontEndError> {
    emu.read().map_err(|_| FrontEndError::Io("emulator lock poisoned".into()))
}

impl FrontEnd for EmulatorFrontEnd {
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        let t = self.epoch.elapsed().as_secs_f64();
        let block = read(&self.emu)?.pilot_block(self.sysid, t, &mut self.rng)?;
        Ok(emulator::measurement(&block, t, beams, &mut self.rng))
    }
    fn steer(&mut self, beam: &Beam) -> Result<SteerAck, FrontEndError> {
        let t = self.epoch.elapsed().as_secs_f64();
        read(&self.emu)?.steer(self.sysid, t, beam)
    }
}

/// Feed the emulator from the truth socket until `shutdown` completes.
pub async fn truth_listener(socket: UdpSocket, emu: Arc<RwLock<Emulator>>, epoch: Instant, shutdown: impl std::future::Future<Output = ()>) {
    let mut buf = vec![0u8; 65_536];
    let mut parsed = Vec::new();
    // The site never changes: read it once.
    let site = match emu.read() {
        Ok(e) => *e.site(),
        Err(_) => return,
    };
    tokio::pin!(shutdown);
    loop {
        let n = tokio::select! {
            _ = &mut shutdown => return,
            r = socket.recv_from(&mut buf) => match r {
                Ok((n, _)) => n,
                Err(e) => {
                    tracing::warn!(error = %e, "truth socket receive failed");
                    continue;
                }
            },
        };
        let t = epoch.elapsed().as_secs_f64();
        // Decode before taking the (write) lock: the workers' reads wait
        // only for the few stores below.
        parsed.clear();
        truth_channel::decode_datagram(&site, t, &buf[..n], &mut parsed);
        parsed.retain(|(_, item)| !matches!(item, TruthItem::Ignored | TruthItem::Bad));
        if parsed.is_empty() {
            continue;
        }
        let Ok(mut emu) = emu.write() else { return };
        for (sysid, item) in parsed.drain(..) {
            if let Err(e) = truth_channel::apply(&mut emu, sysid, item) {
                tracing::debug!(sysid, error = %e, "truth rejected");
            }
        }
    }
}
