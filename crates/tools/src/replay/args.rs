//! `uavbeam replay`'s arguments and the run settings and scheme list they ask for.
use super::run::RunSettings;
use std::path::PathBuf;
use uavbeam_core::geodesy::Geodetic;
use uavbeam_core::tracker::PredictorKind;
use uavbeam_station::config::flags;

/// `uavbeam replay` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct ReplayArgs {
    /// The flight log (.tlog: MAVLink 1/2 frames with 8-byte µs timestamps).
    pub file: PathBuf,
    /// Ground-station site LAT,LON,ALT_M (WGS84, m MSL). Default: 10 m
    /// behind the take-off point, on the take-off ground (see --standoff).
    #[arg(long, value_parser = parse_site, allow_hyphen_values = true)]
    pub site: Option<Geodetic>,
    /// Array boresight AZ_DEG,EL_DEG (compass azimuth, elevation above the
    /// horizon). Default: toward the centroid of the airborne fixes.
    #[arg(long, value_parser = parse_pair, allow_hyphen_values = true)]
    pub boresight: Option<(f64, f64)>,
    /// Default site's distance behind the take-off point (m).
    #[arg(long, default_value_t = 10.0, value_parser = flags::non_negative, allow_hyphen_values = true)]
    pub standoff: f64,
    /// Scheme to run, or `all`.
    #[arg(long, default_value = "all")]
    pub scheme: String,
    /// Pilot SNR per element (dB).
    #[arg(long, default_value_t = 10.0, value_parser = flags::snr_db, allow_hyphen_values = true)]
    pub snr: f64,
    /// Horizontal noise added to every fix the GS sees (σ per axis, m).
    #[arg(long = "gps-noise", default_value_t = 0.0, value_parser = flags::non_negative, allow_hyphen_values = true)]
    pub gps_noise: f64,
    /// Seed of the pilot, GPS-noise and EGI noise streams.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Predictor between fixes (default: the GS configuration's).
    #[arg(long)]
    pub predictor: Option<PredictorKind>,
    /// A ground-station config file (as for `uavbeam gs --config`): its
    /// array, UAV, tracker and GPR settings are used, so the replay runs the
    /// tracker exactly as that GS would. Default: the built-in defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Replay this vehicle (MAVLink sysid). Default: the one with most fixes.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..), allow_hyphen_values = true)]
    pub sysid: Option<u8>,
    /// Skip blocks with the vehicle closer than this (m).
    #[arg(long = "min-range", default_value_t = 3.0, value_parser = flags::non_negative, allow_hyphen_values = true)]
    pub min_range: f64,
    /// Half-angle of the array's field of view (deg, within (0, 90]).
    #[arg(long, default_value_t = 60.0, value_parser = flags::fov_deg, allow_hyphen_values = true)]
    pub fov: f64,
    /// Longest gap between fixes the truth interpolates across (s).
    #[arg(long = "max-gap", default_value_t = 2.0, value_parser = flags::positive, allow_hyphen_values = true)]
    pub max_gap: f64,
    /// Write CSV and SVG plots here (checked writable before the run).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the result as JSON on stdout (the human summary goes to stderr).
    #[arg(long)]
    pub json: bool,
}

pub(crate) fn parse_site(s: &str) -> Result<Geodetic, String> {
    let v: Vec<f64> = s.split(',').map(|x| x.trim().parse::<f64>().map_err(|e| format!("{x:?}: {e}"))).collect::<Result<_, _>>()?;
    match v[..] {
        [lat, lon, alt] => Geodetic::new(lat, lon, alt).map_err(|e| e.to_string()),
        _ => Err(format!("expected LAT,LON,ALT_M, got {s:?}")),
    }
}

fn parse_pair(s: &str) -> Result<(f64, f64), String> {
    let v: Vec<f64> = s.split(',').map(|x| x.trim().parse::<f64>().map_err(|e| format!("{x:?}: {e}"))).collect::<Result<_, _>>()?;
    match v[..] {
        [a, b] if a.is_finite() && (-90.0..=90.0).contains(&b) => Ok((a, b)),
        [_, _] => Err(format!("elevation must be within -90..90 degrees: {s:?}")),
        _ => Err(format!("expected AZ_DEG,EL_DEG, got {s:?}")),
    }
}

impl ReplayArgs {
    /// The run settings: the GS configuration's tracker, overridden by the flags.
    pub fn settings(&self) -> anyhow::Result<RunSettings> {
        let cfg = match &self.config {
            Some(p) => uavbeam_station::config::Config::from_file(p)?,
            None => uavbeam_station::config::Config::from_sources(None)?,
        };
        let mut tracker = cfg.tracker_params();
        if let Some(p) = self.predictor {
            tracker.predictor = p;
        }
        tracker.nominal_snr_db = self.snr;
        let pilot_period_s = cfg.tracker.pilot_period.as_secs_f64();
        Ok(RunSettings {
            pilot_period_s,
            tracker,
            snr_db: self.snr,
            gps_noise_m: self.gps_noise,
            seed: self.seed,
            min_range_m: self.min_range,
            fov_deg: self.fov,
            max_gap_s: self.max_gap,
            ..RunSettings::default()
        })
    }

    /// The schemes `--scheme` names.
    pub fn schemes(&self) -> anyhow::Result<Vec<String>> {
        if self.scheme == "all" {
            return Ok(uavbeam_core::schemes::names().map(String::from).collect());
        }
        let list: Vec<String> = self.scheme.split(',').map(|s| s.trim().to_string()).collect();
        for s in &list {
            uavbeam_core::schemes::build(s, &Default::default()).map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        Ok(list)
    }
}

