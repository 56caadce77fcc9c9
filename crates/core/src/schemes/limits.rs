//! Which scheme settings can work on a given array, from the beam pattern's closed forms, and the refusal (naming the setting) when one cannot.
use super::context::REFERENCE_ELEMENTS;
use super::gp::settings::GpTarget;
use super::params::SchemeParams;
use crate::array::Upa;
use std::f64::consts::PI;

/// A setting the schemes cannot work with on this array.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{param}: expected {expected}, found {found}")]
pub struct SettingError {
    /// The [`SchemeParams`] field (the config maps it to its key).
    pub param: &'static str,
    pub expected: String,
    pub found: String,
}

/// Fewest phase-shifter bits the schemes accept: at l bits the rounded data
/// beam keeps sinc²(π/2^l) of the gain (SPEC §1 quantisation), 0.81
/// (−0.9 dB) at l = 2 and 0.41 (−3.9 dB, a mirror lobe as strong as the
/// beam) at l = 1, and the pilot codebook's beams are as distorted. Such
/// arrays exist (1-bit panels are cheap); the tracker's integrity check
/// keeps their pilots from misleading the beam and `gain_pred` counts the
/// rounding loss.
pub const MIN_BITS: u8 = 1;
/// Most phase-shifter bits (the front-end protocol's codes are 8-bit).
pub const MAX_BITS: u8 = 8;
/// Largest candidate grid, per axis (33 × 33 = 1,089 pilots, 9.7 ms of
/// air at 8.93 µs a symbol: a whole 10 ms block).
pub const MAX_GRID_POINTS: usize = 33;

/// The curvature −f″(0) at the peak of an N-element axis's normalised
/// pattern: π²(N²−1)/12 for the magnitude |D(d)|/N, twice that for the
/// power (the Taylor expansion of the Dirichlet kernel).
pub fn peak_curvature(n: usize, power: bool) -> f64 {
    let c = PI * PI * ((n * n) as f64 - 1.0) / 12.0;
    if power {
        2.0 * c
    } else {
        c
    }
}

/// The largest reference-array step η an ascent with step η·(8/N)² can take
/// on the peak of an N-element axis without overshooting it (η·κ < 2 for a
/// gradient step on a quadratic of curvature κ).
pub fn max_step(n: usize, power: bool) -> f64 {
    let s = REFERENCE_ELEMENTS / n as f64;
    2.0 / (peak_curvature(n, power) * s * s)
}

fn refuse(param: &'static str, expected: impl Into<String>, found: impl std::fmt::Display) -> SettingError {
    SettingError { param, expected: expected.into(), found: found.to_string() }
}

