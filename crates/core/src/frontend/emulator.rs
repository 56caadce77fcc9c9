//! The front-end emulator: pilot magnitudes of any number of vehicles computed from their TRUE state.
//!
//! The truth arrives on the truth channel (SPEC §8: MAVLink SIM_STATE, which
//! the station's `frontend::truth_channel` decodes into [`TruthSample`]s), so
//! any simulator — ours, a pymavlink script, an autopilot SITL — can drive it.
//!
//! Pure and synchronous: the caller passes truth samples with their receive
//! time, and measure/steer requests with the measurement time, all on the
//! emulator's own clock (SIM_STATE carries no timestamp). Truth is
//! interpolated between samples and extrapolated with its velocity for up to
//! [`Emulator::max_extrapolation_s`]. The UAV precoder direction û_a comes
//! from a NAMED_VALUE_FLOAT named `UA_HAT` on the truth channel when the
//! simulator sends one (its EGI-based precoder); otherwise the precoder is
//! taken as perfectly aligned.
//!
//! The ground station never uses this module's truth: only the pilots.
use super::{FrontEndError, Measurement, SteerAck};
use crate::array::{Beam, Upa};
use crate::channel::{LosChannel, PilotBlock};
use super::geometry::{LinkGeometry, Precoder};
use crate::fov::FieldOfView;
use crate::frames::{ArrayFrame, ArrayMount, Attitude};
use crate::geodesy::{Geodetic, LocalFrame};
use crate::impairments::{ImpairedBlock, ImpairmentError, Impairments, RfChannel, RfWorld};
use crate::metrics::spectral_efficiency;
use nalgebra::Vector3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::collections::{HashMap, VecDeque};

/// One truth sample on the emulator clock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthSample {
    pub t: f64,
    pub pos_enu: Vector3<f64>,
    pub vel_enu: Vector3<f64>,
    pub attitude: Attitude,
}

/// Why a truth message was not used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TruthError {
    #[error("SIM_STATE field {0} is not finite or out of range")]
    BadField(&'static str),
    #[error("SIM_STATE position lat/lon 0/0 (no fix)")]
    NoPosition,
    #[error("too many vehicles on the truth channel (cap {0})")]
    TooManyVehicles(usize),
}

#[derive(Debug, Default)]
struct VehicleTruth {
    samples: VecDeque<TruthSample>,
    ua_hat: Option<f64>,
}

/// The emulated front end for any number of vehicles (keyed by sysid).
pub struct Emulator {
    site: LocalFrame,
    frame: ArrayFrame,
    pub upa: Upa,
    pub nu: usize,
    pub snr_db: f64,
    /// Truth older than this past the newest sample is not extrapolated.
    pub max_extrapolation_s: f64,
    rng: ChaCha8Rng,
    vehicles: HashMap<u8, VehicleTruth>,
    max_vehicles: usize,
    /// Truth messages rejected, by reason.
    pub rejected: u64,
    /// The array's element pattern (cosᵠθ, nothing behind the plane): it
    /// scales the pilots' signal and the achieved gain.
    pub fov: FieldOfView,
    /// The world's RF impairments ([`Emulator::set_impairments`]), when any
    /// touch the RF path.
    world: Option<RfWorld>,
}

/// One vehicle's pilot block: the ideal LoS block, or the impaired one.
#[derive(Debug, Clone)]
pub enum EmulatorBlock {
    Ideal(PilotBlock),
    Impaired(ImpairedBlock),
}

impl EmulatorBlock {
    /// The magnitudes of a batch, fresh noise per pilot from `rng`.
    pub fn measure<R: rand::Rng + ?Sized>(&self, beams: &[Beam], rng: &mut R) -> Vec<f64> {
        match self {
            EmulatorBlock::Ideal(b) => b.measure(beams, rng),
            EmulatorBlock::Impaired(b) => b.measure(beams, rng),
        }
    }

    /// The noise variance the receiver reports (the true one when ideal).
    pub fn noise_var_reported(&self) -> f64 {
        match self {
            EmulatorBlock::Ideal(b) => b.noise_var,
            EmulatorBlock::Impaired(b) => b.noise_var_reported,
        }
    }
}

const HISTORY: usize = 64;

impl Emulator {
    pub fn new(site: Geodetic, mount: ArrayMount, upa: Upa, nu: usize, snr_db: f64, seed: u64) -> Result<Self, String> {
        let site = LocalFrame::new(site).map_err(|e| format!("site: {e}"))?;
        Ok(Emulator {
            site,
            frame: mount.frame(),
            upa,
            nu,
            snr_db,
            max_extrapolation_s: 0.5,
            rng: ChaCha8Rng::seed_from_u64(seed),
            vehicles: HashMap::new(),
            max_vehicles: 256,
            rejected: 0,
            fov: FieldOfView::default(),
            world: None,
        })
    }

