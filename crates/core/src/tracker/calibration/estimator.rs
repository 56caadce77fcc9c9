//! The calibration filter: an extended Kalman filter over x = [b_E, b_N, b_U, L, ω_yaw, ω_tilt, ω_roll] — the fix offset (ENU, m, a long Gauss–Markov), the telemetry latency (s) and the mount error (rad) — measured by pilot fits against the fix of the same instant; and the re-seeding of the offset when consistent pilots disagree with the GPS beyond its gate.
//!
//! Measurement: h(x) = (u, v) of R(ω)ᵀ·R_cfgᵀ·(p_fix(t) − b + v·L), the
//! direction the physical array would see if the fix, corrected, were the
//! truth ([`super::state::mount_rotation`]). Noise: the fit's covariance
//! plus the GPS σ (the online one) through ∂h/∂b. Jacobians by central
//! differences (seven directions; a fit is a rare event, not the hot path).
use super::model_check::ModelCheck;
use super::params::CalibrationParams;
use super::state::{CalibrationReport, Correction, FitObservation};
use crate::frames::mount_rotation;
use crate::frames::ArrayFrame;
use nalgebra::{Matrix2, SMatrix, SVector, Vector2, Vector3};

const N: usize = 7;
type V = SVector<f64, N>;
type M = SMatrix<f64, N, N>;
type H = SMatrix<f64, 2, N>;
const LAT: usize = 3;
const MOUNT: usize = 4;

/// The calibration of one vehicle against one array.
#[derive(Debug, Clone)]
pub struct Calibration {
    params: CalibrationParams,
    x: V,
    p: M,
    t: Option<f64>,
    check: ModelCheck,
    fits: u64,
    gated: u64,
    reacquired: u64,
    /// Implied offsets of the consecutive fits beyond the gate.
    pending: Vec<Vector3<f64>>,
    /// The fits' residual noise over the reported one, and its dof.
    resid: Option<(f64, f64)>,
    declared_sigma: f64,
    /// Consecutive fits with the model check in mismatch, and whether that
    /// lasted long enough to say the declared model is wrong (it stays
    /// said: a model once shown wrong is not right again because the
    /// calibration has absorbed the difference).
    mismatch_run: u32,
    latched: bool,
}

/// The largest corrections ever applied: beyond them the estimate is a
/// diverged filter, not a site (GPS offset m, latency s, mount rad).
const MAX_OFFSET_M: f64 = 100.0;
const MAX_LATENCY_S: f64 = 2.0;
const MAX_MOUNT_RAD: f64 = 0.2;

/// Take an axis the fit did not measure (+∞ variance: a one-element axis of
/// the array, whose pattern is flat) out of the update: its row of H, its
/// innovation and its noise become zero with a unit variance, so the gain
/// on it is zero and the update is the scalar one of the measured axis —
/// no information, rather than the fake measurement its value (the
/// prediction) would be. Returns the measured axes (the NIS's dof) and the
/// unit variance to add to the innovation covariance on the others (it
/// keeps S invertible and, with H's row zero, moves nothing).
fn unmeasured(hm: &mut H, nu: &mut Vector2<f64>, fit: &mut Matrix2<f64>) -> (f64, Matrix2<f64>) {
    let (mut dof, mut pad) = (2.0, Matrix2::zeros());
    for a in 0..2 {
        if !fit[(a, a)].is_finite() {
            hm.row_mut(a).fill(0.0);
            nu[a] = 0.0;
            fit[(a, 1 - a)] = 0.0;
            fit[(1 - a, a)] = 0.0;
            fit[(a, a)] = 0.0;
            pad[(a, a)] = 1.0;
            dof -= 1.0;
        }
    }
    (dof, pad)
}

impl Calibration {
    pub fn new(params: &CalibrationParams) -> Self {
        let mut p = M::zeros();
        for i in 0..3 {
            p[(i, i)] = params.offset_sigma_m[i].powi(2);
        }
        p[(LAT, LAT)] = params.latency_sigma_s.powi(2);
        for i in MOUNT..N {
            p[(i, i)] = params.mount_sigma_deg.to_radians().powi(2);
        }
        Calibration {
            params: params.clone(),
            x: V::zeros(),
            p,
            t: None,
            check: ModelCheck::new(params.window),
            fits: 0,
            gated: 0,
            reacquired: 0,
            pending: Vec::new(),
            resid: None,
            declared_sigma: f64::NAN,
            mismatch_run: 0,
            latched: false,
        }
    }

