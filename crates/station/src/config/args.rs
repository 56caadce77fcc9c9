//! The raw `uavbeam gs` (and `uavbeam config`) command-line flags, as typed (validated by `Config::build`).
use std::path::PathBuf;

/// `uavbeam gs` flags (raw, unvalidated; see [`Config::build`]).
#[derive(Debug, Clone, Default, PartialEq, clap::Args)]
pub struct GsArgs {
    /// Configuration file merged over the built-in defaults (default:
    /// $UAVBEAM_CONFIG, else /etc/uavbeam/uavbeam.toml if it exists).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Array reference-element position: latitude, longitude (degrees), altitude (m MSL).
    #[arg(long, value_name = "LAT,LON,ALT_M", allow_hyphen_values = true)]
    pub site: Option<String>,
    /// A MAVLink link to vehicles (repeatable; replaces the file's list):
    /// udpin:HOST:PORT (udp:), udpout:HOST:PORT, tcp:HOST:PORT (client),
    /// tcpin:HOST:PORT (server), DEVICE,BAUD or serial:DEVICE:BAUD.
    #[arg(long, value_name = "udpin:HOST:PORT|tcp:…|tcpin:…|udpout:…|DEV,BAUD")]
    pub mavlink: Vec<String>,
    /// A ground-control station to forward to (repeatable; replaces the
    /// file's list; any link kind): it gets every vehicle frame and our
    /// heartbeat, its frames go to the vehicles they address.
    #[arg(long = "forward", value_name = "udpout:HOST:PORT|…")]
    pub forward: Vec<String>,
    /// Array front end: the in-process simulator or a front-end process
    /// (`udp:HOST:PORT`, the old spelling, still works with a warning).
    #[arg(long, value_name = "sim|udpout:HOST:PORT")]
    pub frontend: Option<String>,
    /// Beam-command subscriber (repeatable; replaces the file's list;
    /// `udp:HOST:PORT`, the old spelling, still works with a warning).
    #[arg(long = "publish", value_name = "udpout:HOST:PORT")]
    pub publish: Vec<String>,
    /// Record every received MAVLink frame to this tlog (appended).
    #[arg(long, value_name = "FILE")]
    pub tlog: Option<PathBuf>,
    /// Start a new tlog file by size or time (100MB, 1h, …): the full one
    /// becomes gs.1.tlog, gs.2.tlog, … (config `[mavlink] tlog_rotate`).
    #[arg(long, value_name = "SIZE|TIME")]
    pub tlog_rotate: Option<String>,
    /// Tracking scheme: a name from the scheme registry (an unknown name is
    /// refused with the list).
    #[arg(long, value_name = "NAME")]
    pub scheme: Option<String>,
    /// Also print beam commands and status lines on stdout.
    #[arg(long)]
    pub stdout: bool,
    /// Publish "block" detail lines (pilots per block) at most this often per vehicle (Hz; 0 = off).
    #[arg(long = "block-detail-hz", value_name = "HZ")]
    pub block_detail_hz: Option<f64>,
    /// `--frontend sim`: where the simulator's SIM_STATE truth arrives.
    #[arg(long, value_name = "udpin:HOST:PORT")]
    pub truth: Option<String>,
    /// `--frontend sim`: per-element pilot SNR in dB.
    #[arg(long, value_name = "DB", allow_hyphen_values = true)]
    pub snr: Option<f64>,
    /// Share tracks with other sites over NATS (JetStream): nats://HOST:PORT.
    #[arg(long, value_name = "nats://HOST:PORT")]
    pub bus: Option<String>,
    /// This site's name on the bus (with --bus).
    #[arg(long = "site-id", value_name = "NAME")]
    pub site_id: Option<String>,
    /// Serve Prometheus /metrics and /healthz on this TCP address (e.g.
    /// 127.0.0.1:9184; "" for none; config `[metrics] listen`).
    #[arg(long = "metrics-listen", value_name = "HOST:PORT")]
    pub metrics_listen: Option<String>,
}

/// `uavbeam config` flags: the ground station's, and what to do with the result.
#[derive(Debug, Clone, Default, PartialEq, clap::Args)]
pub struct ConfigArgs {
    /// Print the effective configuration (defaults, file, flags) as TOML on
    /// stdout; it parses back to the same configuration.
    #[arg(long)]
    pub print: bool,
    #[command(flatten)]
    pub gs: GsArgs,
}
