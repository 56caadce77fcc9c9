//! `uavbeam-sim sweeps`: a synthetic measured-beam-sweep campaign (docs/sweeps.md, SPEC §10) — a drone flown in front of a tilted ULA/UPA, every beam of an oversampled DFT codebook measured per sample through the SPEC §9 world, written as sweeps.csv, codebook.toml (directions withheld) and codebook.truth.toml.
//!
//! # The world
//! - **Array**: `nx × ny` elements at λ/2, mounted with boresight
//!   [`TRUE_YAW_DEG`] / [`TRUE_TILT_DEG`] (frames.rs `ArrayMount`): the x-axis
//!   (the ULA axis) horizontal at compass 70°, the boresight at compass 340°,
//!   30° above the horizon, the reference element [`ARRAY_HEIGHT_M`] above
//!   flat ground. The orientation is what `codebook.toml` withholds.
//! - **Codebook**: beam (ix, iy) steered at u = −1 + (2ix+1)/KX,
//!   v = −1 + (2iy+1)/KY (a ULA: v = 0), index ix·KY + iy.
//! - **Flight** ([`Flight`]): a smooth random flight (Gauss–Markov speed
//!   0–15 m/s, turn rate up to the profile's `max_turn_rate_dps`, climb
//!   rate) held in a box in front of the array — range 24–92 m,
//!   altitude 6–50 m, within ±50° of the boresight's azimuth — so it stays
//!   inside the field of view, 20–100 m from the array.
//! - **Impairments** (the `--impairments` profile, SPEC §9) through core's
//!   [`RfWorld`]: element phase/gain errors and failed elements, the ground
//!   bounce, Rician diffuse multipath, blockage, the site error (the fixes
//!   are relative to the surveyed element, the array truly stands
//!   `site_error_enu_m` off it); the GPS fixes through core's
//!   [`ImpairedGps`] (correlated error, offset, vertical σ) and
//!   [`TelemetryDelay`] (a row carries the newest fix that had arrived by
//!   its time). Not applied: the mount error (with the orientation withheld
//!   there is no configured mount to be off from; the truth file gives the
//!   physical orientation) and the noise-floor error (the file holds
//!   powers, not a noise estimate).
//! - **Powers** ([`Receiver`]): per sample and beam the power of wᴴh, h the
//!   impaired response at the true position scaled by free-space loss
//!   (reference [`REF_RANGE_M`]), w the beam through the beamformer's
//!   amplitude taper ([`TAPER_EXPONENT`]), with a little per-beam fading
//!   ([`SWEEP_FADING_DB`]) and complex Gaussian noise averaged over
//!   [`SNAPSHOTS`] snapshots, in a common arbitrary scale (noise floor at
//!   [`NOISE_FLOOR_DB`]). The constants' docs say how they were set to give
//!   the real campaigns' statistics (SPEC §10).
use anyhow::Context;
use nalgebra::Vector3;
use num_complex::Complex64;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;
use uavbeam_core::array::Upa;
use uavbeam_core::fov::FieldOfView;
use uavbeam_core::frames::{ArrayMount, Attitude};
use uavbeam_core::frontend::geometry::Precoder;
use uavbeam_core::geodesy::{Geodetic, LocalFrame};
use uavbeam_core::impairments::{Impairments, ImpairedGps, RfWorld, TelemetryDelay};
use uavbeam_core::motion::TruthState;
use uavbeam_core::sensors::{GpsFix, GpsParams};
use uavbeam_station::config::Site;

