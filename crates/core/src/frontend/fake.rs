//! Test front ends for scheme and tracker tests, unit and integration alike (so not `#[cfg(test)]`): the array's own pattern toward a UAV at a known direction, and a recorder that logs what a scheme asked for and can corrupt one reply.
//!
//! Nothing in the service uses them. A scheme's unit test drives
//! `Recorder<PatternFrontEnd>`; an integration test wraps the simulator,
//! `Recorder<SimFrontEnd>`, to inject a [`Fault`].
use super::{FrontEnd, FrontEndError, Measurement, SteerAck};
use crate::array::{Beam, Upa};
use num_complex::Complex64;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::ops::{Deref, DerefMut};

/// Pilots of a UAV at `truth`: |c(beam, truth)|·`amp`, plus complex
/// Gaussian noise of std `noise` when it is > 0; all zero while `blank`.
/// No noise variance is reported.
#[derive(Debug, Clone)]
pub struct PatternFrontEnd {
    pub upa: Upa,
    pub truth: [f64; 2],
    pub amp: f64,
    pub noise: f64,
    pub blank: bool,
    rng: ChaCha8Rng,
}

impl PatternFrontEnd {
    /// Noise-free pilots of unit amplitude.
    pub fn new(upa: Upa, truth: [f64; 2]) -> Self {
        Self::noisy(upa, truth, 0.0, 0)
    }

    /// Pilots with complex noise of std `noise`, seeded.
    pub fn noisy(upa: Upa, truth: [f64; 2], noise: f64, seed: u64) -> Self {
        PatternFrontEnd { upa, truth, amp: 1.0, noise, blank: false, rng: ChaCha8Rng::seed_from_u64(seed) }
    }
}

impl FrontEnd for PatternFrontEnd {
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        let magnitudes = beams
            .iter()
            .map(|b| {
                if self.blank {
                    return 0.0;
                }
                let c = self.upa.coupling(b, self.truth[0], self.truth[1]) * self.amp;
                let n = if self.noise > 0.0 {
                    let re: f64 = StandardNormal.sample(&mut self.rng);
                    let im: f64 = StandardNormal.sample(&mut self.rng);
                    Complex64::new(re, im) * (self.noise / 2f64.sqrt())
                } else {
                    Complex64::new(0.0, 0.0)
                };
                (c + n).norm()
            })
            .collect();
        Ok(Measurement { t: 0.0, magnitudes, noise_var: None })
    }

    fn steer(&mut self, _beam: &Beam) -> Result<SteerAck, FrontEndError> {
        Ok(SteerAck::default())
    }
}

/// A corruption of one measurement reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    Error,
    Nan,
    Short,
    Long,
    Empty,
    Negative,
    Infinite,
    // Valid but degenerate: must not panic; an estimate or an error are both fine.
    Zeros,
    Huge,
    Tiny,
    NoiseNan,
    NoiseNegative,
    NoiseInfinite,
}

impl Fault {
    pub const ALL: [Fault; 13] = [
        Fault::Error,
        Fault::Nan,
        Fault::Short,
        Fault::Long,
        Fault::Empty,
        Fault::Negative,
        Fault::Infinite,
        Fault::Zeros,
        Fault::Huge,
        Fault::Tiny,
        Fault::NoiseNan,
        Fault::NoiseNegative,
        Fault::NoiseInfinite,
    ];

    /// Whether the corrupted reply is invalid (the tracker must refuse it).
    pub fn invalid(self) -> bool {
        matches!(self, Fault::Error | Fault::Nan | Fault::Short | Fault::Long | Fault::Empty | Fault::Negative | Fault::Infinite)
    }