impl SchemeParams {
    /// Refuse settings that cannot work on `upa`, with what would.
    pub fn check(&self, upa: &Upa) -> Result<(), SettingError> {
        if !(MIN_BITS..=MAX_BITS).contains(&self.bits) {
            return Err(refuse(
                "bits",
                format!("{MIN_BITS}..={MAX_BITS} phase-shifter bits (fewer form beams with quantisation lobes)"),
                self.bits,
            ));
        }
        if !(self.half_width_factor.is_finite() && self.half_width_factor > 0.0 && self.half_width_factor <= 4.0) {
            return Err(refuse("half_width_factor", "a search half-width in (0, 4] × 2/N", self.half_width_factor));
        }
        if !self.points_per_beamwidth.is_finite() || self.points_per_beamwidth <= 0.0 {
            return Err(refuse("points_per_beamwidth", "a positive number", self.points_per_beamwidth));
        }
        let m = self.half_points(1.0);
        if m < 1 {
            return Err(refuse(
                "points_per_beamwidth",
                format!("a grid of at least 3 points per axis (points_per_beamwidth × half-width ≥ 0.5; half-width {})", self.half_width_factor),
                format!("{} (a 1 × 1 grid)", self.points_per_beamwidth),
            ));
        }
        if 2 * m + 1 > MAX_GRID_POINTS {
            return Err(refuse(
                "points_per_beamwidth",
                format!("at most {MAX_GRID_POINTS} grid points per axis ({} pilots per block)", MAX_GRID_POINTS * MAX_GRID_POINTS),
                format!("{} ({} × {} = {} pilots per block)", self.points_per_beamwidth, 2 * m + 1, 2 * m + 1, (2 * m + 1) * (2 * m + 1)),
            ));
        }
        let n = upa.nx.max(upa.ny);
        let power = matches!(self.gp_target, GpTarget::Power);
        let eta_max = max_step(n, power);
        if !(self.eta.is_finite() && self.eta > 0.0 && self.eta < eta_max) {
            return Err(refuse(
                "eta",
                format!("0 < eta < {eta_max:.4} on this {}×{} array (the ascent step η·(8/N)² overshoots the main lobe's peak beyond)", upa.nx, upa.ny),
                self.eta,
            ));
        }
        if !(self.epsilon.is_finite() && self.epsilon > 0.0 && self.epsilon < 0.1) {
            return Err(refuse("epsilon", "0 < epsilon < 0.1 (a change of the normalised peak)", self.epsilon));
        }
        if self.max_iterations < 1 {
            return Err(refuse("max_iterations", "at least 1", self.max_iterations));
        }
        // Probes at ±δ·(8/N) must stay inside the main lobe (first null at 2/N).
        let delta_max = 2.0 / REFERENCE_ELEMENTS;
        if !(self.perturbation_delta.is_finite() && self.perturbation_delta > 0.0 && self.perturbation_delta < delta_max) {
            return Err(refuse("perturbation_delta", format!("0 < δ < {delta_max} (probes inside the main lobe)"), self.perturbation_delta));
        }
        let peta_max = max_step(n, false);
        if !(self.perturbation_eta.is_finite() && self.perturbation_eta > 0.0 && self.perturbation_eta < peta_max) {
            return Err(refuse("perturbation_eta", format!("0 < eta < {peta_max:.4} on this array"), self.perturbation_eta));
        }
        if self.tracking_window < 1 || !(0.0..=1.0).contains(&self.tracking_rate_gain) {
            return Err(refuse(
                "tracking_window",
                "a window of at least 1 grid step and a rate gain in [0, 1]",
                format!("{} steps, gain {}", self.tracking_window, self.tracking_rate_gain),
            ));
        }
        self.check_nr()?;
        // The GP's length scale must be able to resolve the main lobe
        // (lower bound, scaled to this array, below 2/N) and to reach across
        // neighbouring grid points (upper bound at least a grid step).
        let step = self.grid_step(upa);
        for (axis, (lo, hi)) in self.gp_bounds.length.iter().copied().enumerate() {
            let n_axis = if axis == 0 { upa.nx } else { upa.ny };
            let lo_here = lo * REFERENCE_ELEMENTS / n_axis as f64;
            let lobe = 2.0 / n_axis as f64;
            // A one-element axis has no lobe to resolve: the GP's grid has
            // one point along it, where its length scale does not matter.
            let resolves = lo_here < lobe && hi >= step[axis];
            if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi && (n_axis < 2 || resolves)) {
                return Err(refuse(
                    if axis == 0 { "gp_bounds.length_u" } else { "gp_bounds.length_v" },
                    format!(
                        "0 < lower < upper, lower × 8/N < 2/N = {lobe:.4} (resolve the main lobe), upper ≥ the grid step {:.4}",
                        step[axis]
                    ),
                    format!("[{lo}, {hi}]"),
                ));
            }
        }
        Ok(())
    }
}