/// The array's true yaw (deg, x-axis from East toward North) and tilt (deg,
/// boresight from zenith toward +y): boresight at compass 340°, 30° up.
pub const TRUE_YAW_DEG: f64 = 20.0;
pub const TRUE_TILT_DEG: f64 = 60.0;
/// Height of the array's reference element above the ground (m): a tripod.
pub const ARRAY_HEIGHT_M: f64 = 1.5;
/// The range at which `--snr-db` holds (m); free-space loss scales the
/// signal power by (REF_RANGE_M / r)² elsewhere.
pub const REF_RANGE_M: f64 = 50.0;
/// The written powers' scale: the per-beam noise power is this (dB).
pub const NOISE_FLOOR_DB: f64 = -90.0;
/// Default `--snr-db`: the strongest beam's SNR against the per-beam noise
/// at [`REF_RANGE_M`]. The median beam of a sample sits on the noise floor,
/// so the peak stands SNR(r) less the element errors' loss above it; 12 dB
/// at 50 m puts the median over the flight (≈ 30–100 m, median ≈ 58 m) at
/// ≈ 8.4 dB with seed 1, the real campaigns' 8–9 dB (SPEC §10). Other seeds
/// draw other element errors: 8.3–10.2 dB over seeds 1–10 (with the taper
/// below, the failed element costs up to 1.4 dB if it is a central one).
pub const DEFAULT_SNR_DB: f64 = 12.0;
/// Noise snapshots averaged into one beam's power: a real receiver reports
/// a power estimated over a pilot of many samples, so the noise floor is
/// steady (peak − median ≈ SNR, not spread by exponential noise) and the
/// noise barely reorders the top beams. With few snapshots (8) the noise
/// alone pushes the best − second median to ≈ 0.5 dB.
pub const SNAPSHOTS: usize = 256;
/// Rms (dB) of each beam's own signal fluctuation within a sweep: the beams
/// of one sample are measured one after another while the channel fades
/// (small-scale fading, the airframe's vibration). Kept small: any
/// independent per-beam fluctuation widens the best − second gap (0.1 dB
/// → +0.01 dB on its median, +3 % best-beam changes).
pub const SWEEP_FADING_DB: f64 = 0.05;
/// Exponent q of the beamformer's cosᵠ amplitude taper (Balanis' cosⁿ
/// aperture distributions; 0 = uniform, 2 = Hann). Why a taper: with a
/// uniform 16-element λ/2 ULA, K = 64 beams over u ∈ (−1, 1) are 1/32
/// apart and the main lobe drops 0.91 dB one beam off its peak, so the
/// noise-free best − second is uniform on [0, 0.91] dB (median 0.45 dB),
/// and independent noise or fading only widens it (|g + e| ≥ g on
/// average). The real campaigns' ≈ 0.15 dB needs a main lobe ≈ 1.6× as
/// wide, what a strongly tapered beamformer has: q = 3 gives ≈ 0.16 dB
/// (q = 2: ≈ 0.19 dB). The taper keeps each beam unit-norm and steered at
/// its u_k; it is part of the hardware the reader does not know.
pub const TAPER_EXPONENT: f64 = 3.0;

/// Position columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PositionForm {
    Enu,
    Geodetic,
}

/// Power columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PowerForm {
    Linear,
    Db,
}

/// What to generate (validated by the command line).
#[derive(Debug, Clone)]
pub struct SweepsOptions {
    pub out: PathBuf,
    pub nx: usize,
    pub ny: usize,
    /// Beams along u and v (a ULA: `[K, 1]`).
    pub beams: [usize; 2],
    pub samples: usize,
    pub rate_hz: f64,
    pub seed: u64,
    pub impairments: Impairments,
    pub position: PositionForm,
    pub power: PowerForm,
    pub time: bool,
    pub snr_db: f64,
    /// The site the geodetic fixes are relative to (`--site` of the reader).
    pub site: Site,
}

/// The one-line summary printed on stdout.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub samples: usize,
    pub beams: usize,
    /// Median over samples of the strongest beam minus the second (dB).
    pub best_minus_second_db: f64,
    /// Median over samples of the strongest beam minus the sample's median beam (dB).
    pub peak_minus_median_db: f64,
    /// Fraction of samples whose strongest beam differs from the previous sample's.
    pub best_beam_changes: f64,
    /// True range from the array (m).
    pub range_min_m: f64,
    pub range_max_m: f64,
    /// Largest true off-boresight angle of the drone (deg).
    pub off_boresight_max_deg: f64,
    /// `--site LAT,LON,ALT` for the reader (geodetic positions only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub site: Option<String>,
    pub out: String,
}

