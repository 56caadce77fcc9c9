//! Which beams `flank-track` measures: a cross on the main-lobe flanks where a magnitude says most about the direction, or, when the direction is too uncertain for the flanks to straddle it, a grid covering the uncertainty.
use crate::array::{dirichlet_real, Beam};

/// The offset d from the peak where one beam's magnitude carries the most
/// Fisher information about its axis: the maximum of |D′(d)| on the main
/// lobe (0, 2/N) of the Dirichlet kernel (≈ 1.32/N; ≈ 42 % of the peak
/// amplitude). A pair at ±d measures the offset independently of the
/// unknown path amplitude: their derivatives wrt the offset and wrt the
/// amplitude are orthogonal.
pub fn flank_offset(n: usize) -> f64 {
    let slope = |d: f64| dirichlet_real(n, d).1.abs();
    let hi = 2.0 / n as f64;
    // Coarse scan, then golden-section refinement (the slope is unimodal on
    // the lobe's flank, zero at the peak and at the first null).
    let steps = 64;
    let (mut best, mut best_v) = (hi / 2.0, 0.0);
    for i in 1..steps {
        let d = hi * i as f64 / steps as f64;
        let v = slope(d);
        if v > best_v {
            best = d;
            best_v = v;
        }
    }
    let (mut a, mut b) = (best - hi / steps as f64, best + hi / steps as f64);
    let g = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..40 {
        let (c, d) = (b - g * (b - a), a + g * (b - a));
        if slope(c) > slope(d) {
            b = d;
        } else {
            a = c;
        }
    }
    0.5 * (a + b)
}

/// A measurement design for one block. An axis whose offset is 0 is one
/// the array does not resolve (one element, a flat pattern): no beam is
/// placed along it (a cross is then the pair of flank beams of the other
/// axis, a grid one row).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Design {
    /// No pilots: the filter carries the beam.
    None,
    /// The four flank beams (u ± d, v), (u, v ± d), `repeats` times.
    Cross { repeats: usize },
    /// A (2h_u+1) × (2h_v+1) grid spaced by the flank offsets: acquisition.
    Grid { half: [usize; 2] },
}

impl Design {
    /// Pilots of the design on an array that resolves both axes.
    pub fn pilots(self) -> usize {
        self.pilots_with([1.0, 1.0])
    }

    /// Pilots of the design with these flank offsets (0: an axis not
    /// resolved, which gets no flank pair).
    pub fn pilots_with(self, offset: [f64; 2]) -> usize {
        match self {
            Design::None => 0,
            Design::Cross { repeats } => 2 * offset.iter().filter(|d| **d > 0.0).count() * repeats,
            Design::Grid { half } => (2 * half[0] + 1) * (2 * half[1] + 1),
        }
    }

    /// The exact (hybrid) beams of the design around `centre`.
    pub fn beams(self, centre: [f64; 2], offset: [f64; 2]) -> Vec<Beam> {
        let [u, v] = centre;
        let [du, dv] = offset;
        match self {
            Design::None => Vec::new(),
            Design::Cross { repeats } => {
                let cross = [[u + du, v], [u - du, v], [u, v + dv], [u, v - dv]];
                // A flank pair along an axis with offset 0 would be two
                // beams at the centre, saying nothing about either axis.
                let used = |i: usize| offset[i / 2] > 0.0;
                let cross: Vec<_> = cross.iter().enumerate().filter(|(i, _)| used(*i)).map(|(_, x)| *x).collect();
                (0..repeats).flat_map(|_| cross.iter().map(|x| Beam::exact(x[0], x[1]))).collect()
            }
            Design::Grid { half } => {
                let (hu, hv) = (half[0] as i64, half[1] as i64);
                let mut b = Vec::with_capacity(self.pilots_with(offset));
                for j in -hv..=hv {
                    for i in -hu..=hu {
                        b.push(Beam::exact(u + i as f64 * du, v + j as f64 * dv));
                    }
                }
                b
            }
        }
    }

    /// The box the design spans, widened by one offset (where an estimate
    /// from it may lie).
    pub fn span(self, centre: [f64; 2], offset: [f64; 2]) -> [[f64; 2]; 2] {
        let reach = match self {
            Design::None => [0.0, 0.0],
            Design::Cross { .. } => [2.0, 2.0],
            Design::Grid { half } => [half[0] as f64 + 1.0, half[1] as f64 + 1.0],
        };
        let r = [reach[0] * offset[0], reach[1] * offset[1]];
        [[centre[0] - r[0], centre[1] - r[1]], [centre[0] + r[0], centre[1] + r[1]]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The flank offset is where |D′| peaks: a finite-difference check that
    /// the slope is stationary there, and its known value ≈ 1.32/N for a
    /// long array (sinc: the maximum of |sinc′| at 2.0816 rad).
    #[test]
    fn flank_offset_maximises_the_slope() {
        for n in [8usize, 16, 32] {
            let d = flank_offset(n);
            let s = |x: f64| dirichlet_real(n, x).1.abs();
            let h = 1e-4 / n as f64;
            assert!(s(d) >= s(d + h) && s(d) >= s(d - h), "N={n}: d={d}");
            assert!((d * n as f64 - 2.0 * 2.0816 / std::f64::consts::PI).abs() < 0.03, "N={n}: d·N = {}", d * n as f64);
        }
    }

    #[test]
    fn designs_count_their_pilots() {
        let c = Design::Cross { repeats: 2 };
        assert_eq!(c.beams([0.1, 0.2], [0.1, 0.1]).len(), 8);
        let g = Design::Grid { half: [2, 1] };
        let b = g.beams([0.0, 0.0], [0.05, 0.04]);
        assert_eq!((b.len(), g.pilots()), (15, 15));
        assert!((b[0].u + 0.1).abs() < 1e-12 && (b[0].v + 0.04).abs() < 1e-12);
        assert_eq!(Design::None.pilots(), 0);
    }

    /// With an axis not resolved (offset 0, a ULA) the cross is the other
    /// axis's flank pair, and a grid with no half-width there is one row.
    #[test]
    fn a_flat_axis_gets_no_beams() {
        let c = Design::Cross { repeats: 2 };
        let b = c.beams([0.1, 0.2], [0.08, 0.0]);
        assert_eq!((b.len(), c.pilots_with([0.08, 0.0])), (4, 4));
        assert!(b.iter().all(|x| x.v == 0.2 && (x.u - 0.1).abs() > 0.07));
        let g = Design::Grid { half: [2, 0] };
        let b = g.beams([0.0, 0.3], [0.05, 0.0]);
        assert_eq!((b.len(), g.pilots_with([0.05, 0.0])), (5, 5));
        assert!(b.iter().all(|x| x.v == 0.3));
    }
}
