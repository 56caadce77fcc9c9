//! In-process simulated front end: pilots from the LoS channel model at a configured SNR (SPEC §2), steers acknowledged with the achieved gain/SE.
//!
//! The driver (an experiment, a test, the front-end emulator) sets the true
//! geometry for each block with [`SimFrontEnd::begin_block`]; the channel is
//! constant inside a block, with a fresh random phase μ per block.
use super::{FrontEnd, FrontEndError, Measurement, SteerAck};
use crate::array::{Beam, Upa};
use crate::channel::{db_to_linear, LosChannel, PilotBlock};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

pub struct SimFrontEnd {
    pub upa: Upa,
    pub nu: usize,
    pub snr_db: f64,
    rng: ChaCha8Rng,
    block: Option<PilotBlock>,
    t: f64,
    /// Pilots measured since creation.
    pub pilots_total: u64,
    /// When `Some`, every measured beam is appended in order (experiments
    /// use it for the CRB of the beams a scheme actually measured).
    pub beam_log: Option<Vec<Beam>>,
}

impl SimFrontEnd {
    pub fn new(upa: Upa, nu: usize, snr_db: f64, seed: u64) -> Self {
        SimFrontEnd { upa, nu, snr_db, rng: ChaCha8Rng::seed_from_u64(seed), block: None, t: 0.0, pilots_total: 0, beam_log: None }
    }

    /// Set the truth for the next block: GS arrival angles (u, v), UAV
    /// departure cosine u_a, and the direction û_a the UAV precoder uses.
    pub fn begin_block(&mut self, t: f64, u: f64, v: f64, u_a: f64, u_a_hat: f64) {
        let channel = LosChannel { upa: self.upa, nu: self.nu, u, v, u_a };
        self.block = Some(PilotBlock::new(channel, u_a_hat, self.snr_db, &mut self.rng));
        self.t = t;
    }

    /// The current block, if one was begun.
    pub fn block(&self) -> Option<&PilotBlock> {
        self.block.as_ref()
    }

    /// Achieved normalised gain and SE of a data beam against the truth.
    pub fn evaluate(&self, beam: &Beam) -> Option<(f64, f64)> {
        let b = self.block.as_ref()?;
        let g = self.upa.normalised_gain(beam, b.channel.u, b.channel.v);
        let ga = b.channel.uav_gain(b.u_a_hat);
        let se = crate::metrics::spectral_efficiency(self.snr_db, self.upa.nx, self.upa.ny, self.nu, g, ga);
        Some((g, se))
    }
}

impl FrontEnd for SimFrontEnd {
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        let block = self.block.ok_or_else(|| FrontEndError::Refused("no block begun".into()))?;
        let magnitudes = block.measure(beams, &mut self.rng);
        self.pilots_total += beams.len() as u64;
        if let Some(log) = &mut self.beam_log {
            log.extend_from_slice(beams);
        }
        Ok(Measurement { t: self.t, magnitudes, noise_var: Some(1.0 / db_to_linear(self.snr_db)) })
    }

    fn steer(&mut self, beam: &Beam) -> Result<SteerAck, FrontEndError> {
        let (g, se) = self.evaluate(beam).ok_or_else(|| FrontEndError::Refused("no block begun".into()))?;
        Ok(SteerAck { t: self.t, gain_achieved: Some(g), se_achieved: Some(se) })
    }
}
