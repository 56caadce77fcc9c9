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

/// The median spacing of consecutive beams in u.
fn spacing_of(dirs: &[[f64; 2]]) -> f64 {
    let mut s: Vec<f64> = dirs.windows(2).map(|w| (w[1][0] - w[0][0]).abs()).filter(|x| *x > 0.0).collect();
    s.sort_by(f64::total_cmp);
    s.get(s.len() / 2).copied().unwrap_or(0.1)
}

/// u at a fractional beam index of a known ULA codebook.
fn interp_u(dirs: &[[f64; 2]], k: usize, d: f64) -> f64 {
    let j = if d >= 0.0 { (k + 1).min(dirs.len() - 1) } else { k.saturating_sub(1) };
    dirs[k][0] + d.abs() * (dirs[j][0] - dirs[k][0])
}

/// An unknown ULA codebook: the axis (unless known) and a linear law
/// κ = α + β·u by robust least squares, then each beam's u by its pattern.
fn learn_ula(cb: &Codebook, sweeps: &[Sweep], usable: &[(Vector3<f64>, usize, f64)], mount: Option<ArrayMount>) -> Calibration {
    let kap: Vec<f64> = usable.iter().map(|(_, k, d)| *k as f64 + d).collect();
    let slope = slope_from_shape(cb, sweeps);
    let cost_of = |e: &Vector3<f64>| {
        let u: Vec<f64> = usable.iter().map(|(dv, _, _)| e.dot(dv)).collect();
        signed_offset(&u, &kap, slope, cb.beams)
    };
    let geometry = match mount {
        Some(m) => Geometry::from_mount(&m),
        None => Geometry::from_axis(search_axis(&|e| cost_of(e).2, None)),
    };
    let (a, b, cost) = cost_of(&geometry.ex);
    let residual = (cost / usable.len() as f64).sqrt();
    let mut dirs: Vec<[f64; 2]> = (0..cb.beams).map(|k| [((k as f64 - a) / b).clamp(-1.0, 1.0), 0.0]).collect();
    refine_beams(cb, sweeps, &geometry, &mut dirs);
    Calibration { geometry, directions: dirs, sweeps: sweeps.len(), residual, law: Some((a, b)) }
}

/// Outliers beyond this (beam indices) count as this in the fits' costs.
const CLIP: f64 = 1.5;

/// κ ≈ a + b·u with |b| = `slope` given: the sign and the offset (a median,
/// then a mean over the points within [`CLIP`] of it) that fit best, and the
/// clipped cost. Every one of the `beams` must steer to a direction
/// (|u| ≤ 1), so a ∈ [K − 1 − |b|, |b|]: a codebook that spans the whole
/// visible range pins its offset, which the geometry alone cannot tell from
/// the axis's tilt when the UAV flies at one elevation.
fn signed_offset(u: &[f64], k: &[f64], slope: f64, beams: usize) -> (f64, f64, f64) {
    let (lo, hi) = (beams as f64 - 1.0 - slope, slope);
    let mut best = (0.0, slope, f64::INFINITY);
    for b in [slope, -slope] {
        let mut r: Vec<f64> = u.iter().zip(k).map(|(u, k)| k - b * u).collect();
        r.sort_by(f64::total_cmp);
        let med = r[r.len() / 2];
        let near: Vec<f64> = r.iter().copied().filter(|x| (x - med).abs() < CLIP).collect();
        let a = if near.is_empty() { med } else { near.iter().sum::<f64>() / near.len() as f64 };
        let a = if lo <= hi { a.clamp(lo, hi) } else { a };
        let cost = r.iter().map(|x| (x - a).powi(2).min(CLIP * CLIP)).sum();
        if cost < best.2 {
            best = (a, b, cost);
        }
    }
    best
}