    /// The offset's Gauss–Markov drift to time `t`.
    fn propagate(&mut self, t: f64) {
        let dt = self.t.map_or(0.0, |t0| (t - t0).max(0.0));
        self.t = Some(t);
        if dt <= 0.0 || self.params.offset_tau_s <= 0.0 {
            return;
        }
        let phi = (-dt / self.params.offset_tau_s).exp();
        for i in 0..3 {
            self.x[i] *= phi;
            for j in 0..N {
                self.p[(i, j)] *= phi;
                self.p[(j, i)] *= phi;
            }
            self.p[(i, i)] += self.params.offset_sigma_m[i].powi(2) * (1.0 - phi * phi);
        }
    }

    /// h(x): the direction of the corrected fix in the physical array.
    fn h(x: &V, obs: &FitObservation, frame: &ArrayFrame) -> Option<Vector2<f64>> {
        let p = obs.pos - Vector3::new(x[0], x[1], x[2]) + obs.vel * x[LAT];
        let d = mount_rotation([x[MOUNT], x[MOUNT + 1], x[MOUNT + 2]]).transpose() * frame.enu_to_array(&p);
        let n = d.norm();
        (n > 0.0 && n.is_finite()).then(|| Vector2::new(d.x / n, d.y / n))
    }

    fn jacobian(x: &V, obs: &FitObservation, frame: &ArrayFrame) -> Option<(Vector2<f64>, H)> {
        let z = Self::h(x, obs, frame)?;
        let steps = [0.01, 0.01, 0.01, 1e-4, 1e-6, 1e-6, 1e-6];
        let mut hm = H::zeros();
        for (i, s) in steps.iter().enumerate() {
            let (mut a, mut b) = (*x, *x);
            a[i] += s;
            b[i] -= s;
            let d = (Self::h(&a, obs, frame)? - Self::h(&b, obs, frame)?) / (2.0 * s);
            hm.set_column(i, &d);
        }
        Some((z, hm))
    }

    /// The GPS part of the measurement noise: σ per ENU axis through ∂h/∂b.
    fn gps_noise(hm: &H, sigma: [f64; 3]) -> Matrix2<f64> {
        let mut r = Matrix2::zeros();
        for (i, s) in sigma.iter().enumerate() {
            let c = hm.column(i);
            r += c * c.transpose() * (s * s);
        }
        r
    }

    /// One pilot fit. `resid`: the scheme's residual noise ratio.
    pub fn update(&mut self, obs: &FitObservation, frame: &ArrayFrame, resid: Option<(f64, f64)>) {
        if obs.fix_age_s > self.params.max_fix_age_s {
            // Time still passes (and the probe interval restarts).
            self.propagate(obs.t);
            return;
        }
        if resid.is_some() {
            self.resid = resid;
        }
        self.declared_sigma = obs.gps_sigma[0];
        self.propagate(obs.t);
        let Some((z, mut hm)) = Self::jacobian(&self.x, obs, frame) else { return };
        let mut fit = Matrix2::new(obs.cov_uv[0][0], obs.cov_uv[0][1], obs.cov_uv[1][0], obs.cov_uv[1][1]);
        let mut nu = Vector2::new(obs.uv[0], obs.uv[1]) - z;
        let (dof, pad) = unmeasured(&mut hm, &mut nu, &mut fit);
        let hph = hm * self.p * hm.transpose();
        let nis_of = |r: Matrix2<f64>| (hph + r).try_inverse().map(|si| (nu.transpose() * si * nu)[(0, 0)]);
        let Some(nis_here) = nis_of(fit + Self::gps_noise(&hm, obs.gps_sigma) + pad) else { return };
        // The model check judges the prediction the beam rests on: the
        // scheme's, when it says how sure it was; else this filter's.
        self.check.push(obs.scheme_nis.unwrap_or(nis_here), dof, self.params.inflate_nis);
        self.mismatch_run = if self.check.mismatch(self.params.mismatch_nis) { self.mismatch_run + 1 } else { 0 };
        self.latched |= self.mismatch_run >= 3;
        let r = fit + Self::gps_noise(&hm, obs.gps_sigma) + pad;
        let s = hph + r;
        let Some(si) = s.try_inverse() else { return };
        let nis = (nu.transpose() * si * nu)[(0, 0)];
        if nis > self.params.gate_sigma.powi(2) {
            self.gated += 1;
            self.consider_reseed(obs, frame, &fit);
            return;
        }
        self.pending.clear();
        let k = self.p * hm.transpose() * si;
        self.x += k * nu;
        let ikh = M::identity() - k * hm;
        self.p = ikh * self.p * ikh.transpose() + k * r * k.transpose();
        self.fits += 1;
    }

