//! `uavbeam bench`: the benchmarks run from the command line — the tracker's per-block compute ([`tracker`]), the frame schedule's cost per vehicle ([`schedule`]), the running service's MAVLink ingest ([`ingest`]) and the multi-site bus on a `nats-server` ([`bus`]).
pub mod bus;
pub mod ingest;
pub mod schedule;
pub mod tracker;

pub use tracker::TrackerBenchArgs;
use uavbeam_station::config::flags;

/// `uavbeam bench …`
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    pub what: BenchWhat,
}

#[derive(Debug, clap::Subcommand)]
pub enum BenchWhat {
    /// Per-block compute of every scheme (and the dense-GP baseline).
    Tracker(TrackerBenchArgs),
    /// The frame schedule's cost per vehicle per frame (1–32 vehicles, 1 and 4 RF chains).
    Schedule(schedule::ScheduleBenchArgs),
    /// Sustained MAVLink ingest of the running service with no loss.
    Ingest(IngestBenchArgs),
    /// The multi-site bus: track-record renewals and beam-command latency on a nats-server.
    Bus(BusBenchArgs),
}

#[derive(Debug, Clone, clap::Args)]
pub struct BusBenchArgs {
    /// The server (started with `nats-server -js`).
    #[arg(long, default_value = "nats://127.0.0.1:4222")]
    pub url: String,
    /// Vehicles whose records are renewed.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u32).range(1..=65_536), allow_hyphen_values = true)]
    pub vehicles: u32,
    /// Renewals per vehicle per second.
    #[arg(long, default_value_t = 10.0, value_parser = flags::positive, allow_hyphen_values = true)]
    pub rate: f64,
    /// Seconds per measurement.
    #[arg(long, default_value_t = 10.0, value_parser = flags::positive, allow_hyphen_values = true)]
    pub seconds: f64,
    /// Beam-command lines per second for the latency (40 vehicles at 100 Hz).
    #[arg(long, default_value_t = 4000.0, value_parser = flags::positive, allow_hyphen_values = true)]
    pub lines: f64,
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Clone, clap::Args)]
pub struct IngestBenchArgs {
    /// Offered rates (messages/s) to try.
    #[arg(long, value_delimiter = ',', default_value = "100000,200000,300000", value_parser = flags::positive, allow_hyphen_values = true)]
    pub rates: Vec<f64>,
    /// Seconds per rate.
    #[arg(long, default_value_t = 3.0, value_parser = flags::positive, allow_hyphen_values = true)]
    pub seconds: f64,
    /// Distinct vehicles the messages come from.
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..), allow_hyphen_values = true)]
    pub vehicles: u32,
    /// MAVLink frames per UDP datagram (1 = one message per datagram;
    /// serial-to-UDP bridges forward chunks holding several).
    #[arg(long, default_value_t = 1, value_parser = flags::count, allow_hyphen_values = true)]
    pub frames_per_datagram: usize,
    #[arg(long)]
    pub json: bool,
}

/// Run `uavbeam bench …`.
pub fn run(args: &BenchArgs) -> anyhow::Result<()> {
    match &args.what {
        BenchWhat::Ingest(a) => {
            let cfg = uavbeam_station::config::Config::from_sources(None)?;
            let opts = uavbeam_station::service::ServiceOptions::from_config(&cfg)?;
            let r = ingest::run(&opts, &a.rates, a.seconds, a.vehicles, a.frames_per_datagram)?;
            if a.json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                println!(
                    "max lossless ingest: {:.0} msgs/s ({} frame(s)/datagram, {} vehicles); pymavlink parse rate on the same frames: {}",
                    r.max_lossless_per_s,
                    a.frames_per_datagram,
                    a.vehicles,
                    r.pymavlink_parse_per_s.map_or("not measured (no .venv)".into(), |p| format!("{p:.0} msgs/s (ratio {:.1}×)", r.max_lossless_per_s / p))
                );
            }
            Ok(())
        }
        BenchWhat::Bus(a) => {
            uavbeam_station::config::bus_url("--url", &a.url).map_err(anyhow::Error::msg)?;
            let r = bus::run(&a.url, a.vehicles, a.rate, a.seconds, a.lines)?;
            if a.json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                print!("{}", r.table());
            }
            Ok(())
        }
        BenchWhat::Schedule(a) => {
            let r = schedule::run(a)?;
            if a.json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                print!("{}", r.table());
            }
            Ok(())
        }
        BenchWhat::Tracker(a) => {
            let report = tracker::tracker_bench(a)?;
            if a.json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                print!("{}", report.table());
            }
            Ok(())
        }
    }
}

