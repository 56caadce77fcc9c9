//! `gps-track`, the default on a codebook: the fix's direction through the calibrated geometry plus a pointing bias learned from its own reads (a Kalman filter whose measurement noise is estimated from its innovations), a window of beams around that prediction sized by its uncertainty, a climb when the strongest read sits on the window's edge, and a full sweep when the level says the UAV is lost.
//!
//! Why a bias and not only the fix: a GPS without RTK errs by metres with
//! correlation times of minutes, and the calibrated geometry is itself off
//! by a fraction of a beam — at 30–100 m both are a beam step or more of an
//! oversampled codebook, and both are slow, so the reads of the last samples
//! predict the next sample's error.
use super::neighbours::Neighbours;
use super::{full_sweep, strongest, Step, SweepScheme};
use crate::calibrate::{peak, Calibration, Geometry};
use crate::codebook::Codebook;
use nalgebra::Vector3;
use uavbeam_core::frames::{ArrayFrame, ArrayMount};
use uavbeam_core::tracker::calibration::{Calibration as MountFilter, CalibrationParams, CalibrationReport, FitObservation};
use crate::frontend::DatasetFrontEnd;
use uavbeam_core::frontend::FrontEndError;

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackParams {
    /// The window covers ± this many σ of the prediction.
    pub z: f64,
    /// Most beams either side in the window, and most climbed past it.
    pub max_window: usize,
    pub max_climb: usize,
    /// The bias's drift (σ in u per √s).
    pub drift_per_sqrt_s: f64,
    /// The strongest read this far (dB) below the track's level: lost.
    pub lost_db: f64,
    /// The operator's declared GPS σ per horizontal axis (m), for the
    /// calibration filter.
    pub gps_sigma_m: f64,
    /// … and the correlation time of its error (s): the calibration
    /// filter's offset wanders with it.
    pub gps_tau_s: f64,
    /// Read beams every this many samples (1: every sample); in between
    /// the beam follows the prediction — the loss-against-reads trade.
    pub read_every: usize,
}

impl Default for TrackParams {
    fn default() -> Self {
        TrackParams { z: 1.5, max_window: 4, max_climb: 8, drift_per_sqrt_s: 0.01, lost_db: 8.0, gps_sigma_m: 2.0, gps_tau_s: 60.0, read_every: 1 }
    }
}

/// The calibration filter's settings from the declared GPS model.
fn mount_params(p: &TrackParams) -> CalibrationParams {
    let g = p.gps_sigma_m;
    CalibrationParams { offset_sigma_m: [g, g, 1.5 * g], offset_tau_s: p.gps_tau_s, ..CalibrationParams::default() }
}

/// Consecutive samples below the level before a full sweep.
const LOW_SAMPLES: u32 = 2;

/// Consecutive gated measurements that agree before they re-seed the bias.
const RESEED: usize = 3;

pub struct GpsTrack {
    cb: Codebook,
    cal: Calibration,
    nb: Neighbours,
    p: TrackParams,
    bias: f64,
    var: f64,
    /// The innovations' mean square, and the measurement noise it implies.
    nu2: f64,
    meas_var: f64,
    t: Option<f64>,
    level_db: f64,
    lost: bool,
    low_run: u32,
    last: usize,
    pending: Vec<f64>,
    /// With a known orientation: the tracker's calibration filter (issue
    /// 26's, the same code) on the configured frame, fed every measured peak.
    mount: Option<(MountFilter, ArrayFrame)>,
}

impl GpsTrack {
    pub fn new(cb: &Codebook, cal: Calibration, p: TrackParams) -> Self {
        let nb = Neighbours::new(&cal.directions);
        let s = nb.spacing();
        let mut t = GpsTrack { cb: cb.clone(), cal, mount: None, nb, p, bias: 0.0, var: s * s, nu2: s * s, meas_var: (0.5 * s).powi(2), t: None, level_db: f64::NAN, lost: true, low_run: 0, last: 0, pending: Vec::new() };
        t.restart_filter();
        t
    }

    /// The calibration filter on the frame the fixes are pointed through:
    /// the configured one, or the calibrated geometry's.
    fn restart_filter(&mut self) {
        let frame = match self.cb.mount {
            Some(m) => m.frame(),
            None => {
                let g = &self.cal.geometry;
                let r = nalgebra::Matrix3::from_columns(&[g.ex, g.ey, g.ex.cross(&g.ey)]);
                ArrayMount::default().frame().rotated(&r)
            }
        };
        self.mount = Some((MountFilter::new(&mount_params(&self.p)), frame));
    }

