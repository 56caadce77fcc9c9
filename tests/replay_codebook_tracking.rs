//! `codebook-tracking` on the real ArduCopter log: it keeps the UAV through the flight's gaps (re-acquires after them, measures on the principal branch) instead of losing it at the first gap and falling back on nearly every block; failing under `UAVBEAM_REQUIRE_ALL=1` when shared/ is absent.
//!
//! Before the fix (measured on this log with the same defaults): after the
//! 26 s gap at 593.6 s its search window was carried to û ≈ 40 by the rate
//! estimate, its estimates had û² + v̂² ≈ 1.6e3…5e6 — aliases of the UAV's
//! beam 2k away in u, or no beam at all — and 24,225 of its 39,067 blocks
//! fell back to the prediction (`inconsistent`: the integrity check meets
//! them before the position update's `not-physical` does); its gain was
//! 0.9355 against gps-only's 0.9284. After: 150 such blocks (0.4 %; the
//! codebook has the same 150, where the late fixes mislead the flight
//! data), gain 0.98388 — the codebook's 0.98389 — on 28.4 pilots a block.
mod support;

use clap::Parser;
use uavbeam_tools::replay::{self as rp, ReplayArgs};

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    args: ReplayArgs,
}

#[test]
fn codebook_tracking_keeps_the_uav_on_the_real_log() {
    let Some(path) = support::prerequisites::shared_file("data/flightlogs/dronekit-python_ArduCopter_2015-07-05_real.tlog") else {
        return;
    };
    let schemes = "gps-only,codebook,codebook-tracking,nr-beam-mgmt,flank-track";
    let a = Cli::try_parse_from(["replay", path.to_str().expect("path"), "--scheme", schemes]).expect("arguments").args;
    let (r, l, _) = rp::replay(&a, false).expect("replay");
    eprint!("{}{}", rp::report::setup_text(&a, &l), rp::report::table_text(&r));
    let row = |name: &str| r.rows.iter().find(|x| x.scheme == name).expect(name);
    let count = |m: &std::collections::BTreeMap<String, u64>, k: &str| m.get(k).copied().unwrap_or(0);
    let (gps, cb, cbt) = (row("gps-only"), row("codebook"), row("codebook-tracking"));
    assert!(cbt.blocks > 30_000, "{} blocks", cbt.blocks);
    // Its estimates are directions: none rejected as not physical, and the
    // flight data contradicts few of them (150 of 39,067 measured; 24,225 before).
    assert_eq!(count(&cbt.fallback_reasons, "not-physical"), 0, "{:?}", cbt.fallback_reasons);
    let inconsistent = count(&cbt.estimates, "inconsistent");
    assert!((inconsistent as f64) < 0.01 * cbt.blocks as f64, "{inconsistent} inconsistent of {}: {:?}", cbt.blocks, cbt.estimates);
    assert!(count(&cbt.estimates, "measured") as f64 > 0.85 * cbt.blocks as f64, "{:?}", cbt.estimates);
    // So its gain is the codebook's (0.98388 vs 0.98389 measured), well above
    // gps-only's (0.92839), on a tenth of the codebook's pilots.
    assert!(cbt.gain_mean > gps.gain_mean + 0.04, "codebook-tracking {} vs gps-only {}", cbt.gain_mean, gps.gain_mean);
    assert!(cbt.gain_p5 > gps.gain_p5 + 0.2, "p5 {} vs {}", cbt.gain_p5, gps.gain_p5);
    assert!((cbt.gain_mean - cb.gain_mean).abs() < 0.005, "codebook-tracking {} vs codebook {}", cbt.gain_mean, cb.gain_mean);
    assert!(cbt.pilots_mean < 0.2 * cb.pilots_mean, "pilots {} vs {}", cbt.pilots_mean, cb.pilots_mean);
    // No other scheme's estimate is not physical or (more than rarely) inconsistent.
    for x in &r.rows {
        assert_eq!(count(&x.fallback_reasons, "not-physical"), 0, "{}: {:?}", x.scheme, x.fallback_reasons);
        assert!((count(&x.estimates, "inconsistent") as f64) < 0.01 * x.blocks as f64, "{}: {:?}", x.scheme, x.estimates);
    }
}