/// Beam directions (u, v), index ix·KY + iy.
pub fn codebook(beams: [usize; 2], ula: bool) -> Vec<(f64, f64)> {
    let axis = |k: usize, n: usize| -1.0 + (2 * k + 1) as f64 / n as f64;
    let mut out = Vec::with_capacity(beams[0] * beams[1]);
    for ix in 0..beams[0] {
        for iy in 0..beams[1] {
            out.push((axis(ix, beams[0]), if ula { 0.0 } else { axis(iy, beams[1]) }));
        }
    }
    out
}

/// The beamformer's amplitude taper along one axis of `n` elements:
/// t_i = sin^q(π(i + ½)/n), q = [`TAPER_EXPONENT`] (the cosᵠ distribution
/// about the axis' centre).
fn taper(n: usize) -> Vec<f64> {
    let q = TAPER_EXPONENT;
    (0..n).map(|i| (PI * (i as f64 + 0.5) / n as f64).sin().powf(q)).collect()
}

/// Conjugated unit-norm weights of every beam (element ix·ny + iy gets the
/// taper and phase −π(ix·u + iy·v)), so that wᴴh = Σ conj(w)·h; and the
/// power |wᴴa|² a beam collects from a unit plane wave along its own direction.
fn conj_weights(nx: usize, ny: usize, dirs: &[(f64, f64)]) -> (Vec<Vec<Complex64>>, f64) {
    let (tx, ty) = (taper(nx), taper(ny));
    let amp: Vec<f64> = (0..nx * ny).map(|e| tx[e / ny] * ty[e % ny]).collect();
    let norm = amp.iter().map(|a| a * a).sum::<f64>().sqrt();
    let w = dirs
        .iter()
        .map(|&(u, v)| {
            (0..nx * ny)
                .map(|e| Complex64::from_polar(amp[e] / norm, PI * ((e / ny) as f64 * u + (e % ny) as f64 * v)))
                .collect()
        })
        .collect();
    (w, (amp.iter().sum::<f64>() / norm).powi(2))
}

/// A standard normal draw (Box–Muller).
fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
}

/// The flight box (see the module docs), about the site: compass azimuths
/// (deg), 3-D range and altitude (m).
struct FlightBox {
    centre_az: f64,
    half_az: f64,
    range: (f64, f64),
    alt: (f64, f64),
    /// The range of the point the flight turns back toward.
    home_range: f64,
}

const BOX: FlightBox = FlightBox { centre_az: -20.0, half_az: 50.0, range: (24.0, 92.0), alt: (6.0, 50.0), home_range: 45.0 };
/// The hard limits the flight never crosses (a step that would is not taken).
const HARD: FlightBox = FlightBox { centre_az: -20.0, half_az: 60.0, range: (20.0, 99.0), alt: (4.0, 60.0), home_range: 45.0 };
/// Turn rate when the profile sets none (deg/s): the flight still turns.
const DEFAULT_TURN_DPS: f64 = 20.0;
/// Integration step of the flight (s).
const FLIGHT_STEP_S: f64 = 0.02;

impl FlightBox {
    fn contains(&self, p: &Vector3<f64>) -> bool {
        let rho = p.norm();
        let az = p.x.atan2(p.y).to_degrees();
        let off = uavbeam_core::frames::wrap_pi((az - self.centre_az).to_radians()).to_degrees();
        (self.range.0..=self.range.1).contains(&rho) && (self.alt.0..=self.alt.1).contains(&p.z) && off.abs() <= self.half_az
    }

    fn centre(&self) -> Vector3<f64> {
        let (r, z) = (self.home_range, 0.5 * (self.alt.0 + self.alt.1));
        let (a, rho) = (self.centre_az.to_radians(), (r * r - z * z).max(0.0).sqrt());
        Vector3::new(rho * a.sin(), rho * a.cos(), z)
    }
}

/// The drone's smooth random flight (module docs): compass heading ψ
/// (rad), Gauss–Markov speed, turn rate and climb rate.
struct Flight {
    pos: Vector3<f64>,
    speed: f64,
    heading: f64,
    turn: f64,
    climb: f64,
    max_turn: f64,
    rng: ChaCha8Rng,
}