    /// A fit beyond the gate: where it puts the UAV, as an offset of the
    /// fix (perpendicular to the line of sight). After enough consecutive
    /// ones that agree among themselves, the pilots win over the GPS.
    fn consider_reseed(&mut self, obs: &FitObservation, frame: &ArrayFrame, fit: &Matrix2<f64>) {
        let lat = self.x[LAT];
        let corrected = obs.pos - Vector3::new(self.x[0], self.x[1], self.x[2]) + obs.vel * lat;
        let range = corrected.norm();
        let phys = frame.rotated(&mount_rotation([self.x[MOUNT], self.x[MOUNT + 1], self.x[MOUNT + 2]]));
        let Some(dir) = phys.enu_dir_from_uv(obs.uv[0], obs.uv[1]) else { return };
        let implied = obs.pos + obs.vel * lat - dir * range;
        // How far two honest implied offsets may differ: the GPS noise and
        // the fit's, both at this range.
        let spread = obs.gps_sigma[0].hypot(fit.trace().max(0.0).sqrt() * range).max(0.5);
        if let Some(first) = self.pending.first() {
            if (implied - first).norm() > 4.0 * spread {
                self.pending.clear();
            }
        }
        self.pending.push(implied);
        if self.pending.len() >= self.params.reacquire_fits.max(1) {
            let mean = self.pending.iter().sum::<Vector3<f64>>() / self.pending.len() as f64;
            for i in 0..3 {
                self.x[i] = mean[i];
                for j in 0..N {
                    self.p[(i, j)] = 0.0;
                    self.p[(j, i)] = 0.0;
                }
                self.p[(i, i)] = spread * spread;
            }
            self.pending.clear();
            self.reacquired += 1;
        }
    }

    /// Whether a fit is due at `t` for the model check: every `probe_s`
    /// until enough fits found the model consistent, then every
    /// `verified_probe_s` (while it is wrong, every `probe_s`).
    pub fn wants_fit(&self, t: f64) -> bool {
        let p = &self.params;
        let verified = self.check.count() >= p.verify_fits && !self.model_mismatch();
        let interval = if verified { p.verified_probe_s } else { p.probe_s };
        self.t.is_none_or(|t0| t - t0 >= interval)
    }

    /// How much of a group of estimates to apply: none within its noise of
    /// zero, all of it once clearly significant.
    fn weight(&self, idx: std::ops::Range<usize>) -> f64 {
        if self.fits < self.params.min_fits && self.reacquired == 0 {
            return 0.0;
        }
        let n = idx.len();
        let x = SVector::<f64, 3>::from_fn(|i, _| if i < n { self.x[idx.start + i] } else { 0.0 });
        let mut p = SMatrix::<f64, 3, 3>::identity();
        for i in 0..n {
            for j in 0..n {
                p[(i, j)] = self.p[(idx.start + i, idx.start + j)];
            }
        }
        let Some(pi) = p.try_inverse() else { return 0.0 };
        let m = (x.transpose() * pi * x)[(0, 0)].max(0.0).sqrt();
        let (a, b) = (self.params.apply_from, self.params.apply_full.max(self.params.apply_from + 1e-9));
        ((m - a) / (b - a)).clamp(0.0, 1.0)
    }

    /// The correction the flight data gets now.
    pub fn correction(&self) -> Correction {
        let (wb, wl, wm) = (self.weight(0..3), self.weight(LAT..LAT + 1), self.weight(MOUNT..N));
        let c = Correction {
            offset_enu: Vector3::new(self.x[0], self.x[1], self.x[2]) * wb,
            latency_s: self.x[LAT] * wl,
            mount_rad: [self.x[MOUNT] * wm, self.x[MOUNT + 1] * wm, self.x[MOUNT + 2] * wm],
        };
        // An estimate a real site cannot have (a diverged filter on a
        // degenerate geometry, e.g. a vehicle on the ground beside the
        // array) is never applied: the flight data stays as received.
        let sane = c.offset_enu.iter().all(|x| x.is_finite())
            && c.offset_enu.norm() <= MAX_OFFSET_M
            && c.latency_s.is_finite()
            && c.latency_s.abs() <= MAX_LATENCY_S
            && c.mount_rad.iter().all(|x| x.is_finite() && x.abs() <= MAX_MOUNT_RAD);
        if sane {
            c
        } else {
            Correction::default()
        }
    }

    /// The GPS σ per horizontal axis to use, from the declared one.
    pub fn gps_sigma(&self, declared: f64) -> f64 {
        self.check.gps_sigma(declared)
    }

