//! `SlotFrontEnd`: a vehicle's front end as the worker hands it to the tracker — rounds bounded by the time left in the block's slot, and counts of what the front end did (for the status line's `frontend` health).
//!
//! The worker arms it with the block's slot end (start + T_p). Before each
//! measurement round it predicts the round's latency from the recent ones
//! and, if the round would end past the slot end less the reserve (the
//! data-beam steer and the compute after the last round), says
//! [`FrontEndError::OutOfTime`] without sending: a scheme then keeps what it
//! has measured. A front end answering in 1–2 ms would otherwise make every
//! block of a 10-round scheme miss its deadline.
use std::time::{Duration, Instant};
use uavbeam_core::array::Beam;
use uavbeam_core::frontend::{FrontEnd, FrontEndError, Measurement, SteerAck};

/// Successful rounds whose latencies predict the next one (the largest counts).
const RECENT_ROUNDS: usize = 8;

/// What a front end did, counted since the last [`SlotFrontEnd::take_counts`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(default)]
pub struct FrontEndCounts {
    /// Requests answered (measure rounds and steers).
    pub ok: u64,
    pub timeouts: u64,
    /// Replies rejected: undecodable, wrong length, NaN/negative magnitudes.
    pub malformed: u64,
    /// Requests the front end refused (an error reply).
    pub refused: u64,
    pub io: u64,
    /// Rounds not sent because they would not have finished in the slot.
    pub out_of_time: u64,
}

impl FrontEndCounts {
    /// Failed requests (everything but `ok` and `out_of_time`).
    pub fn errors(&self) -> u64 {
        self.timeouts + self.malformed + self.refused + self.io
    }

    pub fn add(&mut self, o: &FrontEndCounts) {
        self.ok += o.ok;
        self.timeouts += o.timeouts;
        self.malformed += o.malformed;
        self.refused += o.refused;
        self.io += o.io;
        self.out_of_time += o.out_of_time;
    }

    fn count(&mut self, e: &FrontEndError) {
        match e {
            FrontEndError::Timeout(_) => self.timeouts += 1,
            FrontEndError::Malformed(_) => self.malformed += 1,
            FrontEndError::Refused(_) => self.refused += 1,
            FrontEndError::Io(_) => self.io += 1,
            FrontEndError::OutOfTime => self.out_of_time += 1,
        }
    }
}

pub struct SlotFrontEnd {
    inner: Box<dyn FrontEnd + Send>,
    /// A round must end by this (slot end − reserve − steer); `None`: unbounded.
    round_deadline: Option<Instant>,
    /// Compute left after the last round (position update, publishing the report).
    reserve: Duration,
    recent: [Duration; RECENT_ROUNDS],
    next: usize,
    /// Latency of the recent steers (the largest of the last one and a decaying max).
    steer: Duration,
    counts: FrontEndCounts,
    /// The latest failure, for the operator's log line.
    pub last_error: Option<FrontEndError>,
}

impl SlotFrontEnd {
    pub fn new(inner: Box<dyn FrontEnd + Send>, reserve: Duration) -> Self {
        SlotFrontEnd {
            inner,
            round_deadline: None,
            reserve,
            recent: [Duration::ZERO; RECENT_ROUNDS],
            next: 0,
            steer: Duration::ZERO,
            counts: FrontEndCounts::default(),
            last_error: None,
        }
    }

    /// The next block's slot ends at `slot_end`.
    pub fn arm(&mut self, slot_end: Instant) {
        self.round_deadline = Some(slot_end.checked_sub(self.reserve + self.steer).unwrap_or(slot_end));
    }

    /// The latency the next round is expected to take.
    pub fn round_estimate(&self) -> Duration {
        self.recent.iter().copied().max().unwrap_or_default()
    }

    /// The counts since the last call (and zero them).
    pub fn take_counts(&mut self) -> FrontEndCounts {
        std::mem::take(&mut self.counts)
    }

    fn failed(&mut self, e: FrontEndError) -> FrontEndError {
        self.counts.count(&e);
        self.last_error = Some(e.clone());
        e
    }
}

/// Whether a reply's magnitudes can be used (the tracker checks the same;
/// checked here too so the rejection is counted as the front end's).
fn check(m: &Measurement, beams: usize) -> Result<(), FrontEndError> {
    if m.magnitudes.len() != beams {
        return Err(FrontEndError::Malformed(format!("asked for {beams} beams, got {} magnitudes", m.magnitudes.len())));
    }
    match m.magnitudes.iter().find(|y| !y.is_finite() || **y < 0.0) {
        Some(bad) => Err(FrontEndError::Malformed(format!("magnitude {bad} is not a finite non-negative number"))),
        None => Ok(()),
    }
}

