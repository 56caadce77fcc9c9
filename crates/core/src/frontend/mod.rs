//! The `FrontEnd` port — the array as the tracker sees it: measure a batch of beams, steer the data beam.
//!
//! The in-process simulator ([`sim::SimFrontEnd`]) and the truth-driven
//! [`emulator::Emulator`] implement it here; the station crate adapts it to a
//! front-end process (UDP client — the bundled emulator, or hardware).
use crate::array::Beam;
use evidence::PilotEvidence;

pub mod emulator;
pub mod evidence;
pub mod fake;
pub mod geometry;
pub mod sim;

/// Magnitudes of a measured batch of beams, in request order.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement {
    /// Time of the measurement (s, the tracker's clock).
    pub t: f64,
    pub magnitudes: Vec<f64>,
    /// The receiver's noise variance per element (σ²), if it knows it
    /// (a real receiver calibrates its noise floor; the simulator knows it).
    pub noise_var: Option<f64>,
}

/// Acknowledgement of a data-beam steer. A simulator also reports what the
/// beam achieved against the truth; hardware reports `None`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct SteerAck {
    pub t: f64,
    pub gain_achieved: Option<f64>,
    pub se_achieved: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum FrontEndError {
    #[error("front end timed out after {0} ms")]
    Timeout(u64),
    #[error("front end reply malformed: {0}")]
    Malformed(String),
    #[error("front end refused the request: {0}")]
    Refused(String),
    #[error("front end I/O error: {0}")]
    Io(String),
    /// The next measurement round cannot finish inside the block's slot
    /// (said by a front end that knows its slot deadline, before sending):
    /// a scheme stops measuring and uses what it has.
    #[error("no time left in the slot for another measurement round")]
    OutOfTime,
}

/// What the tracker needs from an array front end.
pub trait FrontEnd {
    /// Measure the pilot magnitude of each beam (one pilot per beam).
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError>;
    /// Steer the data beam.
    fn steer(&mut self, beam: &Beam) -> Result<SteerAck, FrontEndError>;
}

/// Wraps a front end and counts the pilots it spends, so that no scheme has
/// to (or can) report its own pilot count.
pub struct CountingFrontEnd<'a> {
    inner: &'a mut dyn FrontEnd,
    pub pilots: usize,
    pub batches: usize,
    pub noise_var: Option<f64>,
    pub last_t: Option<f64>,
    /// What the pilots showed (for the tracker's integrity checks).
    pub evidence: PilotEvidence,
    /// Every pilot: its beam (u, v) and magnitude, in measurement order.
    pub measured: Vec<([f64; 2], f64)>,
}

impl<'a> CountingFrontEnd<'a> {
    pub fn new(inner: &'a mut dyn FrontEnd) -> Self {
        CountingFrontEnd { inner, pilots: 0, batches: 0, noise_var: None, last_t: None, evidence: Default::default(), measured: Vec::new() }
    }
}

impl FrontEnd for CountingFrontEnd<'_> {
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        let m = self.inner.measure(beams)?;
        if m.magnitudes.len() != beams.len() {
            return Err(FrontEndError::Malformed(format!(
                "asked for {} beams, got {} magnitudes",
                beams.len(),
                m.magnitudes.len()
            )));
        }
        if let Some(bad) = m.magnitudes.iter().find(|y| !y.is_finite() || **y < 0.0) {
            return Err(FrontEndError::Malformed(format!("magnitude {bad} is not a finite non-negative number")));
        }
        self.pilots += beams.len();
        self.batches += 1;
        self.evidence.observe(beams.iter().map(|b| [b.u, b.v]), &m.magnitudes, m.noise_var);
        self.measured.extend(beams.iter().zip(&m.magnitudes).map(|(b, y)| ([b.u, b.v], *y)));
        if m.noise_var.is_some() {
            self.noise_var = m.noise_var;
        }
        self.last_t = Some(m.t);
        Ok(m)
    }

    fn steer(&mut self, beam: &Beam) -> Result<SteerAck, FrontEndError> {
        self.inner.steer(beam)
    }
}
