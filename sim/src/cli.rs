//! The `uavbeam-sim` command line: flags → [`VehicleOptions`] / [`FrontendOptions`].
//! Errors name the flag.

use crate::fleet::VehicleOptions;
use crate::frontend::{FrontendOptions, FrontendParams};
use crate::vehicle::{Faults, Outage};
use crate::world::{VehicleType, WorldFile};
use anyhow::Context;
use clap::{Args, Parser, Subcommand};
use std::path::PathBuf;
use std::time::Duration;
use uavbeam_core::mission::PatternKind;
use uavbeam_station::config::{flags, parse_site, udp_endpoint, Config, Direction, ImpairmentsSpec};

#[derive(Debug, Parser)]
#[command(
    name = "uavbeam-sim",
    version,
    about = "uavbeam's simulated world: UAVs and the array front-end emulator"
)]
pub struct Cli {
    #[command(flatten)]
    pub log: uavbeam_station::logging::LogArgs,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulated UAV(s): MAVLink telemetry to the GS, truth to the front-end emulator.
    Vehicle(VehicleArgs),
    /// Front-end emulator: serves the front-end datagram protocol from the truth channel.
    Frontend(FrontendArgs),
    /// Vehicle(s), front-end emulator and the ground station in one process
    /// over loopback: live view, then a summary per vehicle.
    Demo(DemoArgs),
    /// Benchmark: vehicles one ground station keeps at T_p with zero deadline misses.
    Capacity(CapacityArgs),
    /// Long run: `uavbeam gs` as its own process against a fleet, sampled every
    /// 10 s (memory, fds, tlog, misses, pilots, gain); JSON and an SVG plot.
    Soak(SoakArgs),
    /// Print a vehicle's true flight as a CSV table (t_s, east_m, north_m,
    /// up_m, vn, ve, yaw, roll, yaw_rate): the same trajectory as
    /// `uavbeam-sim vehicle` with this seed and sysid (examples/pymavlink_vehicle.py flies it).
    Mission(MissionArgs),
    /// Write a synthetic measured-beam-sweep campaign (docs/sweeps.md):
    /// DIR/sweeps.csv, DIR/codebook.toml (directions withheld) and
    /// DIR/codebook.truth.toml; a one-line JSON summary of its statistics on stdout.
    Sweeps(SweepsArgs),
}

/// `uavbeam-sim mission` flags.
#[derive(Debug, Clone, Args)]
pub struct MissionArgs {
    #[arg(long, value_parser = pattern)]
    pub pattern: Option<PatternKind>,
    /// World file ([motion], [mission]).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    #[arg(long, default_value_t = 60.0, value_parser = flags::positive, allow_hyphen_values = true)]
    pub seconds: f64,
    /// Rows per second.
    #[arg(long, default_value_t = 100.0, value_parser = flags::positive, allow_hyphen_values = true)]
    pub rate: f64,
    /// Run seed and system id, as for `uavbeam-sim vehicle`.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..))]
    pub sysid: u8,
    /// Manoeuvres on top (SPEC §9 `max_turn_rate_dps`): turns up to this rate (deg/s).
    #[arg(long, value_name = "DPS", value_parser = flags::non_negative, allow_hyphen_values = true)]
    pub max_turn_rate: Option<f64>,
}

impl MissionArgs {
    /// The table, one row per 1/rate s from t = 0.
    pub fn table(&self) -> anyhow::Result<String> {
        use std::fmt::Write;
        let world = match &self.config {
            Some(p) => WorldFile::from_file(p).with_context(|| format!("--config {}", p.display()))?,
            None => WorldFile::default(),
        };
        let mut params = world.params;
        if let Some(p) = self.pattern {
            params.mission.pattern = p;
        }
        params.validate()?;
        let mut rng = crate::vehicle::flight_rng(crate::vehicle::vehicle_seed(self.seed, self.sysid));
        if let Some(r) = self.max_turn_rate {
            params.impairments.max_turn_rate_dps = Some(r);
        }
        params.validate()?;
        let stream = u64::from(self.sysid);
        let mut f = uavbeam_core::mission::Flight::new(params.motion, &params.mission, &mut rng)?
            .with_manoeuvres(uavbeam_core::impairments::Manoeuvres::new(&params.impairments, stream));
        let mut out = String::from("t_s,east_m,north_m,up_m,vn_mps,ve_mps,yaw_rad,roll_rad,yaw_rate_rad_s\n");
        let rows = (self.seconds * self.rate).floor() as u64;
        for i in 0..=rows {
            let t = i as f64 / self.rate;
            f.advance_to(t, &mut rng);
            let s = f.sample_at(t).unwrap_or(*f.state());
            // NED velocity and yaw rate (ENU heading rate is counter-clockwise).
            let _ = writeln!(out, "{t:.4},{:.3},{:.3},{:.3},{:.4},{:.4},{:.6},{:.6},{:.6}", s.pos_enu.x, s.pos_enu.y, s.pos_enu.z, s.vel_enu.y, s.vel_enu.x, s.yaw, s.roll, -s.heading_rate);
        }
        Ok(out)
    }
}

