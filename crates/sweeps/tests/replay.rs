//! Replaying a synthetic campaign whose truth is known: calibration of an unknown codebook and orientation against that truth, causality (no selection changes when later samples change), the schemes' scores against each other, and the core port.
use nalgebra::Vector3;
use num_complex::Complex64;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use uavbeam_core::frames::ArrayMount;
use uavbeam_sweeps::codebook::{ArraySpec, Codebook, Directions};
use uavbeam_sweeps::format::{Dataset, Sample};
use uavbeam_sweeps::replay::{self, ReplayOptions, SchemeSpec};
use uavbeam_sweeps::schemes::gps_track::TrackParams;

const N: usize = 16;
const K: usize = 64;

fn truth_dirs() -> Vec<[f64; 2]> {
    (0..K).map(|k| [-1.0 + (2 * k + 1) as f64 / K as f64, 0.0]).collect()
}

fn mount() -> ArrayMount {
    ArrayMount { yaw_deg: 20.0, tilt_deg: 60.0 }
}

/// A flight in front of the array, its GPS (a correlated bias plus white
/// noise) and every beam's power from the true position: an element phase
/// error, a weak diffuse path and receiver noise 25 dB below the peak.
fn campaign(samples: usize, seed: u64) -> Dataset {
    campaign_with(samples, seed, mount().rot_array_to_enu(), 2.0)
}

/// The same with the physical array's rotation (array → ENU) and the GPS
/// error's σ (m, correlation time 60 s) given.
fn campaign_with(samples: usize, seed: u64, r: nalgebra::Matrix3<f64>, gps_sigma: f64) -> Dataset {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let phase: Vec<f64> = (0..N).map(|_| Normal::new(0.0, 0.15).unwrap().sample(&mut rng)).collect();
    let white = Normal::new(0.0, 0.3).unwrap();
    let unit = Normal::new(0.0, 1.0).unwrap();
    let mut bias = Vector3::new(1.5, -1.0, 0.5) * (gps_sigma / 2.0);
    let dirs = truth_dirs();
    let mut out = Vec::with_capacity(samples);
    for i in 0..samples {
        let t = i as f64 * 0.1;
        // Azimuth sweeps ±50° about the boresight's, elevation 15…55°.
        let az = 20.0f64.to_radians() + 0.9 * (0.05 * t).sin();
        let el = (35.0 + 20.0 * (0.031 * t).sin()).to_radians();
        let range = 60.0 + 30.0 * (0.023 * t).cos();
        // The boresight's compass azimuth is −yaw (frames.rs); centre the
        // flight on it.
        let c = -mount().yaw_deg.to_radians() + az - 20.0f64.to_radians();
        let p = Vector3::new(el.cos() * c.sin(), el.cos() * c.cos(), el.sin()) * range;
        let u = (r.transpose() * p).x / range;
        let phi = (-0.1f64 / 60.0).exp();
        bias = bias * phi + Vector3::from_fn(|_, _| unit.sample(&mut rng)) * (gps_sigma * (1.0 - phi * phi).sqrt());
        let fix = p + bias + Vector3::from_fn(|_, _| white.sample(&mut rng));
        let diffuse = Complex64::new(unit.sample(&mut rng), unit.sample(&mut rng)) * 0.1;
        let power: Vec<f64> = dirs
            .iter()
            .map(|d| {
                let y: Complex64 = (0..N).map(|n| Complex64::cis(phase[n] - std::f64::consts::PI * n as f64 * (u - d[0]))).sum::<Complex64>() / N as f64;
                let noise = Complex64::new(unit.sample(&mut rng), unit.sample(&mut rng)) * (0.5f64 * 10f64.powf(-2.5)).sqrt();
                (y + diffuse * y.norm() + noise).norm_sqr() * 1e-3
            })
            .collect();
        let jitter: f64 = rng.random_range(0.0..0.001);
        out.push(Sample { t: t + jitter, pos_enu: [fix.x, fix.y, fix.z], speed_mps: None, heading_deg: None, pitch_deg: None, roll_deg: None, power });
    }
    Dataset { samples: out, beams: K, ignored_columns: vec![], skipped: Default::default() }
}

