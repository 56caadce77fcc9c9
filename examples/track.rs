//! The core tracker used as a library: one simulated vehicle (truth motion, GPS, EGI and the in-process front end, a seeded `Scenario`) tracked by `flank-track` for 10 s; prints the achieved gain and the pilots per block each second, and fails below a mean gain of 0.99.
use std::process::ExitCode;
use uavbeam_core::scenario::{Scenario, ScenarioError, WorldParams};
use uavbeam_core::tracker::TrackerParams;

/// Per second of flight: the mean achieved gain and pilots per block.
fn track(scheme: &str, seed: u64, seconds: usize) -> Result<Vec<(f64, f64)>, ScenarioError> {
    let mut world = Scenario::new(WorldParams::default(), TrackerParams::default(), scheme, seed)?;
    let blocks = (1.0 / world.world.pilot_period_s).round() as usize;
    (0..seconds)
        .map(|_| {
            let (mut gain, mut pilots) = (0.0, 0);
            for _ in 0..blocks {
                let block = world.step()?;
                gain += block.gain;
                pilots += block.report.pilots;
            }
            Ok((gain / blocks as f64, pilots as f64 / blocks as f64))
        })
        .collect()
}

fn mean_gain(per_second: &[(f64, f64)]) -> f64 {
    per_second.iter().map(|s| s.0).sum::<f64>() / per_second.len() as f64
}

fn main() -> ExitCode {
    let per_second = match track("flank-track", 1, 10) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("track: {e}");
            return ExitCode::FAILURE;
        }
    };
    for (i, (gain, pilots)) in per_second.iter().enumerate() {
        println!("t = {:2} s   gain {gain:.5}   pilots/block {pilots:5.2}", i + 1);
    }
    let mean = mean_gain(&per_second);
    println!("mean gain {mean:.5}");
    if mean < 0.99 {
        eprintln!("track: mean gain {mean:.5} below 0.99");
        return ExitCode::FAILURE;
    }
    ExitCode::SUCCESS
}

#[test]
fn the_beam_stays_on_the_vehicle_and_pilots_are_spent() {
    let per_second = track("flank-track", 1, 10).expect("scenario");
    assert!(mean_gain(&per_second) >= 0.99, "{per_second:?}");
    assert!(per_second.iter().any(|s| s.1 > 0.0), "{per_second:?}");
}