/// `uavbeam-sim soak` flags.
#[derive(Debug, Clone, Args)]
pub struct SoakArgs {
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u8).range(1..), allow_hyphen_values = true)]
    pub vehicles: u8,
    #[arg(long, default_value_t = 60.0, value_parser = flags::positive, allow_hyphen_values = true)]
    pub minutes: f64,
    /// Seconds between samples.
    #[arg(long, default_value_t = 10.0, value_parser = flags::positive, allow_hyphen_values = true)]
    pub sample_every: f64,
    #[arg(long, default_value = "flank-track", value_parser = flags::scheme)]
    pub scheme: String,
    /// What the vehicles fly.
    #[arg(long, default_value = "loiter", value_parser = pattern)]
    pub pattern: PatternKind,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The GS's config, tlog, log, soak.json and soak.svg go here (default: a
    /// new directory under the system's temporary directory).
    #[arg(long, value_name = "DIR")]
    pub dir: Option<PathBuf>,
    /// Rotate the GS's tlog (`--tlog-rotate` of `uavbeam gs`: 100MB, 1h, …).
    #[arg(long, value_name = "SIZE|TIME")]
    pub tlog_rotate: Option<String>,
    /// The `uavbeam` binary (default: beside this one).
    #[arg(long)]
    pub gs_bin: Option<PathBuf>,
    /// The world's departures from the GS's model (SPEC §9): a profile
    /// (ideal, typical-site, gps-offset, latency, mount-error, …) or a file
    /// with an [impairments] section.
    #[arg(long, value_name = "NAME|FILE", value_parser = impairments)]
    pub impairments: Option<ImpairmentsSpec>,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    pub json: bool,
}

impl SoakArgs {
    pub fn options(&self) -> anyhow::Result<crate::soak::SoakOptions> {
        let gs = match &self.gs_bin {
            Some(p) => p.clone(),
            None => std::env::current_exe()?.with_file_name("uavbeam"),
        };
        let dir = self.dir.clone().unwrap_or_else(|| std::env::temp_dir().join(format!("uavbeam-soak-{}", std::process::id())));
        let duration = Duration::try_from_secs_f64(self.minutes * 60.0).map_err(|_| anyhow::anyhow!("--minutes: expected a positive number, found {}", self.minutes))?;
        let mut o = crate::soak::SoakOptions::new(gs, dir, self.vehicles, duration);
        o.sample_every = Duration::try_from_secs_f64(self.sample_every).map_err(|_| anyhow::anyhow!("--sample-every: expected a positive number, found {}", self.sample_every))?;
        o.scheme = self.scheme.clone();
        o.pattern = self.pattern;
        o.seed = self.seed;
        o.tlog_rotate = self.tlog_rotate.clone();
        o.impairments = self.impairments.clone().unwrap_or_default();
        Ok(o)
    }
}

