//! The world's RF impairments (SPEC §9) through both simulated front ends and the in-process scenario: the ideal path unchanged, the impaired machinery reducing to the ideal closed form, one model for `SimFrontEnd` and `Emulator`.
use nalgebra::Vector3;
use uavbeam_core::array::{Beam, CandidateSet, Upa};
use uavbeam_core::frames::{ArrayMount, Attitude};
use uavbeam_core::frontend::emulator::{Emulator, TruthSample};
use uavbeam_core::frontend::geometry::{LinkGeometry, Precoder};
use uavbeam_core::frontend::sim::SimFrontEnd;
use uavbeam_core::frontend::FrontEnd;
use uavbeam_core::geodesy::Geodetic;
use uavbeam_core::impairments::installation::Installation;
use uavbeam_core::impairments::{profile, Impairments};
use uavbeam_core::scenario::{Scenario, WorldParams};
use uavbeam_core::tracker::TrackerParams;

const SNR_DB: f64 = 10.0;
const HEIGHT: f64 = 25.0;

/// Every RF key of `typical-site`, none of the GPS ones.
fn typical_rf() -> Impairments {
    let t = profile("typical-site").expect("profile");
    Impairments {
        site_error_enu_m: t.site_error_enu_m,
        mount_error_deg: t.mount_error_deg,
        element_phase_rms_deg: t.element_phase_rms_deg,
        element_gain_rms_db: t.element_gain_rms_db,
        failed_elements: t.failed_elements,
        ground_reflection_db: t.ground_reflection_db,
        rician_k_db: t.rician_k_db,
        noise_floor_error_db: t.noise_floor_error_db,
        blockage_per_min: t.blockage_per_min,
        blockage_ms: t.blockage_ms,
        blockage_db: t.blockage_db,
        seed: 17,
        ..Default::default()
    }
}

/// Pilot beams of every kind: a 17 × 17 per-axis grid, exact beams and
/// rounded beams off the lattice (which do not factorise).
fn beams(upa: &Upa, u: f64, v: f64) -> Vec<Beam> {
    let step = [0.25 / upa.nx as f64, 0.25 / upa.ny as f64];
    let mut b = CandidateSet::grid([u, v], step, [8, 8], 6).beams();
    b.extend([Beam::exact(u, v), Beam::exact(u + 0.01, v - 0.02), Beam::quantised(u + 0.0031, v - 0.0077, 3)]);
    b
}

/// With no RF impairment (a seed alone, or GPS ones) the front end runs
/// today's ideal path: the same pilots, bit for bit, as `SimFrontEnd::new`
/// with the configured frame's geometry.
#[test]
fn ideal_world_is_bit_identical() {
    let upa = Upa::new(8, 8);
    let mount = ArrayMount { yaw_deg: 20.0, tilt_deg: 35.0 };
    let p = Vector3::new(150.0, 220.0, 75.0);
    let att = Attitude::new(0.05, 0.02, 0.7);
    for imp in [Impairments { seed: 4, ..Default::default() }, Impairments { gps_tau_s: 60.0, ..Default::default() }] {
        let mut a = SimFrontEnd::with_impairments(upa, 8, SNR_DB, 9, &imp, mount, HEIGHT).expect("valid");
        assert!(a.world().is_none());
        let mut b = SimFrontEnd::new(upa, 8, SNR_DB, 9);
        let ga = a.begin_block_truth(1.0, &p, &att, Precoder::Aligned).expect("geometry");
        let gb = LinkGeometry::from_truth(&mount.frame(), &p, &att, Precoder::Aligned).expect("geometry");
        assert_eq!(ga, gb);
        b.begin_block(1.0, gb.u, gb.v, gb.u_a, gb.u_a_hat);
        let bs = beams(&upa, gb.u, gb.v);
        assert_eq!(a.measure(&bs).expect("pilots"), b.measure(&bs).expect("pilots"));
        assert_eq!(a.evaluate(&bs[3]), b.evaluate(&bs[3]));
    }
}

/// The impaired machinery (physical response, per-axis projections,
/// peak search) with nothing but a noise-floor error reduces to the ideal
/// closed forms: the same pilots to rounding (the same draws), G and SE
/// of the ideal model, and a noise variance reported 10^(x/10) too high.
#[test]
fn impaired_path_reduces_to_the_ideal_closed_form() {
    let imp = Impairments { noise_floor_error_db: 2.0, ..Default::default() };
    for upa in [Upa::new(8, 8), Upa::new(32, 32), Upa::new(4, 16)] {
        let (u, v, ua, uah) = (0.17, -0.22, 0.3, 0.31);
        let mut a = SimFrontEnd::with_impairments(upa, 8, SNR_DB, 5, &imp, ArrayMount::default(), HEIGHT).expect("valid");
        let mut b = SimFrontEnd::new(upa, 8, SNR_DB, 5);
        a.begin_block(0.5, u, v, ua, uah);
        b.begin_block(0.5, u, v, ua, uah);
        let bs = beams(&upa, u, v);
        let (ma, mb) = (a.measure(&bs).expect("pilots"), b.measure(&bs).expect("pilots"));
        let scale = (upa.len() as f64 * 8.0).sqrt();
        for (x, y) in ma.magnitudes.iter().zip(&mb.magnitudes) {
            assert!((x - y).abs() < 1e-10 * scale, "{x} vs {y}");
        }
        let (na, nb) = (ma.noise_var.expect("reported"), mb.noise_var.expect("reported"));
        assert!((na / nb - 10f64.powf(0.2)).abs() < 1e-12);
        for beam in &bs[285..] {
            let ((ga, sa), (gb, sb)) = (a.evaluate(beam).expect("block"), b.evaluate(beam).expect("block"));
            assert!((ga - gb).abs() < 1e-9 && (sa - sb).abs() < 1e-9, "{upa:?} {beam:?}: {ga} {sa} vs {gb} {sb}");
        }
    }
}

