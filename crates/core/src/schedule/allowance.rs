//! `AllowanceFrontEnd`: a vehicle's front end held to the pilots the frame schedule allows it — a round that would pass the allowance is not sent and the scheme is told `OutOfTime`, as when the slot's time runs out.
use crate::array::Beam;
use crate::frontend::{FrontEnd, FrontEndError, Measurement, SteerAck};

pub struct AllowanceFrontEnd<'a> {
    inner: &'a mut dyn FrontEnd,
    /// Pilots still allowed in this frame.
    pub left: usize,
    /// Pilots measured through this wrapper.
    pub used: usize,
    /// Rounds refused for want of allowance.
    pub refused_rounds: usize,
}

impl<'a> AllowanceFrontEnd<'a> {
    pub fn new(inner: &'a mut dyn FrontEnd, allowance: usize) -> Self {
        AllowanceFrontEnd { inner, left: allowance, used: 0, refused_rounds: 0 }
    }
}

impl FrontEnd for AllowanceFrontEnd<'_> {
    /// A round is sent whole or not at all: a part of a scheme's batch
    /// would be a different design the scheme did not choose.
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        if beams.len() > self.left {
            self.refused_rounds += 1;
            return Err(FrontEndError::OutOfTime);
        }
        let m = self.inner.measure(beams)?;
        self.left -= beams.len();
        self.used += beams.len();
        Ok(m)
    }

    fn steer(&mut self, beam: &Beam) -> Result<SteerAck, FrontEndError> {
        self.inner.steer(beam)
    }
}
