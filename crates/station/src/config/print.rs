//! A validated [`Config`] written back as the TOML it validates from (`uavbeam config --print`).
//!
//! It goes through the same table (`table.rs`) the parser reads, so every
//! key is printed and a printed config parses back to the same [`Config`]
//! (tests/config.rs checks the round trip).
use super::error::{ConfigError, Result};
use super::table::RawConfig;
use super::values::Config;

impl Config {
    /// The whole configuration as a TOML file (every key, canonical
    /// connection strings).
    pub fn to_toml(&self) -> Result<String> {
        let raw = RawConfig::print(self)?;
        toml::to_string(&raw).map_err(|e| ConfigError::Parse { origin: "config --print".into(), message: e.to_string() })
    }
}
