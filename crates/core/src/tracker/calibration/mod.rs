//! Calibration from the pilots (beyond the paper): what is systematic between the flight data and the pilots — GPS offset, telemetry latency, the array's mount error, the noise floor — estimated slowly and causally, and a check of the declared GPS model against the pilots.
//!
//! The pilots measure the direction in the array's own axes; the fix says
//! where the UAV is in the site frame. A fix offset b, a latency L and a
//! mount error ω each move the GPS-derived direction away from the
//! pilot-derived one in their own way over the geometries a flight visits:
//! b by b⊥/range, L along the track by v·L/range, ω by a rotation of every
//! direction. [`estimator`] filters them; [`model_check`] watches the
//! normalised innovations of the pilot fits against the declared GPS model.
pub mod estimator;
pub mod model_check;
pub mod params;
pub mod state;

pub use estimator::Calibration;
pub use model_check::ModelCheck;
pub use params::CalibrationParams;
pub use crate::frames::mount_rotation;
pub use state::{CalibrationReport, Correction, FitObservation};
