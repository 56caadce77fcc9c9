//! Calibration from the data: the array's orientation and, for an unknown codebook, every beam's direction, fitted to full sweeps of the first samples against the fixes' directions (a robust search over the array axis, a linear beam law, then each beam by its own pattern).
use crate::codebook::{Codebook, Directions};
use nalgebra::Vector3;
use uavbeam_core::frames::ArrayMount;

/// The array's axes in ENU: u = ex·d, v = ey·d for a unit line of sight d.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    pub ex: Vector3<f64>,
    pub ey: Vector3<f64>,
}

impl Geometry {
    pub fn from_mount(m: &ArrayMount) -> Self {
        let r = m.rot_array_to_enu();
        Geometry { ex: r.column(0).into(), ey: r.column(1).into() }
    }

    /// A ULA's axis (v is not measured: ey is any perpendicular).
    pub fn from_axis(ex: Vector3<f64>) -> Self {
        let ex = ex.normalize();
        let helper = if ex.z.abs() < 0.9 { Vector3::z() } else { Vector3::x() };
        Geometry { ex, ey: ex.cross(&helper).normalize() }
    }

    /// (u, v) of a position relative to the array (None at the origin).
    pub fn uv(&self, pos_enu: &Vector3<f64>) -> Option<[f64; 2]> {
        let n = pos_enu.norm();
        (n > 1e-6 && n.is_finite()).then(|| [self.ex.dot(pos_enu) / n, self.ey.dot(pos_enu) / n])
    }

    /// The axis as (azimuth from North clockwise, elevation), degrees.
    pub fn axis_deg(&self) -> [f64; 2] {
        let e = self.ex;
        [uavbeam_core::frames::wrap_360(e.x.atan2(e.y).to_degrees()), e.z.clamp(-1.0, 1.0).asin().to_degrees()]
    }
}

/// What calibration found.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibration {
    pub geometry: Geometry,
    pub directions: Vec<[f64; 2]>,
    /// Full sweeps used.
    pub sweeps: usize,
    /// RMS residual of the peaks against the fitted law, in beams (or in u).
    pub residual: f64,
    /// An unknown codebook's beam law κ = a + b·u (fractional beam index
    /// against u), before each beam's own refinement.
    pub law: Option<(f64, f64)>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CalibrationError {
    #[error("calibration needs at least {need} full sweeps with a clear peak, got {got}")]
    TooFew { need: usize, got: usize },
}

/// Fewest usable sweeps a fit is tried on.
pub const MIN_SWEEPS: usize = 8;

/// The strongest beam and its fractional offset (in beam indices) from a
/// parabola through it and its index neighbours, in dB; 0 at an edge.
pub fn peak(p: &[f64]) -> (usize, f64) {
    let k = (0..p.len()).fold(0, |b, i| if p[i] > p[b] { i } else { b });
    if k == 0 || k + 1 >= p.len() || p[k - 1] <= 0.0 || p[k + 1] <= 0.0 || p[k] <= 0.0 {
        return (k, 0.0);
    }
    let (a, b, c) = (10.0 * p[k - 1].log10(), 10.0 * p[k].log10(), 10.0 * p[k + 1].log10());
    let den = a - 2.0 * b + c;
    let d = if den < 0.0 { (0.5 * (a - c) / den).clamp(-0.5, 0.5) } else { 0.0 };
    (k, d)
}

/// Robust line κ ≈ a + b·u: least squares, then again on the points within
/// [`CLIP`] of the first line; the cost counts an outlier as CLIP².
fn robust_line(u: &[f64], k: &[f64]) -> (f64, f64, f64) {
    let fit = |keep: &dyn Fn(usize) -> bool| -> Option<(f64, f64)> {
        let (mut n, mut su, mut sk, mut suu, mut suk) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for i in (0..u.len()).filter(|&i| keep(i)) {
            n += 1.0;
            su += u[i];
            sk += k[i];
            suu += u[i] * u[i];
            suk += u[i] * k[i];
        }
        let det = n * suu - su * su;
        (n >= 2.0 && det.abs() > 1e-12).then(|| {
            let b = (n * suk - su * sk) / det;
            ((sk - b * su) / n, b)
        })
    };
    let Some((a, b)) = fit(&|_| true) else { return (0.0, 0.0, f64::INFINITY) };
    let (a, b) = fit(&|i| (k[i] - a - b * u[i]).abs() < CLIP).unwrap_or((a, b));
    let cost = (0..u.len()).map(|i| (k[i] - a - b * u[i]).powi(2).min(CLIP * CLIP)).sum();
    (a, b, cost)
}

/// A ULA is mounted with its axis level unless its data say otherwise:
/// the cost (beam indices², per peak) of an axis elevation, which breaks
/// the tie a flight at one elevation leaves between a tilted axis with a
/// shallower beam law and a level one with a steeper law.
const LEVEL_PRIOR: f64 = 1.0;

