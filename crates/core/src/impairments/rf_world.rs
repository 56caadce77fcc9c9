//! The RF world ([`RfWorld`]): the physical installation, element errors, ground bounce, diffuse multipath, blockage and the receiver's noise-floor error of one GS array, turning a UAV's true state into an impaired channel — the one model both simulated front ends use.
//!
//! Every draw is seeded from `Impairments::seed` on its own sub-stream: the
//! element errors once ([`super::array_errors`]), the blockage episodes as a
//! pure function of time ([`super::blockage`]), and the diffuse multipath
//! per block as a pure function of (seed, block time) — so the channel at
//! a time does not depend on who asks or how often, and the front end's
//! own stream (block phase μ, pilot noise) is consumed exactly as in the
//! ideal model. The noise-floor error only changes what the receiver
//! reports: σ²·10^(x/10), the pilots draw at the true σ².
use super::array_errors::ElementErrors;
use super::blockage::Blockage;
use super::installation::Installation;
use super::multipath::{ground_image, ground_ray, physical_response, Paths, Ray};
use super::params::{ImpairmentError, Impairments};
use super::rf_channel::{ImpairedBlock, RfChannel};
use crate::array::Upa;
use crate::channel::{db_to_linear, LosChannel};
use crate::fov::FieldOfView;
use crate::frames::{ArrayMount, Attitude};
use crate::frontend::geometry::{LinkGeometry, Precoder};
use nalgebra::Vector3;
use num_complex::Complex64;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const DIFFUSE_STREAM: u64 = 0xD1FF_0000_0000_0005;

/// The RF impairments of one array (module docs).
#[derive(Debug, Clone)]
pub struct RfWorld {
    pub upa: Upa,
    pub installation: Installation,
    pub errors: ElementErrors,
    /// Ground bounce amplitude Γ (linear), `None` for none.
    pub ground_gamma: Option<f64>,
    /// Height of the configured array element above the ground (m).
    pub gs_array_height_m: f64,
    /// Rician K (linear), `None` for pure specular paths.
    pub rician_k: Option<f64>,
    pub blockage: Option<Blockage>,
    /// Reported / true noise variance.
    pub noise_report_factor: f64,
    seed: u64,
}

impl RfWorld {
    /// The RF world `imp` describes for `upa` mounted as `configured`, the
    /// configured element `gs_array_height_m` above flat ground. Checks the
    /// keys (and `failed_elements` against the array).
    pub fn new(upa: Upa, imp: &Impairments, configured: ArrayMount, gs_array_height_m: f64) -> Result<Self, ImpairmentError> {
        imp.check()?;
        imp.check_array(upa.len())?;
        if imp.ground_reflection_db.is_some() && !(gs_array_height_m.is_finite() && gs_array_height_m > 0.0) {
            return Err(ImpairmentError {
                key: "ground_reflection_db",
                value: format!("{:?}", imp.ground_reflection_db),
                why: format!("needs the array above the ground (gs_array_height_m = {gs_array_height_m})"),
            });
        }
        Ok(RfWorld {
            upa,
            installation: Installation::new(configured, imp),
            errors: ElementErrors::from_impairments(upa.len(), imp),
            ground_gamma: imp.ground_reflection_db.map(|db| 10f64.powf(db / 20.0)),
            gs_array_height_m,
            rician_k: imp.rician_k_db.map(db_to_linear),
            blockage: Blockage::from_impairments(imp),
            noise_report_factor: db_to_linear(imp.noise_floor_error_db),
            seed: imp.seed,
        })
    }

    /// The true geometry of a UAV at `pos_enu` (configured-site ENU): (u, v)
    /// in the physical frame ([`Installation::geometry`]).
    pub fn geometry(&self, pos_enu: &Vector3<f64>, attitude: &Attitude, precoder: Precoder) -> Option<LinkGeometry> {
        self.installation.geometry(pos_enu, attitude, precoder)
    }

