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

/// A measurement design for one block.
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
    pub fn pilots(self) -> usize {
        match self {
            Design::None => 0,
            Design::Cross { repeats } => 4 * repeats,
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
                (0..repeats).flat_map(|_| cross.iter().map(|x| Beam::exact(x[0], x[1]))).collect()
            }
            Design::Grid { half } => {
                let (hu, hv) = (half[0] as i64, half[1] as i64);
                let mut b = Vec::with_capacity(self.pilots());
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
}
