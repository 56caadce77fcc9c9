//! Configuration: `config/default.toml`, an optional user file merged over it (`--config`, `$UAVBEAM_CONFIG` or `/etc/uavbeam/uavbeam.toml`), and command-line overrides.
//!
//! Layers are kept apart, ripgrep style: [`GsArgs`] holds the raw flags as
//! typed by the user (`args.rs`); `table.rs` declares every key once — its
//! TOML type, its rule (`rules.rs`), where it lives in the [`Config`] the
//! rest of the program uses (`values.rs`) and, for a tracker setting, its
//! core parameter — and from it come the strict mirror of the TOML
//! (`deny_unknown_fields`), the validation (`validate.rs` adds the checks
//! across sections and the core's), `config --print` (`print.rs`) and the
//! one mapping to the core's tracker parameters (`tracker_params.rs`, used
//! by the service, the replay and the experiments alike); `flags.rs` holds
//! the value checks of the other commands' flags. Every error names the
//! key (`array.phase_bits`) or flag (`--site`) and says what was expected.
mod args;
mod bus;
mod error;
pub mod impairments;
pub mod flags;
mod parse;
mod print;
mod raw;
mod rules;
mod table;
mod tracker_params;
mod validate;
mod values;

pub use args::{ConfigArgs, GsArgs};
pub use bus::{bus_url, site_id, BusConfig};
pub use error::ConfigError;
pub use parse::{check_publish_addr, parse_endpoint, parse_link, udp_endpoint};
pub use table::parse_site;
pub use values::*;

use error::Result;
use std::path::{Path, PathBuf};

/// The sections of a ground-station config file, as the table (`table.rs`)
/// has them (a test checks the two agree). The simulated vehicle reads a GS
/// file's `[site]` and ignores the others.
pub const SECTIONS: [&str; 12] = ["site", "array", "uav", "tracker", "airtime", "frame", "gpr", "mavlink", "frontend", "publish", "bus", "metrics"];

/// The environment variable naming a config file when `--config` is not given.
pub const CONFIG_ENV: &str = "UAVBEAM_CONFIG";
/// The system-wide config file, used when it exists and neither `--config`
/// nor `$UAVBEAM_CONFIG` names one (the systemd unit's, `deploy/`).
pub const SYSTEM_CONFIG: &str = "/etc/uavbeam/uavbeam.toml";

/// Which configuration file a ground station uses over the built-in defaults.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ConfigSource {
    /// `--config FILE`.
    Flag(PathBuf),
    /// `$UAVBEAM_CONFIG`.
    Env(PathBuf),
    /// `/etc/uavbeam/uavbeam.toml`, which exists.
    System(PathBuf),
    /// None: the built-in defaults.
    BuiltIn,
}

impl ConfigSource {
    /// The search: `--config FILE`, else `$UAVBEAM_CONFIG` (if set and not
    /// empty; a file named there must exist, like `--config`'s), else
    /// `system` if it exists, else the built-ins.
    pub fn locate(flag: Option<&Path>, env: Option<&std::ffi::OsStr>, system: &Path) -> Self {
        if let Some(p) = flag {
            return Self::Flag(p.to_path_buf());
        }
        match env {
            Some(v) if !v.is_empty() => Self::Env(PathBuf::from(v)),
            _ if system.is_file() => Self::System(system.to_path_buf()),
            _ => Self::BuiltIn,
        }
    }

    /// The file to read, if any.
    pub fn file(&self) -> Option<&Path> {
        match self {
            Self::Flag(p) | Self::Env(p) | Self::System(p) => Some(p),
            Self::BuiltIn => None,
        }
    }
}

impl std::fmt::Display for ConfigSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Flag(p) => write!(f, "{} (--config) over the built-in defaults", p.display()),
            Self::Env(p) => write!(f, "{} (${CONFIG_ENV}) over the built-in defaults", p.display()),
            Self::System(p) => write!(f, "{} over the built-in defaults", p.display()),
            Self::BuiltIn => write!(f, "the built-in defaults (no --config, ${CONFIG_ENV} or {SYSTEM_CONFIG})"),
        }
    }
}