    /// Apply the world's RF impairments to every vehicle's pilots and steers
    /// (the configured mount the emulator was built with, its element
    /// `gs_array_height_m` above the ground); impairments that do not touch
    /// the RF path keep the ideal model.
    pub fn set_impairments(&mut self, imp: &Impairments, gs_array_height_m: f64) -> Result<(), ImpairmentError> {
        self.world = if imp.touches_rf() { Some(RfWorld::new(self.upa, imp, self.frame.mount(), gs_array_height_m)?) } else { None };
        Ok(())
    }

    /// The RF world, if impaired.
    pub fn world(&self) -> Option<&RfWorld> {
        self.world.as_ref()
    }

    /// The site the truth is expressed relative to (truth decoders need it).
    pub fn site(&self) -> &LocalFrame {
        &self.site
    }

    /// A truth sample of vehicle `sysid` (see `TruthSample::t` for its clock).
    pub fn on_truth(&mut self, sysid: u8, sample: TruthSample) -> Result<(), TruthError> {
        let n = self.vehicles.len();
        let cap = self.max_vehicles;
        let v = match self.vehicles.get_mut(&sysid) {
            Some(v) => v,
            None if n >= cap => {
                self.rejected += 1;
                return Err(TruthError::TooManyVehicles(cap));
            }
            None => self.vehicles.entry(sysid).or_default(),
        };
        // Keep samples time-ordered; a late one replaces nothing.
        if v.samples.back().is_some_and(|b| b.t > sample.t) {
            return Ok(());
        }
        if v.samples.len() == HISTORY {
            v.samples.pop_front();
        }
        v.samples.push_back(sample);
        Ok(())
    }

    /// A truth message that could not be decoded (counted with the rejections).
    pub fn on_bad_truth(&mut self) {
        self.rejected += 1;
    }

    /// The UAV's precoder direction (û_a) for vehicle `sysid`.
    pub fn on_precoder(&mut self, sysid: u8, ua_hat: f64) {
        if ua_hat.is_finite() && ua_hat.abs() <= 1.0 {
            if let Some(v) = self.vehicles.get_mut(&sysid) {
                v.ua_hat = Some(ua_hat);
            }
        } else {
            self.rejected += 1;
        }
    }

    /// The truth of vehicle `sysid` at time `t`.
    pub fn truth_at(&self, sysid: u8, t: f64) -> Option<TruthSample> {
        let s = &self.vehicles.get(&sysid)?.samples;
        let last = s.back()?;
        if t >= last.t {
            if t - last.t > self.max_extrapolation_s {
                return None;
            }
            return Some(TruthSample { t, pos_enu: last.pos_enu + last.vel_enu * (t - last.t), ..*last });
        }
        // Interpolate between the bracketing samples (or hold the oldest).
        let i = s.iter().position(|x| x.t > t)?;
        if i == 0 {
            return Some(s[0]);
        }
        let (a, b) = (&s[i - 1], &s[i]);
        let w = if b.t > a.t { (t - a.t) / (b.t - a.t) } else { 1.0 };
        let lerp = |x: f64, y: f64| x + (y - x) * w;
        let ang = |x: f64, y: f64| x + crate::frames::wrap_pi(y - x) * w;
        Some(TruthSample {
            t,
            pos_enu: a.pos_enu.lerp(&b.pos_enu, w),
            vel_enu: a.vel_enu.lerp(&b.vel_enu, w),
            attitude: Attitude::new(lerp(a.attitude.roll, b.attitude.roll), lerp(a.attitude.pitch, b.attitude.pitch), ang(a.attitude.yaw, b.attitude.yaw)),
        })
    }

    /// The true link geometry of vehicle `sysid` at `t`: û_a as the UAV
    /// reported it, else aligned; (u, v) in the physical array frame when
    /// the world has a site or mount error.
    pub fn geometry(&self, sysid: u8, t: f64) -> Option<LinkGeometry> {
        let truth = self.truth_at(sysid, t)?;
        let precoder = self.precoder(sysid);
        match &self.world {
            Some(w) => w.geometry(&truth.pos_enu, &truth.attitude, precoder),
            None => LinkGeometry::from_truth(&self.frame, &truth.pos_enu, &truth.attitude, precoder),
        }
    }

    fn precoder(&self, sysid: u8) -> Precoder {
        match self.vehicles.get(&sysid).and_then(|v| v.ua_hat) {
            Some(x) => Precoder::Reported(x),
            None => Precoder::Aligned,
        }
    }

    /// The impaired channel of vehicle `sysid` at `t` (`Ok(None)` in an
    /// ideal world): for front ends that form their own weights.
    pub fn rf_channel(&self, sysid: u8, t: f64) -> Result<Option<RfChannel>, FrontEndError> {
        let Some(w) = &self.world else { return Ok(None) };
        let truth = self.truth_at(sysid, t).ok_or_else(|| no_truth(sysid))?;
        w.channel(t, &truth.pos_enu, &truth.attitude, self.precoder(sysid), self.nu, &self.fov).map(Some).ok_or_else(|| no_truth(sysid))
    }