fn unknown() -> Codebook {
    Codebook { array: ArraySpec { nx: N, ny: 1, spacing: 0.5 }, mount: None, beams: K, directions: Directions::Unknown }
}

#[test]
fn calibrates_an_unknown_codebook_and_axis() {
    let data = campaign(3000, 1);
    let run = replay::run(&data, &unknown(), SchemeSpec::by_name("gps-track").unwrap(), &ReplayOptions::default()).unwrap();
    let true_axis = Vector3::from(mount().rot_array_to_enu().column(0));
    let off = |c: &uavbeam_sweeps::calibrate::Calibration| c.geometry.ex.dot(&true_axis).abs().min(1.0).acos().to_degrees();
    let first = run.calibration.expect("calibrated");
    let cal = run.final_calibration.expect("calibrated");
    eprintln!("axis off by {:.2}° after the sweeps, {:.2}° after the flight", off(&first), off(&cal));
    // The fixes' 2-m correlated error, and an arc of ±50° in azimuth that a
    // rotated axis with a shifted law fits nearly as well, leave a few degrees.
    assert!(off(&first) < 8.0 && off(&cal) < 8.0, "axis off by {:.2}° / {:.2}°", off(&first), off(&cal));
    // What the geometry and the directions predict together (an axis off
    // by a few degrees comes with a law that compensates it over the arc
    // flown): the beam nearest the fix's direction against each later
    // sample's strongest, with the fixes' own 2-m error in it.
    let nb = uavbeam_sweeps::schemes::neighbours::Neighbours::new(&first.directions);
    let later = &data.samples[1000..];
    let near = later
        .iter()
        .filter(|s| {
            let uv = first.geometry.uv(&Vector3::from(s.pos_enu)).unwrap();
            let k = nb.nearest(uv) as i64;
            (k - uavbeam_sweeps::calibrate::peak(&s.power).0 as i64).abs() <= 2
        })
        .count() as f64
        / later.len() as f64;
    eprintln!("predicted within ±2 beams of the strongest: {near:.3}");
    assert!(near > 0.9, "{near}");
}

#[test]
fn schemes_rank_as_their_reads_allow() {
    let data = campaign(2000, 2);
    let cb = unknown();
    let opts = ReplayOptions::default();
    let score = |name: &str| replay::run(&data, &cb, SchemeSpec::by_name(name).unwrap(), &opts).unwrap().score;
    let (ex, track, pos, local, nr) = (score("exhaustive"), score("gps-track"), score("position-only"), score("local-search"), score("nr-beam-mgmt"));
    assert_eq!((ex.mean_loss_db, ex.top1, ex.reads_per_sample), (0.0, 1.0, K as f64));
    assert!(track.reads_per_sample < 5.0, "{track:?}");
    assert!(track.mean_loss_db < 0.05, "{track:?}");
    assert!(track.mean_loss_db < pos.mean_loss_db / 3.0, "{track:?} vs {pos:?}");
    assert!(pos.mean_loss_db < 1.0 && pos.top3 > 0.85, "{pos:?}");
    assert!(pos.reads_per_sample - pos.calibration_reads_per_sample == 0.0);
    assert!(local.reads_per_sample > 4.9 && nr.reads_per_sample > 3.0);
    eprintln!("{ex:?}\n{track:?}\n{pos:?}\n{local:?}\n{nr:?}");
}