impl FrontEnd for SlotFrontEnd {
    fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
        let t0 = Instant::now();
        if self.round_deadline.is_some_and(|d| t0 + self.round_estimate() > d) {
            self.counts.out_of_time += 1;
            // Forget the oldest latency: one slow round (a preempted thread)
            // must not keep every later round from being sent.
            self.recent[self.next] = Duration::ZERO;
            self.next = (self.next + 1) % RECENT_ROUNDS;
            return Err(FrontEndError::OutOfTime);
        }
        let m = self.inner.measure(beams).map_err(|e| self.failed(e))?;
        check(&m, beams.len()).map_err(|e| self.failed(e))?;
        self.recent[self.next] = t0.elapsed();
        self.next = (self.next + 1) % RECENT_ROUNDS;
        self.counts.ok += 1;
        Ok(m)
    }

    fn steer(&mut self, beam: &Beam) -> Result<SteerAck, FrontEndError> {
        let t0 = Instant::now();
        let ack = self.inner.steer(beam).map_err(|e| self.failed(e))?;
        // A slow steer raises the reserve at once; a fast one lowers it slowly.
        let took = t0.elapsed();
        self.steer = took.max(self.steer.mul_f64(0.9));
        self.counts.ok += 1;
        Ok(ack)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Answers after `delay` (a busy wait: sleeps overshoot on a loaded CI).
    struct Slow {
        delay: Duration,
        nan: bool,
    }

    impl FrontEnd for Slow {
        fn measure(&mut self, beams: &[Beam]) -> Result<Measurement, FrontEndError> {
            let t0 = Instant::now();
            while t0.elapsed() < self.delay {
                std::hint::spin_loop();
            }
            let y = if self.nan { f64::NAN } else { 1.0 };
            Ok(Measurement { t: 0.0, magnitudes: vec![y; beams.len()], noise_var: None })
        }
        fn steer(&mut self, _: &Beam) -> Result<SteerAck, FrontEndError> {
            Ok(SteerAck::default())
        }
    }

    #[test]
    fn rounds_stop_before_the_slot_ends_and_errors_are_counted() {
        let mut fe = SlotFrontEnd::new(Box::new(Slow { delay: Duration::from_millis(2), nan: false }), Duration::from_millis(1));
        let start = Instant::now();
        fe.arm(start + Duration::from_millis(10));
        let b = [Beam::exact(0.1, 0.2)];
        let mut rounds = 0;
        while fe.measure(&b).is_ok() {
            rounds += 1;
            assert!(rounds < 10, "never out of time");
        }
        // Rounds of 2 ms by 9 ms (slot less the reserve): four fit, the
        // fifth is refused before sending. (Margins for a preempted thread.)
        // (A preempted round, longer than predicted, may still overrun: the
        // bound is on what is sent, judged only when no round overran.)
        if fe.round_estimate() < Duration::from_micros(2500) {
            assert!(start.elapsed() <= Duration::from_micros(9500), "{:?}", start.elapsed());
        }
        assert!((2..=4).contains(&rounds), "{rounds} rounds");
        let c = fe.take_counts();
        assert_eq!((c.ok, c.out_of_time, c.errors()), (rounds, 1, 0));
        // Re-armed for the next slot it measures again.
        fe.arm(Instant::now() + Duration::from_millis(10));
        assert!(fe.measure(&b).is_ok());
        // A spike (one 20 ms round) is forgotten after RECENT_ROUNDS refusals.
        fe.recent[0] = Duration::from_millis(20);
        let refused = (0..2 * RECENT_ROUNDS)
            .take_while(|_| {
                fe.arm(Instant::now() + Duration::from_millis(10));
                fe.measure(&b).is_err()
            })
            .count();
        assert!(refused <= RECENT_ROUNDS, "{refused} rounds refused after one spike");

        let mut bad = SlotFrontEnd::new(Box::new(Slow { delay: Duration::ZERO, nan: true }), Duration::ZERO);
        assert!(matches!(bad.measure(&b), Err(FrontEndError::Malformed(_))));
        assert_eq!(bad.take_counts().malformed, 1);
        assert_eq!(bad.take_counts(), FrontEndCounts::default());
    }
}
