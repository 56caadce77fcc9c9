//! The TOML layers as written: strict mirrors of the file (`deny_unknown_fields`, also what `config --print` writes), the merge of a user file over the defaults.
use super::error::ConfigError;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawConfig {
    pub(super) site: RawSite,
    pub(super) array: RawArray,
    pub(super) uav: RawUav,
    pub(super) tracker: RawTracker,
    pub(super) airtime: RawAirtime,
    pub(super) gpr: RawGpr,
    pub(super) mavlink: RawMavlink,
    pub(super) frontend: RawFrontend,
    pub(super) publish: RawPublish,
    pub(super) bus: super::bus::RawBus,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSite {
    pub(super) lat: f64,
    pub(super) lon: f64,
    pub(super) alt_m: f64,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawArray {
    pub(super) nx: i64,
    pub(super) ny: i64,
    pub(super) phase_bits: i64,
    pub(super) yaw_deg: f64,
    pub(super) tilt_deg: f64,
    pub(super) fov_deg: f64,
    pub(super) element_exponent: f64,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawUav {
    pub(super) nu: i64,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawTracker {
    pub(super) scheme: String,
    pub(super) predictor: String,
    pub(super) pilot_period_ms: i64,
    pub(super) max_worker_load: f64,
    pub(super) eta: f64,
    pub(super) epsilon: f64,
    pub(super) max_iterations: i64,
    pub(super) points_per_beamwidth: f64,
    pub(super) search_half_width: f64,
    pub(super) nr_p1_points_per_beamwidth: f64,
    pub(super) nr_p3_half_points: i64,
    pub(super) nr_failure_threshold_db: f64,
    pub(super) nr_failure_count: i64,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawAirtime {
    pub(super) symbol_us: f64,
    pub(super) turnaround_us: f64,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawGpr {
    pub(super) sigma_s: [f64; 2],
    pub(super) length_u: [f64; 2],
    pub(super) length_v: [f64; 2],
    pub(super) sigma_n: [f64; 2],
    pub(super) target: String,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawMavlink {
    /// One connection string or a list of them.
    pub(super) listen: OneOrMany,
    /// GCS links to forward to.
    #[serde(default)]
    pub(super) forward: Vec<String>,
    pub(super) gs_sysid: i64,
    pub(super) gs_compid: i64,
    pub(super) gs_type: String,
    pub(super) position_interval_ms: i64,
    pub(super) attitude_interval_ms: i64,
    pub(super) heartbeat_period_ms: i64,
    pub(super) link_loss_heartbeats: i64,
    pub(super) command_retry_ms: i64,
    pub(super) stale_after_ms: i64,
    pub(super) reboot_backstep_ms: i64,
    pub(super) max_vehicles: i64,
    pub(super) evict_after_s: i64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) signing_key_file: Option<PathBuf>,
    pub(super) require_signed: bool,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) tlog: Option<PathBuf>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(super) tlog_rotate: Option<String>,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawFrontend {
    pub(super) kind: String,
    pub(super) timeout_ms: i64,
    pub(super) truth: String,
    pub(super) snr_db: f64,
    pub(super) seed: i64,
}

#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawPublish {
    pub(super) targets: Vec<String>,
    pub(super) allow_broadcast: bool,
    pub(super) stdout: bool,
    pub(super) status_period_ms: i64,
    /// Block detail lines per second per vehicle (0 = off).
    #[serde(default)]
    pub(super) block_detail_hz: f64,
}

/// A string or a list of strings.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(untagged)]
pub(super) enum OneOrMany {
    One(String),
    Many(Vec<String>),
}

impl OneOrMany {
    pub(super) fn items(&self) -> Vec<&str> {
        match self {
            Self::One(s) => vec![s.as_str()],
            Self::Many(v) => v.iter().map(String::as_str).collect(),
        }
    }
}

/// Merge `over` into `base`, table by table; other values are replaced.
pub(super) fn merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

pub(super) fn parse_table(origin: &str, text: &str) -> Result<toml::Table, ConfigError> {
    // toml's Display draws the offending line over several lines; an error
    // here is one line: where, then what.
    text.parse::<toml::Table>().map_err(|e| {
        let at = e
            .span()
            .and_then(|s| text.get(..s.start))
            .map(|before| {
                let line = before.matches('\n').count() + 1;
                let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
                format!("line {line}, column {column}: ")
            })
            .unwrap_or_default();
        ConfigError::Parse {
            origin: origin.to_string(),
            message: format!("{at}{}", e.message().trim().replace('\n', "; ")),
        }
    })
}