impl Flight {
    fn new(seed: u64, max_turn_dps: f64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5EE9_F11E_0000_0001);
        let heading = rng.random::<f64>() * 2.0 * PI;
        Flight { pos: BOX.centre(), speed: 5.0, heading, turn: 0.0, climb: 0.0, max_turn: max_turn_dps.to_radians(), rng }
    }

    fn velocity(&self) -> Vector3<f64> {
        Vector3::new(self.speed * self.heading.sin(), self.speed * self.heading.cos(), self.climb)
    }

    /// One integration step of `dt` s.
    fn step(&mut self, dt: f64) {
        let gm = |x: f64, mean: f64, sigma: f64, tau: f64, e: f64| {
            let r = (-dt / tau).exp();
            r * x + (1.0 - r) * mean + sigma * (1.0 - r * r).sqrt() * e
        };
        let (e1, e2, e3) = (gauss(&mut self.rng), gauss(&mut self.rng), gauss(&mut self.rng));
        self.speed = gm(self.speed, 7.0, 4.0, 6.0, e1).clamp(0.0, 15.0);
        self.turn = gm(self.turn, 0.0, 0.5 * self.max_turn, 3.0, e2).clamp(-self.max_turn, self.max_turn);
        self.climb = gm(self.climb, 0.0, 1.0, 5.0, e3).clamp(-3.0, 3.0);
        // Heading back into the box: turn toward its centre at the full rate.
        let ahead = self.pos + self.velocity() * 2.5;
        if !BOX.contains(&ahead) {
            let c = BOX.centre() - self.pos;
            let want = c.x.atan2(c.y);
            let err = uavbeam_core::frames::wrap_pi(want - self.heading);
            self.turn = err.signum() * self.max_turn.min(err.abs() / dt);
            self.climb = (c.z * 0.2).clamp(-3.0, 3.0);
        }
        self.heading = uavbeam_core::frames::wrap_pi(self.heading + self.turn * dt);
        let next = self.pos + self.velocity() * dt;
        if HARD.contains(&next) {
            self.pos = next;
        } else {
            self.speed *= 0.5;
        }
    }

    /// The true state at time `t` (ENU heading, level attitude).
    fn state(&self, t: f64) -> TruthState {
        let enu_heading = PI / 2.0 - self.heading;
        let mut s = TruthState::level(t, self.pos, self.speed, enu_heading);
        s.vel_enu = self.velocity();
        s.heading_rate = -self.turn;
        s
    }
}

/// The true states at the row times t = i/rate, i = −warm_up … samples−1
/// (the first `warm_up` only feed the delayed fixes).
fn fly(o: &SweepsOptions, warm_up: usize) -> Vec<TruthState> {
    let dt = 1.0 / o.rate_hz;
    let steps = (dt / FLIGHT_STEP_S).ceil().max(1.0) as usize;
    let mut f = Flight::new(o.seed, o.impairments.max_turn_rate_dps.unwrap_or(DEFAULT_TURN_DPS));
    // Settle the random state before the first row.
    for _ in 0..(10.0 / FLIGHT_STEP_S) as usize {
        f.step(FLIGHT_STEP_S);
    }
    let mut out = Vec::with_capacity(o.samples + warm_up);
    for i in 0..o.samples + warm_up {
        let t = (i as f64 - warm_up as f64) * dt;
        out.push(f.state(t));
        for _ in 0..steps {
            f.step(dt / steps as f64);
        }
    }
    out
}

/// The fix each row carries: the GPS fixes (one per row time, through the
/// impaired receiver) and their arrival; row i gets the newest fix that
/// had arrived by its time (the first fix if none had).
fn fixes(o: &SweepsOptions, truth: &[TruthState], warm_up: usize) -> Vec<GpsFix> {
    let exact = GpsParams { sigma_h_m: 0.0, sigma_vert_m: 0.0, ..GpsParams::default() };
    let mut gps = ImpairedGps::new(exact, &o.impairments, 0);
    let mut delay = TelemetryDelay::new(&o.impairments, 0);
    let mut rng = ChaCha8Rng::seed_from_u64(o.seed ^ 0x6F1C_5000_0000_0002);
    let all: Vec<(f64, GpsFix)> = truth.iter().map(|s| (delay.arrival(s.t), gps.measure(s, &mut rng))).collect();
    let mut newest = 0;
    (warm_up..truth.len())
        .map(|i| {
            while newest + 1 < all.len() && all[newest + 1].0 <= truth[i].t {
                newest += 1;
            }
            all[newest].1
        })
        .collect()
}