    /// Corrupt `m` (or fail the call outright).
    pub fn apply(self, mut m: Measurement) -> Result<Measurement, FrontEndError> {
        let y = &mut m.magnitudes;
        match self {
            Fault::Error => return Err(FrontEndError::Timeout(20)),
            Fault::Nan => {
                let mid = y.len() / 2;
                y[mid] = f64::NAN;
            }
            Fault::Short => {
                y.pop();
            }
            Fault::Long => y.push(1.0),
            Fault::Empty => y.clear(),
            Fault::Negative => y[0] = -1.0,
            Fault::Infinite => y[0] = f64::INFINITY,
            Fault::Zeros => y.iter_mut().for_each(|v| *v = 0.0),
            Fault::Huge => y.iter_mut().for_each(|v| *v *= 1e300),
            Fault::Tiny => y.iter_mut().for_each(|v| *v *= 1e-310),
            Fault::NoiseNan => m.noise_var = Some(f64::NAN),
            Fault::NoiseNegative => m.noise_var = Some(-1.0),
            Fault::NoiseInfinite => m.noise_var = Some(f64::INFINITY),
        }
        Ok(m)
    }
}

/// Wraps a front end: logs the beams of every measurement call and can
/// corrupt one reply ([`Recorder::arm`]). Derefs to the wrapped front end,
/// so a test moves the truth through it.
#[derive(Debug, Clone)]
pub struct Recorder<F> {
    pub inner: F,
    /// Beams per `measure` call, in order.
    pub calls: Vec<usize>,
    /// The call (index into `calls`) whose reply is corrupted, and how.
    fault: Option<(usize, Fault)>,
    /// The armed fault was applied.
    pub fired: bool,
}

impl<F> Recorder<F> {
    pub fn new(inner: F) -> Self {
        Recorder { inner, calls: Vec::new(), fault: None, fired: false }
    }

    /// Corrupt the reply of the `call`-th measurement from now (0: the next).
    pub fn arm(&mut self, call: usize, fault: Fault) {
        self.fault = Some((self.calls.len() + call, fault));
        self.fired = false;
    }

    pub fn disarm(&mut self) {
        self.fault = None;
    }

    /// Pilots measured so far.
    pub fn pilots(&self) -> usize {
        self.calls.iter().sum()
    }

    /// Beams of each call since call `from`.
    pub fn pilots_since(&self, from: usize) -> Vec<usize> {
        self.calls[from..].to_vec()
    }
}

impl<F> Deref for Recorder<F> {
    type Target = F;
    fn deref(&self) -> &F {
        &self.inner
    }
}

impl<F> DerefMut for Recorder<F> {
    fn deref_mut(&mut self) -> &mut F {
        &mut self.inner
    }
}

impl<F: FrontEnd> FrontEnd for Recorder<F> {
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        let call = self.calls.len();
        self.calls.push(beams.len());
        let m = self.inner.measure(beams)?;
        match self.fault {
            Some((n, fault)) if n == call => {
                self.fired = true;
                fault.apply(m)
            }
            _ => Ok(m),
        }
    }

    fn steer(&mut self, beam: &Beam) -> Result<SteerAck, FrontEndError> {
        self.inner.steer(beam)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_armed_call_alone_is_corrupted() {
        let upa = Upa::new(8, 8);
        let mut fe = Recorder::new(PatternFrontEnd::new(upa, [0.1, 0.0]));
        let beams = [Beam::exact(0.1, 0.0), Beam::exact(0.0, 0.0)];
        fe.measure(&beams).expect("clean");
        fe.arm(1, Fault::Short);
        assert_eq!(fe.measure(&beams).expect("clean").magnitudes.len(), 2);
        assert!(!fe.fired);
        assert_eq!(fe.measure(&beams).expect("short").magnitudes.len(), 1);
        assert!(fe.fired);
        assert_eq!(fe.measure(&beams).expect("clean again").magnitudes.len(), 2);
        assert_eq!((fe.pilots(), fe.pilots_since(2)), (8, vec![2, 2]));
        // On target the pattern is the array's full coupling √(NxNy).
        let y = fe.measure(&beams[..1]).expect("clean").magnitudes[0];
        assert!((y - (upa.len() as f64).sqrt()).abs() < 1e-9, "{y}");
    }
}
