//! Configuration: `config/default.toml`, an optional user file merged over it,
//! and command-line overrides.
//!
//! Layers are kept apart, ripgrep style: [`GsArgs`] holds the raw flags as
//! typed by the user, `Raw*` structs mirror the TOML (strict:
//! `deny_unknown_fields`), and [`Config`] is the validated result the rest of
//! the program uses. Every error names the key (`array.phase_bits`) or flag
//! (`--site`) and says what was expected.

use serde::Deserialize;
use std::fmt;
use std::net::{IpAddr, SocketAddr, ToSocketAddrs};
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::Duration;

use crate::link::{ClockRules, GsType, LinkConfig, SigningKey};

/// The built-in defaults (the paper's settings).
pub const DEFAULT_TOML: &str = include_str!("../config/default.toml");

// ------------------------------------------------------------------ CLI --

/// `uavbeam gs` flags (raw, unvalidated; see [`Config::build`]).
#[derive(Debug, Clone, Default, PartialEq, clap::Args)]
pub struct GsArgs {
    /// Configuration file merged over the built-in defaults.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Array reference-element position: latitude, longitude (degrees), altitude (m MSL).
    #[arg(long, value_name = "LAT,LON,ALT_M", allow_hyphen_values = true)]
    pub site: Option<String>,
    /// MAVLink listen address.
    #[arg(long, value_name = "udpin:HOST:PORT")]
    pub mavlink: Option<String>,
    /// Array front end: the in-process simulator or a front-end process.
    #[arg(long, value_name = "sim|udp:HOST:PORT")]
    pub frontend: Option<String>,
    /// Beam-command subscriber (repeatable; replaces the file's list).
    #[arg(long = "publish", value_name = "udp:HOST:PORT")]
    pub publish: Vec<String>,
    /// Record every received MAVLink frame to this tlog (appended).
    #[arg(long, value_name = "FILE")]
    pub tlog: Option<PathBuf>,
    /// Tracking scheme (gps-only, codebook, codebook-tracking, perturbation,
    /// gpr-analog, gpr-hybrid, gpr-ml).
    #[arg(long, value_name = "NAME")]
    pub scheme: Option<String>,
    /// Also print beam commands and status lines on stdout.
    #[arg(long)]
    pub stdout: bool,
    /// `--frontend sim`: where the simulator's SIM_STATE truth arrives.
    #[arg(long, value_name = "udpin:HOST:PORT")]
    pub truth: Option<String>,
    /// `--frontend sim`: per-element pilot SNR in dB.
    #[arg(long, value_name = "DB", allow_hyphen_values = true)]
    pub snr: Option<f64>,
}

// -------------------------------------------------------------- errors --

/// A configuration problem.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config file {path}: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// TOML syntax, unknown key, missing key or wrong type (the message names
    /// the key and, for syntax errors, the line).
    #[error("{origin}: {message}")]
    Parse { origin: String, message: String },
    /// A value outside what the key accepts.
    #[error("{key}: expected {expected}, found {found}")]
    Invalid {
        key: String,
        expected: String,
        found: String,
    },
}

impl ConfigError {
    fn invalid(key: &str, expected: impl Into<String>, found: impl fmt::Display) -> Self {
        Self::Invalid {
            key: key.to_string(),
            expected: expected.into(),
            found: found.to_string(),
        }
    }
}

type Result<T> = std::result::Result<T, ConfigError>;

