//! One array, many vehicles: the frame schedule that shares the array's symbols and RF chains among the vehicles' pilots and data beams, and what each vehicle's share is worth on the air.
//!
//! A block of T_p is a frame of N symbols (`Airtime::symbol_us`, NR
//! numerology 3: 1120 symbols in 10 ms) on each of R RF chains; each symbol
//! of each chain carries one beam, given to one vehicle's pilot or data
//! stream. Per frame the [`FrameScheduler`]:
//! 1. admits at most ⌊R / min_share⌋ vehicles (the rest are refused, counted
//!    and offered again next frame), oldest first;
//! 2. gives each admitted vehicle a pilot allowance ([`FramePlan`]): a fair
//!    part of the pilot budget (what the admitted vehicles' minimum data
//!    shares leave), plus what the vehicles served before it left unused —
//!    a scheme that asks for more is told `OutOfTime` ([`AllowanceFrontEnd`]);
//! 3. packs every pilot at the frame's start (R beams a symbol) and shares
//!    the remaining data symbols by the policy (round-robin or
//!    proportional-fair), each vehicle on at most one chain at a time and
//!    vehicles closer than `min_separation` beamwidths never at the same
//!    time ([`FrameSchedule`], with its timeline of runs);
//! 4. scores the timeline ([`sinr::throughputs`]): where streams overlap in
//!    time, each receive beam collects the others' vehicles through its
//!    sidelobes, |w_iᴴ a(u_j, v_j)|², decoded per chain or by the
//!    baseband's MMSE combiner across the chains.
pub mod allocation;
pub mod allowance;
pub mod params;
pub mod scheduler;
pub mod sinr;

pub use allowance::AllowanceFrontEnd;
pub use params::{Combiner, FrameParams, Policy};
pub use sinr::Streams;
pub use scheduler::{Allocation, AirSplit, FramePlan, FrameSchedule, FrameScheduler, Run, RunKind, Served};