    /// u where the reads peak: a parabola (in dB) through the strongest and
    /// its neighbours along u when both were read.
    fn measured_u(&self, k: usize, read: &[(usize, f64)]) -> f64 {
        let get = |b: Option<usize>| b.and_then(|b| read.iter().find(|(j, _)| *j == b).map(|(j, p)| (*j, *p)));
        let (lo, hi) = (get(self.nb.step(k, false)), get(self.nb.step(k, true)));
        let pk = read.iter().find(|(j, _)| *j == k).map_or(0.0, |(_, p)| *p);
        let (Some((l, pl)), Some((h, ph))) = (lo, hi) else { return self.nb.dir(k)[0] };
        let (_, d) = peak(&[pl, pk, ph]);
        let other = if d >= 0.0 { h } else { l };
        self.nb.dir(k)[0] + d.abs() * (self.nb.dir(other)[0] - self.nb.dir(k)[0])
    }

    /// The fix's direction: through the calibration filter's correction of
    /// the fix and the frame when it runs, else the calibrated geometry.
    fn predict(&self, s: &Step) -> Option<[f64; 2]> {
        let Some((f, frame)) = &self.mount else { return self.cal.geometry.uv(&s.pos_enu) };
        let c = f.correction();
        let p = s.pos_enu - c.offset_enu + s.vel_enu.unwrap_or_default() * c.latency_s;
        let d = c.frame(frame).enu_to_array(&p);
        let n = d.norm();
        (n > 1e-6).then(|| [d.x / n, d.y / n])
    }

    /// Feed a measured u to the calibration filter (v unmeasured on a ULA:
    /// an infinite variance takes it out of the update, one dof).
    fn observe(&mut self, s: &Step, u: f64, v_pred: f64) {
        let var_u = self.meas_var;
        let Some((f, frame)) = self.mount.as_mut() else { return };
        let g = self.p.gps_sigma_m;
        let var_v = if self.nb.is_planar() { var_u } else { f64::INFINITY };
        let v = if self.nb.is_planar() { v_pred } else { frame.enu_to_array(&s.pos_enu).normalize().y };
        let obs = FitObservation {
            t: s.t,
            pos: s.pos_enu,
            vel: s.vel_enu.unwrap_or_else(Vector3::zeros),
            fix_age_s: 0.0,
            uv: [u, v],
            cov_uv: [[var_u, 0.0], [0.0, var_v]],
            gps_sigma: [g, g, 1.5 * g],
            scheme_nis: None,
        };
        f.update(&obs, frame, None);
    }


    /// Acquire: a full sweep, the bias from its peak.
    fn acquire(&mut self, u_fix: f64, fe: &mut DatasetFrontEnd) -> Result<usize, FrontEndError> {
        let (k, p) = full_sweep(fe)?;
        self.lost = false;
        self.low_run = 0;
        let db = 10.0 * p[k].max(1e-300).log10();
        if db < self.level_db - self.p.lost_db {
            // Still nothing near the track's level: a blockage, not a UAV
            // elsewhere. Keep the track; the level gives way a little, so a
            // lasting drop is accepted in the end.
            self.level_db -= 3.0;
            return Ok(k);
        }
        let read: Vec<(usize, f64)> = p.iter().copied().enumerate().collect();
        self.bias = self.measured_u(k, &read) - u_fix;
        self.var = self.meas_var;
        self.level_db = db;
        self.pending.clear();
        Ok(k)
    }

    /// Read the window and climb while the strongest is on its edge.
    fn read_around(&mut self, centre: usize, w: usize, fe: &mut DatasetFrontEnd) -> Result<Vec<(usize, f64)>, FrontEndError> {
        let beams = self.nb.window(centre, w);
        let p = fe.read(&beams)?;
        let mut read: Vec<(usize, f64)> = beams.into_iter().zip(p).collect();
        if self.nb.is_planar() {
            return Ok(read);
        }
        for _ in 0..self.p.max_climb {
            let ks: Vec<usize> = read.iter().map(|r| r.0).collect();
            let ps: Vec<f64> = read.iter().map(|r| r.1).collect();
            let (k, _) = strongest(&ks, &ps);
            let next = [true, false].into_iter().filter_map(|up| self.nb.step(k, up)).find(|n| !ks.contains(n));
            let Some(n) = next else { break };
            let p = fe.read(&[n])?;
            read.push((n, p[0]));
        }
        Ok(read)
    }