/// The line's cost plus the level prior, for an axis.
fn line_cost(e: &Vector3<f64>, peaks: &[(Vector3<f64>, f64)]) -> (f64, f64, f64) {
    let u: Vec<f64> = peaks.iter().map(|(d, _)| e.dot(d)).collect();
    let k: Vec<f64> = peaks.iter().map(|(_, k)| *k).collect();
    let (a, b, cost) = robust_line(&u, &k);
    (a, b, cost + LEVEL_PRIOR * peaks.len() as f64 * e.z * e.z)
}

fn axis(az_deg: f64, el_deg: f64) -> Vector3<f64> {
    let (a, e) = (az_deg.to_radians(), el_deg.to_radians());
    Vector3::new(e.cos() * a.sin(), e.cos() * a.cos(), e.sin())
}

/// The axis minimising `cost`: over the sphere on a 2° grid (or, from a
/// `start`, within ±6° of it on a 0.5° grid), then two finer grids.
fn search_axis(cost: &dyn Fn(&Vector3<f64>) -> f64, start: Option<Vector3<f64>>) -> Vector3<f64> {
    let mut best = (f64::INFINITY, 0.0, 0.0);
    let scan = |az0: f64, el0: f64, half: f64, step: f64, best: &mut (f64, f64, f64)| {
        let n = (half / step).round() as i32;
        for i in -n..=n {
            for j in -n..=n {
                let (az, el) = (az0 + i as f64 * step, (el0 + j as f64 * step).clamp(-90.0, 90.0));
                let c = cost(&axis(az, el));
                if c < best.0 {
                    *best = (c, az, el);
                }
            }
        }
    };
    if let Some(e) = start {
        let g = Geometry::from_axis(e).axis_deg();
        scan(g[0], g[1], 6.0, 0.5, &mut best);
    } else {
        // Azimuth over a full turn, elevation over ±90°.
        for az in (0..180).map(|i| i as f64 * 2.0) {
            for el in (0..=90).map(|j| -90.0 + j as f64 * 2.0) {
                let c = cost(&axis(az, el));
                if c < best.0 {
                    best = (c, az, el);
                }
            }
        }
    }
    for (half, step) in [(3.0, 0.25), (0.3, 0.02)] {
        let (_, az, el) = best;
        scan(az, el, half, step, &mut best);
    }
    axis(best.1, best.2)
}

/// One calibration sweep: the fix (ENU, relative to the array) and every
/// beam's power.
pub struct Sweep<'a> {
    pub pos_enu: Vector3<f64>,
    pub power: &'a [f64],
}

/// Fit what the codebook leaves unknown from full sweeps.
pub fn calibrate(cb: &Codebook, sweeps: &[Sweep]) -> Result<Calibration, CalibrationError> {
    let usable: Vec<(Vector3<f64>, usize, f64)> = sweeps
        .iter()
        .filter(|s| s.pos_enu.norm() > 1e-3)
        .map(|s| {
            let (k, d) = peak(s.power);
            (s.pos_enu.normalize(), k, d)
        })
        .collect();
    if let (Directions::Known(d), Some(m)) = (&cb.directions, cb.mount) {
        return Ok(Calibration { geometry: Geometry::from_mount(&m), directions: d.clone(), sweeps: 0, residual: 0.0, law: None });
    }
    if usable.len() < MIN_SWEEPS {
        return Err(CalibrationError::TooFew { need: MIN_SWEEPS, got: usable.len() });
    }
    match (&cb.directions, cb.mount) {
        (Directions::Known(d), _) if cb.array.is_ula() => Ok(orient_ula(d, &usable, sweeps.len())),
        (Directions::Known(d), _) => Ok(orient_upa(d, &usable, sweeps.len())),
        (Directions::Unknown, mount) => Ok(learn_ula(cb, sweeps, &usable, mount)),
    }
}

/// A known ULA codebook, unknown axis: the peaks' u against e·d.
fn orient_ula(dirs: &[[f64; 2]], usable: &[(Vector3<f64>, usize, f64)], n: usize) -> Calibration {
    let meas: Vec<f64> = usable.iter().map(|(_, k, d)| interp_u(dirs, *k, *d)).collect();
    let c = 2.0 * spacing_of(dirs);
    let cost = |e: &Vector3<f64>| usable.iter().zip(&meas).map(|((dv, _, _), m)| (e.dot(dv) - m).powi(2).min(c * c)).sum::<f64>();
    let e = search_axis(&cost, None);
    let residual = (cost(&e) / usable.len() as f64).sqrt();
    Calibration { geometry: Geometry::from_axis(e), directions: dirs.to_vec(), sweeps: n, residual, law: None }
}

