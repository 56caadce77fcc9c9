//! `uavbeam bench`: the benchmarks run from the command line — the tracker's per-block compute ([`tracker`]) and the running service's MAVLink ingest ([`ingest`]).
pub mod ingest;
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
    /// Sustained MAVLink ingest of the running service with no loss.
    Ingest(IngestBenchArgs),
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