// ----------------------------------------------------------- raw (TOML) --

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    site: RawSite,
    array: RawArray,
    uav: RawUav,
    tracker: RawTracker,
    gpr: RawGpr,
    mavlink: RawMavlink,
    frontend: RawFrontend,
    publish: RawPublish,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSite {
    lat: f64,
    lon: f64,
    alt_m: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawArray {
    nx: i64,
    ny: i64,
    phase_bits: i64,
    yaw_deg: f64,
    tilt_deg: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawUav {
    nu: i64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTracker {
    scheme: String,
    predictor: String,
    pilot_period_ms: i64,
    eta: f64,
    epsilon: f64,
    max_iterations: i64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawGpr {
    sigma_s: [f64; 2],
    length_u: [f64; 2],
    length_v: [f64; 2],
    sigma_n: [f64; 2],
    target: String,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawMavlink {
    listen: String,
    gs_sysid: i64,
    gs_compid: i64,
    gs_type: String,
    position_interval_ms: i64,
    attitude_interval_ms: i64,
    heartbeat_period_ms: i64,
    link_loss_heartbeats: i64,
    command_retry_ms: i64,
    stale_after_ms: i64,
    reboot_backstep_ms: i64,
    max_vehicles: i64,
    evict_after_s: i64,
    #[serde(default)]
    signing_key_file: Option<PathBuf>,
    require_signed: bool,
    #[serde(default)]
    tlog: Option<PathBuf>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFrontend {
    kind: String,
    timeout_ms: i64,
    truth: String,
    snr_db: f64,
    seed: i64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPublish {
    targets: Vec<String>,
    stdout: bool,
    status_period_ms: i64,
}

// ------------------------------------------------------- validated types --

/// A tracking scheme's name (CLI/config names as in SPEC §5), validated
/// against the scheme registry ([`crate::schemes::REGISTRY`]) — the one list
/// of schemes, so adding a scheme does not touch the config.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize)]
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
        crate::schemes::names()
            .find(|n| *n == s)
            .map(Scheme)
            .ok_or_else(|| format!("one of {}", crate::schemes::names().collect::<Vec<_>>().join(", ")))
    }
}

/// Position predictor between GPS fixes: the tracker's own type.
pub use crate::tracker::PredictorKind as Predictor;

/// `host:port` as written (resolved when used). IPv6 literals in brackets.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct HostPort {
    pub host: String,
    pub port: u16,
}

impl fmt::Display for HostPort {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.host.contains(':') {
            write!(f, "[{}]:{}", self.host, self.port)
        } else {
            write!(f, "{}:{}", self.host, self.port)
        }
    }
}

impl HostPort {
    /// Parse `HOST:PORT` (`[V6]:PORT` for IPv6).
    pub fn parse(s: &str) -> std::result::Result<Self, String> {
        let (host, port) = if let Some(rest) = s.strip_prefix('[') {
            let (h, p) = rest.split_once("]:").ok_or("[IPV6]:PORT")?;
            h.parse::<std::net::Ipv6Addr>()
                .map_err(|_| "a valid IPv6 address in brackets")?;
            (h, p)
        } else {
            let (h, p) = s.rsplit_once(':').ok_or("HOST:PORT")?;
            if h.contains(':') {
                return Err("IPv6 addresses in brackets, [V6]:PORT".into());
            }
            (h, p)
        };
        let valid_host = !host.is_empty()
            && host
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '-' | '_' | ':'));
        if !valid_host {
            return Err("a host name or IP address before the port".into());
        }
        let port: u16 = port
            .parse()
            .map_err(|_| "a port number 0..=65535 after the host")?;
        Ok(Self {
            host: host.to_string(),
            port,
        })
    }

    /// The IP address, if the host is a literal.
    pub fn ip(&self) -> Option<IpAddr> {
        self.host.parse().ok()
    }

    /// Resolve to the first socket address.
    pub fn resolve(&self) -> std::io::Result<SocketAddr> {
        if let Some(ip) = self.ip() {
            return Ok(SocketAddr::new(ip, self.port));
        }
        (self.host.as_str(), self.port)
            .to_socket_addrs()?
            .next()
            .ok_or_else(|| {
                std::io::Error::new(std::io::ErrorKind::NotFound, format!("{self}: no address"))
            })
    }
}

/// Geodetic position of the array's reference element.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Site {
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// m above mean sea level.
    pub alt_m: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArrayConfig {
    pub nx: usize,
    pub ny: usize,
    pub phase_bits: u8,
    pub yaw_deg: f64,
    pub tilt_deg: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UavConfig {
    pub nu: usize,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerConfig {
    pub scheme: Scheme,
    pub predictor: Predictor,
    pub pilot_period: Duration,
    pub eta: f64,
    pub epsilon: f64,
    pub max_iterations: u32,
}

/// Closed interval `[lo, hi]`, 0 < lo < hi.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds {
    pub lo: f64,
    pub hi: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GprConfig {
    pub sigma_s: Bounds,
    pub length_u: Bounds,
    pub length_v: Bounds,
    pub sigma_n: Bounds,
    /// What the GP is fitted to (pilot magnitudes or powers).
    pub target: crate::schemes::GpTarget,
}

#[derive(Debug, Clone, PartialEq)]
pub struct MavlinkConfig {
    /// UDP address to bind (`udpin:` stripped).
    pub listen: HostPort,
    pub gs_sysid: u8,
    pub gs_compid: u8,
    pub gs_type: GsType,
    pub position_interval: Duration,
    pub attitude_interval: Duration,
    pub heartbeat_period: Duration,
    pub link_loss_heartbeats: u32,
    pub command_retry: Duration,
    pub stale_after: Duration,
    pub reboot_backstep: Duration,
    pub max_vehicles: usize,
    pub evict_after: Duration,
    pub signing_key_file: Option<PathBuf>,
    pub require_signed: bool,
    pub tlog: Option<PathBuf>,
}

impl MavlinkConfig {
    /// Build the link settings, reading the signing key file if configured.
    pub fn link_config(
        &self,
    ) -> std::result::Result<LinkConfig, crate::link::signing::SigningKeyError> {
        let signing_key = self
            .signing_key_file
            .as_deref()
            .map(SigningKey::from_file)
            .transpose()?;
        Ok(LinkConfig {
            gs_sysid: self.gs_sysid,
            gs_compid: self.gs_compid,
            gs_type: self.gs_type,
            position_interval: self.position_interval,
            attitude_interval: self.attitude_interval,
            heartbeat_period: self.heartbeat_period,
            link_loss_heartbeats: self.link_loss_heartbeats,
            command_retry: self.command_retry,
            clock: ClockRules {
                reboot_backstep: self.reboot_backstep,
                stale_after: self.stale_after,
                ..ClockRules::default()
            },
            gate: crate::link::JumpGate::default(),
            max_vehicles: self.max_vehicles,
            evict_after: self.evict_after,
            signing_key,
            require_signed: self.require_signed,
            signing_link_id: 0,
        })
    }
}

/// Which front end drives the array.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum FrontendKind {
    /// The in-process simulator.
    Sim,
    /// A front-end process speaking `docs/frontend-protocol.md`.
    Udp(HostPort),
}

#[derive(Debug, Clone, PartialEq)]
pub struct FrontendConfig {
    pub kind: FrontendKind,
    pub timeout: Duration,
    /// `sim` only: where SIM_STATE truth arrives (`udpin:` stripped).
    pub truth: HostPort,
    /// `sim` only: per-element pilot SNR (dB).
    pub snr_db: f64,
    /// `sim` only: seed of the pilot noise.
    pub seed: u64,
}

#[derive(Debug, Clone, PartialEq)]
pub struct PublishConfig {
    pub targets: Vec<HostPort>,
    pub stdout: bool,
    pub status_period: Duration,
}

/// The validated configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    pub site: Site,
    pub array: ArrayConfig,
    pub uav: UavConfig,
    pub tracker: TrackerConfig,
    pub gpr: GprConfig,
    pub mavlink: MavlinkConfig,
    pub frontend: FrontendConfig,
    pub publish: PublishConfig,
}

// ------------------------------------------------------------- parsing --

/// Parse `udp:HOST:PORT`-style endpoints.
pub fn parse_endpoint(key: &str, scheme: &str, s: &str) -> Result<HostPort> {
    let expected = format!("\"{scheme}:HOST:PORT\"");
    let rest = s
        .strip_prefix(scheme)
        .and_then(|r| r.strip_prefix(':'))
        .ok_or_else(|| ConfigError::invalid(key, expected.clone(), format!("{s:?}")))?;
    HostPort::parse(rest).map_err(|why| {
        ConfigError::invalid(key, format!("{expected} with {why}"), format!("{s:?}"))
    })
}

/// Parse `LAT,LON,ALT_M`.
pub fn parse_site(key: &str, s: &str) -> Result<Site> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let bad = || {
        ConfigError::invalid(
            key,
            "LAT,LON,ALT_M (three numbers: degrees, degrees, metres MSL)",
            format!("{s:?}"),
        )
    };
    let [lat, lon, alt] = parts.as_slice() else {
        return Err(bad());
    };
    let num = |v: &str| v.parse::<f64>().map_err(|_| bad());
    validate_site(key, num(lat)?, num(lon)?, num(alt)?)
}