/// Beams per unit of u of an unknown codebook, from the shape of its
/// sweeps' main lobes: the array's pattern (known: N elements at spacing
/// s) is |D(2s·Δu)|², and a sweep samples it at Δu = (k − κ)/b, so the
/// lobe's width in beam indices gives b — independently of the geometry,
/// which alone cannot tell a steeper law from a tilted axis.
fn slope_from_shape(cb: &Codebook, sweeps: &[Sweep]) -> f64 {
    let obs: Vec<(f64, Vec<f64>)> = sweeps
        .iter()
        .filter_map(|s| {
            let (k, d) = peak(s.power);
            let top = s.power[k];
            (top > 0.0).then(|| (k as f64 + d, s.power.iter().map(|p| p / top).collect()))
        })
        .collect();
    let cost = |b: f64| -> f64 {
        // The main lobe and its first sidelobes: ±1.5 lobe widths.
        let reach = (1.5 * b * cb.array.lobe_u()).ceil().max(2.0);
        obs.iter()
            .map(|(kap, p)| {
                let lo = (kap - reach).floor().max(0.0) as usize;
                let hi = ((kap + reach).ceil() as usize).min(p.len() - 1);
                (lo..=hi).map(|k| (p[k].min(1.5) - cb.array.gain([0.0, 0.0], [(k as f64 - kap) / b, 0.0])).powi(2)).sum::<f64>() / (hi - lo + 1) as f64
            })
            .sum()
    };
    let (mut best, mut bc) = (cb.beams as f64 / 2.0, f64::INFINITY);
    let mut b = 0.5;
    while b < 16.0 * cb.beams as f64 {
        let c = cost(b);
        if c < bc {
            (best, bc) = (b, c);
        }
        b *= 1.03;
    }
    let centre = best;
    for i in -30..=30 {
        let b = centre * 1.001f64.powi(i);
        let c = cost(b);
        if c < bc {
            (best, bc) = (b, c);
        }
    }
    best
}

/// One peak a tracker measured: the fix's line of sight and the peak's
/// fractional beam index (k plus the parabola's offset toward a neighbour).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    pub dir: Vector3<f64>,
    pub kappa: f64,
}

/// A ULA's calibration refitted to the peaks a tracker measured since
/// (every read counts): the axis searched near the current one, an unknown
/// codebook's law refitted with each beam keeping its own refinement.
/// `None` when the array is a UPA or its orientation was given.
pub fn refit_ula(cb: &Codebook, prev: &Calibration, peaks: &[Peak]) -> Option<Calibration> {
    if !cb.array.is_ula() || cb.mount.is_some() || peaks.len() < MIN_SWEEPS {
        return None;
    }
    let start = Some(prev.geometry.ex);
    match prev.law {
        Some((a0, b0)) => {
            let kap: Vec<f64> = peaks.iter().map(|p| p.kappa).collect();
            // The slope stays the one the lobes' shape gave.
            let line = |e: &Vector3<f64>| {
                let u: Vec<f64> = peaks.iter().map(|p| e.dot(&p.dir)).collect();
                signed_offset(&u, &kap, b0.abs(), cb.beams)
            };
            let e = search_axis(&|e| line(e).2, start);
            let (a, b, cost) = line(&e);
            let law = |k: usize, a: f64, b: f64| (k as f64 - a) / b;
            let directions = (0..cb.beams).map(|k| [(law(k, a, b) + prev.directions[k][0] - law(k, a0, b0)).clamp(-1.0, 1.0), 0.0]).collect();
            Some(Calibration { geometry: Geometry::from_axis(e), directions, sweeps: prev.sweeps, residual: (cost / peaks.len() as f64).sqrt(), law: Some((a, b)) })
        }
        None => {
            let dirs = &prev.directions;
            let meas: Vec<f64> = peaks
                .iter()
                .map(|p| {
                    let k = (p.kappa.floor().max(0.0) as usize).min(dirs.len() - 1);
                    interp_u(dirs, k, p.kappa - k as f64)
                })
                .collect();
            let c = 2.0 * spacing_of(dirs);
            let cost = |e: &Vector3<f64>| peaks.iter().zip(&meas).map(|(p, m)| (e.dot(&p.dir) - m).powi(2).min(c * c)).sum::<f64>();
            let e = search_axis(&cost, start);
            Some(Calibration { geometry: Geometry::from_axis(e), residual: (cost(&e) / peaks.len() as f64).sqrt(), ..prev.clone() })
        }
    }
}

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
