//! The scheme registry: every scheme by its CLI/config name, and building one by name.
use super::params::SchemeParams;
use super::scheme::Scheme;
use super::{codebook, codebook_tracking, flank_track, gpr_analog, gpr_hybrid, gpr_ml, gps_only, nr_beam_mgmt, perturbation};

type Ctor = fn(&SchemeParams) -> Box<dyn Scheme>;

/// Every scheme by name, in the order experiments list them.
pub const REGISTRY: &[(&str, Ctor)] = &[
    ("gps-only", |_| Box::new(gps_only::GpsOnly)),
    ("codebook", |_| Box::new(codebook::Codebook)),
    ("codebook-tracking", |_| Box::new(codebook_tracking::CodebookTracking::default())),
    ("nr-beam-mgmt", |_| Box::new(nr_beam_mgmt::NrBeamMgmt::default())),
    ("perturbation", |_| Box::new(perturbation::Perturbation)),
    ("gpr-analog", |p| Box::new(gpr_analog::GprAnalog::new(p))),
    ("gpr-hybrid", |p| Box::new(gpr_hybrid::GprHybrid::new(p))),
    ("gpr-ml", |p| Box::new(gpr_ml::GprMl::new(p))),
    ("flank-track", |_| Box::new(flank_track::FlankTrack::default())),
];

/// All scheme names.
pub fn names() -> impl Iterator<Item = &'static str> {
    REGISTRY.iter().map(|(n, _)| *n)
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("unknown scheme {0:?} (expected one of: {list})", list = names().collect::<Vec<_>>().join(", "))]
pub struct UnknownScheme(pub String);

/// Build a scheme by its name.
pub fn build(name: &str, params: &SchemeParams) -> Result<Box<dyn Scheme>, UnknownScheme> {
    REGISTRY
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, ctor)| ctor(params))
        .ok_or_else(|| UnknownScheme(name.to_string()))
}