fn validate_site(prefix: &str, lat: f64, lon: f64, alt: f64) -> Result<Site> {
    let k = |f: &str| {
        if prefix.starts_with("--") {
            prefix.to_string()
        } else {
            format!("{prefix}.{f}")
        }
    };
    Ok(Site {
        lat_deg: float_in(&k("lat"), lat, -90.0, 90.0)?,
        lon_deg: float_in(&k("lon"), lon, -180.0, 180.0)?,
        alt_m: float_in(&k("alt_m"), alt, -1_000.0, 30_000.0)?,
    })
}

fn float_in(key: &str, v: f64, lo: f64, hi: f64) -> Result<f64> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(ConfigError::invalid(
            key,
            format!("a number in [{lo}, {hi}]"),
            v,
        ))
    }
}

fn positive(key: &str, v: f64) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(ConfigError::invalid(key, "a finite number > 0", v))
    }
}

fn int_in(key: &str, v: i64, lo: i64, hi: i64) -> Result<i64> {
    if (lo..=hi).contains(&v) {
        Ok(v)
    } else {
        Err(ConfigError::invalid(
            key,
            format!("an integer in {lo}..={hi}"),
            v,
        ))
    }
}

fn millis(key: &str, v: i64, lo: i64, hi: i64) -> Result<Duration> {
    int_in(key, v, lo, hi).map(|v| Duration::from_millis(v as u64))
}

