//! Pilot synthesis of the simulated front end (the in-process emulator's cost per block): a 289-beam D_s sweep through the batch path (`PilotBlock::measure`, per-axis couplings shared among the grid's beams) against the beam-by-beam path (`PilotBlock::measure_complex`), the baseline, measured in the same run.
//!
//! `cargo bench --bench pilots`
use criterion::Criterion;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;
use uavbeam_core::array::{CandidateSet, Upa};
use uavbeam_core::channel::{LosChannel, PilotBlock};

fn main() {
    let upa = Upa::default();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let beams = CandidateSet::paper(&upa, 0.1, 0.05, 6).beams();
    let blk = PilotBlock::new(LosChannel { upa, nu: 8, u: 0.11, v: 0.06, u_a: 0.2 }, 0.2, 10.0, &mut rng);
    let mut c = Criterion::default().configure_from_args();
    let mut g = c.benchmark_group(format!("pilot_sweep_{}", beams.len()));
    g.bench_function("beam_by_beam", |b| b.iter(|| beams.iter().map(|x| blk.measure_complex(x, &mut rng).norm()).sum::<f64>()));
    g.bench_function("batch", |b| b.iter(|| black_box(blk.measure(&beams, &mut rng))));
    g.finish();
    c.final_summary();
}
