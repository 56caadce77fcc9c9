//! What a replay loads (the log, the prepared flight, settings, schemes) and what it reports (`--json`).
use super::geometry::Installation;
use super::log::{FlightLog, LogSummary};
use super::run::{Prepared, RunSettings, SchemeRow, Skips};
use serde::Serialize;

/// The whole replay result (`--json`).
#[derive(Debug, Clone, Serialize)]
pub struct ReplayResult {
    pub replay: String,
    pub rows: Vec<SchemeRow>,
    pub skipped: Skips,
    pub blocks_total: u64,
    pub block_window_s: [f64; 2],
    pub installation: Installation,
    pub log: LogSummary,
    pub fixes_without_altitude: u64,
    pub settings: SettingsEcho,
    pub wall_s: f64,
}

/// The settings, echoed.
#[derive(Debug, Clone, Serialize)]
pub struct SettingsEcho {
    pub snr_db: f64,
    pub gps_noise_m: f64,
    pub seed: u64,
    pub predictor: String,
    pub pilot_period_ms: f64,
    pub min_range_m: f64,
    pub fov_deg: f64,
    pub max_gap_s: f64,
    pub min_elevation_deg: f64,
    pub candidate_set: usize,
}

/// What a replay needs before running: the log, the prepared flight, the
/// settings and the schemes.
pub struct Loaded {
    pub flight: FlightLog,
    pub prepared: Prepared,
    pub settings: RunSettings,
    pub schemes: Vec<String>,
}