/// `uavbeam-sim capacity` flags.
#[derive(Debug, Clone, Args)]
pub struct CapacityArgs {
    /// Fleet sizes to try.
    #[arg(long, value_delimiter = ',', default_value = "8,16,24,32,40", value_parser = clap::value_parser!(u8).range(1..), allow_hyphen_values = true)]
    pub vehicles: Vec<u8>,
    /// Seconds per fleet size.
    #[arg(long, default_value_t = 60.0, value_parser = flags::positive, allow_hyphen_values = true)]
    pub seconds: f64,
    #[arg(long, default_value = "flank-track", value_parser = flags::scheme)]
    pub scheme: String,
    /// Tracker worker threads (default: the machine's cores).
    #[arg(long, value_parser = flags::count, allow_hyphen_values = true)]
    pub workers: Option<usize>,
    /// Print the report as JSON on stdout.
    #[arg(long)]
    pub json: bool,
    /// Run the GS as its own process (`uavbeam gs`), as in service.
    #[arg(long)]
    pub gs_process: bool,
    /// The `uavbeam` binary for `--gs-process` (default: beside this one).
    #[arg(long, requires = "gs_process")]
    pub gs_bin: Option<std::path::PathBuf>,
    /// RF chains of the array (`[array] rf_chains`: 1 analog).
    #[arg(long, default_value_t = 1, value_parser = rf_chains)]
    pub rf_chains: usize,
    /// The per-vehicle throughput (bit/s/Hz: data share × SE) the array
    /// must give its worst vehicle: reports vehicles per array.
    #[arg(long, value_parser = flags::non_negative, allow_hyphen_values = true)]
    pub min_throughput: Option<f64>,
    /// The world's departures from the GS's model (SPEC §9): a profile
    /// (ideal, typical-site, gps-offset, latency, mount-error, …) or a file
    /// with an [impairments] section.
    #[arg(long, value_name = "NAME|FILE", value_parser = impairments)]
    pub impairments: Option<ImpairmentsSpec>,
}

/// `uavbeam-sim demo` flags (defaults: the paper's poor-accuracy case).
#[derive(Debug, Clone, Args)]
pub struct DemoArgs {
    /// How long to fly.
    #[arg(long, default_value_t = 20.0, value_parser = flags::positive, allow_hyphen_values = true)]
    pub seconds: f64,
    /// Number of vehicles.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..), allow_hyphen_values = true)]
    pub vehicles: u8,
    /// Tracking scheme of the ground station.
    #[arg(long, default_value = "flank-track", value_parser = flags::scheme)]
    pub scheme: String,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// GPS σ per horizontal axis (m).
    #[arg(long, default_value_t = 5.0, value_parser = flags::non_negative, allow_hyphen_values = true)]
    pub gps_sigma: f64,
    /// Pilot SNR per element (dB).
    #[arg(long, default_value_t = 10.0, value_parser = flags::snr_db, allow_hyphen_values = true)]
    pub snr: f64,
    /// Also publish the beam commands here (e.g. for `uavbeam monitor`).
    #[arg(long = "publish", value_name = "udpout:HOST:PORT")]
    pub publish: Vec<String>,
    /// Print the summary as one JSON object on stdout.
    #[arg(long)]
    pub json: bool,
    /// No live view (`-q` also turns it off, with the info log).
    #[arg(long = "no-live")]
    pub no_live: bool,
    /// A corridor of this many sites sharing tracks over --bus (1: the single site).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=26), allow_hyphen_values = true)]
    pub sites: u8,
    /// The NATS server the sites share (started with `nats-server -js`).
    #[arg(long, value_name = "nats://HOST:PORT")]
    pub bus: Option<String>,
    /// What the vehicles fly: loiter | survey | patrol | corridor | free (the paper's).
    #[arg(long, default_value = "loiter", value_parser = pattern)]
    pub pattern: PatternKind,
    /// The world's departures from the GS's model (SPEC §9): a profile
    /// (ideal, typical-site, gps-offset, latency, mount-error, …) or a file
    /// with an [impairments] section.
    #[arg(long, value_name = "NAME|FILE", value_parser = impairments)]
    pub impairments: Option<ImpairmentsSpec>,
    /// RF chains of the array (`[array] rf_chains`: 1 analog).
    #[arg(long, default_value_t = 1, value_parser = rf_chains)]
    pub rf_chains: usize,
}

/// `--rf-chains N`: 1…64, as `[array] rf_chains`.
fn rf_chains(s: &str) -> Result<usize, String> {
    match s.trim().parse::<usize>() {
        Ok(n) if (1..=64).contains(&n) => Ok(n),
        _ => Err(format!("{s:?}: expected RF chains 1…64")),
    }
}

/// `--impairments NAME|FILE`.
fn impairments(s: &str) -> Result<ImpairmentsSpec, String> {
    let value = uavbeam_station::config::impairments::impairments_arg(s)?;
    Ok(ImpairmentsSpec { spec: s.to_string(), value })
}