fn bounds(key: &str, b: [f64; 2]) -> Result<Bounds> {
    let [lo, hi] = b;
    if lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi {
        Ok(Bounds { lo, hi })
    } else {
        Err(ConfigError::invalid(
            key,
            "[lower, upper] with 0 < lower < upper",
            format!("[{lo}, {hi}]"),
        ))
    }
}

fn parse_scheme(key: &str, s: &str) -> Result<Scheme> {
    s.parse()
        .map_err(|expected| ConfigError::invalid(key, expected, format!("{s:?}")))
}

fn parse_frontend(key: &str, s: &str) -> Result<FrontendKind> {
    if s == "sim" {
        return Ok(FrontendKind::Sim);
    }
    if s.starts_with("udp:") {
        return parse_endpoint(key, "udp", s).map(FrontendKind::Udp);
    }
    Err(ConfigError::invalid(
        key,
        "\"sim\" or \"udp:HOST:PORT\"",
        format!("{s:?}"),
    ))
}

/// Merge `over` into `base`, table by table; other values are replaced.
fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

fn parse_table(origin: &str, text: &str) -> Result<toml::Table> {
    text.parse::<toml::Table>().map_err(|e| ConfigError::Parse {
        origin: origin.to_string(),
        message: e.to_string().trim_end().to_string(),
    })
}

impl Default for Config {
    fn default() -> Self {
        // The built-in file is tested to validate (tests/config.rs).
        match Self::from_sources(None) {
            Ok(c) => c,
            Err(e) => panic!("built-in config/default.toml is invalid: {e}"),
        }
    }
}

