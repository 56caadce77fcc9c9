//! What the service runs with: its validated options (from the config), the front-end choice, and the sockets the caller binds.
use crate::config::{Config, FrontendKind};
use crate::link::{Endpoint, LinkConfig};
use anyhow::Context;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::time::Duration;
use tokio::net::UdpSocket;
use uavbeam_core::geodesy::Geodetic;
use uavbeam_core::impairments::Impairments;
use uavbeam_core::motion::MotionParams;
use uavbeam_core::tracker::TrackerParams;

/// The front end the service drives: the config's `[frontend]` with its
/// address resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct FrontEndSpec {
    /// `Sim`: the emulator in process, fed by SIM_STATE on the `truth`
    /// socket; `Udp`: a front-end process at that address.
    pub kind: FrontendKind<SocketAddr>,
    /// A `Udp` front end's reply deadline per request.
    pub timeout: Duration,
    /// The `Sim` emulator's per-element pilot SNR (dB) and noise seed.
    pub snr_db: f64,
    pub seed: u64,
    /// The `Sim` emulator's world (SPEC §9; default `ideal`): its RF
    /// impairments shape every pilot and steer. Never given to the tracker.
    pub impairments: Impairments,
    /// The `Sim` emulator's array element height above the ground (m),
    /// where the ground bounce comes from.
    pub gs_array_height_m: f64,
}

impl FrontEndSpec {
    /// The in-process emulator (the other fields at the config defaults).
    pub fn sim(snr_db: f64, seed: u64) -> Self {
        FrontEndSpec { kind: FrontendKind::Sim, timeout: Duration::from_millis(5), snr_db, seed, ..Self::ideal() }
    }

    /// A front-end process at `addr` (the other fields at the config defaults).
    pub fn udp(addr: SocketAddr, timeout: Duration) -> Self {
        FrontEndSpec { kind: FrontendKind::Udp(addr), timeout, snr_db: 10.0, seed: 1, ..Self::ideal() }
    }

    /// The fields of an ideal world (the kind and noise to be set).
    fn ideal() -> Self {
        FrontEndSpec {
            kind: FrontendKind::Sim,
            timeout: Duration::from_millis(5),
            snr_db: 10.0,
            seed: 1,
            impairments: Impairments::default(),
            gs_array_height_m: MotionParams::default().gs_array_height_m,
        }
    }
}

/// Everything the service needs, validated (built from `config::Config`).
#[derive(Debug, Clone)]
pub struct ServiceOptions {
    pub site: Geodetic,
    pub tracker: TrackerParams,
    pub scheme: String,
    pub pilot_period: Duration,
    pub link: LinkConfig,
    /// The links to vehicles. The first `udpin` one is served by
    /// [`Sockets::mavlink`] (bound by the caller); the others are opened by
    /// the service.
    pub links: Vec<Endpoint>,
    /// Ground-control stations to forward to (opened by the service).
    pub forward: Vec<Endpoint>,
    pub tlog: Option<PathBuf>,
    /// Rotate the tlog by size or time.
    pub tlog_rotate: Option<crate::link::tlog::Rotate>,
    pub frontend: FrontEndSpec,
    pub publish_targets: Vec<SocketAddr>,
    /// Publish targets may be broadcast addresses (`publish.allow_broadcast`).
    pub publish_allow_broadcast: bool,
    pub stdout: bool,
    pub status_period: Duration,
    /// Block detail lines per second per vehicle (0 = off).
    pub block_detail_hz: f64,
    /// Tracker worker threads (default: the machine's cores).
    pub workers: usize,
    /// Admission control and the slot reserve of the workers.
    pub admission: Admission,
    /// Share tracks with other sites (`--bus`); `None`: a single site.
    pub bus: Option<crate::bus::BusOptions>,
    /// `/healthz` (when [`Sockets::metrics`] serves it): no vehicle heard
    /// for this long is unhealthy (`[metrics] stale_after_s`).
    pub metrics_stale_after: Duration,
    /// How the array's symbols and RF chains are shared among the vehicles.
    pub frame: uavbeam_core::schedule::FrameParams,
}

/// The sockets the service runs on (bound by the caller, so tests can use
/// port 0 and read the ports back).
pub struct Sockets {
    /// The first `udpin` link of `ServiceOptions::links` (unused, and
    /// closed at start, when no link is `udpin`).
    pub mavlink: UdpSocket,
    /// Truth channel for the `Sim` front end.
    pub truth: Option<UdpSocket>,
    /// `/metrics` and `/healthz` are served here (`[metrics] listen`); `None`: not served.
    pub metrics: Option<tokio::net::TcpListener>,
}