/// `uavbeam-sim sweeps` flags.
#[derive(Debug, Clone, Args)]
pub struct SweepsArgs {
    /// Directory of sweeps.csv, codebook.toml and codebook.truth.toml (made if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Elements NXxNY (NY = 1: a ULA along the array's x-axis).
    #[arg(long, value_name = "NXxNY", default_value = "16x1", value_parser = array_dims)]
    pub array: [usize; 2],
    /// Codebook beams: K for a ULA (default 64), KXxKY for a UPA (default
    /// 2·NX × 2·NY), index ix·KY + iy.
    #[arg(long, value_name = "K|KXxKY", value_parser = beam_counts)]
    pub beams: Option<[usize; 2]>,
    /// Rows (sweeps) to write, at most 1000000.
    #[arg(long, default_value_t = 2000, value_parser = sweep_samples, allow_hyphen_values = true)]
    pub samples: usize,
    /// Samples per second.
    #[arg(long, value_name = "HZ", default_value_t = 10.0, value_parser = sweep_rate, allow_hyphen_values = true)]
    pub rate: f64,
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The world's departures from the ideal (SPEC §9): a profile or a file
    /// with an [impairments] section.
    #[arg(long, value_name = "NAME|FILE", default_value = "typical-site", value_parser = impairments)]
    pub impairments: ImpairmentsSpec,
    /// Position columns: enu (east_m, north_m, up_m) or geodetic (lat_deg,
    /// lon_deg, alt_m; the summary names the --site to read them with).
    #[arg(long, value_name = "enu|geodetic", default_value = "enu", value_parser = position_form)]
    pub position: crate::sweeps::PositionForm,
    /// Power columns: db (pdb_k) or linear (p_k).
    #[arg(long, value_name = "linear|db", default_value = "db", value_parser = power_form)]
    pub power: crate::sweeps::PowerForm,
    /// Omit the t_s column (the reader then needs --rate).
    #[arg(long)]
    pub no_time: bool,
    /// SNR of the strongest beam against the per-beam noise, at 50 m (free-space loss elsewhere).
    #[arg(long, value_name = "DB", default_value_t = crate::sweeps::DEFAULT_SNR_DB, value_parser = flags::snr_db, allow_hyphen_values = true)]
    pub snr_db: f64,
}

impl SweepsArgs {
    pub fn options(&self) -> anyhow::Result<crate::sweeps::SweepsOptions> {
        let [nx, ny] = self.array;
        let beams = match self.beams {
            None if ny == 1 => [64, 1],
            None => [2 * nx, 2 * ny],
            Some([k, 1]) if ny == 1 => [k, 1],
            Some([k, ky]) if ny == 1 => anyhow::bail!("--beams {k}x{ky}: a ULA (--array {nx}x1) takes one count K"),
            Some([k, 1]) => anyhow::bail!("--beams {k}: a UPA (--array {nx}x{ny}) needs KXxKY"),
            Some(b) => b,
        };
        anyhow::ensure!(beams[0] * beams[1] >= 2, "--beams: at least 2 beams");
        let mut imp = self.impairments.value.clone();
        imp.seed = imp.seed.wrapping_add(self.seed);
        imp.check_array(nx * ny).map_err(|e| anyhow::anyhow!("--impairments {}: {e}", self.impairments.spec))?;
        Ok(crate::sweeps::SweepsOptions {
            out: self.out.clone(),
            nx,
            ny,
            beams,
            samples: self.samples,
            rate_hz: self.rate,
            seed: self.seed,
            impairments: imp,
            position: self.position,
            power: self.power,
            time: !self.no_time,
            snr_db: self.snr_db,
            site: Config::default().site,
        })
    }
}

/// `AxB` of two whole numbers in [1, max] (or a single `A` when `single`).
fn dims(s: &str, max: usize, single: bool) -> Result<[usize; 2], String> {
    let parts: Vec<&str> = s.trim().split(['x', 'X', '×']).collect();
    let num = |p: &str| p.trim().parse::<usize>().ok().filter(|n| (1..=max).contains(n));
    match parts.as_slice() {
        [a] if single => num(a).map(|a| [a, 1]),
        [a, b] => num(a).zip(num(b)).map(|(a, b)| [a, b]),
        _ => None,
    }
    .ok_or_else(|| format!("expected {} of whole numbers in [1, {max}]", if single { "K or KXxKY" } else { "NXxNY" }))
}

