//! Configuration: `config/default.toml`, an optional user file merged over it, and command-line overrides.
//!
//! Layers are kept apart, ripgrep style: [`GsArgs`] holds the raw flags as
//! typed by the user (`args.rs`), `raw.rs` mirrors the TOML (strict:
//! `deny_unknown_fields`), `validate.rs` turns it into the [`Config`] the
//! rest of the program uses (`values.rs`), and `tracker_params.rs` is the one
//! mapping from a config to the core's tracker parameters — used by the
//! service, the replay and the experiments alike. Every error names the key
//! (`array.phase_bits`) or flag (`--site`) and says what was expected.
mod args;
mod error;
mod parse;
mod raw;
mod tracker_params;
mod validate;
mod values;

pub use args::GsArgs;
pub use error::ConfigError;
pub use parse::{check_publish_addr, parse_endpoint, parse_link, parse_site};
pub use values::*;

use error::Result;
use std::path::Path;

/// The sections of a ground-station config file, as [`RawConfig`](raw)
/// has them (a test checks the two agree). The simulated vehicle reads a GS
/// file's `[site]` and ignores the others.
pub const SECTIONS: [&str; 9] = ["site", "array", "uav", "tracker", "airtime", "gpr", "mavlink", "frontend", "publish"];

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
        let mut table = raw::parse_table("built-in config/default.toml", DEFAULT_TOML)?;
        let origin = match user {
            Some((origin, text)) => {
                raw::merge(&mut table, raw::parse_table(origin, text)?);
                origin
            }
            None => "built-in config/default.toml",
        };
        let raw: raw::RawConfig = table
            .try_into()
            .map_err(|e: toml::de::Error| ConfigError::Parse {
                origin: origin.to_string(),
                message: e.to_string().trim_end().replace('\n', " "),
            })?;
        validate::config(raw)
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
            self.site = parse::parse_site("--site", s)?;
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
                .map(|s| parse::publish_target("--publish", "udp", s, self.publish.allow_broadcast))
                .collect::<Result<_>>()?;
        }
        if let Some(p) = &args.tlog {
            self.mavlink.tlog = Some(p.clone());
        }
        if let Some(s) = &args.scheme {
            self.tracker.scheme = parse::parse_scheme("--scheme", s)?;
        }
        if args.stdout {
            self.publish.stdout = true;
        }
        if let Some(s) = &args.truth {
            self.frontend.truth = parse::parse_endpoint("--truth", "udpin", s)?;
        }
        if let Some(db) = args.snr {
            self.frontend.snr_db = parse::float_in("--snr", db, -50.0, 100.0)?;
        }
        // A flag may have broken a cross-key rule (`--frontend udp:…` with a
        // timeout that only the simulator could ignore).
        validate::keys_agree(self)
    }
}