    /// The true channel of vehicle `sysid` at `t`, its precoder direction
    /// û_a and the element power gain toward it (0 behind the array plane).
    fn channel(&self, sysid: u8, t: f64) -> Result<(LosChannel, f64, f64), FrontEndError> {
        let none = || no_truth(sysid);
        let g = self.geometry(sysid, t).ok_or_else(none)?;
        let truth = self.truth_at(sysid, t).ok_or_else(none)?;
        let element = self.fov.element_gain(&self.frame.enu_to_array(&truth.pos_enu));
        Ok((LosChannel { upa: self.upa, nu: self.nu, u: g.u, v: g.v, u_a: g.u_a }, g.u_a_hat, element))
    }

    /// A pilot block whose signal carries the element gain (amplitude √e);
    /// impaired when the world is.
    fn block<R: rand::Rng + ?Sized>(&self, sysid: u8, t: f64, rng: &mut R) -> Result<EmulatorBlock, FrontEndError> {
        Ok(self.recipe(sysid, t)?.draw(self.snr_db, rng))
    }

    /// What a block of vehicle `sysid` at `t` is made of, before its draws.
    fn recipe(&self, sysid: u8, t: f64) -> Result<Recipe, FrontEndError> {
        if let (Some(w), Some(ch)) = (&self.world, self.rf_channel(sysid, t)?) {
            return Ok(Recipe::Impaired(ch, w.noise_report_factor));
        }
        let (channel, ua_hat, element) = self.channel(sysid, t)?;
        Ok(Recipe::Ideal(channel, ua_hat, element))
    }

    /// The pilot block of vehicle `sysid` at `t` (truth geometry, a fresh
    /// phase from `rng`). Read-only on the emulator, so a caller holding a
    /// shared lock can take it and draw the pilots after releasing the lock
    /// ([`measurement`]).
    pub fn pilot_block<R: rand::Rng + ?Sized>(&self, sysid: u8, t: f64, rng: &mut R) -> Result<EmulatorBlock, FrontEndError> {
        self.block(sysid, t, rng)
    }

    /// Measure beams for vehicle `sysid` at time `t` (the emulator's own noise stream).
    pub fn measure(&mut self, sysid: u8, t: f64, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        let block = self.recipe(sysid, t)?.draw(self.snr_db, &mut self.rng);
        Ok(measurement(&block, t, beams, &mut self.rng))
    }

    /// Steer the data beam; acknowledged with the achieved gain (the
    /// array's normalised gain times the element gain) and SE.
    pub fn steer(&self, sysid: u8, t: f64, beam: &Beam) -> Result<SteerAck, FrontEndError> {
        if let Some(ch) = self.rf_channel(sysid, t)? {
            let (g, se) = ch.evaluate(beam, self.snr_db);
            return Ok(SteerAck { t, gain_achieved: Some(g), se_achieved: Some(se) });
        }
        let (channel, ua_hat, element) = self.channel(sysid, t)?;
        let (u, v) = (channel.u, channel.v);
        let g = self.upa.normalised_gain(beam, u, v) * element;
        let ga = channel.uav_gain(ua_hat);
        let se = spectral_efficiency(self.snr_db, self.upa.nx, self.upa.ny, self.nu, g, ga);
        Ok(SteerAck { t, gain_achieved: Some(g), se_achieved: Some(se) })
    }

    /// Vehicles with truth.
    pub fn vehicles(&self) -> impl Iterator<Item = u8> + '_ {
        self.vehicles.keys().copied()
    }
}

/// A block before its random draws: the ideal LoS channel with the UAV's
/// û_a and the element power gain, or the impaired channel.
enum Recipe {
    Ideal(LosChannel, f64, f64),
    /// The channel and the receiver's noise report factor.
    Impaired(RfChannel, f64),
}

impl Recipe {
    /// The block, its phase μ from `rng`.
    fn draw<R: rand::Rng + ?Sized>(self, snr_db: f64, rng: &mut R) -> EmulatorBlock {
        match self {
            Recipe::Impaired(ch, report) => EmulatorBlock::Impaired(ImpairedBlock::draw(ch, snr_db, report, rng)),
            Recipe::Ideal(channel, ua_hat, element) => EmulatorBlock::Ideal(element_block(channel, ua_hat, element, snr_db, rng)),
        }
    }
}

/// A pilot block (fresh phase from `rng`) whose signal is scaled by the
/// element power gain `element` (amplitude √e).
fn element_block<R: rand::Rng + ?Sized>(channel: LosChannel, ua_hat: f64, element: f64, snr_db: f64, rng: &mut R) -> PilotBlock {
    let mut block = PilotBlock::new(channel, ua_hat, snr_db, rng);
    block.mu *= element.sqrt();
    block
}

/// The measurement of `beams` in `block`, noise from `rng`; the noise
/// variance as the receiver reports it.
pub fn measurement<R: rand::Rng + ?Sized>(block: &EmulatorBlock, t: f64, beams: &[Beam], rng: &mut R) -> Measurement {
    Measurement { t, magnitudes: block.measure(beams, rng), noise_var: Some(block.noise_var_reported()) }
}

fn no_truth(sysid: u8) -> FrontEndError {
    FrontEndError::Refused(format!("no current truth for vehicle {sysid}"))
}
