//! Scoring on measured data (SPEC §10): per sample the power lost by the selected beam against the sample's strongest (dB), top-1 / top-3, beams read; summarised as mean, p95 and rates.
use serde::Serialize;

/// Accumulates one scheme's samples.
#[derive(Debug, Clone, Default)]
pub struct Scorer {
    loss_db: Vec<f64>,
    top1: u64,
    top3: u64,
    reads: u64,
}

/// One scheme's score.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Score {
    pub scheme: String,
    pub samples: usize,
    pub mean_loss_db: f64,
    pub p95_loss_db: f64,
    pub top1: f64,
    pub top3: f64,
    /// Beams read per sample, calibration included.
    pub reads_per_sample: f64,
    /// Of which the calibration's full sweeps.
    pub calibration_reads_per_sample: f64,
}

/// The loss of beam `sel` at a sample, and its rank (0 = strongest).
pub fn loss_and_rank(power: &[f64], sel: usize) -> (f64, usize) {
    let best = power.iter().cloned().fold(0.0, f64::max);
    let p = power[sel];
    let loss = if best <= 0.0 {
        0.0
    } else if p <= 0.0 {
        // A beam that measured nothing against one that measured something:
        // the data's dynamic range is the honest bound; 60 dB stands for it.
        60.0
    } else {
        10.0 * (best / p).log10()
    };
    let rank = power.iter().filter(|&&q| q > p).count();
    (loss, rank)
}

impl Scorer {
    pub fn push(&mut self, power: &[f64], sel: usize, reads: usize) {
        let (loss, rank) = loss_and_rank(power, sel);
        self.loss_db.push(loss);
        self.top1 += u64::from(rank == 0);
        self.top3 += u64::from(rank < 3);
        self.reads += reads as u64;
    }

    pub fn finish(mut self, scheme: String, calibration_reads: u64) -> Score {
        let n = self.loss_db.len().max(1);
        let mean = self.loss_db.iter().sum::<f64>() / n as f64;
        self.loss_db.sort_by(f64::total_cmp);
        let p95 = self.loss_db.get(((0.95 * n as f64).ceil() as usize).saturating_sub(1)).copied().unwrap_or(0.0);
        Score {
            scheme,
            samples: self.loss_db.len(),
            mean_loss_db: mean,
            p95_loss_db: p95,
            top1: self.top1 as f64 / n as f64,
            top3: self.top3 as f64 / n as f64,
            reads_per_sample: self.reads as f64 / n as f64,
            calibration_reads_per_sample: calibration_reads as f64 / n as f64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn loss_rank_and_summary() {
        let p = [1.0, 10.0, 5.0, 2.0];
        assert_eq!(loss_and_rank(&p, 1), (0.0, 0));
        let (l, r) = loss_and_rank(&p, 3);
        assert!((l - 6.9897).abs() < 1e-4 && r == 2);
        let mut s = Scorer::default();
        s.push(&p, 1, 4);
        s.push(&p, 0, 2);
        let sc = s.finish("x".into(), 4);
        assert_eq!((sc.top1, sc.top3, sc.reads_per_sample), (0.5, 0.5, 3.0));
        assert!((sc.mean_loss_db - 5.0).abs() < 1e-9 && (sc.p95_loss_db - 10.0).abs() < 1e-9);
    }
}