impl ServiceOptions {
    /// Build the service's options from the validated configuration
    /// (resolving addresses and reading the signing key, if any).
    pub fn from_config(cfg: &Config) -> anyhow::Result<Self> {
        let site = Geodetic::new(cfg.site.lat_deg, cfg.site.lon_deg, cfg.site.alt_m).map_err(|e| anyhow::anyhow!("site: {e}"))?;
        let tracker = cfg.tracker_params();
        let kind = match &cfg.frontend.kind {
            FrontendKind::Sim => FrontendKind::Sim,
            FrontendKind::Udp(hp) => FrontendKind::Udp(hp.resolve().with_context(|| format!("frontend address {hp}"))?),
        };
        let frontend = FrontEndSpec { kind, timeout: cfg.frontend.timeout, snr_db: cfg.frontend.snr_db, seed: cfg.frontend.seed, impairments: cfg.frontend.impairments.value.clone(), ..FrontEndSpec::ideal() };
        let publish_targets = cfg
            .publish
            .targets
            .iter()
            .map(|hp| {
                let a = hp.resolve().with_context(|| format!("publish target {hp}"))?;
                // A host name may resolve to what a literal would be refused for.
                crate::config::check_publish_addr(a, cfg.publish.allow_broadcast)
                    .map_err(|why| anyhow::anyhow!("publish target {hp} resolves to {a}: expected {why}"))?;
                Ok(a)
            })
            .collect::<anyhow::Result<_>>()?;
        Ok(ServiceOptions {
            site,
            tracker,
            scheme: cfg.tracker.scheme.as_str().to_string(),
            pilot_period: cfg.tracker.pilot_period,
            link: cfg.mavlink.link_config().context("mavlink signing key")?,
            links: cfg.mavlink.links.clone(),
            forward: cfg.mavlink.forward.clone(),
            tlog: cfg.mavlink.tlog.clone(),
            tlog_rotate: cfg.mavlink.tlog_rotate,
            frontend,
            publish_targets,
            publish_allow_broadcast: cfg.publish.allow_broadcast,
            stdout: cfg.publish.stdout,
            status_period: cfg.publish.status_period,
            block_detail_hz: cfg.publish.block_detail_hz,
            workers: std::thread::available_parallelism().map_or(2, |n| n.get()),
            admission: Admission { utilisation: cfg.tracker.max_worker_load, ..Admission::default() },
            bus: crate::bus::BusOptions::from_config(&cfg.bus),
            metrics_stale_after: cfg.metrics.stale_after,
            frame: cfg.frame,
        })
    }
}

/// Bind the sockets the configuration names.
pub async fn bind_sockets(cfg: &Config) -> anyhow::Result<Sockets> {
    // `listen` is the first `udpin` link's address (`127.0.0.1:0`, a socket
    // the service closes, when there is none).
    let listen = cfg.mavlink.listen.resolve().with_context(|| format!("mavlink link udpin:{}", cfg.mavlink.listen))?;
    let mavlink = UdpSocket::bind(listen).await.with_context(|| format!("cannot bind MAVLink socket udpin:{listen}"))?;
    let truth = match cfg.frontend.kind {
        FrontendKind::Sim => {
            let a = cfg.frontend.truth.resolve().context("frontend.truth")?;
            Some(UdpSocket::bind(a).await.with_context(|| format!("cannot bind truth socket {a}"))?)
        }
        _ => None,
    };
    let metrics = match &cfg.metrics.listen {
        Some(hp) => {
            let a = hp.resolve().with_context(|| format!("metrics.listen {hp}"))?;
            Some(tokio::net::TcpListener::bind(a).await.with_context(|| format!("cannot bind the metrics listener {a} (metrics.listen)"))?)
        }
        None => None,
    };
    Ok(Sockets { mavlink, truth, metrics })
}

/// Admission control: a worker admits a new vehicle while its vehicles'
/// recent block times, with the newcomer's estimated one, stay within
/// `utilisation` of T_p — vehicles already tracked keep their deadlines when
/// more arrive.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Admission {
    /// Share of T_p a worker may fill with blocks (0..1]; infinite: no
    /// admission control (every vehicle in the link's table is tracked).
    pub utilisation: f64,
    /// What a vehicle's block is assumed to cost before any block on the
    /// worker was timed (a fleet powering up all at once).
    pub prior_block: Duration,
    /// What each vehicle costs the process per T_p besides its block
    /// (telemetry ingest, the beam line, the emulator's truth), charged to
    /// its worker: with cheap blocks this is what limits the fleet.
    pub per_vehicle: Duration,
    /// After a deadline miss on a worker, it admits nobody for this long:
    /// the machine is already short (other processes, a slow front end).
    pub hold_after_miss: Duration,
    /// Time kept back in each slot after the last measurement round
    /// (compute after it; the data-beam steer is measured and added).
    pub slot_reserve: Duration,
    /// Whether rounds are bounded by the slot at all (`false` only to
    /// measure what the bound buys).
    pub slot_bound: bool,
}

impl Default for Admission {
    /// 50 % of T_p per worker: the workers share the cores with the link,
    /// the publisher and (in tests and `capacity`) the simulated fleet. The
    /// per-vehicle charge of 50 µs is the measured capacity's: 120
    /// flank-track vehicles (2 µs blocks) on 2 cores with the GS as its own
    /// process (docs/BENCHMARKS.md). The prior is a cold GP block (0.4–1 ms
    /// measured), so a burst of new vehicles is admitted at the rate their
    /// blocks are timed rather than all at once.
    fn default() -> Self {
        Admission {
            utilisation: 0.5,
            prior_block: Duration::from_micros(800),
            per_vehicle: Duration::from_micros(50),
            hold_after_miss: Duration::from_secs(2),
            slot_reserve: Duration::from_micros(500),
            slot_bound: true,
        }
    }
}