fn array_dims(s: &str) -> Result<[usize; 2], String> {
    let d = dims(s, 256, false)?;
    if d[0] < 2 {
        return Err("expected NX ≥ 2 elements along the array's x-axis".into());
    }
    Ok(d)
}

fn beam_counts(s: &str) -> Result<[usize; 2], String> {
    dims(s, 4096, true)
}

fn sweep_samples(s: &str) -> Result<usize, String> {
    match flags::count(s)? {
        n if n <= 1_000_000 => Ok(n),
        _ => Err("expected a whole number in [1, 1000000]".into()),
    }
}

fn sweep_rate(s: &str) -> Result<f64, String> {
    match flags::positive(s)? {
        v if v <= 1000.0 => Ok(v),
        _ => Err("expected a rate in Hz within (0, 1000]".into()),
    }
}

fn position_form(s: &str) -> Result<crate::sweeps::PositionForm, String> {
    match s {
        "enu" => Ok(crate::sweeps::PositionForm::Enu),
        "geodetic" => Ok(crate::sweeps::PositionForm::Geodetic),
        _ => Err("expected enu or geodetic".into()),
    }
}

fn power_form(s: &str) -> Result<crate::sweeps::PowerForm, String> {
    match s {
        "db" => Ok(crate::sweeps::PowerForm::Db),
        "linear" => Ok(crate::sweeps::PowerForm::Linear),
        _ => Err("expected linear or db".into()),
    }
}

fn pattern(s: &str) -> Result<PatternKind, String> {
    PatternKind::parse(s)
}

impl DemoArgs {
    pub fn options(&self) -> anyhow::Result<crate::demo::DemoOptions> {
        if !(self.seconds > 0.0 && self.seconds.is_finite()) {
            anyhow::bail!("--seconds must be a positive number, got {}", self.seconds);
        }
        if !(self.gps_sigma >= 0.0 && self.gps_sigma.is_finite()) {
            anyhow::bail!("--gps-sigma must be a non-negative number, got {}", self.gps_sigma);
        }
        let publish = self
            .publish
            .iter()
            .map(|s| {
                let hp = udp_endpoint("--publish", Direction::Out, s)?;
                hp.resolve().with_context(|| format!("--publish {s}"))
            })
            .collect::<anyhow::Result<Vec<_>>>()?;
        Ok(crate::demo::DemoOptions {
            seconds: self.seconds,
            vehicles: self.vehicles,
            scheme: self.scheme.clone(),
            seed: self.seed,
            gps_sigma: self.gps_sigma,
            snr_db: self.snr,
            live: !self.no_live && !self.json,
            publish,
            pattern: self.pattern,
            impairments: self.impairments.clone().unwrap_or_default().value,
            rf_chains: self.rf_chains,
            ..crate::demo::DemoOptions::default()
        })
    }
}

