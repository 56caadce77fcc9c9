//! Beam-estimation schemes (SPEC §5 table), one type per file behind the [`Scheme`] trait.
//! A scheme takes the predicted direction and a front end, spends pilots, and returns
//! its estimate of the true direction (û, v̂). Pilots are counted by the tracker's
//! [`CountingFrontEnd`](crate::frontend::CountingFrontEnd), not by the scheme.
//!
//! Adding a scheme: write its file, declare its module below and add its
//! [`REGISTRY`] entry (`registry.rs`). Config validation, the experiments'
//! all-scheme lists and the plot colours derive from the registry.
//!
//! This file only declares and re-exports: the shared types sit in their own
//! files below the schemes ([`params`], [`context`], [`scheme`]), and a scheme
//! imports those files, never this facade, so no import runs in a circle.
pub mod codebook;
pub mod codebook_tracking;
pub mod context;
pub mod flank_track;
pub mod flight;
pub mod gps_only;
pub mod gpr_analog;
pub mod gp;
pub mod gpr_hybrid;
pub mod gpr_ml;
pub mod limits;
pub mod nr_beam_mgmt;
pub mod params;
pub mod perturbation;
pub mod registry;
pub mod scheme;

pub use context::{BlockContext, REFERENCE_ELEMENTS};
pub use flight::{FlightNoise, FlightPrior};
pub use gp::{GpBackend, GpFit, GpTarget};
pub use limits::SettingError;
pub use nr_beam_mgmt::NrParams;
pub use params::SchemeParams;
pub use registry::{build, names, UnknownScheme, REGISTRY};
pub use scheme::{PilotFit, Scheme, SchemeOutput};
