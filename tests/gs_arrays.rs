//! The live service on 16×16 and 32×32 arrays with 4- to 8-bit phase shifters (issue 18): only `[array]` changed in the config, a simulated vehicle over MAVLink, the gain the front-end emulator reports for every published beam.
mod support;

use support::station::*;
use uavbeam_core::array::{Beam, Upa};
use uavbeam_station::config::Config;
use uavbeam_station::clock::unix_time_us;
use uavbeam_station::service::{FrontEndSpec, ServiceOptions};

/// Mean achieved gain and, at each beam's time, the mean gain of the rounded
/// beam steered exactly at the truth (the analog quantisation limit), and
/// the mean pilots per block, after the first 1.5 s of a `secs` run.
async fn live(n: usize, bits: u8, scheme: &str, sigma_g: f64, secs: f64) -> (f64, f64, f64) {
    let toml = format!("[array]\nnx = {n}\nny = {n}\nphase_bits = {bits}\n[tracker]\nscheme = \"{scheme}\"\n");
    let cfg = Config::from_sources(Some(("test", &toml))).expect("config");
    let mut o = ServiceOptions::from_config(&cfg).expect("options");
    o.frontend = FrontEndSpec::sim(10.0, 11);
    o.publish_targets.clear();
    o.stdout = false;
    let gs = start(o).await;
    let mut v = gs.vehicle_options(1, 1, 5);
    v.params.gps.sigma_h_m = sigma_g;
    if sigma_g == 0.0 {
        v.params.gps.vel_sigma_h_mps = 0.0;
    }
    let fleet = spawn(v).await;
    let t0 = unix_time_us();
    sleep_s(secs).await;
    fleet.stop().await.expect("fleet");
    let upa = Upa::new(n, n);
    let (mut g, mut lim, mut pilots, mut k) = (0.0, 0.0, 0.0, 0usize);
    for b in gs.beams_of(1).iter().filter(|b| b.t_us > t0 + 1_500_000) {
        let (Some(ga), Some([u, v])) = (b.gain_achieved, gs.truth_at(1, b.t_us)) else { continue };
        g += ga;
        lim += upa.normalised_gain(&Beam::quantised(u, v, bits), u, v);
        pilots += b.pilots as f64;
        k += 1;
    }
    let summary = gs.stop().await;
    assert!(k >= 200, "{n}x{n} l={bits} {scheme}: only {k} beams compared; {summary:?}");
    let k = k as f64;
    (g / k, lim / k, pilots / k)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn large_arrays_and_coarse_or_fine_shifters_keep_the_beam_through_the_service() {
    // Before issue 18 (pymavlink vehicle, exact GPS): 16×16 gpr-hybrid 0.53,
    // gpr-analog 0.57; 32×32 gpr-hybrid 0.11; 8-bit shifters 4,228 pilots.
    let cases: [(usize, u8, &str, bool); 6] = [
        (16, 8, "gpr-hybrid", false),
        (32, 6, "flank-track", false),
        (32, 4, "gpr-hybrid", false),
        (32, 4, "gpr-analog", true),
        (16, 5, "perturbation", false),
        (32, 8, "gpr-ml", false),
    ];
    let mut failures = Vec::new();
    for (n, bits, scheme, analog) in cases {
        let (g, lim, pilots) = live(n, bits, scheme, 0.0, 4.5).await;
        let floor = 0.999 * if analog { lim } else { 1.0 };
        eprintln!("live {n}x{n} l={bits} {scheme}: gain {g:.5} (floor {floor:.5}), {pilots:.1} pilots per block");
        if g < floor {
            failures.push(format!("{n}x{n} l={bits} {scheme}: {g:.5} < {floor:.5}"));
        }
        if pilots > 340.0 {
            failures.push(format!("{n}x{n} l={bits} {scheme}: {pilots:.1} pilots per block"));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_5_m_gps_on_32x32_the_gp_tracker_beats_gps_only_through_the_service() {
    let (gps, _, _) = live(32, 4, "gps-only", 5.0, 4.5).await;
    let (gp, _, _) = live(32, 4, "gpr-hybrid", 5.0, 4.5).await;
    eprintln!("live 32x32 l=4 σ_G = 5 m: gpr-hybrid {gp:.5} vs gps-only {gps:.5}");
    assert!(gp >= gps && gp >= 0.99, "gpr-hybrid {gp} vs gps-only {gps}");
    // The few-pilot tracker: the same beam on a handful of pilots per block
    // (an acquisition grid, then flank crosses when they pay).
    let (ft, _, pilots) = live(32, 4, "flank-track", 5.0, 4.5).await;
    eprintln!("live 32x32 σ_G = 5 m: flank-track {ft:.5} with {pilots:.2} pilots per block");
    assert!(ft >= gps && ft >= 0.99 && pilots <= 8.0, "flank-track {ft} ({pilots} pilots) vs gps-only {gps}");
}
