//! Raw TOML → the validated [`Config`]: the table's checks (`table.rs`), then what the core's schemes accept on this array, then the checks across sections; every error names the key and what it expected.
use super::error::{ConfigError, Result};
use super::table::RawConfig;
use super::values::*;

/// Validate every section.
pub(super) fn config(r: RawConfig) -> Result<Config> {
    let mut cfg = Config::blank();
    r.check_into(&mut cfg)?;
    schemes_can_work(&cfg)?;
    keys_agree(&cfg)?;
    Ok(cfg)
}

/// Checks across sections (also run after the command-line flags).
pub(super) fn keys_agree(cfg: &Config) -> Result<()> {
    // One element per axis is a ULA; one in all steers nothing (a 1×1
    // array once spent 55,807 pilots per block searching for a beam).
    if cfg.array.nx * cfg.array.ny < 2 {
        return Err(ConfigError::invalid(
            "array.ny",
            format!("at least 2 elements in all (nx × ny ≥ 2; nx = {})", cfg.array.nx),
            cfg.array.ny,
        ));
    }
    // A front-end request that may outlast the pilot block misses the
    // block's deadline every time it is slow (1000 ms with T_p 10 ms:
    // every late reply a miss). The in-process simulator has no timeout.
    if matches!(cfg.frontend.kind, FrontendKind::Udp(_)) && cfg.frontend.timeout >= cfg.tracker.pilot_period {
        return Err(ConfigError::invalid(
            "frontend.timeout_ms",
            format!("less than tracker.pilot_period_ms ({} ms) with a udp front end", cfg.tracker.pilot_period.as_millis()),
            format!("{} ms", cfg.frontend.timeout.as_millis()),
        ));
    }
    Ok(())
}

/// The scheme settings must work on this array (the core's limits, from the
/// beam pattern); a refusal names the config key (the table knows which
/// key sets which core parameter; one the config does not set is named as
/// the core names it).
fn schemes_can_work(cfg: &Config) -> Result<()> {
    let tp = cfg.tracker_params();
    tp.scheme
        .check(&tp.upa)
        .map_err(|e| ConfigError::invalid(RawConfig::key_of(e.param).unwrap_or(e.param), e.expected, e.found))
}
