//! What the station and the ownership task share: this site's candidates (the vehicles it tracks, with score and estimate), the records it saw, its serve windows, and the bus counters.
use std::collections::HashMap;
use std::sync::{Arc, Mutex, MutexGuard};
use uavbeam_core::handover::{Candidate, TrackRecord};
use uavbeam_core::vehicle::VehicleKey;

/// A vehicle's latest candidate, with when the station wrote it (µs).
#[derive(Debug, Clone, Copy)]
pub struct Fresh {
    pub candidate: Candidate,
    pub at_us: u64,
}

/// Counters of the bus, for the status line: the line schema's type.
pub use crate::publish::BusCounters;

/// The shared state (behind one mutex: written at the block rate, read at 20 Hz).
#[derive(Debug, Default)]
pub struct State {
    pub connected: bool,
    pub candidates: HashMap<VehicleKey, Fresh>,
    /// The latest record of every vehicle on the bus, with its revision.
    pub records: HashMap<VehicleKey, (TrackRecord, u64)>,
    /// Where this site may serve each vehicle: [from, until) µs of Unix time.
    pub windows: HashMap<VehicleKey, (u64, u64)>,
    pub counters: BusCounters,
}

/// A handle on the shared state.
#[derive(Debug, Clone, Default)]
pub struct Shared(Arc<Mutex<State>>);

impl Shared {
    pub fn lock(&self) -> MutexGuard<'_, State> {
        // A panic elsewhere leaves plain data: keep using it.
        self.0.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Whether this site serves `key`'s block `[t_us, t_us + len_us)`.
    pub fn serves(&self, key: VehicleKey, t_us: u64, len_us: u64) -> bool {
        uavbeam_core::handover::serves(self.lock().windows.get(&key).copied(), t_us, len_us)
    }
}
