//! `uavbeam` — the ground-station binary and its operator/experiment tools.
//!
//! Each subcommand's arguments live beside the code that runs it; this file
//! only dispatches. Adding a subcommand is one variant and one match arm.
use clap::{Parser, Subcommand};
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
    /// Compute-time benchmarks (`bench tracker`).
    Bench(uavbeam_tools::bench::BenchArgs),
    /// Reproduce the paper's figures (SPEC §7): CSV, SVG, table, optional JSON.
    Experiment(uavbeam_tools::experiments::ExperimentArgs),
    /// Live view of a ground station's published beam commands and status.
    Monitor(uavbeam_station::monitor::MonitorArgs),
    /// Run the tracker offline over a recorded flight (.tlog).
    Replay(uavbeam_tools::replay::ReplayArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // A RUST_LOG that does not parse falls back to the flags' level.
    let filter = tracing_subscriber::EnvFilter::try_new(cli.log.filter()).unwrap_or_else(|_| cli.log.level().into());
    tracing_subscriber::fmt().with_env_filter(filter).with_ansi(uavbeam_station::logging::ansi()).with_writer(std::io::stderr).init();
    tracing::trace!(filter = %cli.log.filter(), ansi = uavbeam_station::logging::ansi(), "log filter");
    let result: anyhow::Result<()> = match cli.command {
        Command::Gs(args) => gs(args),
        Command::Bench(a) => uavbeam_tools::bench::run(&a),
        Command::Experiment(args) => uavbeam_tools::experiments::run(args),
        Command::Monitor(args) => uavbeam_station::monitor::run(args),
        Command::Replay(args) => uavbeam_tools::replay::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn gs(args: uavbeam_station::config::GsArgs) -> anyhow::Result<()> {
    use uavbeam_station::service;
    let cfg = uavbeam_station::config::Config::build(&args)?;
    let opts = service::ServiceOptions::from_config(&cfg)?;
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    let summary = rt.block_on(async {
        let sockets = service::bind_sockets(&cfg).await?;
        tracing::info!(scheme = %opts.scheme, site = %opts.site, "ground station running");
        service::run(opts, sockets, service::shutdown_signal()).await
    })?;
    eprintln!("{}", serde_json::to_string_pretty(&summary)?);
    Ok(())
}
