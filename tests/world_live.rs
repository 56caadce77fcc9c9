//! The live path in the world as it is: a GS with its emulated front end, a simulated vehicle and the `typical-site` impairments (SPEC §9) on loopback — the statistics the operator sees, not timings.
use uavbeam_core::impairments::profile;
use uavbeam_sim::demo::{run_demo, DemoOptions};

/// `uavbeam-sim demo --impairments typical-site` for 30 s: flank-track keeps
/// the gain ≥ 0.999 and ahead of plain GPS pointing on the same world and
/// seed, says the declared model is wrong (the world's GPS is not the
/// declared white 5 m), and its mount estimate lands within 1° of the
/// world's 2° / 1° (the observable parts over a 30 s loiter).
#[test]
fn typical_site_live_gain_and_calibration() {
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().expect("runtime");
    let run = |scheme: &str| {
        let o = DemoOptions { live: false, seconds: 30.0, scheme: scheme.into(), impairments: profile("typical-site").expect("profile"), ..Default::default() };
        rt.block_on(run_demo(o)).expect("demo")
    };
    let ours = run("flank-track");
    print!("{}", uavbeam_sim::demo::summary_table(&ours));
    let gps = run("gps-only");
    print!("{}", uavbeam_sim::demo::summary_table(&gps));
    let (v, g) = (&ours.vehicles[0], &gps.vehicles[0]);
    assert!(v.block.blocks > 2000, "{v:?}");
    assert!(v.block.gain_mean >= 0.999, "flank-track gain {} on typical-site", v.block.gain_mean);
    assert!(v.block.gain_mean > g.block.gain_mean, "flank-track {} vs gps-only {}", v.block.gain_mean, g.block.gain_mean);
    let c = v.calibration.as_ref().expect("calibration reported");
    assert!(c.model_mismatch && c.fits > 100, "{c:?}");
    assert!((c.mount_deg[0] - 2.0).abs() < 1.0 && (c.mount_deg[1] - 1.0).abs() < 1.0, "mount {:?}", c.mount_deg);
}