    /// Fuse a measured u against the prediction; `false` if it was gated.
    fn update(&mut self, u_meas: f64, u_fix: f64) -> bool {
        let nu = u_meas - (u_fix + self.bias);
        let s = self.var + self.meas_var;
        if nu * nu > 16.0 * s {
            let implied = u_meas - u_fix;
            let spacing = self.nb.spacing();
            if self.pending.first().is_some_and(|f| (f - implied).abs() > 2.0 * spacing) {
                self.pending.clear();
            }
            self.pending.push(implied);
            if self.pending.len() >= RESEED {
                self.bias = self.pending.iter().sum::<f64>() / self.pending.len() as f64;
                self.var = self.meas_var;
                self.pending.clear();
            }
            return false;
        }
        self.pending.clear();
        let k = self.var / s;
        self.bias += k * nu;
        self.var *= 1.0 - k;
        // The measurement noise the innovations imply (never below a tenth
        // of a beam step: the data's beams are not finer than that).
        self.nu2 += 0.05 * (nu * nu - self.nu2);
        let floor = (0.1 * self.nb.spacing()).powi(2);
        self.meas_var = (self.nu2 - self.var).max(floor);
        true
    }
}

impl SweepScheme for GpsTrack {
    fn name(&self) -> String {
        match self.p.read_every {
            0 | 1 => "gps-track".into(),
            n => format!("gps-track(reads 1/{n})"),
        }
    }
    fn uses_fixes(&self) -> bool {
        true
    }
    fn calibration(&self) -> Option<Calibration> {
        // The geometry the filter's mount estimate makes of the calibrated one.
        let Some((f, frame)) = &self.mount else { return Some(self.cal.clone()) };
        let r = f.correction().frame(frame).rot_array_to_enu();
        Some(Calibration { geometry: Geometry { ex: r.column(0).into(), ey: r.column(1).into() }, ..self.cal.clone() })
    }
    fn mount_report(&self) -> Option<CalibrationReport> {
        self.mount.as_ref().map(|(f, _)| f.report(self.p.gps_sigma_m))
    }
    fn select(&mut self, s: &Step, fe: &mut DatasetFrontEnd) -> Result<usize, FrontEndError> {
        let Some(uv) = self.predict(s) else { return Ok(self.last) };
        let dt = self.t.map_or(0.0, |t0| (s.t - t0).max(0.0));
        self.t = Some(s.t);
        if self.lost {
            self.last = self.acquire(uv[0], fe)?;
            return Ok(self.last);
        }
        self.var += self.p.drift_per_sqrt_s.powi(2) * dt;
        let centre = self.nb.nearest([uv[0] + self.bias, uv[1]]);
        // Between reads (read_every > 1): the prediction alone.
        if !s.index.is_multiple_of(self.p.read_every.max(1)) {
            self.last = centre;
            return Ok(centre);
        }
        let sigma = (self.var + self.meas_var).sqrt();
        let w = ((self.p.z * sigma / self.nb.spacing() - 0.5).ceil().max(1.0) as usize).min(self.p.max_window);
        let read = self.read_around(centre, w, fe)?;
        let ks: Vec<usize> = read.iter().map(|r| r.0).collect();
        let ps: Vec<f64> = read.iter().map(|r| r.1).collect();
        let (k, pk) = strongest(&ks, &ps);
        let db = 10.0 * pk.max(1e-300).log10();
        if db < self.level_db - self.p.lost_db {
            // A sidelobe, or a blockage (SPEC §9: 300 ms): nothing is learned
            // from it; a full sweep once it lasts.
            self.low_run += 1;
            self.lost = self.low_run >= LOW_SAMPLES;
        } else {
            self.low_run = 0;
            let u = if self.nb.is_planar() { self.nb.dir(k)[0] } else { self.measured_u(k, &read) };
            // The calibration filter gets only what the track accepted.
            if self.update(u, uv[0]) {
                self.observe(s, u, uv[1]);
            }
            self.level_db += 0.1 * (db - self.level_db);
        }
        self.last = k;
        Ok(k)
    }
}
