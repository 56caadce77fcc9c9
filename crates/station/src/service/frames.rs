//! The live frame schedule: one [`FrameScheduler`] shared by the tracker workers — each vehicle's block asks it for its pilot allowance and reports what it spent, frames roll on the block clock, and the station reads each vehicle's share and the array's air-time split.
//!
//! Frame f covers [epoch + f·T_p, epoch + (f+1)·T_p); a vehicle's block
//! belongs to the frame its slot starts in (every vehicle has one block a
//! period). The first block of frame f+2 closes frame f (a block of f may
//! still run, on another worker, after one of f+1 began): its data symbols
//! are shared among the vehicles that ran in it. The lock is held for
//! microseconds (no I/O under it).
use std::collections::BTreeMap;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};
use uavbeam_core::array::Upa;
use uavbeam_core::schedule::{AirSplit, Allocation, FrameParams, FramePlan, FrameScheduler, Served};
use uavbeam_core::vehicle::VehicleKey;

struct Open {
    index: u64,
    plan: FramePlan<VehicleKey>,
    served: Vec<Served<VehicleKey>>,
}

struct State {
    sched: FrameScheduler<VehicleKey>,
    /// Vehicles the workers track (those a frame is planned for).
    tracked: Vec<VehicleKey>,
    /// The frames blocks may still report into: the newest and the one
    /// before it (a block of frame f can run on another worker after a
    /// block of f+1 has begun), oldest first.
    open: Vec<Open>,
    /// The last closed frame's allocations and split.
    last: BTreeMap<VehicleKey, Allocation<VehicleKey>>,
    split: AirSplit,
    frames: u64,
}

/// The schedule, shared by the workers and the station.
#[derive(Clone)]
pub struct SharedFrames {
    state: Arc<Mutex<State>>,
    pub params: FrameParams,
    pub symbols: usize,
    epoch: Instant,
    period: Duration,
}

/// What the station shows of the schedule.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AirStatus {
    pub split: AirSplit,
    pub frames: u64,
    pub tracked: usize,
}

impl SharedFrames {
    pub fn new(params: FrameParams, upa: Upa, symbols: usize, epoch: Instant, period: Duration) -> Self {
        let state = State { sched: FrameScheduler::new(params, upa, symbols), tracked: Vec::new(), open: Vec::new(), last: BTreeMap::new(), split: AirSplit::default(), frames: 0 };
        SharedFrames { state: Arc::new(Mutex::new(state)), params, symbols, epoch, period }
    }

    fn lock(&self) -> MutexGuard<'_, State> {
        // A worker that panicked under the lock left plain numbers behind.
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Whether the array has room for one more vehicle (its minimum share);
    /// if so it is tracked from now on.
    pub fn admit(&self, key: VehicleKey) -> bool {
        let mut s = self.lock();
        if s.tracked.contains(&key) {
            return true;
        }
        if s.tracked.len() >= self.params.max_vehicles() {
            return false;
        }
        s.tracked.push(key);
        true
    }

    /// The vehicle is no longer tracked.
    pub fn forget(&self, key: VehicleKey) {
        let mut s = self.lock();
        s.tracked.retain(|k| *k != key);
        s.sched.forget(key);
        s.last.remove(&key);
    }

    fn index(&self, slot_start: Instant) -> u64 {
        (slot_start.saturating_duration_since(self.epoch).as_nanos() / self.period.as_nanos().max(1)) as u64
    }

    /// Close the frames older than `index − 1`, and open `index` if it is new.
    fn roll(&self, s: &mut State, index: u64) {
        while s.open.first().is_some_and(|o| o.index + 1 < index) {
            let o = s.open.remove(0);
            let f = s.sched.finish(o.plan, &o.served);
            s.last = f.allocations.iter().map(|a| (a.key, *a)).collect();
            s.split = f.split;
            s.frames += 1;
        }
        if s.open.last().is_none_or(|o| o.index < index) {
            let tracked = s.tracked.clone();
            let plan = s.sched.begin(&tracked);
            s.open.push(Open { index, plan, served: Vec::new() });
        }
    }