/// The emulator and the in-process front end run one model: for the same
/// impairments, seed and truth they give the same geometry, the same pilots
/// and noise report, and the same steer gain and SE.
#[test]
fn emulator_and_sim_front_end_are_one_model() {
    let upa = Upa::new(8, 8);
    let mount = ArrayMount::from_boresight(60.0, 20.0);
    let imp = typical_rf();
    let site = Geodetic::new(47.0, 8.0, 500.0).expect("site");
    let mut emu = Emulator::new(site, mount, upa, 8, SNR_DB, 33).expect("emulator");
    emu.set_impairments(&imp, HEIGHT).expect("valid");
    let mut sim = SimFrontEnd::with_impairments(upa, 8, SNR_DB, 33, &imp, mount, HEIGHT).expect("valid");
    let p = Vector3::new(300.0, 170.0, 40.0);
    let att = Attitude::new(0.1, -0.03, 2.0);
    for (i, t) in [3.0, 3.01, 47.2].into_iter().enumerate() {
        emu.on_truth(1, TruthSample { t, pos_enu: p, vel_enu: Vector3::zeros(), attitude: att }).expect("truth");
        let g = sim.begin_block_truth(t, &p, &att, Precoder::Aligned).expect("geometry");
        assert_eq!(emu.geometry(1, t), Some(g), "block {i}");
        let bs = beams(&upa, g.u, g.v);
        let (me, ms) = (emu.measure(1, t, &bs).expect("pilots"), sim.measure(&bs).expect("pilots"));
        assert_eq!(me.magnitudes, ms.magnitudes, "block {i}");
        assert_eq!(me.noise_var, ms.noise_var);
        let ack = emu.steer(1, t, &bs[100]).expect("steer");
        let (gs, ses) = sim.evaluate(&bs[100]).expect("block");
        assert_eq!((ack.gain_achieved, ack.se_achieved), (Some(gs), Some(ses)));
    }
}

/// A scenario in the typical site's RF world: `uv_true` is the direction
/// in the physical frame (Installation of the truth), off the configured
/// frame's by about the mount error; every G is in [0, 1]; and the world
/// costs SE against the ideal world with the same seed.
#[test]
fn scenario_runs_in_the_physical_frame() {
    let tp = TrackerParams::default();
    let imp = typical_rf();
    let run = |imp: Impairments| {
        let world = WorldParams { impairments: imp, ..Default::default() };
        let mut sc = Scenario::new(world, tp.clone(), "gpr-analog", 3).expect("scenario");
        (0..300).map(|_| sc.step().expect("block")).collect::<Vec<_>>()
    };
    let (bad, good) = (run(imp.clone()), run(Impairments::default()));
    let inst = Installation::new(tp.mount, &imp);
    let mut off = 0.0f64;
    for r in &bad {
        let g = inst.geometry(&r.truth.pos_enu, &r.truth.attitude(), Precoder::Aligned).expect("geometry");
        assert_eq!(r.uv_true, [g.u, g.v]);
        let c = LinkGeometry::from_truth(&tp.mount.frame(), &r.truth.pos_enu, &r.truth.attitude(), Precoder::Aligned).expect("geometry");
        off = off.max((r.uv_true[0] - c.u).hypot(r.uv_true[1] - c.v));
        assert!((0.0..=1.0).contains(&r.gain) && r.se.is_finite(), "{} {}", r.gain, r.se);
    }
    assert!(off > 1e-3 && off < 0.1, "{off}");
    let mean = |rs: &[uavbeam_core::scenario::BlockRecord]| rs.iter().map(|r| r.se).sum::<f64>() / rs.len() as f64;
    assert!(mean(&bad) < mean(&good), "{} vs {}", mean(&bad), mean(&good));
}

/// Not a test of time: prints the per-block cost of 289 pilots, ideal vs
/// impaired (`cargo test --release --test world_rf -- --ignored --nocapture`).
#[test]
#[ignore]
fn print_measure_cost() {
    for n in [8usize, 32] {
        let upa = Upa::new(n, n);
        let bs = CandidateSet::grid([0.1, 0.2], [0.25 / n as f64; 2], [8, 8], 6).beams();
        assert_eq!(bs.len(), 289);
        for (name, imp) in [("ideal", Impairments::default()), ("typical-site RF", typical_rf())] {
            let mut fe = SimFrontEnd::with_impairments(upa, 8, SNR_DB, 1, &imp, ArrayMount::default(), HEIGHT).expect("valid");
            let p = Vector3::new(100.0, 200.0, 75.0);
            let reps = 2000;
            let t0 = std::time::Instant::now();
            let mut sink = 0.0;
            for k in 0..reps {
                fe.begin_block_truth(k as f64 * 0.01, &p, &Attitude::default(), Precoder::Aligned).expect("geometry");
                sink += fe.measure(&bs).expect("pilots").magnitudes[7];
            }
            let per = t0.elapsed().as_secs_f64() / reps as f64 * 1e6;
            let t1 = std::time::Instant::now();
            for k in 0..reps {
                fe.begin_block_truth(k as f64 * 0.01, &p, &Attitude::default(), Precoder::Aligned).expect("geometry");
                sink += fe.evaluate(&bs[144]).expect("block").0;
            }
            let ev = t1.elapsed().as_secs_f64() / reps as f64 * 1e6;
            println!("{n}x{n} {name}: begin + measure 289 beams {per:.1} µs/block; begin + evaluate {ev:.1} µs/block ({sink:.3})");
        }
    }
}
