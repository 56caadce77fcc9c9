//! The validated configuration's types: what the rest of the program reads.
use crate::link::{LinkConfig, SigningKey};
use std::fmt;
use std::path::PathBuf;
use std::str::FromStr;
use std::time::Duration;

/// A tracking scheme's name (CLI/config names as in SPEC §5), validated
/// against the scheme registry ([`uavbeam_core::schemes::REGISTRY`]) — the one list
/// of schemes, so adding a scheme does not touch the config.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(transparent)]
pub struct Scheme(&'static str);

impl Scheme {
    pub fn as_str(self) -> &'static str {
        self.0
    }
}

impl fmt::Display for Scheme {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.0)
    }
}

impl FromStr for Scheme {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        uavbeam_core::schemes::names()
            .find(|n| *n == s)
            .map(Scheme)
            .ok_or_else(|| format!("one of {}", uavbeam_core::schemes::names().collect::<Vec<_>>().join(", ")))
    }
}

/// Position predictor between GPS fixes: the tracker's own type.
pub use uavbeam_core::tracker::PredictorKind as Predictor;

/// Addresses as written (`HOST:PORT`, pymavlink's UDP prefixes): the link layer's types.
pub use crate::link::address::{Direction, HostPort};

/// Geodetic position of the array's reference element.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Site {
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// m above mean sea level.
    pub alt_m: f64,
}

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ArrayConfig {
    pub nx: usize,
    pub ny: usize,
    pub phase_bits: u8,
    pub yaw_deg: f64,
    pub tilt_deg: f64,
    /// Largest off-boresight angle served (deg) and the element pattern
    /// exponent q of cosᵠθ.
    pub fov_deg: f64,
    pub element_exponent: f64,
}

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct UavConfig {
    pub nu: usize,
}

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TrackerConfig {
    pub scheme: Scheme,
    pub predictor: Predictor,
    pub pilot_period: Duration,
    /// Share of T_p a tracker worker may fill before it refuses new
    /// vehicles (admission control).
    pub max_worker_load: f64,
    pub eta: f64,
    pub epsilon: f64,
    pub max_iterations: u32,
    /// Candidate-grid points per main-lobe half-width 2/N.
    pub points_per_beamwidth: f64,
    /// Half-width of D_s in units of 2/N.
    pub search_half_width: f64,
    /// `nr-beam-mgmt`: P1 beams per 2/N, per axis.
    pub nr_p1_points_per_beamwidth: f64,
    /// `nr-beam-mgmt`: P3 fine-grid steps either side of the serving beam.
    pub nr_p3_half_points: u32,
    /// `nr-beam-mgmt`: a beam-failure instance is the serving beam this far
    /// below its reference (dB).
    pub nr_failure_threshold_db: f64,
    /// `nr-beam-mgmt`: consecutive failure instances before a P1 sweep.
    pub nr_failure_count: u32,
}

/// Closed interval `[lo, hi]`, 0 < lo < hi.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Interval {
    pub lo: f64,
    pub hi: f64,
}

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GprConfig {
    pub sigma_s: Interval,
    pub length_u: Interval,
    pub length_v: Interval,
    pub sigma_n: Interval,
    /// What the GP is fitted to (pilot magnitudes or powers).
    pub target: uavbeam_core::schemes::GpTarget,
}

/// The `[mavlink]` section: the links, the link settings, the signing
/// key file (read when the service starts, not when the config is
/// validated) and the tlog.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MavlinkConfig {
    /// The first `udpin` link's address (`udpin:` stripped), or
    /// `127.0.0.1:0` when no link is `udpin` (then unused).
    pub listen: HostPort,
    /// The links to vehicles (`listen`, `--mavlink`), in order.
    pub links: Vec<crate::link::Endpoint>,
    /// Ground-control stations to forward to (`forward`, `--forward`).
    pub forward: Vec<crate::link::Endpoint>,
    /// The link settings; `signing_key` stays `None` here (see [`MavlinkConfig::link_config`]).
    pub link: LinkConfig,
    pub signing_key_file: Option<PathBuf>,
    pub tlog: Option<PathBuf>,
    /// Start a new tlog file by size or time (`tlog_rotate`, `--tlog-rotate`).
    pub tlog_rotate: Option<crate::link::tlog::Rotate>,
}

