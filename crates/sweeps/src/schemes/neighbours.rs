//! Which codebook beams are near a direction: the nearest beam, and the window of beams around one (by rank along u for a ULA, by distance in (u, v) for a UPA).
/// The codebook's directions, indexed for neighbourhood queries.
#[derive(Debug, Clone)]
pub struct Neighbours {
    dirs: Vec<[f64; 2]>,
    /// Beams in increasing u, and each beam's place in that order.
    order: Vec<usize>,
    rank: Vec<usize>,
    planar: bool,
}

impl Neighbours {
    pub fn new(dirs: &[[f64; 2]]) -> Self {
        let mut order: Vec<usize> = (0..dirs.len()).collect();
        order.sort_by(|&a, &b| dirs[a][0].total_cmp(&dirs[b][0]));
        let mut rank = vec![0; dirs.len()];
        for (r, &k) in order.iter().enumerate() {
            rank[k] = r;
        }
        let planar = dirs.iter().any(|d| d[1] != dirs[0][1]);
        Neighbours { dirs: dirs.to_vec(), order, rank, planar }
    }

    pub fn len(&self) -> usize {
        self.dirs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.dirs.is_empty()
    }

    pub fn dir(&self, k: usize) -> [f64; 2] {
        self.dirs[k]
    }

    fn dist2(&self, k: usize, uv: [f64; 2]) -> f64 {
        let d = self.dirs[k];
        (d[0] - uv[0]).powi(2) + if self.planar { (d[1] - uv[1]).powi(2) } else { 0.0 }
    }

    /// The beam nearest `uv`.
    pub fn nearest(&self, uv: [f64; 2]) -> usize {
        (0..self.dirs.len()).fold(0, |b, k| if self.dist2(k, uv) < self.dist2(b, uv) { k } else { b })
    }

    /// The beams within `w` steps of `k`: 2w+1 by rank along u (a ULA), or
    /// the (2w+1)² nearest in (u, v) (a UPA); clipped at the codebook's edges.
    pub fn window(&self, k: usize, w: usize) -> Vec<usize> {
        if self.planar {
            let mut all: Vec<usize> = (0..self.dirs.len()).collect();
            let c = self.dirs[k];
            all.sort_by(|&a, &b| self.dist2(a, c).total_cmp(&self.dist2(b, c)));
            all.truncate((2 * w + 1).pow(2));
            return all;
        }
        let r = self.rank[k];
        let (lo, hi) = (r.saturating_sub(w), (r + w).min(self.order.len() - 1));
        self.order[lo..=hi].to_vec()
    }

    /// The next beam along u beyond `k` on the side `up` (a ULA), if any.
    pub fn step(&self, k: usize, up: bool) -> Option<usize> {
        let r = self.rank[k];
        if up {
            self.order.get(r + 1).copied()
        } else {
            r.checked_sub(1).map(|r| self.order[r])
        }
    }

    /// Whether the beams spread in v too (a UPA's codebook).
    pub fn is_planar(&self) -> bool {
        self.planar
    }

    /// The median step between consecutive beams along u.
    pub fn spacing(&self) -> f64 {
        let mut s: Vec<f64> = self.order.windows(2).map(|w| self.dirs[w[1]][0] - self.dirs[w[0]][0]).filter(|x| *x > 0.0).collect();
        s.sort_by(f64::total_cmp);
        s.get(s.len() / 2).copied().unwrap_or(0.1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_by_rank() {
        let d: Vec<[f64; 2]> = [0.3, -0.1, 0.1, -0.3].iter().map(|&u| [u, 0.0]).collect();
        let n = Neighbours::new(&d);
        assert_eq!(n.nearest([0.12, 0.0]), 2);
        assert_eq!(n.window(2, 1), vec![1, 2, 0]);
        assert_eq!(n.window(3, 1), vec![3, 1]);
        assert_eq!(n.step(0, true), None);
        assert_eq!(n.step(0, false), Some(2));
        assert!((n.spacing() - 0.2).abs() < 1e-12);
    }
}
