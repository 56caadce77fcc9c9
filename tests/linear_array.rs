//! A 16 × 1 uniform linear array (issue 27 item 3): every scheme tracks a seeded UAV on it without error, NaN or pilots along the flat axis; its pattern, D_s and CRB against references; the config's array size limits.
use uavbeam_core::array::{Beam, CandidateSet, Upa};
use uavbeam_core::crb::{digital_crb_axis, MagnitudeModel};
use uavbeam_core::scenario::{Scenario, WorldParams};
use uavbeam_core::schemes;
use uavbeam_core::tracker::TrackerParams;
use uavbeam_station::config::Config;

const BLOCKS: usize = 300;
const SEED: u64 = 11;

/// One seeded run's figures.
struct Run {
    gain: f64,
    pilots: f64,
    /// Blocks whose pilots or beam left v at the prediction (must be 0 on a
    /// ULA), and blocks with a non-finite output.
    v_moved: usize,
    non_finite: usize,
    /// Per-block achieved gain (against the truth, from the front end).
    gains: Vec<f64>,
}

fn run(upa: Upa, scheme: &str, seed: u64) -> Run {
    let world = WorldParams { snr_db: 10.0, ..WorldParams::default() };
    let tp = TrackerParams { upa, ..TrackerParams::default() };
    let mut sc = Scenario::new(world, tp, scheme, seed).expect("scenario");
    let flat_v = !upa.resolves()[1];
    let (mut pilots, mut v_moved, mut non_finite, mut gains) = (0.0, 0, 0, Vec::with_capacity(BLOCKS));
    for k in 0..BLOCKS {
        let r = sc.step().unwrap_or_else(|e| panic!("{scheme} block {k}: {e}"));
        let rep = &r.report;
        let finite = r.gain.is_finite()
            && r.se.is_finite()
            && rep.uv.iter().chain(&rep.pos_enu).all(|x| x.is_finite())
            && rep.gain_pred.is_finite()
            && rep.se_pred.is_finite()
            && rep.measured.iter().all(|(b, y)| b[0].is_finite() && b[1].is_finite() && y.is_finite());
        non_finite += usize::from(!finite);
        if flat_v {
            let pv = rep.pred_uv[1];
            let off = |v: f64| (v - pv).abs() > 1e-12;
            v_moved += usize::from(off(rep.uv[1]) || rep.measured.iter().any(|(b, _)| off(b[1])));
        }
        pilots += rep.pilots as f64;
        gains.push(r.gain);
    }
    let n = BLOCKS as f64;
    Run { gain: gains.iter().sum::<f64>() / n, pilots: pilots / n, v_moved, non_finite, gains }
}