    /// Pilots the vehicle may measure in the block whose slot starts at `slot_start`.
    pub fn allowance(&self, key: VehicleKey, slot_start: Instant) -> usize {
        let index = self.index(slot_start);
        let mut s = self.lock();
        self.roll(&mut s, index);
        match s.open.iter().find(|o| o.index == index) {
            Some(o) => o.plan.allowance(key),
            // A block more than a frame late (the worker fell behind): no pilots.
            None => 0,
        }
    }

    /// What the vehicle's block spent and expects; its share of the last
    /// closed frame (two frames back: the one before is still open).
    pub fn served(&self, slot_start: Instant, served: Served<VehicleKey>) -> Option<Allocation<VehicleKey>> {
        let index = self.index(slot_start);
        let mut s = self.lock();
        if let Some(o) = s.open.iter_mut().find(|o| o.index == index) {
            o.plan.spend(served.key, served.pilots);
            o.served.push(served);
        }
        s.last.get(&served.key).copied()
    }

    pub fn status(&self) -> AirStatus {
        let s = self.lock();
        AirStatus { split: s.split, frames: s.frames, tracked: s.tracked.len() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_roll_on_the_block_clock_and_admission_holds_min_share() {
        let epoch = Instant::now();
        let tp = Duration::from_millis(10);
        // Room for ⌊1/0.4⌋ = 2; their floors (2 × 448) leave 224 pilot symbols.
        let params = FrameParams { min_share: 0.4, ..FrameParams::default() };
        let f = SharedFrames::new(params, Upa::new(8, 8), 1120, epoch, tp);
        let (a, b, c) = (VehicleKey { sysid: 1, compid: 1 }, VehicleKey { sysid: 2, compid: 1 }, VehicleKey { sysid: 3, compid: 1 });
        assert!(f.admit(a) && f.admit(b));
        assert!(!f.admit(c), "two vehicles of min_share 0.4 fill an analog array");
        let served = |key, pilots| Served { key, pilots, se: 8.0, uv: [0.0, 0.0] };
        for frame in 0..3u32 {
            let t = epoch + tp * frame + Duration::from_millis(1);
            assert!(f.allowance(a, t) > 0);
            let share = f.served(t, served(a, 4));
            assert!(f.allowance(b, t + Duration::from_millis(3)) > 0);
            f.served(t + Duration::from_millis(3), served(b, 0));
            if frame > 1 {
                let s = share.expect("a share of the frame before the previous");
                assert!((s.share - (1120.0 - 4.0) / 2.0 / 1120.0).abs() < 1e-3, "{s:?}");
            }
        }
        assert_eq!(f.status().frames, 1);

        assert_eq!(f.status().split.pilots, 4);
        f.forget(a);
        assert!(f.admit(c));
    }

    /// A block of frame f that runs (on another worker) after a block of
    /// f+1 began still gets its allowance in f and counts there.
    #[test]
    fn a_late_block_of_the_previous_frame_is_still_scheduled() {
        let epoch = Instant::now();
        let tp = Duration::from_millis(10);
        let f = SharedFrames::new(FrameParams::default(), Upa::new(8, 8), 1120, epoch, tp);
        let (a, b) = (VehicleKey { sysid: 1, compid: 1 }, VehicleKey { sysid: 2, compid: 1 });
        assert!(f.admit(a) && f.admit(b));
        let served = |key, pilots| Served { key, pilots, se: 8.0, uv: [0.0, 0.0] };
        let (f0_late, f1_early) = (epoch + Duration::from_millis(9), epoch + tp + Duration::from_micros(100));
        assert!(f.allowance(a, epoch) > 0);
        f.served(epoch, served(a, 0));
        assert!(f.allowance(a, f1_early) > 0);
        f.served(f1_early, served(a, 0));
        assert!(f.allowance(b, f0_late) > 0, "frame 0 is still open");
        f.served(f0_late, served(b, 7));
        // Frame 2 closes frame 0, with b's 7 pilots in it.
        assert!(f.allowance(a, epoch + tp * 2) > 0);
        assert_eq!((f.status().frames, f.status().split.pilots), (1, 7));
    }
}
