//! `uavbeam` — the ground-station binary and its operator/experiment tools.
//!
//! Each subcommand's arguments live beside the code that runs it; this file
//! only dispatches. Adding a subcommand is one variant and one match arm.
use clap::{Parser, Subcommand};
use std::io::Write;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "uavbeam", version, about = "Keep a mmWave beam locked on moving UAVs")]
struct Cli {
    #[command(flatten)]
    log: uavbeam_station::logging::LogArgs,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the ground-station service (MAVLink in, beam commands out).
    Gs(uavbeam_station::config::GsArgs),
    /// Check the ground station's effective configuration; `--print` writes it as TOML.
    Config(uavbeam_station::config::ConfigArgs),
    /// Compute-time benchmarks (`bench tracker`).
    Bench(uavbeam_tools::bench::BenchArgs),
    /// Reproduce the paper's figures (SPEC §7): CSV, SVG, table, optional JSON.
    Experiment(uavbeam_tools::experiments::ExperimentArgs),
    /// Live view of a ground station's published beam commands and status.
    Monitor(uavbeam_monitor::MonitorArgs),
    /// Run the tracker offline over a recorded flight (.tlog).
    Replay(uavbeam_tools::replay::ReplayArgs),
    /// Replay recorded beam sweeps of any array and codebook (docs/sweeps.md): power loss per beam read.
    Sweeps(uavbeam_tools::sweeps::SweepsArgs),
}

fn main() -> ExitCode {
    let cli: Cli = uavbeam_station::config::flags::parse_or_exit();
    // A RUST_LOG that does not parse falls back to the flags' level.
    let filter = tracing_subscriber::EnvFilter::try_new(cli.log.filter()).unwrap_or_else(|_| cli.log.level().into());
    tracing_subscriber::fmt().with_env_filter(filter).with_ansi(uavbeam_station::logging::ansi()).with_writer(std::io::stderr).init();
    tracing::trace!(filter = %cli.log.filter(), ansi = uavbeam_station::logging::ansi(), "log filter");
    let result: anyhow::Result<()> = match cli.command {
        Command::Gs(args) => gs(args),
        Command::Config(args) => config(args),
        Command::Bench(a) => uavbeam_tools::bench::run(&a),
        Command::Experiment(args) => uavbeam_tools::experiments::run(args),
        Command::Monitor(args) => uavbeam_monitor::run(args),
        Command::Replay(args) => uavbeam_tools::replay::run(args),
        Command::Sweeps(args) => uavbeam_tools::sweeps::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line, whatever a message inside the chain holds.
            eprintln!("error: {}", format!("{e:#}").replace('\n', " "));
            if e.downcast_ref::<BadConfig>().is_some() {
                ExitCode::from(EX_CONFIG)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

/// sysexits.h's EX_CONFIG: the configuration cannot work. The systemd unit
/// says `RestartPreventExitStatus=78`, so a bad config is not restarted in
/// a loop the way a crash would be (exit 1).
const EX_CONFIG: u8 = 78;

/// An error in the configuration (file, flags, or what they name: a key
/// file, an address), shown exactly as the error it wraps.
#[derive(Debug)]
struct BadConfig(anyhow::Error);

impl std::fmt::Display for BadConfig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:#}", self.0)
    }
}

impl std::error::Error for BadConfig {}

fn bad_config(e: impl Into<anyhow::Error>) -> anyhow::Error {
    anyhow::Error::new(BadConfig(e.into()))
}

fn gs(args: uavbeam_station::config::GsArgs) -> anyhow::Result<()> {
    use uavbeam_station::service;
    let (cfg, source) = uavbeam_station::config::Config::load(&args).map_err(bad_config)?;
    let opts = service::ServiceOptions::from_config(&cfg).map_err(bad_config)?;
    // Logged once the configuration is usable (key read, addresses
    // resolved): a bad one is the error line alone.
    tracing::info!("configuration: {source}");
    tracing::info!("{}", cfg.frontend_summary());
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    let summary = rt.block_on(async {
        let sockets = service::bind_sockets(&cfg).await?;
        tracing::info!(scheme = %opts.scheme, site = %opts.site, "ground station running");
        service::run(opts, sockets, service::shutdown_signal()).await
    })?;
    // One line: one journal entry (a pretty object was 17).
    eprintln!("{}", serde_json::to_string(&summary)?);
    Ok(())
}

/// `uavbeam config [--print]`: the configuration `uavbeam gs` would run with.
fn config(args: uavbeam_station::config::ConfigArgs) -> anyhow::Result<()> {
    let (cfg, source) = uavbeam_station::config::Config::load(&args.gs).map_err(bad_config)?;
    tracing::info!("configuration: {source}: valid");
    if args.print {
        let mut out = std::io::stdout().lock();
        writeln!(out, "# uavbeam effective configuration: {source}, then the command-line flags")?;
        write!(out, "{}", cfg.to_toml()?)?;
        out.flush()?;
    }
    Ok(())
}