/// Every registered scheme on 16 × 1 at 10 dB: no error, finite outputs,
/// nothing spent on or moved along v, and the gain of a tracker: ≥ 0.99 for
/// the hybrid schemes; for the analog grid schemes (which point at a grid
/// beam by design) at least what they reach on the 16-element UPA, 4 × 4 —
/// the same aligned SNR and the same grid in beamwidths, lost on one axis
/// instead of two; gps-only never below the 16 × 16 array's gain in the
/// same world (it loses only the u factor of it).
#[test]
fn every_scheme_tracks_on_a_16x1_array() {
    let ula = Upa::new(16, 1);
    let mut failures = Vec::new();
    for scheme in schemes::names() {
        let r = run(ula, scheme, SEED);
        let upa = run(Upa::new(4, 4), scheme, SEED);
        let wide = if scheme == "gps-only" { Some(run(Upa::new(16, 16), scheme, SEED)) } else { None };
        let analog = schemes::build(scheme, &Default::default()).expect("scheme").analog();
        eprintln!(
            "{scheme:>17}: 16x1 gain {:.5} ({:.1} pilots/block), 4x4 gain {:.5} ({:.1} pilots/block)",
            r.gain, r.pilots, upa.gain, upa.pilots
        );
        if r.non_finite > 0 {
            failures.push(format!("{scheme}: {} blocks with non-finite outputs", r.non_finite));
        }
        if r.v_moved > 0 {
            failures.push(format!("{scheme}: {} blocks with pilots or the beam off the predicted v", r.v_moved));
        }
        let floor = match scheme {
            "gps-only" => 0.0,
            _ if analog => upa.gain - 1e-3,
            _ => 0.99,
        };
        if r.gain < floor {
            failures.push(format!("{scheme}: 16x1 mean gain {:.5} < {floor:.5}", r.gain));
        }
        if let Some(wide) = wide {
            // The same world (no pilots drawn): 16 × 1 loses only the u
            // factor of what 16 × 16 loses, block by block.
            for (k, (a, b)) in r.gains.iter().zip(&wide.gains).enumerate() {
                if a + 1e-12 < *b {
                    failures.push(format!("gps-only block {k}: 16x1 gain {a} < 16x16 gain {b}"));
                    break;
                }
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// gps-only on 16 × 1 achieves exactly the gain of its predicted beam
/// against the truth, evaluated by the element-by-element reference.
#[test]
fn gps_only_gain_is_the_reference_gain_of_its_beam() {
    let ula = Upa::new(16, 1);
    let tp = TrackerParams { upa: ula, ..TrackerParams::default() };
    let mut sc = Scenario::new(WorldParams::default(), tp, "gps-only", SEED).expect("scenario");
    for k in 0..100 {
        let r = sc.step().expect("block");
        let [u, v] = r.uv_true;
        let want = ula.coupling_reference(&r.report.data_beam, u, v).norm_sqr() / ula.len() as f64;
        assert!((r.gain - want).abs() < 1e-9, "block {k}: {} vs {want}", r.gain);
    }
}

/// The 16 × 1 pattern (fast path, every kind of beam) against the
/// element-by-element sum, and flat in v.
#[test]
fn ula_pattern_matches_the_element_sum_and_is_flat_in_v() {
    let ula = Upa::new(16, 1);
    let beams = [
        Beam::exact(0.13, -0.4),
        Beam::per_axis(0.1371, 0.77, 6),
        Beam::quantised(-0.2213, 0.05, 4),
        Beam::quantised(0.125, 0.0, 6),
    ];
    for b in &beams {
        for &(u, v) in &[(0.13, 0.0), (0.2, -0.9), (-0.5, 0.31), (0.9, 0.9)] {
            let fast = ula.coupling(b, u, v);
            let slow = ula.coupling_reference(b, u, v);
            assert!((fast - slow).norm() < 1e-12, "{b:?} at ({u},{v}): {fast} vs {slow}");
            let other_v = ula.coupling(b, u, v + 0.37);
            assert!((fast - other_v).norm() < 1e-12, "{b:?}: gain depends on v");
        }
    }
    // Aligned: the full array gain; one element per column is the ULA's own.
    assert!((ula.normalised_gain(&Beam::exact(0.3, 0.0), 0.3, 0.8) - 1.0).abs() < 1e-12);
}

/// D_s on a ULA is one row: the paper's 17 points along u, one along v at
/// the prediction itself (not snapped to the lattice).
#[test]
fn the_candidate_set_of_a_ula_is_one_row_at_the_predicted_v() {
    let ula = Upa::new(16, 1);
    let cs = CandidateSet::paper(&ula, 0.137, -0.2013, 6);
    assert_eq!((cs.us.len(), cs.vs.len()), (9, 1));
    assert_eq!(cs.vs, vec![-0.2013]);
    let p = schemes::SchemeParams::default();
    let ctx = schemes::BlockContext::new(1, 0.0, [0.137, -0.2013], ula, &p, 1.0);
    let ds = ctx.candidate_set();
    assert_eq!((ds.len(), ds.vs.clone()), (17, vec![-0.2013]));
    // A grid centred elsewhere still keeps v at the prediction.
    assert_eq!(ctx.grid_at([0.2, 0.5], [2, 2]).vs, vec![-0.2013]);
    assert!(p.check(&ula).is_ok());
}

/// The CRB of a ULA: u against the closed form of its Fisher information
/// (finite differences of the magnitude model), v unbounded, no failure.
#[test]
fn ula_crb_is_the_one_dimensional_bound() {
    let ula = Upa::new(16, 1);
    let model = MagnitudeModel::aligned(ula, 8);
    let (u, v, noise_var) = (0.21, -0.3, 0.1);
    let beams: Vec<Beam> = (-4..=4).map(|i| Beam::exact(u + 0.02 * i as f64 + 0.003, v)).collect();
    let crb = model.crb(&beams, u, v, noise_var).expect("a ULA's CRB is not singular");
    assert_eq!(crb.v(), f64::INFINITY);
    // 1-D Fisher information of magnitudes: Σ (∂μ/∂u)² / (σ²/2), with ∂μ/∂u
    // by central differences of μ = √Nu |wᴴa|, itself from the element sum.
    let mu = |b: &Beam, u: f64| 8f64.sqrt() * ula.coupling_reference(b, u, v).norm();
    let h = 1e-6;
    let j: f64 = beams.iter().map(|b| ((mu(b, u + h) - mu(b, u - h)) / (2.0 * h)).powi(2)).sum::<f64>() / (noise_var / 2.0);
    assert!((crb.u() * j - 1.0).abs() < 1e-6, "CRB_u {} vs 1/J {}", crb.u(), 1.0 / j);
    // A full DFT beam set attains the digital bound (SPEC §6) on u.
    let dft: Vec<Beam> = (0..16).map(|k| Beam::exact(-1.0 + 2.0 * k as f64 / 16.0, v)).collect();
    let c = model.crb(&dft, u, v, noise_var).expect("dft crb");
    let d = digital_crb_axis(16, 16.0 * 8.0 / noise_var);
    assert!((c.u() / d - 1.0).abs() < 1e-9, "{} vs digital {d}", c.u());
    assert_eq!(model.digital_crb(noise_var)[1], f64::INFINITY);
}

fn config(array: &str) -> Result<Config, String> {
    Config::from_sources(Some(("test.toml", &format!("[array]\n{array}\n")))).map_err(|e| e.to_string())
}

/// `[array]`: one element per axis is accepted (a 16 × 1 ULA), none is
/// refused naming the key, and so is a single element in all.
#[test]
fn config_accepts_a_ula_and_refuses_empty_axes() {
    let c = config("nx = 16\nny = 1").expect("16 x 1 accepted");
    assert_eq!((c.array.nx, c.array.ny), (16, 1));
    assert!(config("nx = 1\nny = 16").is_ok());
    let e = config("nx = 16\nny = 0").expect_err("ny = 0 refused");
    assert!(e.contains("array.ny"), "{e}");
    let e = config("nx = 0\nny = 8").expect_err("nx = 0 refused");
    assert!(e.contains("array.nx"), "{e}");
    let e = config("nx = 1\nny = 1").expect_err("1 x 1 refused");
    assert!(e.contains("array.ny") || e.contains("array.nx"), "{e}");
}