/// A known UPA codebook, unknown yaw/tilt: the strongest beams' (u, v).
fn orient_upa(dirs: &[[f64; 2]], usable: &[(Vector3<f64>, usize, f64)], n: usize) -> Calibration {
    let c = 0.2f64;
    let cost = |m: &ArrayMount| {
        let g = Geometry::from_mount(m);
        usable
            .iter()
            .map(|(dv, k, _)| {
                let uv = g.uv(dv).unwrap_or([9.0, 9.0]);
                ((uv[0] - dirs[*k][0]).powi(2) + (uv[1] - dirs[*k][1]).powi(2)).min(c * c)
            })
            .sum::<f64>()
    };
    let mut best = (f64::INFINITY, ArrayMount::default());
    for (half, step, y0, t0) in [(180.0f64, 2.0f64, 0.0f64, 90.0f64), (3.0, 0.25, f64::NAN, f64::NAN), (0.3, 0.02, f64::NAN, f64::NAN)] {
        let (y0, t0) = if y0.is_nan() { (best.1.yaw_deg, best.1.tilt_deg) } else { (y0, t0) };
        let n = (half / step).round() as i32;
        for i in -n..n {
            for j in -n..=n {
                let m = ArrayMount { yaw_deg: y0 + i as f64 * step, tilt_deg: (t0 + j as f64 * step).clamp(0.0, 180.0) };
                let cst = cost(&m);
                if cst < best.0 {
                    best = (cst, m);
                }
            }
        }
    }
    Calibration { geometry: Geometry::from_mount(&best.1), directions: dirs.to_vec(), sweeps: n, residual: (best.0 / usable.len() as f64).sqrt(), law: None }
}

/// The median step between consecutive beams along u (the schemes' one
/// definition, `Neighbours::spacing`).
fn spacing_of(dirs: &[[f64; 2]]) -> f64 {
    crate::schemes::neighbours::Neighbours::new(dirs).spacing()
}

/// u at a fractional beam index of a known ULA codebook.
fn interp_u(dirs: &[[f64; 2]], k: usize, d: f64) -> f64 {
    let j = if d >= 0.0 { (k + 1).min(dirs.len() - 1) } else { k.saturating_sub(1) };
    dirs[k][0] + d.abs() * (dirs[j][0] - dirs[k][0])
}

/// An unknown ULA codebook: the axis (unless known) and a linear law
/// κ = α + β·u by robust least squares, then each beam's u by its pattern.
fn learn_ula(cb: &Codebook, sweeps: &[Sweep], usable: &[(Vector3<f64>, usize, f64)], mount: Option<ArrayMount>) -> Calibration {
    let peaks: Vec<(Vector3<f64>, f64)> = usable.iter().map(|(d, k, f)| (*d, *k as f64 + f)).collect();
    let geometry = match mount {
        Some(m) => Geometry::from_mount(&m),
        None => Geometry::from_axis(search_axis(&|e| line_cost(e, &peaks).2, None)),
    };
    let (a, b, cost) = line_cost(&geometry.ex, &peaks);
    let residual = (cost / usable.len() as f64).sqrt();
    let b = if b.abs() < 1e-9 { 1e-9 } else { b };
    let mut dirs: Vec<[f64; 2]> = (0..cb.beams).map(|k| [((k as f64 - a) / b).clamp(-1.0, 1.0), 0.0]).collect();
    refine_beams(cb, sweeps, &geometry, &mut dirs);
    Calibration { geometry, directions: dirs, sweeps: sweeps.len(), residual, law: Some((a, b)) }
}

/// Outliers beyond this (beam indices) count as this in the fits' costs.
const CLIP: f64 = 1.5;

/// Each beam's u: the value whose pattern best explains its powers
/// (normalised by each sweep's peak) over the sweeps that lit its main lobe.
fn refine_beams(cb: &Codebook, sweeps: &[Sweep], g: &Geometry, dirs: &mut [[f64; 2]]) {
    let lobe = cb.array.lobe_u();
    let obs: Vec<(f64, Vec<f64>)> = sweeps
        .iter()
        .filter_map(|s| {
            let uv = g.uv(&s.pos_enu)?;
            let top = s.power.iter().cloned().fold(0.0, f64::max);
            (top > 0.0).then(|| (uv[0], s.power.iter().map(|p| (p / top).min(1.0)).collect()))
        })
        .collect();
    let step = spacing_of(dirs);
    for (k, d) in dirs.iter_mut().enumerate() {
        let near: Vec<(f64, f64)> = obs.iter().filter(|(u, _)| (u - d[0]).abs() < 0.7 * lobe).map(|(u, p)| (*u, p[k])).collect();
        if near.len() < 3 {
            continue;
        }
        let cost = |b: f64| near.iter().map(|(u, p)| (p - cb.array.gain([b, 0.0], [*u, 0.0])).powi(2)).sum::<f64>();
        let (mut best, mut bc) = (d[0], cost(d[0]));
        for i in -60..=60 {
            let b = d[0] + i as f64 * step / 40.0;
            let c = cost(b);
            if c < bc {
                (best, bc) = (b, c);
            }
        }
        d[0] = best.clamp(-1.0, 1.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parabola_peak_is_exact_for_a_parabola_in_db() {
        // dB values −(x − 0.3)² at x = 0, 1, 2 around index 1: peak at 1.3.
        let p: Vec<f64> = [-1.69f64, -0.09, -0.49].iter().map(|d| 10f64.powf(d / 10.0)).collect();
        let (k, d) = peak(&[0.0001, p[0], p[1], p[2], 0.0001]);
        assert_eq!(k, 2);
        assert!((d - 0.3).abs() < 1e-9, "{d}");
    }

}