impl MavlinkConfig {
    /// The link settings with the signing key read from its file, if configured.
    pub fn link_config(&self) -> std::result::Result<LinkConfig, crate::link::signing::SigningKeyError> {
        let signing_key = self.signing_key_file.as_deref().map(SigningKey::from_file).transpose()?;
        Ok(LinkConfig { signing_key, ..self.link.clone() })
    }
}

/// Which front end drives the array: one enum for the config (`A` = the
/// address as written, [`HostPort`]) and the service (`A` = the resolved
/// `SocketAddr`, `service::FrontEndSpec`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum FrontendKind<A = HostPort> {
    /// The in-process simulator.
    #[default]
    Sim,
    /// A front-end process speaking `docs/frontend-protocol.md`.
    Udp(A),
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrontendConfig {
    pub kind: FrontendKind,
    pub timeout: Duration,
    /// `sim` only: where SIM_STATE truth arrives (bound; `udpin:` stripped).
    pub truth: HostPort,
    /// `sim` only: per-element pilot SNR (dB).
    pub snr_db: f64,
    /// `sim` only: seed of the pilot noise.
    pub seed: u64,
    /// `sim` only: how the emulated world departs from the tracker's model
    /// (SPEC §9; a profile name or a file). The emulator applies it; the
    /// tracker never sees it.
    pub impairments: ImpairmentsSpec,
}

/// An impairments setting as written (profile name or file) and what it holds.
#[derive(Debug, Clone, PartialEq)]
pub struct ImpairmentsSpec {
    pub spec: String,
    pub value: uavbeam_core::impairments::Impairments,
}

impl Default for ImpairmentsSpec {
    fn default() -> Self {
        ImpairmentsSpec { spec: "ideal".into(), value: Default::default() }
    }
}

#[derive(Debug, Clone, Default, PartialEq)]
pub struct PublishConfig {
    pub targets: Vec<HostPort>,
    /// Targets may be broadcast addresses (the sockets get SO_BROADCAST).
    pub allow_broadcast: bool,
    pub stdout: bool,
    pub status_period: Duration,
    /// Block detail lines per second per vehicle (0 = off).
    pub block_detail_hz: f64,
}

/// The `[metrics]` section: the /metrics and /healthz server (off by default).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct MetricsConfig {
    /// The TCP address it serves on; `None`: no server.
    pub listen: Option<HostPort>,
    /// `/healthz` fails when no vehicle has been heard for this long.
    pub stale_after: Duration,
}

/// The validated configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    pub site: Site,
    pub array: ArrayConfig,
    pub uav: UavConfig,
    pub tracker: TrackerConfig,
    /// What a pilot and a measurement round cost on the air.
    pub airtime: uavbeam_core::airtime::Airtime,
    /// How the array's symbols and RF chains are shared (`[array]
    /// rf_chains`, `combiner` and `[frame]`).
    pub frame: uavbeam_core::schedule::FrameParams,
    pub gpr: GprConfig,
    pub mavlink: MavlinkConfig,
    pub frontend: FrontendConfig,
    pub publish: PublishConfig,
    pub bus: super::bus::BusConfig,
    pub metrics: MetricsConfig,
}

impl Config {
    /// Every section at its type's default: what the table's checks fill in.
    pub(super) fn blank() -> Self {
        Config {
            site: Site::default(),
            array: ArrayConfig::default(),
            uav: UavConfig::default(),
            tracker: TrackerConfig::default(),
            airtime: uavbeam_core::airtime::Airtime::default(),
            frame: uavbeam_core::schedule::FrameParams::default(),
            gpr: GprConfig::default(),
            mavlink: MavlinkConfig::default(),
            frontend: FrontendConfig::default(),
            publish: PublishConfig::default(),
            bus: super::bus::BusConfig::default(),
            metrics: MetricsConfig::default(),
        }
    }
}