/// The built-in defaults (the paper's settings).
pub const DEFAULT_TOML: &str = include_str!("../../../../config/default.toml");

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
        let mut doc = raw::parse_table("built-in config/default.toml", DEFAULT_TOML)?;
        let origin = match user {
            Some((origin, text)) => {
                raw::merge(&mut doc, raw::parse_table(origin, text)?);
                origin
            }
            None => "built-in config/default.toml",
        };
        let raw: table::RawConfig = doc
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError::Parse {
                origin: origin.to_string(),
                message: e.to_string().trim_end().replace('\n', " "),
            })?;
        validate::config(raw)
    }

    /// Defaults merged with the TOML file at `path`.
    pub fn from_file(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Read {
            path: path.display().to_string(),
            error,
        })?;
        Self::from_sources(Some((&path.display().to_string(), &text)))
    }

    /// Defaults, then the file [`ConfigSource::locate`] finds (`--config
    /// FILE`, `$UAVBEAM_CONFIG`, `/etc/uavbeam/uavbeam.toml`), then the
    /// other flags; logs at info which file was used (once it all validated,
    /// so an error stays the one line on stderr).
    pub fn build(args: &GsArgs) -> Result<Self> {
        let (cfg, source) = Self::load(args)?;
        tracing::info!("configuration: {source}");
        Ok(cfg)
    }

    /// [`Config::build`] without the log line: the config and where it came from.
    pub fn load(args: &GsArgs) -> Result<(Self, ConfigSource)> {
        let env = std::env::var_os(CONFIG_ENV);
        Self::load_from(args, ConfigSource::locate(args.config.as_deref(), env.as_deref(), Path::new(SYSTEM_CONFIG)))
    }

    /// Defaults, the file of `source`, then the other flags.
    pub fn load_from(args: &GsArgs, source: ConfigSource) -> Result<(Self, ConfigSource)> {
        let mut cfg = match source.file() {
            Some(p) => Self::from_file(p)?,
            None => Self::from_sources(None)?,
        };
        cfg.apply_args(args)?;
        Ok((cfg, source))
    }

    /// One line on the front end in use (logged at start-up): the simulator
    /// says where its truth is expected, since nothing tracks without it.
    pub fn frontend_summary(&self) -> String {
        match &self.frontend.kind {
            FrontendKind::Sim => format!(
                "front end: the simulated one in process (no front-end process; --frontend udpout:HOST:PORT for one), pilots computed from SIM_STATE truth expected on {}",
                self.frontend.truth.canonical(Direction::In)
            ),
            FrontendKind::Udp(hp) => format!("front end: the process at {}", hp.canonical(Direction::Out)),
        }
    }

    /// Apply command-line overrides (validated; errors name the flag).
    pub fn apply_args(&mut self, args: &GsArgs) -> Result<()> {
        if let Some(s) = &args.site {
            self.site = table::parse_site("--site", s)?;
        }
        if !args.mavlink.is_empty() {
            self.mavlink.links = args.mavlink.iter().map(|s| parse::parse_link("--mavlink", s)).collect::<Result<_>>()?;
            self.mavlink.listen = parse::first_udpin(&self.mavlink.links);
        }
        if !args.forward.is_empty() {
            self.mavlink.forward = args.forward.iter().map(|s| parse::parse_link("--forward", s)).collect::<Result<_>>()?;
        }
        if let Some(s) = &args.frontend {
            self.frontend.kind = parse::parse_frontend("--frontend", s)?;
        }
        if !args.publish.is_empty() {
            self.publish.targets = args
                .publish
                .iter()
                .map(|s| parse::publish_target("--publish", s, self.publish.allow_broadcast))
                .collect::<Result<_>>()?;
        }
        if let Some(p) = &args.tlog {
            self.mavlink.tlog = Some(p.clone());
        }
        if let Some(s) = &args.tlog_rotate {
            self.mavlink.tlog_rotate = Some(
                crate::link::tlog::Rotate::parse(s)
                    .map_err(|_| ConfigError::invalid("--tlog-rotate", crate::link::tlog::Rotate::EXPECTED, format!("{s:?}")))?,
            );
        }
        if let Some(s) = &args.scheme {
            self.tracker.scheme = parse::parse_scheme("--scheme", s)?;
        }
        if args.stdout {
            self.publish.stdout = true;
        }
        if let Some(hz) = args.block_detail_hz {
            self.publish.block_detail_hz = parse::float_in("--block-detail-hz", hz, 0.0, 100.0)?;
        }
        if let Some(s) = &args.truth {
            self.frontend.truth = parse::udp_endpoint("--truth", Direction::In, s)?;
        }
        if let Some(s) = &args.bus {
            self.bus.url = Some(bus::bus_url("--bus", s)?);
        }
        if let Some(s) = &args.site_id {
            self.bus.site_id = bus::site_id("--site-id", s)?;
        }
        if self.bus.url.is_some() && self.bus.site_id.is_empty() {
            return Err(ConfigError::invalid("--site-id", "a site id with --bus (or bus.site_id)", "none"));
        }
        if let Some(s) = &args.metrics_listen {
            self.metrics.listen = parse::metrics_listen("--metrics-listen", s)?;
        }
        if let Some(db) = args.snr {
            self.frontend.snr_db = parse::float_in("--snr", db, -50.0, 100.0)?;
        }
        // A flag may have broken a cross-key rule (`--frontend udp:…` with a
        // timeout that only the simulator could ignore).
        validate::keys_agree(self)
    }
}
