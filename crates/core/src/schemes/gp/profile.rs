//! Opt-in, per-thread timers of the GP schemes (for `uavbeam bench tracker`): where a block's time goes.
//! Disabled (one thread-local test per timer) unless [`start`] was called on this
//! thread.
//!
//! The core reads no clock: the caller of [`start`] passes the clock (a
//! function returning monotonic nanoseconds), so only a benchmark that asks
//! for timings pays for them.
use std::cell::{Cell, RefCell};

/// A monotonic clock in nanoseconds, supplied by the caller of [`start`].
pub type Clock = fn() -> u64;

/// Accumulated GP-scheme time on this thread since [`start`] (ns).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct GpProfile {
    /// Hyperparameter optimisation + final fit.
    pub fit_ns: u64,
    pub fits: u64,
    /// Objective evaluations the optimiser spent.
    pub fit_evals: u64,
    /// Ascent: posterior mean/gradient evaluations and bookkeeping
    /// (excluding appends and front-end measurements).
    pub ascent_ns: u64,
    pub ascent_iterations: u64,
    /// Appending measured iterates to the GP.
    pub append_ns: u64,
    pub appends: u64,
    /// Inside the front end (measurements issued by the GP schemes).
    pub measure_ns: u64,
    /// gpr-ml's pattern fit.
    pub ml_fit_ns: u64,
    pub ml_fits: u64,
}

thread_local! {
    static CLOCK: Cell<Option<Clock>> = const { Cell::new(None) };
    static ACC: RefCell<GpProfile> = RefCell::new(GpProfile::default());
}

/// Start (or restart) collecting on this thread, timing with `clock`.
pub fn start(clock: Clock) {
    CLOCK.with(|c| c.set(Some(clock)));
    ACC.with(|a| *a.borrow_mut() = GpProfile::default());
}

/// Stop collecting and return what was collected.
pub fn stop() -> GpProfile {
    CLOCK.with(|c| c.set(None));
    ACC.with(|a| std::mem::take(&mut *a.borrow_mut()))
}

/// The current totals (collection continues).
pub fn snapshot() -> GpProfile {
    ACC.with(|a| *a.borrow())
}

/// `Some(now)` (ns) when collecting.
#[inline]
pub fn now() -> Option<u64> {
    CLOCK.with(|c| c.get()).map(|clock| clock())
}

/// Add the time since `t0` (if collecting) with `f(profile, ns)`.
#[inline]
pub fn add(t0: Option<u64>, f: impl FnOnce(&mut GpProfile, u64)) {
    if let (Some(t0), Some(now)) = (t0, now()) {
        let ns = now.saturating_sub(t0);
        ACC.with(|a| f(&mut a.borrow_mut(), ns));
    }
}
