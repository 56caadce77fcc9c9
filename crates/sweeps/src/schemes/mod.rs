//! Schemes on a fixed codebook: what each reads at a sample and which beam it selects — exhaustive, position-only, local search, NR beam management and the GPS-aided tracker.
use crate::frontend::DatasetFrontEnd;
use nalgebra::Vector3;
use uavbeam_core::frontend::FrontEndError;

pub mod exhaustive;
pub mod gps_track;
pub mod local_search;
pub mod neighbours;
pub mod nr;
pub mod position_only;

/// What a scheme knows of a sample besides its reads: when, and the fix.
#[derive(Debug, Clone, Copy)]
pub struct Step {
    pub index: usize,
    pub t: f64,
    pub pos_enu: Vector3<f64>,
    /// The fix's velocity (ENU, m/s) when the file has speed and heading.
    pub vel_enu: Option<Vector3<f64>>,
}

/// A scheme over a codebook front end.
pub trait SweepScheme {
    fn name(&self) -> String;
    /// Whether it uses the fixes, and so the calibration before it starts.
    fn uses_fixes(&self) -> bool;
    /// Read what it wants of the current sample and select a beam (0-based).
    fn select(&mut self, s: &Step, fe: &mut DatasetFrontEnd) -> Result<usize, FrontEndError>;
    /// The calibration it holds now (with what it learned from its reads).
    fn calibration(&self) -> Option<crate::calibrate::Calibration> {
        None
    }
    /// The core calibration filter's estimates (mount error, GPS offset,
    /// latency), when it runs one.
    fn mount_report(&self) -> Option<uavbeam_core::tracker::calibration::CalibrationReport> {
        None
    }
}

/// The strongest of `beams` by their read `powers`: (beam, power).
pub fn strongest(beams: &[usize], powers: &[f64]) -> (usize, f64) {
    beams.iter().zip(powers).fold((beams[0], f64::NEG_INFINITY), |b, (&k, &p)| if p > b.1 { (k, p) } else { b })
}

/// Read every beam and take the strongest.
pub fn full_sweep(fe: &mut DatasetFrontEnd) -> Result<(usize, Vec<f64>), FrontEndError> {
    let all: Vec<usize> = (0..fe.beams()).collect();
    let p = fe.read(&all)?;
    Ok((strongest(&all, &p).0, p))
}
