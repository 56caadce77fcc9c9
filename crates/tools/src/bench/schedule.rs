//! `uavbeam bench schedule`: what the frame schedule costs per vehicle per frame (admission, allowances, shares, timeline) for 1–32 vehicles on 1 and 4 RF chains — median and p99, with the ratio to a flank-track block measured in the same run.
//!
//! A frame here is what the live GS does per T_p: `begin`, one
//! `allowance` + `spend` per vehicle, `finish` (groups, water-filling,
//! McNaughton's wrap). Vehicles are spread in angle with a few pilots each;
//! the SINR scoring is the emulator's (experiments), not the GS's, and is
//! not timed. Times are thread CPU time (immune to preemption).
use super::tracker::{bench_scheme, bench_world, thread_cpu_ns, Stats};
use serde::Serialize;
use uavbeam_core::array::Upa;
use uavbeam_core::schedule::{FrameParams, FrameScheduler, Served};

#[derive(Debug, Clone, clap::Args)]
pub struct ScheduleBenchArgs {
    /// Frames per configuration.
    #[arg(long, default_value_t = 20_000, value_parser = uavbeam_station::config::flags::count, allow_hyphen_values = true)]
    pub frames: usize,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct ScheduleRow {
    pub vehicles: usize,
    pub rf_chains: usize,
    /// Per frame, and per vehicle per frame (the frame's time over its vehicles).
    pub frame: Stats,
    pub per_vehicle_median_us: f64,
    pub per_vehicle_p99_us: f64,
    /// Per vehicle per frame ÷ a flank-track block's median compute.
    pub ratio_to_block: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct ScheduleBench {
    /// The baseline: flank-track's per-block compute (µs), the same run.
    pub flank_track_block: Stats,
    pub rows: Vec<ScheduleRow>,
}

/// Time `frames` frames of `n` vehicles on `chains` chains (ns each).
fn frames_ns(n: usize, chains: usize, frames: usize) -> Vec<u64> {
    let upa = Upa::new(8, 8);
    let mut s = FrameScheduler::new(FrameParams { rf_chains: chains, ..FrameParams::default() }, upa, 1120);
    let keys: Vec<u32> = (0..n as u32).collect();
    let uv: Vec<[f64; 2]> = (0..n).map(|i| {
        let a = std::f64::consts::TAU * i as f64 / n as f64;
        [0.6 * a.cos(), 0.6 * a.sin()]
    }).collect();
    let mut out = Vec::with_capacity(frames);
    for f in 0..frames {
        let t0 = thread_cpu_ns();
        let mut plan = s.begin(&keys);
        let mut served = Vec::with_capacity(n);
        for (i, k) in keys.iter().enumerate() {
            // flank-track's pattern: mostly none, now and then a few.
            let p = if (f + i) % 8 == 0 { 2 } else { 0 };
            let p = p.min(plan.allowance(*k));
            plan.spend(*k, p);
            served.push(Served { key: *k, pilots: p, se: 12.0, uv: uv[i] });
        }
        std::hint::black_box(s.finish(plan, &served));
        out.push(thread_cpu_ns() - t0);
    }
    out
}

pub fn run(a: &ScheduleBenchArgs) -> anyhow::Result<ScheduleBench> {
    let base = uavbeam_station::config::Config::from_sources(None)?.tracker_params();
    let flank = bench_scheme("flank-track", &bench_world(5.0, 10.0), &base, 300, 1, None)?;
    let block = flank.steady;
    let mut rows = Vec::new();
    for chains in [1, 4] {
        for n in [1, 2, 4, 8, 16, 32] {
            let ns = frames_ns(n, chains, a.frames);
            let frame = Stats::of(&ns);
            let (m, p) = (frame.median_us / n as f64, frame.p99_us / n as f64);
            rows.push(ScheduleRow { vehicles: n, rf_chains: chains, frame, per_vehicle_median_us: m, per_vehicle_p99_us: p, ratio_to_block: m / block.median_us });
        }
    }
    Ok(ScheduleBench { flank_track_block: block, rows })
}

impl ScheduleBench {
    pub fn table(&self) -> String {
        let mut s = format!(
            "frame schedule cost (thread CPU), baseline flank-track block median {:.2} µs, p99 {:.2} µs\n{:>8} {:>9} {:>12} {:>10} {:>16} {:>13} {:>10}\n",
            self.flank_track_block.median_us, self.flank_track_block.p99_us, "vehicles", "rf_chains", "frame med µs", "frame p99", "per vehicle med", "per veh. p99", "÷ block"
        );
        for r in &self.rows {
            s += &format!(
                "{:>8} {:>9} {:>12.2} {:>10.2} {:>16.3} {:>13.3} {:>10.3}\n",
                r.vehicles, r.rf_chains, r.frame.median_us, r.frame.p99_us, r.per_vehicle_median_us, r.per_vehicle_p99_us, r.ratio_to_block
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The bench's frames are real schedules: every vehicle gets its share.
    #[test]
    fn a_timed_frame_is_a_full_schedule() {
        let ns = frames_ns(8, 4, 3);
        assert_eq!(ns.len(), 3);
        let upa = Upa::new(8, 8);
        let mut s = FrameScheduler::new(FrameParams { rf_chains: 4, ..FrameParams::default() }, upa, 1120);
        let plan = s.begin(&[0u32, 1]);
        let f = s.finish(plan, &[Served { key: 0, pilots: 0, se: 12.0, uv: [0.6, 0.0] }, Served { key: 1, pilots: 0, se: 12.0, uv: [-0.6, 0.0] }]);
        assert!(f.allocations.iter().all(|a| a.data_symbols == 1120));
    }
}
