//! `uavbeam-sim` — the simulated world's processes:
//! `vehicle` (one or more simulated UAVs) and `frontend` (the array front-end
//! emulator).
use std::process::ExitCode;
use uavbeam_sim::cli::{Cli, Command};

/// Resolves on Ctrl-C or SIGTERM.
async fn shutdown_signal() {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        match signal(SignalKind::terminate()) {
            Ok(mut term) => {
                tokio::select! {
                    _ = tokio::signal::ctrl_c() => {}
                    _ = term.recv() => {}
                }
            }
            Err(_) => {
                let _ = tokio::signal::ctrl_c().await;
            }
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
    }
    tracing::info!("shutting down");
}

async fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Vehicle(args) => {
            let reports = uavbeam_sim::run_vehicles(args.options()?, shutdown_signal()).await?;
            println!("{}", serde_json::to_string(&reports)?);
        }
        Command::Frontend(args) => {
            let stats = uavbeam_sim::run_frontend(args.options()?, shutdown_signal()).await?;
            println!("{}", serde_json::to_string(&stats)?);
        }
        Command::Capacity(a) => {
            let gs = match (a.gs_process, &a.gs_bin) {
                (false, _) => None,
                (true, Some(p)) => Some(p.clone()),
                (true, None) => Some(std::env::current_exe()?.with_file_name("uavbeam")),
            };
            let set = uavbeam_sim::capacity::CapacitySettings {
                sizes: a.vehicles.clone(),
                seconds: a.seconds,
                scheme: a.scheme.clone(),
                workers: a.workers,
                gs_process: gs,
                impairments: a.impairments.clone().unwrap_or_default(),
                rf_chains: a.rf_chains,
                min_throughput: a.min_throughput,
            };
            let r = uavbeam_sim::capacity::run(&set).await?;
            if a.json {
                println!("{}", serde_json::to_string(&r)?);
            } else {
                println!("vehicles per host (zero deadline misses): {} ({} workers, {})", r.vehicles_per_host, r.workers, r.scheme);
                match (r.vehicles_per_array, r.min_throughput) {
                    (Some(n), Some(m)) => println!("vehicles per array (worst vehicle ≥ {m} bit/s/Hz, {} RF chain(s)): {n}", r.rf_chains),
                    _ => println!("vehicles per array: give --min-throughput (bit/s/Hz per vehicle)"),
                }
            }
        }
        Command::Mission(a) => print!("{}", a.table()?),
        Command::Sweeps(a) => println!("{}", serde_json::to_string(&uavbeam_sim::sweeps::run(&a.options()?)?)?),
        Command::Soak(a) => {
            let r = uavbeam_sim::soak::run(&a.options()?).await?;
            if a.json {
                println!("{}", serde_json::to_string(&r)?);
            } else {
                println!(
                    "soak: {} vehicles, {:.1} min: frames sent {} / in tlog {} (lost {}), RSS {} → {} KiB ({:+.1} % after the first minute), fds ≤ {}, deadline misses {} of {} blocks ({:.4} %), pilots/block {:.3}, gain {:.5}; {}/soak.json, soak.svg",
                    r.vehicles, r.minutes, r.frames_sent, r.frames_in_tlog, r.frames_lost, r.rss_base_kib, r.rss_max_kib, r.rss_growth * 100.0, r.fds_max,
                    r.deadline_misses, r.blocks, r.miss_fraction * 100.0, r.pilots_per_block, r.gain_mean, r.dir
                );
            }
        }
        Command::Demo(args) if args.sites > 1 => {
            let Some(bus) = &args.bus else {
                anyhow::bail!("--sites {} needs --bus nats://HOST:PORT (start a server with `nats-server -js`)", args.sites);
            };
            let bus = uavbeam_station::config::bus_url("--bus", bus).map_err(anyhow::Error::msg)?;
            let mut o = args.options()?;
            o.live &= cli.log.quiet == 0;
            // Long enough to fly past every site (≈ 15 s each at 150 km/h).
            if (o.seconds - 20.0).abs() < 1e-9 {
                o.seconds = 15.0 * f64::from(args.sites) + 10.0;
            }
            let summary = uavbeam_sim::sites::run_sites(o, usize::from(args.sites), &bus).await?;
            if args.json {
                println!("{}", serde_json::to_string(&summary)?);
            } else {
                print!("{}", uavbeam_sim::sites::summary_table(&summary));
            }
        }
        Command::Demo(args) => {
            let mut o = args.options()?;
            // -q: quieter everywhere, the live view too.
            o.live &= cli.log.quiet == 0;
            let summary = uavbeam_sim::demo::run_demo(o).await?;
            if args.json {
                println!("{}", serde_json::to_string(&summary)?);
            } else {
                print!("{}", uavbeam_sim::demo::summary_table(&summary));
            }
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli: Cli = uavbeam_station::config::flags::parse_or_exit();
    // A RUST_LOG that does not parse falls back to the flags' level.
    let filter = tracing_subscriber::EnvFilter::try_new(cli.log.filter())
        .unwrap_or_else(|_| cli.log.level().into());
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_ansi(uavbeam_station::logging::ansi())
        .with_writer(std::io::stderr)
        .init();
    tracing::trace!(filter = %cli.log.filter(), ansi = uavbeam_station::logging::ansi(), "log filter");
    let rt = match tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            eprintln!("error: cannot start the runtime: {e}");
            return ExitCode::FAILURE;
        }
    };
    match rt.block_on(run(cli)) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // One line, whatever a message inside the chain holds.
            eprintln!("error: {}", format!("{e:#}").replace('\n', " "));
            ExitCode::FAILURE
        }
    }
}
