//! The dataset front end: answers, for the current sample only, the codebook beams a scheme asks for (each read is a pilot), never a power nobody asked for, never a later sample; and the core `FrontEnd` port over it for schemes that steer by direction.
use crate::format::Dataset;
use uavbeam_core::array::Beam;
use uavbeam_core::frontend::{FrontEnd, FrontEndError, Measurement, SteerAck};

/// A causal cursor over a dataset.
#[derive(Debug)]
pub struct DatasetFrontEnd<'a> {
    data: &'a Dataset,
    cursor: usize,
    reads: u64,
    reads_here: usize,
}

impl<'a> DatasetFrontEnd<'a> {
    /// At the first sample.
    pub fn new(data: &'a Dataset) -> Self {
        DatasetFrontEnd { data, cursor: 0, reads: 0, reads_here: 0 }
    }

    /// The current sample's index.
    pub fn index(&self) -> usize {
        self.cursor
    }

    pub fn beams(&self) -> usize {
        self.data.beams
    }

    /// Move to the next sample; `false` at the end.
    pub fn advance(&mut self) -> bool {
        if self.cursor + 1 >= self.data.samples.len() {
            return false;
        }
        self.cursor += 1;
        self.reads_here = 0;
        true
    }

    /// The measured power of each asked beam (0-based) at the current sample.
    pub fn read(&mut self, beams: &[usize]) -> Result<Vec<f64>, FrontEndError> {
        let p = &self.data.samples[self.cursor].power;
        let out = beams
            .iter()
            .map(|&k| p.get(k).copied().ok_or_else(|| FrontEndError::Refused(format!("beam {} is not in the {}-beam codebook", k + 1, p.len()))))
            .collect::<Result<Vec<_>, _>>()?;
        self.reads += beams.len() as u64;
        self.reads_here += beams.len();
        Ok(out)
    }

    /// Beams read so far, and at this sample.
    pub fn reads(&self) -> u64 {
        self.reads
    }

    pub fn reads_here(&self) -> usize {
        self.reads_here
    }
}

/// The core port over the dataset: a `Beam` must point at a codebook
/// direction (within 1e-9); magnitudes are √power. `steer` reports the
/// selected beam's power against the sample's strongest as the achieved
/// gain (the scoring's view, not the scheme's).
pub struct CodebookPort<'f, 'a> {
    pub fe: &'f mut DatasetFrontEnd<'a>,
    pub directions: &'f [[f64; 2]],
    pub t: f64,
}

impl CodebookPort<'_, '_> {
    fn index_of(&self, b: &Beam) -> Result<usize, FrontEndError> {
        self.directions
            .iter()
            .position(|d| (d[0] - b.u).abs() < 1e-9 && (d[1] - b.v).abs() < 1e-9)
            .ok_or_else(|| FrontEndError::Refused(format!("beam ({:.6}, {:.6}) is not a codebook direction: the data holds no power for it", b.u, b.v)))
    }
}

impl FrontEnd for CodebookPort<'_, '_> {
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        let idx = beams.iter().map(|b| self.index_of(b)).collect::<Result<Vec<_>, _>>()?;
        let p = self.fe.read(&idx)?;
        Ok(Measurement { t: self.t, magnitudes: p.into_iter().map(f64::sqrt).collect(), noise_var: None })
    }

    fn steer(&mut self, beam: &Beam) -> Result<SteerAck, FrontEndError> {
        let k = self.index_of(beam)?;
        let p = &self.fe.data.samples[self.fe.cursor].power;
        let best = p.iter().cloned().fold(0.0, f64::max);
        Ok(SteerAck { t: self.t, gain_achieved: (best > 0.0).then(|| p[k] / best), se_achieved: None })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::format::Sample;
    use uavbeam_core::array::Phases;

    fn data() -> Dataset {
        let s = |t: f64, p: Vec<f64>| Sample { t, pos_enu: [0.0, 0.0, 10.0], speed_mps: None, heading_deg: None, pitch_deg: None, roll_deg: None, power: p };
        Dataset { samples: vec![s(0.0, vec![1.0, 2.0, 3.0]), s(0.1, vec![4.0, 5.0, 6.0])], beams: 3, ignored_columns: vec![], skipped: Default::default() }
    }

    #[test]
    fn reads_count_and_stay_on_the_sample() {
        let d = data();
        let mut fe = DatasetFrontEnd::new(&d);
        assert_eq!(fe.read(&[2, 0]).unwrap(), vec![3.0, 1.0]);
        assert!(fe.read(&[3]).is_err());
        assert!(fe.advance());
        assert_eq!(fe.read(&[1]).unwrap(), vec![5.0]);
        assert_eq!((fe.reads(), fe.reads_here()), (3, 1));
        assert!(!fe.advance());
    }

    #[test]
    fn port_refuses_off_codebook_beams() {
        let d = data();
        let mut fe = DatasetFrontEnd::new(&d);
        let dirs = [[-0.5, 0.0], [0.0, 0.0], [0.5, 0.0]];
        let mut port = CodebookPort { fe: &mut fe, directions: &dirs, t: 0.0 };
        let b = |u| Beam { u, v: 0.0, phases: Phases::Exact };
        let m = port.measure(&[b(0.5)]).unwrap();
        assert!((m.magnitudes[0] - 3f64.sqrt()).abs() < 1e-12);
        assert!(matches!(port.measure(&[b(0.25)]), Err(FrontEndError::Refused(_))));
        assert!((port.steer(&b(0.0)).unwrap().gain_achieved.unwrap() - 2.0 / 3.0).abs() < 1e-12);
    }
}