/// `uavbeam-sim vehicle` flags.
#[derive(Debug, Clone, Args)]
pub struct VehicleArgs {
    /// Ground station's MAVLink address.
    #[arg(long, value_name = "udpout:HOST:PORT")]
    pub gcs: String,
    /// Truth channel (SIM_STATE + UA_HAT) to the front-end emulator.
    #[arg(long, value_name = "udpout:HOST:PORT")]
    pub truth: Option<String>,
    /// More sites' truth channels (the multi-site world): SIM_STATE only.
    #[arg(long = "truth-also", value_name = "udpout:HOST:PORT")]
    pub truth_also: Vec<String>,
    /// GS array reference element: latitude, longitude (deg), altitude (m MSL).
    /// Default: the config file's [site], else the built-in GS default.
    #[arg(long, value_name = "LAT,LON,ALT_M", allow_hyphen_values = true)]
    pub site: Option<String>,
    /// World file ([site], [motion], [gps], [egi], [vehicle]; a GS config is accepted for its [site]).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// MAVLink system id of the first vehicle.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..), allow_hyphen_values = true)]
    pub sysid: u8,
    /// Number of vehicles (sysids sysid..sysid+N−1, one socket each).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..), allow_hyphen_values = true)]
    pub vehicles: u8,
    /// Run seed (trajectories, noise, loss).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// GPS horizontal noise σ_G per axis, m.
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub gps_sigma: Option<f64>,
    /// EGI horizontal position noise σ_G,ins per axis, m.
    #[arg(long, value_name = "M", allow_hyphen_values = true)]
    pub egi_sigma: Option<f64>,
    /// EGI attitude noise σ_I per angle, degrees.
    #[arg(long, value_name = "DEG", allow_hyphen_values = true)]
    pub att_sigma_deg: Option<f64>,
    /// HEARTBEAT vehicle type.
    #[arg(long, value_name = "fixed-wing|quadrotor")]
    pub mav_type: Option<String>,
    /// GPS outage: no GLOBAL_POSITION_INT in [START, START+DURATION) s (repeatable).
    #[arg(long = "gps-outage", value_name = "START_S:DURATION_S")]
    pub gps_outage: Vec<String>,
    /// Fraction of telemetry datagrams lost, each direction (seeded).
    #[arg(
        long,
        value_name = "FRACTION",
        default_value_t = 0.0,
        allow_hyphen_values = true
    )]
    pub loss: f64,
    /// Reboot at this time, s (repeatable): time_boot_ms restarts near 0.
    #[arg(long = "reboot-at", value_name = "S", allow_hyphen_values = true)]
    pub reboot_at: Vec<f64>,
    /// Stop after this many seconds (default: run until interrupted).
    #[arg(long, value_name = "S", allow_hyphen_values = true)]
    pub duration: Option<f64>,
    /// What to fly: loiter | survey | patrol | corridor | free (the paper's
    /// free Gauss–Markov flight). Default: the world file's [mission], else loiter.
    #[arg(long, value_parser = pattern)]
    pub pattern: Option<PatternKind>,
    /// The world's departures from the GS's model (SPEC §9): a profile
    /// (ideal, typical-site, gps-offset, latency, mount-error, …) or a file
    /// with an [impairments] section (overrides the world file's).
    #[arg(long, value_name = "NAME|FILE", value_parser = impairments)]
    pub impairments: Option<ImpairmentsSpec>,
}

/// `uavbeam-sim frontend` flags.
#[derive(Debug, Clone, Args)]
pub struct FrontendArgs {
    /// Request socket (front-end protocol), bound here (a bare HOST:PORT,
    /// the old spelling, still works with a warning).
    #[arg(long, value_name = "udpin:HOST:PORT")]
    pub listen: String,
    /// Truth channel socket (default: the config's [frontend] truth).
    #[arg(long, value_name = "udpin:HOST:PORT")]
    pub truth: Option<String>,
    /// GS array reference element (overrides the config file's [site]).
    #[arg(long, value_name = "LAT,LON,ALT_M", allow_hyphen_values = true)]
    pub site: Option<String>,
    /// GS config file: [site], [array], [uav] and [frontend] snr_db/seed/truth are used.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Pilot SNR per element, dB (default: the config's [frontend] snr_db).
    #[arg(long, value_name = "DB", value_parser = flags::snr_db, allow_hyphen_values = true)]
    pub snr: Option<f64>,
    /// Seed of the pilot noise and block phases (default: the config's [frontend] seed).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Log the counters every this many seconds.
    #[arg(long, value_name = "S", value_parser = flags::non_negative, allow_hyphen_values = true)]
    pub stats_every: Option<f64>,
    /// The world's departures from the GS's model (SPEC §9): a profile
    /// (ideal, typical-site, gps-offset, latency, mount-error, …) or a file
    /// with an [impairments] section (default: the config's [frontend] impairments).
    #[arg(long, value_name = "NAME|FILE", value_parser = impairments)]
    pub impairments: Option<ImpairmentsSpec>,
}

fn seconds(flag: &str, s: f64) -> anyhow::Result<Duration> {
    Duration::try_from_secs_f64(s).map_err(|_| {
        anyhow::anyhow!("{flag}: expected a non-negative number of seconds, found {s}")
    })
}

fn sigma(flag: &str, v: f64) -> anyhow::Result<f64> {
    anyhow::ensure!(
        v.is_finite() && v >= 0.0,
        "{flag}: expected a finite value ≥ 0, found {v}"
    );
    Ok(v)
}

