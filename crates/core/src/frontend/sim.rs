//! In-process simulated front end: pilots from the LoS channel model at a configured SNR (SPEC §2), steers acknowledged with the achieved gain/SE; optionally through the world's RF impairments (SPEC §9, [`RfWorld`]).
//!
//! The driver (an experiment, a test, the front-end emulator) sets the true
//! geometry for each block with [`SimFrontEnd::begin_block`] (angles) or
//! [`SimFrontEnd::begin_block_truth`] (the UAV's state, through the physical
//! installation); the channel is constant inside a block, with a fresh
//! random phase μ per block. Without impairments (or with none that touch
//! the RF path) the ideal closed-form path runs, unchanged.
use super::geometry::{LinkGeometry, Precoder};
use super::{FrontEnd, FrontEndError, Measurement, SteerAck};
use crate::array::{Beam, Upa};
use crate::channel::{db_to_linear, LosChannel, PilotBlock};
use crate::fov::FieldOfView;
use crate::frames::{ArrayFrame, ArrayMount, Attitude};
use crate::impairments::{ImpairedBlock, ImpairmentError, Impairments, RfWorld};
use nalgebra::Vector3;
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
    /// The configured array frame (the ideal path's truth → angles rule).
    frame: ArrayFrame,
    /// The RF impairments, when any touch the RF path.
    world: Option<RfWorld>,
    impaired: Option<ImpairedBlock>,
    /// The element pattern the impaired path applies (LoS and ground
    /// bounce); the ideal path has none.
    pub fov: FieldOfView,
}

impl SimFrontEnd {
    pub fn new(upa: Upa, nu: usize, snr_db: f64, seed: u64) -> Self {
        SimFrontEnd {
            upa,
            nu,
            snr_db,
            rng: ChaCha8Rng::seed_from_u64(seed),
            block: None,
            t: 0.0,
            pilots_total: 0,
            beam_log: None,
            frame: ArrayFrame::default(),
            world: None,
            impaired: None,
            fov: FieldOfView::default(),
        }
    }

    /// A front end in the world `imp` describes: the array configured as
    /// `configured_mount`, its element `gs_array_height_m` above the ground.
    /// Impairments that do not touch the RF path leave it the ideal one.
    pub fn with_impairments(
        upa: Upa,
        nu: usize,
        snr_db: f64,
        seed: u64,
        imp: &Impairments,
        configured_mount: ArrayMount,
        gs_array_height_m: f64,
    ) -> Result<Self, ImpairmentError> {
        let mut fe = Self::new(upa, nu, snr_db, seed);
        fe.frame = configured_mount.frame();
        if imp.touches_rf() {
            fe.world = Some(RfWorld::new(upa, imp, configured_mount, gs_array_height_m)?);
        }
        Ok(fe)
    }

    /// The RF world, if impaired.
    pub fn world(&self) -> Option<&RfWorld> {
        self.world.as_ref()
    }

    /// Set the truth for the next block: GS arrival angles (u, v), UAV
    /// departure cosine u_a, and the direction û_a the UAV precoder uses.
    /// In an impaired world, the angles are taken as physical and the
    /// element errors, diffuse multipath, blockage and noise-floor error
    /// apply; the ground bounce needs positions ([`Self::begin_block_truth`]).
    pub fn begin_block(&mut self, t: f64, u: f64, v: f64, u_a: f64, u_a_hat: f64) {
        self.t = t;
        if let Some(w) = &self.world {
            let ch = w.channel_with(t, LinkGeometry { u, v, u_a, u_a_hat }, 1.0, None, self.nu);
            self.impaired = Some(w.block(ch, self.snr_db, &mut self.rng));
            self.block = None;
            return;
        }
        let channel = LosChannel { upa: self.upa, nu: self.nu, u, v, u_a };
        self.block = Some(PilotBlock::new(channel, u_a_hat, self.snr_db, &mut self.rng));
    }

    /// Set the truth for the next block from the UAV's true position
    /// (configured-site ENU) and attitude, its precoder per `precoder`.
    /// Returns the true geometry — (u, v) in the PHYSICAL array frame when
    /// impaired — or `None` (no block begun) when the UAV is at the array.
    pub fn begin_block_truth(&mut self, t: f64, pos_enu: &Vector3<f64>, attitude: &Attitude, precoder: Precoder) -> Option<LinkGeometry> {
        let Some(w) = &self.world else {
            let g = LinkGeometry::from_truth(&self.frame, pos_enu, attitude, precoder)?;
            self.begin_block(t, g.u, g.v, g.u_a, g.u_a_hat);
            return Some(g);
        };
        let ch = w.channel(t, pos_enu, attitude, precoder, self.nu, &self.fov)?;
        let g = ch.geometry;
        self.impaired = Some(w.block(ch, self.snr_db, &mut self.rng));
        self.block = None;
        self.t = t;
        Some(g)
    }

    /// The current ideal block, if one was begun (`None` when impaired).
    pub fn block(&self) -> Option<&PilotBlock> {
        self.block.as_ref()
    }

    /// The current impaired block, if one was begun.
    pub fn impaired_block(&self) -> Option<&ImpairedBlock> {
        self.impaired.as_ref()
    }

    /// Achieved normalised gain and SE of a data beam against the truth
    /// (impaired: G and SE as `impairments::rf_channel` defines them).
    pub fn evaluate(&self, beam: &Beam) -> Option<(f64, f64)> {
        if let Some(b) = &self.impaired {
            return Some(b.channel.evaluate(beam, self.snr_db));
        }
        let b = self.block.as_ref()?;
        let g = self.upa.normalised_gain(beam, b.channel.u, b.channel.v);
        let ga = b.channel.uav_gain(b.u_a_hat);
        let se = crate::metrics::spectral_efficiency(self.snr_db, self.upa.nx, self.upa.ny, self.nu, g, ga);
        Some((g, se))
    }
}

impl FrontEnd for SimFrontEnd {
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        let (magnitudes, noise_var) = match (&self.impaired, &self.block) {
            (Some(b), _) => (b.measure(beams, &mut self.rng), b.noise_var_reported),
            (None, Some(block)) => (block.measure(beams, &mut self.rng), 1.0 / db_to_linear(self.snr_db)),
            (None, None) => return Err(FrontEndError::Refused("no block begun".into())),
        };
        self.pilots_total += beams.len() as u64;
        if let Some(log) = &mut self.beam_log {
            log.extend_from_slice(beams);
        }
        Ok(Measurement { t: self.t, magnitudes, noise_var: Some(noise_var) })
    }

    fn steer(&mut self, beam: &Beam) -> Result<SteerAck, FrontEndError> {
        let (g, se) = self.evaluate(beam).ok_or_else(|| FrontEndError::Refused("no block begun".into()))?;
        Ok(SteerAck { t: self.t, gain_achieved: Some(g), se_achieved: Some(se) })
    }
}
