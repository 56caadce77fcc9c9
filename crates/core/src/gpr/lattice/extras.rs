//! The off-lattice training points that border the lattice system (their Schur-complement factor and cached products).

/// Off-lattice training points bordering the lattice system.
#[derive(Debug, Clone, Default)]
pub(super) struct Extras {
    pub(super) x: Vec<[f64; 2]>,
    pub(super) y: Vec<f64>,
    /// B̃ columns: (Qu⊗Qv)ᵀ k(X_L, x_k), m × N.
    pub(super) bt: Vec<f64>,
    /// W̃ = B̃ / S, m × N.
    pub(super) wt: Vec<f64>,
    /// Packed Cholesky factor of the Schur complement.
    pub(super) lc: Vec<f64>,
    /// Weights of the extras in α (α_E = Sc⁻¹ r).
    pub(super) c: Vec<f64>,
    /// Scratch r = y_E − offset − B̃ᵀ α̃0.
    pub(super) r: Vec<f64>,
    /// B̃_kᵀ (Ỹ/S) and B̃_kᵀ (1̃/S) per extra, so r needs no N-long dot
    /// products when the offset moves (r_k = y_k − m − (p_k − m q_k)).
    pub(super) p: Vec<f64>,
    pub(super) q: Vec<f64>,
}

impl Extras {
    pub(super) fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.bt.clear();
        self.wt.clear();
        self.lc.clear();
        self.c.clear();
        self.r.clear();
        self.p.clear();
        self.q.clear();
    }
    pub(super) fn m(&self) -> usize {
        self.x.len()
    }
}
