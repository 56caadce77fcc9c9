//! What a block's pilots showed ([`PilotEvidence`]): gathered by the counting front end, judged by the tracker's integrity checks.

/// What the block's pilots showed, accumulated over its measurement rounds.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PilotEvidence {
    pub pilots: usize,
    /// Σ|r|² over the pilots.
    pub energy: f64,
    /// Largest and smallest magnitude |r| measured.
    pub max: f64,
    pub min: f64,
    /// The direction (u, v) of the beam that measured `max`.
    pub max_beam: [f64; 2],
    /// Noise variance σ² of |r|'s complex sample, when the front end says.
    pub noise_var: Option<f64>,
}

impl PilotEvidence {
    /// Add one round: its beams' directions and magnitudes.
    pub fn observe(&mut self, beams: impl IntoIterator<Item = [f64; 2]>, magnitudes: &[f64], noise_var: Option<f64>) {
        for (b, &y) in beams.into_iter().zip(magnitudes) {
            if self.pilots == 0 || y > self.max {
                self.max = y;
                self.max_beam = b;
            }
            self.min = if self.pilots == 0 { y } else { self.min.min(y) };
            self.energy += y * y;
            self.pilots += 1;
        }
        if noise_var.is_some() {
            self.noise_var = noise_var;
        }
    }
}