/// The measuring receiver: the world, the beams and the noise.
struct Receiver {
    world: RfWorld,
    fov: FieldOfView,
    weights: Vec<Vec<Complex64>>,
    sigma2: f64,
    rng: ChaCha8Rng,
}

impl Receiver {
    fn new(o: &SweepsOptions, dirs: &[(f64, f64)]) -> anyhow::Result<Self> {
        let imp = Impairments { mount_error_deg: [0.0; 3], ..o.impairments.clone() };
        let mount = ArrayMount { yaw_deg: TRUE_YAW_DEG, tilt_deg: TRUE_TILT_DEG };
        let world = RfWorld::new(Upa::new(o.nx, o.ny), &imp, mount, ARRAY_HEIGHT_M).map_err(|e| anyhow::anyhow!("--impairments: {e}"))?;
        // The beam on the LoS collects `peak` from a unit LoS: SNR = peak / σ² at REF_RANGE_M.
        let (weights, peak) = conj_weights(o.nx, o.ny, dirs);
        let sigma2 = peak / 10f64.powf(o.snr_db / 10.0);
        let rng = ChaCha8Rng::seed_from_u64(o.seed ^ 0x9E5E_0000_0000_0003);
        Ok(Receiver { world, fov: FieldOfView::default(), weights, sigma2, rng })
    }

    /// The mean of |c + n_j|² over `m` snapshots, n_j ~ CN(0, σ²): exactly
    /// |c + n̄|² + σ²/(2m)·χ²(2(m − 1)), n̄ ~ CN(0, σ²/m) the snapshots' mean;
    /// the χ² (the spread about that mean) drawn from its normal
    /// approximation, 2(m−1) + 2√(m−1)·ε (clamped at 0).
    fn averaged(&mut self, c: Complex64, m: usize) -> f64 {
        let m = m.max(1) as f64;
        let s = (self.sigma2 / (2.0 * m)).sqrt();
        let mean = c + Complex64::new(gauss(&mut self.rng), gauss(&mut self.rng)) * s;
        let chi2 = (2.0 * (m - 1.0) + 2.0 * (m - 1.0).sqrt() * gauss(&mut self.rng)).max(0.0);
        mean.norm_sqr() + self.sigma2 / (2.0 * m) * chi2
    }

    /// The true range (m) and off-boresight angle (deg) of `pos`.
    fn geometry(&self, pos: &Vector3<f64>) -> (f64, f64) {
        let d = self.world.installation.to_array(pos);
        (d.norm(), (d.z / d.norm()).clamp(-1.0, 1.0).acos().to_degrees())
    }

    /// Every beam's measured power (noise σ² = 1 scale) at the true `s`.
    fn sweep(&mut self, s: &TruthState) -> Vec<f64> {
        let (r, _) = self.geometry(&s.pos_enu);
        let h = self
            .world
            .channel(s.t, &s.pos_enu, &Attitude::default(), Precoder::Aligned, 1, &self.fov)
            .map(|c| c.h)
            .unwrap_or_else(|| vec![Complex64::new(0.0, 0.0); self.world.upa.len()]);
        let amp = REF_RANGE_M / r.max(1.0);
        let m = SNAPSHOTS;
        let fade = SWEEP_FADING_DB / 20.0 * 10f64.ln();
        let couplings: Vec<Complex64> = self
            .weights
            .iter()
            .map(|w| w.iter().zip(&h).map(|(w, h)| w * h).sum::<Complex64>() * amp)
            .collect();
        let mut out = Vec::with_capacity(couplings.len());
        for c in couplings {
            let c = c * (fade * gauss(&mut self.rng)).exp();
            out.push(self.averaged(c, m) / self.sigma2);
        }
        out
    }
}

