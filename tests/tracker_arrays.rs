//! Every scheme on 8×8, 16×16 and 32×32 arrays with 4-, 5-, 6- and 8-bit phase shifters (issue 18): with exact GPS at its quantisation limit (≥ 0.999 of it), with σ_G = 5 m at least as good as GPS-only, and always the same pilots per block.
use uavbeam_core::array::{Beam, Upa};
use uavbeam_core::scenario::{Scenario, WorldParams};
use uavbeam_core::schemes;
use uavbeam_core::tracker::TrackerParams;

const ARRAYS: [usize; 3] = [8, 16, 32];
const BITS: [u8; 4] = [4, 5, 6, 8];
const BLOCKS: usize = 150;

/// One run: mean achieved gain, the mean gain of the rounded data beam
/// steered exactly at the truth (what analog shifters allow at best), and
/// the mean pilots per block.
struct Run {
    gain: f64,
    limit: f64,
    pilots: f64,
}

fn run(n: usize, bits: u8, scheme: &str, sigma_g: f64, seed: u64) -> Run {
    let mut w = WorldParams::default();
    w.gps.sigma_h_m = sigma_g;
    if sigma_g == 0.0 {
        w.gps.vel_sigma_h_mps = 0.0;
        w.egi.sigma_pos_h_m = 0.0;
    }
    let mut tp = TrackerParams { upa: Upa::new(n, n), gps_sigma_h: sigma_g.max(0.5), ..TrackerParams::default() };
    tp.scheme.bits = bits;
    let upa = tp.upa;
    let mut sc = Scenario::new(w, tp, scheme, seed).expect("scenario");
    let (mut gain, mut limit, mut pilots) = (0.0, 0.0, 0.0);
    for _ in 0..BLOCKS {
        let r = sc.step().expect("block");
        let [u, v] = r.uv_true;
        gain += r.gain;
        limit += upa.normalised_gain(&Beam::quantised(u, v, bits), u, v);
        pilots += r.report.pilots as f64;
    }
    let k = BLOCKS as f64;
    Run { gain: gain / k, limit: limit / k, pilots: pilots / k }
}

fn analog(scheme: &str) -> bool {
    schemes::build(scheme, &Default::default()).expect("scheme").analog()
}

#[test]
fn every_scheme_reaches_its_limit_with_exact_gps_on_every_array_and_resolution() {
    let mut failures = Vec::new();
    for scheme in schemes::names() {
        // What a scheme can reach: the data beam's quantisation limit for
        // analog schemes (1 for exact beams), times, for the codebook
        // schemes and NR beam management, their grid-resolution loss as
        // measured on the paper's hardware (8×8, 6 bits): they point at a
        // grid beam by design.
        let grid_loss = if scheme.starts_with("codebook") || scheme == "nr-beam-mgmt" {
            let r = run(8, 6, scheme, 0.0, 3);
            r.gain / r.limit
        } else {
            1.0
        };
        for n in ARRAYS {
            let mut pilots_seen: Vec<f64> = Vec::new();
            for bits in BITS {
                let r = run(n, bits, scheme, 0.0, 3);
                let limit = if analog(scheme) { r.limit } else { 1.0 };
                let floor = 0.999 * limit * grid_loss;
                eprintln!("{n:>2}x{n:<2} l={bits} {scheme:>17}: gain {:.5} (limit {limit:.5}, floor {floor:.5}), {:.1} pilots", r.gain, r.pilots);
                if r.gain < floor {
                    failures.push(format!("{n}x{n} l={bits} {scheme}: {:.5} < {floor:.5}", r.gain));
                }
                pilots_seen.push(r.pilots);
            }
            // Pilots per block do not grow with the shifter resolution (the
            // grid is in beamwidths): within 10 % of each other.
            let (lo, hi) = pilots_seen.iter().fold((f64::MAX, 0f64), |(a, b), &p| (a.min(p), b.max(p)));
            if hi > 1.1 * lo + 1.0 {
                failures.push(format!("{n}x{n} {scheme}: pilots per block range {lo:.1}…{hi:.1} over {BITS:?} bits"));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn with_5_m_gps_every_scheme_is_at_least_as_good_as_gps_only() {
    let mut failures = Vec::new();
    for n in ARRAYS {
        for bits in BITS {
            let gps = run(n, bits, "gps-only", 5.0, 7).gain;
            for scheme in schemes::names().filter(|s| *s != "gps-only") {
                let g = run(n, bits, scheme, 5.0, 7).gain;
                eprintln!("{n:>2}x{n:<2} l={bits} σ_G=5 m {scheme:>17}: gain {g:.5} vs gps-only {gps:.5}");
                if g < gps {
                    failures.push(format!("{n}x{n} l={bits} {scheme}: {g:.5} < gps-only {gps:.5}"));
                }
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn the_default_grid_is_the_papers_lattice_on_the_papers_hardware() {
    // 8×8 at 6 bits: 8 points per 2/N is the 2/2^6 lattice, so the candidate
    // set (and every 8×8 row in docs/results) is the paper's 17 × 17 = 289.
    let p = schemes::SchemeParams::default();
    let upa = Upa::new(8, 8);
    let grid = uavbeam_core::array::CandidateSet::grid([0.137, -0.201], p.grid_step(&upa), [8, 8], 6);
    let paper = uavbeam_core::array::CandidateSet::paper(&upa, 0.137, -0.201, 6);
    assert_eq!(grid, paper);
    // and the paper's lattice at 8 bits would ask for 65 × 65 pilots.
    assert_eq!(uavbeam_core::array::CandidateSet::paper(&upa, 0.0, 0.0, 8).len(), 4225);
}