impl Config {
    /// Defaults merged with an optional `(origin, toml_text)` user layer.
    pub fn from_sources(user: Option<(&str, &str)>) -> Result<Self> {
        let mut table = parse_table("built-in config/default.toml", DEFAULT_TOML)?;
        let origin = match user {
            Some((origin, text)) => {
                merge(&mut table, parse_table(origin, text)?);
                origin
            }
            None => "built-in config/default.toml",
        };
        let raw: RawConfig = table
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError::Parse {
                origin: origin.to_string(),
                message: e.to_string().trim_end().replace('\n', " "),
            })?;
        Self::validate(raw)
    }

    /// Defaults merged with the TOML file at `path`.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_sources(Some((&path.display().to_string(), &text)))
    }

    /// Defaults, then `--config FILE`, then the other flags.
    pub fn build(args: &GsArgs) -> Result<Self> {
        let mut cfg = match &args.config {
            Some(p) => Self::from_file(p)?,
            None => Self::from_sources(None)?,
        };
        cfg.apply_args(args)?;
        Ok(cfg)
    }

    /// Apply command-line overrides (validated; errors name the flag).
    pub fn apply_args(&mut self, args: &GsArgs) -> Result<()> {
        if let Some(s) = &args.site {
            self.site = parse_site("--site", s)?;
        }
        if let Some(s) = &args.mavlink {
            self.mavlink.listen = parse_endpoint("--mavlink", "udpin", s)?;
        }
        if let Some(s) = &args.frontend {
            self.frontend.kind = parse_frontend("--frontend", s)?;
        }
        if !args.publish.is_empty() {
            self.publish.targets = args
                .publish
                .iter()
                .map(|s| parse_endpoint("--publish", "udp", s))
                .collect::<Result<_>>()?;
        }
        if let Some(p) = &args.tlog {
            self.mavlink.tlog = Some(p.clone());
        }
        if let Some(s) = &args.scheme {
            self.tracker.scheme = parse_scheme("--scheme", s)?;
        }
        if args.stdout {
            self.publish.stdout = true;
        }
        if let Some(s) = &args.truth {
            self.frontend.truth = parse_endpoint("--truth", "udpin", s)?;
        }
        if let Some(db) = args.snr {
            self.frontend.snr_db = float_in("--snr", db, -50.0, 100.0)?;
        }
        Ok(())
    }

    fn validate(r: RawConfig) -> Result<Self> {
        let site = validate_site("site", r.site.lat, r.site.lon, r.site.alt_m)?;
        let array = ArrayConfig {
            nx: int_in("array.nx", r.array.nx, 1, 64)? as usize,
            ny: int_in("array.ny", r.array.ny, 1, 64)? as usize,
            phase_bits: int_in("array.phase_bits", r.array.phase_bits, 1, 8)? as u8,
            yaw_deg: float_in("array.yaw_deg", r.array.yaw_deg, -360.0, 360.0)?,
            tilt_deg: float_in("array.tilt_deg", r.array.tilt_deg, 0.0, 90.0)?,
        };
        let uav = UavConfig {
            nu: int_in("uav.nu", r.uav.nu, 1, 64)? as usize,
        };
        let t = &r.tracker;
        let tracker = TrackerConfig {
            scheme: parse_scheme("tracker.scheme", &t.scheme)?,
            predictor: match t.predictor.as_str() {
                "paper" => Predictor::Paper,
                "kalman" => Predictor::Kalman,
                other => {
                    return Err(ConfigError::invalid(
                        "tracker.predictor",
                        "\"paper\" or \"kalman\"",
                        format!("{other:?}"),
                    ))
                }
            },
            pilot_period: millis("tracker.pilot_period_ms", t.pilot_period_ms, 1, 1000)?,
            eta: positive("tracker.eta", t.eta)?,
            epsilon: positive("tracker.epsilon", t.epsilon)?,
            max_iterations: int_in("tracker.max_iterations", t.max_iterations, 1, 10_000)? as u32,
        };
        let gpr = GprConfig {
            sigma_s: bounds("gpr.sigma_s", r.gpr.sigma_s)?,
            length_u: bounds("gpr.length_u", r.gpr.length_u)?,
            length_v: bounds("gpr.length_v", r.gpr.length_v)?,
            sigma_n: bounds("gpr.sigma_n", r.gpr.sigma_n)?,
            target: r
                .gpr
                .target
                .parse()
                .map_err(|_| ConfigError::invalid("gpr.target", "\"power\" or \"magnitude\"", format!("{:?}", r.gpr.target)))?,
        };
        let m = &r.mavlink;
        let heartbeat_period = millis(
            "mavlink.heartbeat_period_ms",
            m.heartbeat_period_ms,
            100,
            60_000,
        )?;
        let mavlink = MavlinkConfig {
            listen: parse_endpoint("mavlink.listen", "udpin", &m.listen)?,
            gs_sysid: int_in("mavlink.gs_sysid", m.gs_sysid, 1, 255)? as u8,
            gs_compid: int_in("mavlink.gs_compid", m.gs_compid, 1, 255)? as u8,
            gs_type: match m.gs_type.as_str() {
                "antenna-tracker" => GsType::AntennaTracker,
                "gcs" => GsType::Gcs,
                other => {
                    return Err(ConfigError::invalid(
                        "mavlink.gs_type",
                        "\"antenna-tracker\" or \"gcs\"",
                        format!("{other:?}"),
                    ));
                }
            },
            position_interval: millis(
                "mavlink.position_interval_ms",
                m.position_interval_ms,
                1,
                60_000,
            )?,
            attitude_interval: millis(
                "mavlink.attitude_interval_ms",
                m.attitude_interval_ms,
                1,
                60_000,
            )?,
            heartbeat_period,
            link_loss_heartbeats: int_in(
                "mavlink.link_loss_heartbeats",
                m.link_loss_heartbeats,
                1,
                1000,
            )? as u32,
            command_retry: millis("mavlink.command_retry_ms", m.command_retry_ms, 10, 60_000)?,
            stale_after: millis("mavlink.stale_after_ms", m.stale_after_ms, 1, 3_600_000)?,
            reboot_backstep: millis(
                "mavlink.reboot_backstep_ms",
                m.reboot_backstep_ms,
                1,
                3_600_000,
            )?,
            max_vehicles: int_in("mavlink.max_vehicles", m.max_vehicles, 1, 65_536)? as usize,
            evict_after: Duration::from_secs(int_in(
                "mavlink.evict_after_s",
                m.evict_after_s,
                1,
                7 * 86_400,
            )? as u64),
            signing_key_file: m.signing_key_file.clone(),
            require_signed: m.require_signed,
            tlog: m.tlog.clone(),
        };
        if mavlink.require_signed && mavlink.signing_key_file.is_none() {
            return Err(ConfigError::invalid(
                "mavlink.require_signed",
                "mavlink.signing_key_file to be set when signing is required",
                "require_signed = true without a key file",
            ));
        }
        if mavlink.evict_after < heartbeat_period * mavlink.link_loss_heartbeats {
            return Err(ConfigError::invalid(
                "mavlink.evict_after_s",
                "at least heartbeat_period_ms × link_loss_heartbeats",
                format!("{} s", mavlink.evict_after.as_secs()),
            ));
        }
        let frontend = FrontendConfig {
            kind: parse_frontend("frontend.kind", &r.frontend.kind)?,
            timeout: millis("frontend.timeout_ms", r.frontend.timeout_ms, 1, 10_000)?,
            truth: parse_endpoint("frontend.truth", "udpin", &r.frontend.truth)?,
            snr_db: float_in("frontend.snr_db", r.frontend.snr_db, -50.0, 100.0)?,
            seed: int_in("frontend.seed", r.frontend.seed, 0, i64::MAX)? as u64,
        };
        let publish = PublishConfig {
            targets: r
                .publish
                .targets
                .iter()
                .enumerate()
                .map(|(i, s)| parse_endpoint(&format!("publish.targets[{i}]"), "udp", s))
                .collect::<Result<_>>()?,
            stdout: r.publish.stdout,
            status_period: millis(
                "publish.status_period_ms",
                r.publish.status_period_ms,
                100,
                3_600_000,
            )?,
        };
        Ok(Self {
            site,
            array,
            uav,
            tracker,
            gpr,
            mavlink,
            frontend,
            publish,
        })
    }
}