impl VehicleArgs {
    /// Validate the flags (and read the world file).
    pub fn options(&self) -> anyhow::Result<VehicleOptions> {
        let world = match &self.config {
            Some(p) => {
                WorldFile::from_file(p).with_context(|| format!("--config {}", p.display()))?
            }
            None => WorldFile::default(),
        };
        let site = match &self.site {
            Some(s) => parse_site("--site", s)?,
            None => world.site.unwrap_or(Config::default().site),
        };
        let mut params = world.params;
        if let Some(v) = self.gps_sigma {
            params.gps.sigma_h_m = sigma("--gps-sigma", v)?;
        }
        if let Some(v) = self.egi_sigma {
            params.egi.sigma_pos_h_m = sigma("--egi-sigma", v)?;
        }
        if let Some(v) = self.att_sigma_deg {
            params.egi.sigma_att_deg = sigma("--att-sigma-deg", v)?;
        }
        if let Some(t) = &self.mav_type {
            params.vehicle_type =
                VehicleType::parse(t).map_err(|e| anyhow::anyhow!("--mav-type: {e}"))?;
        }
        if let Some(p) = self.pattern {
            params.mission.pattern = p;
        }
        if let Some(i) = &self.impairments {
            params.impairments = i.value.clone();
        }
        params.validate()?;
        anyhow::ensure!(
            self.loss.is_finite() && (0.0..=1.0).contains(&self.loss),
            "--loss: expected a fraction in [0, 1], found {}",
            self.loss
        );
        let gps_outages = self
            .gps_outage
            .iter()
            .map(|s| Outage::parse(s).map_err(|e| anyhow::anyhow!("--gps-outage: {e}")))
            .collect::<anyhow::Result<_>>()?;
        for &r in &self.reboot_at {
            seconds("--reboot-at", r)?;
        }
        let mut o = VehicleOptions::new(udp_endpoint("--gcs", Direction::Out, &self.gcs)?, site);
        o.truth = self
            .truth
            .as_deref()
            .map(|s| udp_endpoint("--truth", Direction::Out, s))
            .transpose()?;
        o.truth_also = self.truth_also.iter().map(|s| udp_endpoint("--truth-also", Direction::Out, s)).collect::<Result<_, _>>()?;
        o.sysid = self.sysid;
        o.vehicles = self.vehicles;
        o.seed = self.seed;
        o.params = params;
        o.faults = Faults {
            gps_outages,
            loss: self.loss,
            reboot_at: self.reboot_at.clone(),
        };
        o.duration = self
            .duration
            .map(|d| seconds("--duration", d))
            .transpose()?;
        Ok(o)
    }
}