impl SchemeParams {
    /// The NR beam-management settings: P1 and P3 sweeps of 3 × 3 to 64
    /// beams (NR's FR2 SSB burst), adjacent P1 beams within a main-lobe
    /// half-width of each other, a failure threshold below the reference.
    /// The beam counts are in beamwidths, so they are the same on every array.
    fn check_nr(&self) -> Result<(), SettingError> {
        use super::nr_beam_mgmt::params::{MAX_HALF_POINTS, MAX_SWEEP_BEAMS};
        let nr = &self.nr;
        let p1 = nr.p1_points_per_beamwidth;
        // Fewer than one beam per 2/N leaves gaps between the P1 beams below
        // −4 dB, where the UAV can sit unseen by the sweep.
        if !(p1.is_finite() && p1 >= 1.0) {
            return Err(refuse("nr.p1_points_per_beamwidth", "at least 1 P1 beam per main-lobe half-width 2/N", p1));
        }
        let m = nr.p1_half_points(self.half_width_factor);
        let side = 2 * m + 1;
        if !(1..=MAX_HALF_POINTS).contains(&m) {
            return Err(refuse(
                "nr.p1_points_per_beamwidth",
                format!(
                    "a P1 sweep of 3 × 3 to at most {MAX_SWEEP_BEAMS} beams (NR's SSB burst): p1_points_per_beamwidth × half-width in [0.5, {}) (half-width {})",
                    MAX_HALF_POINTS as f64 + 0.5,
                    self.half_width_factor
                ),
                format!("{p1} ({side} × {side} = {} beams)", side * side),
            ));
        }
        let h = nr.p3_half_points;
        if !(1..=MAX_HALF_POINTS).contains(&h) {
            let side = 2 * h + 1;
            return Err(refuse(
                "nr.p3_half_points",
                format!("1..={MAX_HALF_POINTS} fine-grid steps either side (a P3 set of 3 × 3 to at most {MAX_SWEEP_BEAMS} beams)"),
                format!("{h} ({side} × {side} beams)"),
            ));
        }
        let db = nr.failure_threshold_db;
        if !(db.is_finite() && db < 0.0) {
            return Err(refuse("nr.failure_threshold_db", "a finite level below 0 dB (relative to the reference magnitude)", db));
        }
        if nr.failure_count < 1 {
            return Err(refuse("nr.failure_count", "at least 1 failure instance", nr.failure_count));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::array::{Beam, Upa};

    #[test]
    fn peak_curvature_matches_finite_differences_of_the_pattern() {
        for n in [4usize, 8, 16, 32] {
            let upa = Upa::new(n, 1);
            let g = |d: f64| upa.normalised_gain(&Beam::exact(d, 0.0), 0.0, 0.0);
            let h = 1e-4;
            let fd_power = -(g(h) - 2.0 * g(0.0) + g(-h)) / (h * h);
            let m = |d: f64| g(d).sqrt();
            let fd_mag = -(m(h) - 2.0 * m(0.0) + m(-h)) / (h * h);
            assert!((fd_power / peak_curvature(n, true) - 1.0).abs() < 1e-4, "n={n}: {fd_power}");
            assert!((fd_mag / peak_curvature(n, false) - 1.0).abs() < 1e-4, "n={n}: {fd_mag}");
        }
    }

    #[test]
    fn the_defaults_pass_on_every_array_and_bad_settings_are_named() {
        let p = SchemeParams::default();
        for n in [4usize, 8, 16, 32, 64] {
            for bits in MIN_BITS..=MAX_BITS {
                assert_eq!(SchemeParams { bits, ..p.clone() }.check(&Upa::new(n, n)), Ok(()), "{n}x{n} l={bits}");
            }
        }
        let upa = Upa::new(16, 16);
        let bad = |q: SchemeParams| q.check(&upa).unwrap_err().param;
        assert_eq!(bad(SchemeParams { bits: 0, ..p.clone() }), "bits");
        assert_eq!(bad(SchemeParams { bits: 9, ..p.clone() }), "bits");
        assert_eq!(bad(SchemeParams { points_per_beamwidth: 0.4, ..p.clone() }), "points_per_beamwidth");
        assert_eq!(bad(SchemeParams { points_per_beamwidth: 20.0, ..p.clone() }), "points_per_beamwidth");
        assert_eq!(bad(SchemeParams { eta: 0.05, ..p.clone() }), "eta");
        assert_eq!(bad(SchemeParams { perturbation_delta: 0.3, ..p.clone() }), "perturbation_delta");
        let mut q = p.clone();
        q.gp_bounds.length[1] = (0.5, 2.0);
        assert_eq!(bad(q), "gp_bounds.length_v");
        let nr = |f: &dyn Fn(&mut super::super::NrParams)| {
            let mut q = p.clone();
            f(&mut q.nr);
            bad(q)
        };
        assert_eq!(nr(&|n| n.p1_points_per_beamwidth = 0.5), "nr.p1_points_per_beamwidth");
        assert_eq!(nr(&|n| n.p1_points_per_beamwidth = 4.0), "nr.p1_points_per_beamwidth");
        assert_eq!(nr(&|n| n.p1_points_per_beamwidth = f64::NAN), "nr.p1_points_per_beamwidth");
        assert_eq!(nr(&|n| n.p3_half_points = 0), "nr.p3_half_points");
        assert_eq!(nr(&|n| n.p3_half_points = 4), "nr.p3_half_points");
        assert_eq!(nr(&|n| n.failure_threshold_db = 0.0), "nr.failure_threshold_db");
        assert_eq!(nr(&|n| n.failure_threshold_db = f64::NEG_INFINITY), "nr.failure_threshold_db");
        assert_eq!(nr(&|n| n.failure_count = 0), "nr.failure_count");
        // 3.4 beams per 2/N is a 7 × 7 sweep (49 ≤ 64): accepted.
        let mut q = p.clone();
        q.nr.p1_points_per_beamwidth = 3.4;
        assert_eq!(q.check(&upa), Ok(()));
    }
}