/// Causal: what a scheme selects up to sample t does not depend on any
/// sample after t — the same file cut after t selects the same beams, and
/// so does one whose later samples are replaced by another flight's.
#[test]
fn no_scheme_reads_the_future() {
    let data = campaign(300, 3);
    let other = campaign(300, 4);
    let opts = ReplayOptions { calibration_sweeps: 10, calibration_stride: 10, early_stop: true };
    let cut = 150;
    let mut spliced = data.clone();
    spliced.samples.truncate(cut);
    spliced.samples.extend(other.samples[cut..].iter().map(|s| Sample { t: s.t + 100.0, ..s.clone() }));
    let mut short = data.clone();
    short.samples.truncate(cut);
    for name in replay::SCHEMES {
        let spec = SchemeSpec::by_name(name).unwrap();
        let a = replay::run(&data, &unknown(), spec, &opts).unwrap().selected;
        let b = replay::run(&short, &unknown(), spec, &opts).unwrap().selected;
        let c = replay::run(&spliced, &unknown(), spec, &opts).unwrap().selected;
        assert_eq!(a[..cut], b[..], "{name}");
        assert_eq!(a[..cut], c[..cut], "{name}");
    }
}

/// A known codebook and orientation need no calibration sweep.
#[test]
fn known_codebook_spends_no_calibration() {
    let data = campaign(300, 5);
    let cb = Codebook { mount: Some(mount()), directions: Directions::Known(truth_dirs()), ..unknown() };
    let run = replay::run(&data, &cb, SchemeSpec::by_name("gps-track").unwrap(), &ReplayOptions::default()).unwrap();
    assert_eq!(run.score.calibration_reads_per_sample, 0.0);
    assert!(run.score.mean_loss_db < 0.3, "{:?}", run.score);
}

/// A known codebook on an array mounted 2° off in yaw and 1° in roll (the
/// two a ULA's axis shows): the calibration filter of the tracker (issue 26)
/// finds them from the tracker's own reads — to a fraction of a degree with
/// RTK-grade fixes; with a 2-m correlated GPS error, which a ULA's one
/// angle cannot tell from a rotation, within its own stated uncertainty.
#[test]
fn known_codebook_estimates_the_mount_error() {
    use uavbeam_core::frames::mount_rotation;
    let truth = [2.0, 0.0, 1.0];
    let r = mount().rot_array_to_enu() * mount_rotation(truth.map(f64::to_radians));
    let cb = Codebook { mount: Some(mount()), directions: Directions::Known(truth_dirs()), ..unknown() };
    for (gps, declared, tol) in [(0.2, 0.3, 0.3), (2.0, 2.0, f64::NAN)] {
        let data = campaign_with(3000, 6, r, gps);
        let spec = SchemeSpec::GpsTrack(TrackParams { gps_sigma_m: declared, ..TrackParams::default() });
        let run = replay::run(&data, &cb, spec, &ReplayOptions::default()).unwrap();
        let m = run.mount_report.expect("a mount estimate");
        eprintln!("gps {gps} m: mount {:.2?} ± {:.2?}, offset {:.2?} ± {:.2?}, {:?}", m.mount_deg, m.mount_sigma_deg, m.offset_enu_m, m.offset_sigma_m, run.score);
        for i in [0, 2] {
            let err = (m.mount_deg[i] - truth[i]).abs();
            let bound = if tol.is_nan() { 3.0 * m.mount_sigma_deg[i] } else { tol };
            assert!(err < bound, "gps {gps}: axis {i} estimated {:.2}° ± {:.2}° against {}°", m.mount_deg[i], m.mount_sigma_deg[i], truth[i]);
        }
        assert!(run.score.mean_loss_db < 0.1, "{:?}", run.score);
    }
}

/// A UAV that hovers through the calibration: every fit predicts it, none
/// knows the axis — gps-track does not stop early, and still tracks.
#[test]
fn hovering_spends_every_calibration_sweep() {
    let mut data = campaign(1500, 7);
    let first = data.samples[0].clone();
    for (i, s) in data.samples.iter_mut().enumerate().take(1100) {
        *s = uavbeam_sweeps::format::Sample { t: i as f64 * 0.1, ..first.clone() };
    }
    let run = replay::run(&data, &unknown(), SchemeSpec::by_name("gps-track").unwrap(), &ReplayOptions::default()).unwrap();
    assert_eq!(run.calibration.map(|c| c.sweeps), Some(40));
    assert!(run.score.mean_loss_db.is_finite(), "{:?}", run.score);
}