/// The median of `xs` (sorted in place; the mean of the middle two for an even count).
fn median(xs: &mut [f64]) -> f64 {
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        xs[n / 2]
    } else {
        0.5 * (xs[n / 2 - 1] + xs[n / 2])
    }
}

/// Per-sample statistics accumulated over the campaign.
#[derive(Default)]
struct Stats {
    gaps: Vec<f64>,
    peaks: Vec<f64>,
    changes: usize,
    last_best: Option<usize>,
    range: (f64, f64),
    off_max: f64,
}

impl Stats {
    fn add(&mut self, powers_db: &[f64], range: f64, off: f64) {
        let mut sorted = powers_db.to_vec();
        let mid = median(&mut sorted);
        let n = sorted.len();
        let best = (0..n).max_by(|&a, &b| powers_db[a].total_cmp(&powers_db[b])).unwrap_or(0);
        self.gaps.push(if n > 1 { sorted[n - 1] - sorted[n - 2] } else { 0.0 });
        self.peaks.push(sorted[n - 1] - mid);
        if self.last_best.is_some_and(|b| b != best) {
            self.changes += 1;
        }
        self.last_best = Some(best);
        self.range = if self.gaps.len() == 1 { (range, range) } else { (self.range.0.min(range), self.range.1.max(range)) };
        self.off_max = self.off_max.max(off);
    }
}

/// The CSV header.
fn header(o: &SweepsOptions, beams: usize) -> String {
    let mut h = String::new();
    if o.time {
        h.push_str("t_s,");
    }
    h.push_str(match o.position {
        PositionForm::Enu => "east_m,north_m,up_m",
        PositionForm::Geodetic => "lat_deg,lon_deg,alt_m",
    });
    h.push_str(",speed_mps,heading_deg");
    let prefix = if o.power == PowerForm::Db { "pdb_" } else { "p_" };
    for k in 1..=beams {
        let _ = write!(h, ",{prefix}{k}");
    }
    h.push('\n');
    h
}

/// One CSV row: the fix (as `o.position` says), its speed and compass heading, the powers.
fn row(o: &SweepsOptions, frame: &LocalFrame, t: f64, fix: &GpsFix, powers: &[f64], out: &mut String) {
    if o.time {
        let _ = write!(out, "{t:.3},");
    }
    match o.position {
        PositionForm::Enu => {
            let _ = write!(out, "{:.3},{:.3},{:.3}", fix.pos_enu.x, fix.pos_enu.y, fix.pos_enu.z);
        }
        PositionForm::Geodetic => {
            let g = frame.to_geodetic(&fix.pos_enu);
            let _ = write!(out, "{:.9},{:.9},{:.3}", g.lat_deg, g.lon_deg, g.alt_m);
        }
    }
    let v = fix.vel_enu;
    let heading = uavbeam_core::frames::wrap_360(v.x.atan2(v.y).to_degrees());
    let _ = write!(out, ",{:.3},{heading:.2}", v.x.hypot(v.y));
    let scale = 10f64.powf(NOISE_FLOOR_DB / 10.0);
    for p in powers {
        let _ = match o.power {
            PowerForm::Db => write!(out, ",{:.3}", 10.0 * p.log10() + NOISE_FLOOR_DB),
            PowerForm::Linear => write!(out, ",{:.6e}", p * scale),
        };
    }
    out.push('\n');
}

/// The `[array]` table, with the orientation when `mount` is given.
fn array_toml(o: &SweepsOptions, mount: bool) -> String {
    let mut s = format!("[array]\nnx = {}\nny = {}\nspacing_wavelengths = 0.5\n", o.nx, o.ny);
    if mount {
        let _ = write!(s, "yaw_deg = {TRUE_YAW_DEG:?}\ntilt_deg = {TRUE_TILT_DEG:?}\n");
    }
    s
}

/// The `[codebook]` table's head: the beam count (and its grid for a UPA).
fn codebook_head(o: &SweepsOptions, kind: &str) -> String {
    let mut s = format!("\n[codebook]\nbeams = {}\n", o.beams[0] * o.beams[1]);
    if o.ny > 1 {
        let _ = write!(s, "beams_x = {}\nbeams_y = {}\n", o.beams[0], o.beams[1]);
    }
    let _ = writeln!(s, "kind = \"{kind}\"");
    s
}

