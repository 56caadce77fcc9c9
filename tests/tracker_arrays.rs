//! The schemes on larger arrays (issue 18, first part): with exact GPS, the beamwidth-scaled ascent step, perturbation probes and GP prior keep every scheme on the UAV on 16×16 and 32×32 arrays, and leave 8×8 unchanged.
use uavbeam_core::array::Upa;
use uavbeam_core::scenario::{Scenario, WorldParams};
use uavbeam_core::tracker::TrackerParams;

/// Mean achieved gain of `scheme` over `blocks` blocks with exact GPS/EGI on an n×n array.
fn mean_gain(n: usize, scheme: &str, seed: u64, blocks: usize) -> f64 {
    let mut w = WorldParams::default();
    w.gps.sigma_h_m = 0.0;
    w.gps.vel_sigma_h_mps = 0.0;
    w.egi.sigma_pos_h_m = 0.0;
    let tp = TrackerParams { upa: Upa::new(n, n), gps_sigma_h: 0.5, ..TrackerParams::default() };
    let mut sc = Scenario::new(w, tp, scheme, seed).expect("scenario");
    (0..blocks).map(|_| sc.step().expect("block").gain).sum::<f64>() / blocks as f64
}

#[test]
fn every_scheme_keeps_the_beam_on_16x16_with_exact_gps() {
    // Before the scaling: gpr-hybrid 0.545, gpr-analog 0.537 (the ascent
    // step, fit for 8×8, overshoots a main lobe half as wide).
    for scheme in ["gps-only", "perturbation", "gpr-analog", "gpr-hybrid", "gpr-ml"] {
        let g = mean_gain(16, scheme, 3, 150);
        eprintln!("16x16 {scheme}: mean gain {g:.5}");
        assert!(g >= 0.999, "16x16 {scheme}: mean gain {g}");
    }
}

#[test]
fn the_ascent_converges_on_32x32_with_exact_gps() {
    // Before the scaling: gpr-hybrid 0.104, gpr-analog 0.209, gpr-ml 0.772.
    // What is left for the GP ascent (≈ 0.994) is the candidate set: the
    // 6-bit lattice gives it only 5 × 5 points across the main lobe here.
    for (scheme, floor) in [("perturbation", 0.999), ("gpr-ml", 0.999), ("gpr-analog", 0.99), ("gpr-hybrid", 0.99)] {
        let g = mean_gain(32, scheme, 3, 150);
        eprintln!("32x32 {scheme}: mean gain {g:.5}");
        assert!(g >= floor, "32x32 {scheme}: mean gain {g} < {floor}");
    }
}

#[test]
fn the_scaling_is_the_identity_on_the_reference_8x8_array() {
    // The scale is exactly 1 on 8×8 (the experiments' rows in docs/results
    // are bit-identical); here: 8×8 still tracks as documented.
    for scheme in ["perturbation", "gpr-analog", "gpr-hybrid", "gpr-ml"] {
        let g = mean_gain(8, scheme, 3, 100);
        assert!(g >= 0.999, "8x8 {scheme}: mean gain {g}");
    }
}