    /// The factor on the declared flight-data noise (position, velocity,
    /// wander) the model check found the pilots to need (≥ 1).
    pub fn flight_scale(&self) -> f64 {
        self.check.scale()
    }

    pub fn model_mismatch(&self) -> bool {
        let b = Vector3::new(self.x[0], self.x[1], self.x[2]);
        let big_offset = self.weight(0..3) >= 1.0 && b.xy().norm() > self.declared_sigma;
        self.latched || self.check.mismatch(self.params.mismatch_nis) || self.reacquired > 0 || big_offset
    }

    pub fn report(&self, declared_sigma: f64) -> CalibrationReport {
        let sd = |i: usize| self.p[(i, i)].max(0.0).sqrt();
        let noise = self.resid.filter(|(r, dof)| *r > 0.0 && *dof > 0.0);
        CalibrationReport {
            offset_enu_m: [self.x[0], self.x[1], self.x[2]],
            offset_sigma_m: [sd(0), sd(1), sd(2)],
            latency_ms: self.x[LAT] * 1e3,
            latency_sigma_ms: sd(LAT) * 1e3,
            mount_deg: [0, 1, 2].map(|i| self.x[MOUNT + i].to_degrees()),
            mount_sigma_deg: [0, 1, 2].map(|i| sd(MOUNT + i).to_degrees()),
            noise_floor_db: noise.map(|(r, _)| -10.0 * r.log10()),
            noise_floor_sigma_db: noise.map(|(_, dof)| 10.0 / std::f64::consts::LN_10 * (2.0 / dof).sqrt()),
            gps_sigma_m: self.gps_sigma(declared_sigma),
            nis: self.check.mean(),
            model_mismatch: self.model_mismatch(),
            fits: self.fits,
            gated: self.gated,
            reacquired: self.reacquired,
            applied: !self.correction().is_identity(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, StandardNormal};

    /// Where a UAV flying a diamond of straight legs through (±350, 0) and
    /// (0, ±350) m, 175 m up at 28 m/s, is at `t` — or, with `one_place`,
    /// always the same point — and its velocity.
    fn diamond(t: f64, one_place: bool) -> (Vector3<f64>, Vector3<f64>) {
        let w = [[350.0, 0.0], [0.0, 350.0], [-350.0, 0.0], [0.0, -350.0]];
        let leg = 350.0 * std::f64::consts::SQRT_2;
        let s = if one_place { 100.0 } else { (28.0 * t) % (4.0 * leg) };
        let i = (s / leg) as usize % 4;
        let (a, b) = (w[i], w[(i + 1) % 4]);
        let f = (s - i as f64 * leg) / leg;
        let dir = Vector3::new(b[0] - a[0], b[1] - a[1], 0.0) / leg;
        (Vector3::new(a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), 175.0), dir * 28.0)
    }

    /// Observations of that UAV through a fix with offset `b`, latency `lat`
    /// and GPS noise σ 0.5 m, and pilots of σ 1e-3 through an array mounted
    /// off by `mount` (rad).
    fn observe(b: Vector3<f64>, lat: f64, mount: [f64; 3], n: usize, one_place: bool, seed: u64) -> Calibration {
        observe_aged(b, lat, mount, n, one_place, seed, 0.0)
    }

    /// The same, each fix `age` s old at its fit.
    fn observe_aged(b: Vector3<f64>, lat: f64, mount: [f64; 3], n: usize, one_place: bool, seed: u64, age: f64) -> Calibration {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut g = || -> f64 { StandardNormal.sample(&mut rng) };
        let configured = ArrayFrame::default();
        let physical = configured.rotated(&mount_rotation(mount));
        let mut cal = Calibration::new(&CalibrationParams::default());
        for i in 0..n {
            let t = i as f64 * 0.1;
            let (p, v) = diamond(t, one_place);
            let d = physical.enu_to_array(&p).normalize();
            let fix = p + b - v * lat + Vector3::new(g(), g(), 0.0) * 0.5;
            let obs = FitObservation { t, pos: fix, vel: v, fix_age_s: age, uv: [d.x + 1e-3 * g(), d.y + 1e-3 * g()], cov_uv: [[1e-6, 0.0], [0.0, 1e-6]], gps_sigma: [0.5, 0.5, 0.75], scheme_nis: None };
            cal.update(&obs, &configured, None);
        }
        cal
    }

    /// Over straight legs in four directions every error separates (on a
    /// circle flown at constant speed a yaw error is a latency plus an
    /// offset: both a rotation): the horizontal offset, the
    /// latency and the mount error come out within 3σ of the truth, with
    /// σ well below what the issue asks (0.5 m, 20 ms, 0.2°); the
    /// correction is applied and the model is consistent (NIS ≈ 1).
    #[test]
    fn a_circle_separates_offset_latency_and_mount() {
        let (b, lat, mount) = (Vector3::new(2.0, -3.0, 1.0), 0.15, [2f64.to_radians(), 1f64.to_radians(), 0.5f64.to_radians()]);
        let cal = observe(b, lat, mount, 1200, false, 3);
        let r = cal.report(0.5);
        eprintln!("{r:?}");
        for i in 0..2 {
            assert!((r.offset_enu_m[i] - b[i]).abs() < 3.0 * r.offset_sigma_m[i] && r.offset_sigma_m[i] < 0.5, "offset {i}: {r:?}");
        }
        assert!((r.latency_ms - 150.0).abs() < 3.0 * r.latency_sigma_ms && r.latency_sigma_ms < 10.0, "{r:?}");
        for i in 0..3 {
            let want = mount[i].to_degrees();
            assert!((r.mount_deg[i] - want).abs() < 3.0 * r.mount_sigma_deg[i].max(0.01) && r.mount_sigma_deg[i] < 0.1, "mount {i}: {r:?}");
        }
        assert!(r.applied && (r.nis - 1.0).abs() < 0.5, "{r:?}");
    }

    /// From one place an offset and a mount error are the same thing (both
    /// a direction shift): the filter keeps the mount's σ near its prior
    /// instead of inventing an estimate, while the direction it predicts
    /// still matches the pilots.
    #[test]
    fn one_geometry_confounds_offset_and_mount() {
        let cal = observe(Vector3::new(2.0, -3.0, 0.0), 0.0, [0.0, 1f64.to_radians(), 0.0], 1200, true, 4);
        let r = cal.report(0.5);
        eprintln!("{r:?}");
        let worst = r.mount_sigma_deg.iter().cloned().fold(0.0, f64::max);
        assert!(worst > 1.0, "one geometry cannot pin the mount: {r:?}");
        assert!((r.nis - 1.0).abs() < 0.5, "{r:?}");
    }

    /// Fits against fixes older than `max_fix_age_s` (a telemetry gap) are
    /// not evidence of a systematic error: the same flight, every fix 1 s
    /// old, leaves the filter at its prior with nothing applied.
    #[test]
    fn stale_fixes_are_not_compared() {
        let mount = [2f64.to_radians(), 1f64.to_radians(), 0.0];
        let cal = observe_aged(Vector3::new(2.0, -3.0, 1.0), 0.15, mount, 1200, false, 3, 1.0);
        let r = cal.report(0.5);
        assert_eq!((r.fits, r.gated, r.applied), (0, 0, false), "{r:?}");
        assert_eq!(cal.correction(), Correction::default());
        let fresh = observe_aged(Vector3::new(2.0, -3.0, 1.0), 0.15, mount, 1200, false, 3, 0.4);
        assert!(fresh.report(0.5).fits > 1000, "a fix within the age limit is used");
    }

    /// A fit from a one-row array (a ULA: v not measured, +∞ variance, its
    /// value any — here far off) gives v no information: the update equals
    /// the one with v's variance at 1e30, the filter stays finite, and the
    /// model check counts one degree of freedom.
    #[test]
    fn an_unmeasured_axis_gives_no_information() {
        let configured = ArrayFrame::default();
        let (mut flat, mut huge) = (Calibration::new(&CalibrationParams::default()), Calibration::new(&CalibrationParams::default()));
        for i in 0..200 {
            let t = i as f64 * 0.1;
            let (p, v) = diamond(t, false);
            let d = configured.enu_to_array(&(p - Vector3::new(2.0, -3.0, 0.0))).normalize();
            let obs = |var: f64| FitObservation { t, pos: p, vel: v, fix_age_s: 0.0, uv: [d.x, 0.9], cov_uv: [[1e-6, 0.0], [0.0, var]], gps_sigma: [0.5, 0.5, 0.75], scheme_nis: None };
            flat.update(&obs(f64::INFINITY), &configured, None);
            let mut o = obs(1e30);
            o.uv[1] = d.y;
            huge.update(&o, &configured, None);
        }
        assert!(flat.x.iter().chain(flat.p.iter()).all(|x| x.is_finite()), "{:?}", flat.x);
        assert!((flat.x - huge.x).norm() < 1e-6, "{:?} vs {:?}", flat.x, huge.x);
        assert!(flat.fits > 150, "the u measurements are used: {} fits", flat.fits);
        let r = flat.report(0.5);
        assert!(r.nis.is_finite(), "{r:?}");
    }
}