/// codebook.toml (directions and orientation withheld) and codebook.truth.toml.
fn codebook_files(o: &SweepsOptions, dirs: &[(f64, f64)]) -> (String, String) {
    let what = "# uavbeam-sim sweeps: synthetic campaign";
    let public = format!("{what} (the array's orientation and the beams' directions are withheld)\n{}{}", array_toml(o, false), codebook_head(o, "unknown"));
    let list = |f: &dyn Fn(&(f64, f64)) -> f64| dirs.iter().map(|d| format!("{:?}", f(d))).collect::<Vec<_>>().join(", ");
    let mut truth = format!(
        "{what}: the truth (physical orientation, true beam directions; impairments seed {}, site error {:?} m ENU)\n{}{}u = [{}]\n",
        o.impairments.seed,
        o.impairments.site_error_enu_m,
        array_toml(o, true),
        codebook_head(o, "directions"),
        list(&|d| d.0)
    );
    if o.ny > 1 {
        let _ = writeln!(truth, "v = [{}]", list(&|d| d.1));
    }
    (public, truth)
}

/// Generate the campaign into `o.out` (made if missing) and measure it.
pub fn run(o: &SweepsOptions) -> anyhow::Result<Summary> {
    uavbeam_station::config::flags::writable_dir("--out", &o.out)?;
    let dirs = codebook(o.beams, o.ny == 1);
    let frame = Geodetic::new(o.site.lat_deg, o.site.lon_deg, o.site.alt_m)
        .and_then(LocalFrame::new)
        .map_err(|e| anyhow::anyhow!("site: {e}"))?;
    let lag_s = (o.impairments.telemetry_latency_ms + o.impairments.telemetry_jitter_ms) * 1e-3;
    let warm_up = (lag_s * o.rate_hz).ceil() as usize + 1;
    let truth = fly(o, warm_up);
    let fixes = fixes(o, &truth, warm_up);
    let mut rx = Receiver::new(o, &dirs)?;
    let csv_path = o.out.join("sweeps.csv");
    let cannot = |e: std::io::Error| anyhow::anyhow!("--out: cannot write {}: {e}", csv_path.display());
    let mut csv = std::io::BufWriter::new(std::fs::File::create(&csv_path).map_err(cannot)?);
    csv.write_all(header(o, dirs.len()).as_bytes()).map_err(cannot)?;
    let (mut stats, mut line) = (Stats::default(), String::new());
    for (s, fix) in truth[warm_up..].iter().zip(&fixes) {
        let powers = rx.sweep(s);
        let db: Vec<f64> = powers.iter().map(|p| 10.0 * p.log10()).collect();
        let (range, off) = rx.geometry(&s.pos_enu);
        stats.add(&db, range, off);
        line.clear();
        row(o, &frame, s.t, fix, &powers, &mut line);
        csv.write_all(line.as_bytes()).map_err(cannot)?;
    }
    csv.flush().map_err(cannot)?;
    let (public, truth_toml) = codebook_files(o, &dirs);
    for (name, text) in [("codebook.toml", &public), ("codebook.truth.toml", &truth_toml)] {
        let path = o.out.join(name);
        std::fs::write(&path, text).with_context(|| format!("--out: cannot write {}", path.display()))?;
    }
    let samples = stats.gaps.len();
    Ok(Summary {
        samples,
        beams: dirs.len(),
        best_minus_second_db: median(&mut stats.gaps),
        peak_minus_median_db: median(&mut stats.peaks),
        best_beam_changes: if samples > 1 { stats.changes as f64 / (samples - 1) as f64 } else { 0.0 },
        range_min_m: stats.range.0,
        range_max_m: stats.range.1,
        off_boresight_max_deg: stats.off_max,
        site: (o.position == PositionForm::Geodetic).then(|| format!("{},{},{}", o.site.lat_deg, o.site.lon_deg, o.site.alt_m)),
        out: o.out.display().to_string(),
    })
}