impl FrontendArgs {
    /// Validate the flags (and read the config file).
    pub fn options(&self) -> anyhow::Result<FrontendOptions> {
        let mut cfg = match &self.config {
            Some(p) => Config::from_file(p)?,
            None => Config::default(),
        };
        if let Some(s) = &self.site {
            cfg.site = parse_site("--site", s)?;
        }
        let mut params = FrontendParams::from_config(&cfg);
        if let Some(snr) = self.snr {
            params.snr_db = snr;
        }
        if let Some(seed) = self.seed {
            params.seed = seed;
        }
        if let Some(imp) = &self.impairments {
            params.impairments = imp.value.clone();
        }
        let truth = match &self.truth {
            Some(t) => udp_endpoint("--truth", Direction::In, t)?,
            None => cfg.frontend.truth.clone(),
        };
        let mut o = FrontendOptions::new(udp_endpoint("--listen", Direction::In, &self.listen)?, truth, params);
        o.stats_period = self
            .stats_every
            .map(|s| seconds("--stats-every", s))
            .transpose()?
            .filter(|d| !d.is_zero());
        Ok(o)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vehicle(args: &[&str]) -> anyhow::Result<VehicleOptions> {
        let mut full = vec!["uavbeam-sim", "vehicle"];
        full.extend_from_slice(args);
        match Cli::try_parse_from(full)?.command {
            Command::Vehicle(v) => v.options(),
            other => panic!("not vehicle: {other:?}"),
        }
    }

    #[test]
    fn vehicle_flags() {
        let o = vehicle(&[
            "--gcs",
            "udpout:127.0.0.1:14550",
            "--truth",
            "udpout:127.0.0.1:14600",
            "--site",
            "-35.36,149.16,609",
            "--sysid",
            "7",
            "--vehicles",
            "3",
            "--seed",
            "9",
            "--gps-sigma",
            "5",
            "--egi-sigma",
            "1",
            "--att-sigma-deg",
            "0.05",
            "--gps-outage",
            "2:1.5",
            "--gps-outage",
            "10:1",
            "--loss",
            "0.1",
            "--reboot-at",
            "5",
            "--duration",
            "12",
            "--pattern",
            "survey",
        ])
        .expect("valid");
        assert_eq!(o.gcs.port, 14550);
        assert_eq!(o.truth.as_ref().map(|t| t.port), Some(14600));
        assert_eq!((o.sysid, o.vehicles, o.seed), (7, 3, 9));
        assert_eq!(o.site.lat_deg, -35.36);
        assert_eq!(o.params.gps.sigma_h_m, 5.0);
        assert_eq!(o.params.egi.sigma_pos_h_m, 1.0);
        assert_eq!(o.params.egi.sigma_att_deg, 0.05);
        assert_eq!(
            o.faults.gps_outages,
            vec![
                Outage {
                    start_s: 2.0,
                    duration_s: 1.5
                },
                Outage {
                    start_s: 10.0,
                    duration_s: 1.0
                }
            ]
        );
        assert_eq!(o.faults.loss, 0.1);
        assert_eq!(o.faults.reboot_at, vec![5.0]);
        assert_eq!(o.duration, Some(Duration::from_secs(12)));
        assert_eq!(o.params.mission.pattern, PatternKind::Survey);
    }

    #[test]
    fn vehicle_flag_errors_name_the_flag() {
        for (args, flag) in [
            (vec!["--gcs", "127.0.0.1:14550"], "--gcs"),
            (
                vec!["--gcs", "udpout:127.0.0.1:1", "--loss", "1.5"],
                "--loss",
            ),
            (
                vec!["--gcs", "udpout:127.0.0.1:1", "--gps-sigma", "-1"],
                "--gps-sigma",
            ),
            (
                vec!["--gcs", "udpout:127.0.0.1:1", "--gps-outage", "3"],
                "--gps-outage",
            ),
            (
                vec!["--gcs", "udpout:127.0.0.1:1", "--site", "1,2"],
                "--site",
            ),
            (
                vec!["--gcs", "udpout:127.0.0.1:1", "--truth", "udpin:1.2.3.4:5"],
                "--truth",
            ),
            (
                vec!["--gcs", "udpout:127.0.0.1:1", "--duration", "-3"],
                "--duration",
            ),
            (
                vec!["--gcs", "udpout:127.0.0.1:1", "--pattern", "zigzag"],
                "--pattern",
            ),
        ] {
            let e = vehicle(&args).expect_err("invalid");
            assert!(format!("{e:#}").contains(flag), "{args:?}: {e:#}");
        }
    }

    #[test]
    fn frontend_flags() {
        let cli = Cli::try_parse_from([
            "uavbeam-sim",
            "frontend",
            "--listen",
            "udpin:127.0.0.1:15000",
            "--truth",
            "udpin:127.0.0.1:14600",
            "--snr",
            "-3",
            "--seed",
            "4",
        ])
        .expect("parse");
        let Command::Frontend(f) = cli.command else {
            panic!("frontend")
        };
        let o = f.options().expect("valid");
        assert_eq!(o.listen.port, 15000);
        assert_eq!(o.truth.port, 14600);
        assert_eq!(o.params.snr_db, -3.0);
        assert_eq!(o.params.seed, 4);
        assert_eq!(o.params.upa.len(), 64);
        assert_eq!(o.params.site, Config::default().site);
        // Defaults from the config's [frontend] section; the old bare
        // HOST:PORT still parses (with a warning).
        let cli =
            Cli::try_parse_from(["uavbeam-sim", "frontend", "--listen", "127.0.0.1:15000"])
                .expect("parse");
        let Command::Frontend(f) = cli.command else {
            panic!("frontend")
        };
        let o = f.options().expect("valid");
        let cfg = Config::default();
        assert_eq!(
            (o.truth.clone(), o.params.snr_db, o.params.seed),
            (cfg.frontend.truth, cfg.frontend.snr_db, cfg.frontend.seed)
        );
        let e = Cli::try_parse_from([
            "uavbeam-sim",
            "frontend",
            "--listen",
            "udpin:127.0.0.1:1",
            "--truth",
            "udpout:1.2.3.4:5",
        ])
        .map_err(anyhow::Error::from)
        .and_then(|c| match c.command {
            Command::Frontend(f) => f.options(),
            other => panic!("not frontend: {other:?}"),
        })
        .expect_err("udpout is not a listen address");
        assert!(format!("{e:#}").contains("--truth"), "{e:#}");
    }
}