    /// The impaired channel at time `t` of a UAV at `pos_enu` with
    /// `attitude`, its precoder per `precoder`, seen through the element
    /// pattern `fov`. `None` when the UAV is at the array.
    pub fn channel(&self, t: f64, pos_enu: &Vector3<f64>, attitude: &Attitude, precoder: Precoder, nu: usize, fov: &FieldOfView) -> Option<RfChannel> {
        let g = self.geometry(pos_enu, attitude, precoder)?;
        let los = self.installation.to_array(pos_enu);
        let ground = self.ground_gamma.and_then(|gamma| {
            let image = self.installation.to_array(&ground_image(pos_enu, self.gs_array_height_m));
            ground_ray(&los, &image, gamma, fov)
        });
        Some(self.channel_with(t, g, fov.element_gain(&los), ground, nu))
    }

    /// The impaired channel for a known geometry (physical (u, v)), the LoS
    /// element power gain `element` and the ground ray, if any (a caller
    /// that knows only angles passes 1 and `None`).
    pub fn channel_with(&self, t: f64, g: LinkGeometry, element: f64, ground: Option<Ray>, nu: usize) -> RfChannel {
        let blocked = self.blockage.as_ref().is_some_and(|b| b.is_blocked(t));
        let b = if blocked { self.blockage.as_ref().map_or(1.0, |b| b.amplitude) } else { 1.0 };
        let k = self.rician_k.map_or(1.0, |k| k / (k + 1.0));
        let diffuse_power = self.rician_k.map_or(0.0, |k| 1.0 / (k + 1.0));
        let los = Ray { u: g.u, v: g.v, amplitude: Complex64::new(b * (k * element).sqrt(), 0.0) };
        let paths = Paths { los, ground, diffuse_power };
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ DIFFUSE_STREAM);
        rng.set_stream(t.to_bits());
        let mut h = Vec::with_capacity(self.upa.len());
        physical_response(&self.upa, &self.errors.gains, &paths, &mut rng, &mut h);
        let uav = LosChannel { upa: self.upa, nu, u: g.u, v: g.v, u_a: g.u_a }.uav_coupling(g.u_a_hat);
        RfChannel::new(self.upa, nu, g, h, uav, blocked)
    }

    /// A pilot block on `channel` at `snr_db`: a fresh block phase μ from
    /// `rng` (the one draw the ideal `PilotBlock::new` makes), the true σ²
    /// and the reported one.
    pub fn block<R: Rng + ?Sized>(&self, channel: RfChannel, snr_db: f64, rng: &mut R) -> ImpairedBlock {
        ImpairedBlock::draw(channel, snr_db, self.noise_report_factor, rng)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::array::Beam;
    use std::f64::consts::PI;

    const SNR_DB: f64 = 10.0;

    fn world(upa: Upa, imp: Impairments, mount: ArrayMount) -> RfWorld {
        RfWorld::new(upa, &imp, mount, 25.0).expect("valid")
    }

    fn geometry(u: f64, v: f64) -> LinkGeometry {
        LinkGeometry { u, v, u_a: 0.3, u_a_hat: 0.3 }
    }

    /// The mean over seeded arrays of |wᴴh|²/N for the beam steered at the
    /// true direction (h = g ⊙ a_g, so |wᴴh|²/N = |Σg|²/N²) against the
    /// closed form (M·E|g|² + M(M−1)·|E g|²)/N² over the M live elements
    /// (array_errors docs), within 5 standard errors; per draw the achieved
    /// gain G lies in [|Σg|²/(N·Σ|g|²), 1] (the lower end: what the best
    /// possible weights, g's matched filter, would make of it), and dead
    /// elements are zeros of h.
    #[test]
    fn element_errors_cost_the_closed_form_gain() {
        let upa = Upa::new(8, 8);
        let n = upa.len() as f64;
        let (sp, sa, failed) = (15.0f64, 1.0f64, 2usize);
        let (u, v) = (0.12, -0.27);
        let draws = 2000;
        let mut raw = Vec::with_capacity(draws);
        for seed in 0..draws as u64 {
            let imp = Impairments { element_phase_rms_deg: sp, element_gain_rms_db: sa, failed_elements: failed, seed, ..Default::default() };
            let w = world(upa, imp, ArrayMount::default());
            let ch = w.channel_with(0.0, geometry(u, v), 1.0, None, 8);
            assert_eq!(ch.h.iter().filter(|x| x.norm() == 0.0).count(), failed);
            let c = ch.coupling(&Beam::exact(u, v));
            let sum: Complex64 = w.errors.gains.iter().sum();
            let energy: f64 = w.errors.gains.iter().map(|g| g.norm_sqr()).sum();
            assert!((c.norm_sqr() - sum.norm_sqr() / n).abs() < 1e-9 * n);
            let (g, _) = ch.evaluate(&Beam::exact(u, v), SNR_DB);
            assert!(g <= 1.0 && g >= sum.norm_sqr() / (n * energy) - 1e-12, "seed {seed}: G {g}");
            raw.push(c.norm_sqr() / n);
        }
        let mean = raw.iter().sum::<f64>() / draws as f64;
        let sd = (raw.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (draws - 1) as f64).sqrt();
        let c = 10f64.ln() / 20.0;
        let (e2, m1sq) = ((2.0 * c * c * sa * sa).exp(), (c * c * sa * sa - sp.to_radians().powi(2)).exp());
        let m = n - failed as f64;
        let want = (m * e2 + m * (m - 1.0) * m1sq) / (n * n);
        assert!((mean - want).abs() < 5.0 * sd / (draws as f64).sqrt(), "{mean} vs {want} (sd {sd})");
    }

    /// Through the world: a low UAV before an array facing east 10° above
    /// the horizon sees the ground bounce from its mirrored point (computed
    /// here from the mount directly), |h_n| = |1 + Γe^{−j(φ + π(ix Δu + iy Δv))}|;
    /// a zenith array's channel is bit-for-bit the one without a reflection.
    #[test]
    fn ground_bounce_through_the_world() {
        let upa = Upa::new(8, 4);
        let p = Vector3::new(400.0, 30.0, 35.0);
        let imp = Impairments { ground_reflection_db: Some(-6.0), ..Default::default() };
        let mount = ArrayMount::from_boresight(90.0, 10.0);
        let w = world(upa, imp.clone(), mount);
        let ch = w.channel(0.0, &p, &Attitude::default(), Precoder::Aligned, 8, &FieldOfView::default()).expect("channel");
        let r = mount.rot_enu_to_array();
        let (los, img) = ((r * p).normalize(), (r * Vector3::new(400.0, 30.0, -2.0 * 25.0 - 35.0)).normalize());
        assert!((ch.geometry.u - los.x).abs() < 1e-12 && (ch.geometry.v - los.y).abs() < 1e-12);
        let gamma = 10f64.powf(-6.0 / 20.0);
        let extra: f64 = Vector3::new(400.0, 30.0, -85.0).norm() - p.norm();
        let phi: f64 = 2.0 * PI * extra / super::super::multipath::wavelength_m();
        for ix in 0..upa.nx {
            for iy in 0..upa.ny {
                let ph = -phi - PI * (ix as f64 * (img.x - los.x) + iy as f64 * (img.y - los.y));
                let want = (1.0 + gamma * ph.cos()).hypot(gamma * ph.sin());
                assert!((ch.h[ix * upa.ny + iy].norm() - want).abs() < 1e-9, "{ix},{iy}");
            }
        }
        let zenith = world(upa, imp, ArrayMount::default());
        let plain = world(upa, Impairments { noise_floor_error_db: 1.0, ..Default::default() }, ArrayMount::default());
        let fov = FieldOfView::default();
        let a = zenith.channel(0.0, &p, &Attitude::default(), Precoder::Aligned, 8, &fov).expect("channel");
        let b = plain.channel(0.0, &p, &Attitude::default(), Precoder::Aligned, 8, &fov).expect("channel");
        assert_eq!(a.h, b.h);
    }

    /// A blocked block's LoS is 10^(−depth/20) of the unblocked one, the
    /// diffuse part is not blocked (the same world without blockage draws
    /// the same diffuse at the same time), the LoS beam keeps G ≈ 1 and
    /// its SE falls by the depth.
    #[test]
    fn blockage_attenuates_only_the_los() {
        let upa = Upa::new(8, 8);
        let base = Impairments { rician_k_db: Some(10.0), seed: 3, ..Default::default() };
        let blocked = Impairments { blockage_per_min: 20.0, blockage_ms: 500.0, blockage_db: 20.0, ..base.clone() };
        let (wb, wo) = (world(upa, blocked.clone(), ArrayMount::default()), world(upa, base, ArrayMount::default()));
        let b = wb.blockage.as_ref().expect("on");
        let t = (0..100_000).map(|i| i as f64 * 0.01).find(|&t| b.is_blocked(t)).expect("an episode");
        let (u, v) = (0.05, 0.3);
        let (hb, ho) = (wb.channel_with(t, geometry(u, v), 1.0, None, 8), wo.channel_with(t, geometry(u, v), 1.0, None, 8));
        assert!(hb.blocked && !ho.blocked);
        let k = 10.0 / 11.0f64;
        let los = upa.response(u, v);
        for ((x, y), a) in hb.h.iter().zip(&ho.h).zip(&los) {
            assert!((x - y - a * ((0.1 - 1.0) * k.sqrt())).norm() < 1e-12);
        }
        // Pure LoS: G stays 1 at the true beam, SE loses the 20 dB.
        let wb = world(upa, Impairments { rician_k_db: None, ..blocked }, ArrayMount::default());
        let beam = Beam::exact(u, v);
        let ch = wb.channel_with(t, geometry(u, v), 1.0, None, 8);
        let (gb, seb) = ch.evaluate(&beam, SNR_DB);
        let (go, seo) = wb.channel_with(t + 600.0, geometry(u, v), 1.0, None, 8).evaluate(&beam, SNR_DB);
        assert!(ch.blocked && (gb - 1.0).abs() < 1e-9 && (go - 1.0).abs() < 1e-9, "{gb} {go}");
        let snr = db_to_linear(SNR_DB) * 64.0 * 8.0;
        assert!((seb - (1.0 + snr * 0.01).log2()).abs() < 1e-9, "{seb}");
        if !wb.blockage.as_ref().is_some_and(|b| b.is_blocked(t + 600.0)) {
            assert!((seo - (1.0 + snr).log2()).abs() < 1e-9, "{seo}");
        }
    }

    /// The receiver reports σ²·10^(x/10); the pilots draw at the true σ².
    #[test]
    fn noise_floor_error_changes_only_the_report() {
        let upa = Upa::new(4, 4);
        let w = world(upa, Impairments { noise_floor_error_db: -2.5, ..Default::default() }, ArrayMount::default());
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let b = w.block(w.channel_with(0.0, geometry(0.1, 0.1), 1.0, None, 8), SNR_DB, &mut rng);
        assert!((b.noise_var_reported / b.noise_var - 10f64.powf(-0.25)).abs() < 1e-15);
        assert!((b.noise_var - 0.1).abs() < 1e-15);
        // Far off the beam pattern's peak nothing but noise is left: E|r|² = σ².
        b.channel.h.iter().for_each(|x| assert!((x.norm() - 1.0).abs() < 1e-12));
        let dark = ImpairedBlock { channel: RfChannel::new(upa, 8, geometry(0.1, 0.1), vec![Complex64::new(0.0, 0.0); 16], Complex64::new(1.0, 0.0), false), ..b };
        let pilots = dark.measure(&vec![Beam::exact(0.0, 0.0); 20_000], &mut rng);
        let p = pilots.iter().map(|y| y * y).sum::<f64>() / pilots.len() as f64;
        assert!((p - 0.1).abs() < 5.0 * 0.1 / (pilots.len() as f64).sqrt(), "{p}");
    }
}
