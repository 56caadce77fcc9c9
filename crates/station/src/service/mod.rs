//! `uavbeam gs`: the ground-station service — MAVLink in, beam steering commands out, every pilot period, for any number of vehicles.
//!
//! [`run`] takes its sockets and a shutdown future (the mini-redis shape), so
//! tests drive it on ephemeral loopback ports and the binary on SIGINT/SIGTERM.
//! Inside: the link task (owns the MAVLink socket, records the tlog) emits
//! typed events; the [`station`] maps vehicle clocks to the service clock,
//! converts telemetry to the site's ENU frame and hands each vehicle's
//! events to the worker the [`Router`] assigned it; [`worker`]s run the
//! tracker every T_p against the vehicle's front end; their reports become
//! beam commands and, once per status period, a status line. Every queue is
//! bounded with counted drops, and every task stops on the shutdown signal.
//!
//! Files: [`options`] (what it runs with), [`station`] (the event handlers),
//! [`stats`] (statistics and summaries), [`beam_command`], [`router`],
//! [`worker`], [`shutdown`].
pub mod beam_command;
pub mod frames;
pub mod options;
pub mod router;
mod sites;
mod station;
pub mod stats;
pub mod shutdown;
pub mod worker;

pub use beam_command::{beam_angles, beam_command, BeamAngles};
pub use options::{bind_sockets, FrontEndSpec, ServiceOptions, Sockets};
pub use router::Router;
pub use shutdown::shutdown_signal;
pub use stats::{Summary, VehicleSummary, MAX_FINISHED_SUMMARIES};

use crate::frontend::emulated::{truth_listener, EmulatorFrontEnd};
use crate::frontend::udp::UdpFrontEnd;
use crate::link::task::{self as link_task, LinkTaskOptions};
use crate::publish::Publisher;
use crate::clock::unix_time_us;
use crate::config::FrontendKind;
use anyhow::Context;
use station::Station;
use std::future::Future;
use std::sync::{Arc, RwLock};
use std::time::Instant;
use tokio::net::UdpSocket;
use tokio::sync::watch;
use tokio::task::JoinHandle;
use uavbeam_core::frontend::emulator::Emulator;
use uavbeam_core::frontend::FrontEnd;
use uavbeam_core::geodesy::LocalFrame;
use uavbeam_core::vehicle::VehicleKey;
use worker::{FrontEndFactory, ReportSink, WorkerPool, REPORT_QUEUE};

/// Run the ground station until `shutdown` completes.
pub async fn run(opts: ServiceOptions, sockets: Sockets, shutdown: impl Future<Output = ()>) -> anyhow::Result<Summary> {
    let epoch = Instant::now();
    let epoch_unix_us = unix_time_us();
    let site = LocalFrame::new(opts.site).map_err(|e| anyhow::anyhow!("site: {e}"))?;
    // Tasks of our own (the truth listener) stop when this flips.
    let (stop_tx, stop_rx) = watch::channel(false);

    // The bus first: a site that cannot reach it refuses to start.
    let bus = match &opts.bus {
        Some(b) => Some(join_bus(b, stop_rx.clone()).await?),
        None => None,
    };
    let metrics = start_metrics(&opts, sockets.metrics, epoch, stop_rx.clone());
    let (factory, truth_task) = front_ends(&opts, sockets.truth, epoch, epoch_unix_us, stop_rx)?;
    let link_opts = LinkTaskOptions { tlog: opts.tlog.clone(), tlog_rotate: opts.tlog_rotate, ..LinkTaskOptions::default() };
    let (link, mut events) = spawn_links(&opts, sockets.mavlink, link_opts).await?;
    let (report_tx, mut reports) = tokio::sync::mpsc::channel(REPORT_QUEUE);
    let symbols = opts.tracker.airtime.symbols_per_frame(opts.pilot_period.as_secs_f64());
    let frames = frames::SharedFrames::new(opts.frame, opts.tracker.upa, symbols, epoch, opts.pilot_period);
    let workers = WorkerPool::start(&opts, epoch, factory, ReportSink::new(report_tx), frames.clone())?;
    let mut publisher = publisher(&opts)?;
    let sites = bus.as_ref().map(|b| {
        publisher.add(Box::new(crate::bus::sink::BusSink::new(&b.site, b.out.clone(), b.shared.clone())));
        sites::Sites::new(&b.site, b.shared.clone(), opts.tracker.gps_sigma_h, opts.pilot_period)
    });
    let mut station = Station::new(&opts, site, (epoch, epoch_unix_us), workers, publisher, sites, frames);
    station.metrics = metrics.as_ref().map(|(shared, _)| shared.clone());

    let mut status_timer = tokio::time::interval(opts.status_period);
    status_timer.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    tokio::pin!(shutdown);
    let result = loop {
        tokio::select! {
            _ = &mut shutdown => break Ok(()),
            ev = events.recv() => match ev {
                Some(ev) => {
                    if let Err(e) = station.on_link_event(ev) {
                        break Err(anyhow::Error::new(e));
                    }
                }
                None => {
                    tracing::error!("link task ended");
                    break Ok(());
                }
            },
            rep = reports.recv() => match rep {
                Some(rep) => station.on_report(rep),
                None => break Ok(()),
            },
            _ = status_timer.tick() => station.on_status_tick(&link.snapshot()),
        }
    };

    // Orderly stop: our tasks and the workers first (no more reports; the
    // queued ones are still published), then the link (flushes the tlog).
    let _ = stop_tx.send(true);
    let dropped = station.stop_workers();
    while let Ok(rep) = reports.try_recv() {
        station.on_report(rep);
    }
    if let Some(t) = truth_task {
        if let Err(e) = t.await {
            tracing::error!(error = %e, "truth listener task failed");
        }
    }
    let snap = link.stop().await?;
    if let Some(b) = bus {
        b.stop().await;
    }
    if let Some((_, task)) = metrics {
        // A scrape in flight may hold the server a moment; not the stop.
        let _ = tokio::time::timeout(std::time::Duration::from_secs(2), task).await;
    }
    result?;
    Ok(station.summary(&snap, dropped))
}

/// The `/metrics` and `/healthz` server on `listener`, if one was bound:
/// the snapshot the station writes on each status tick, and its task.
fn start_metrics(
    opts: &ServiceOptions,
    listener: Option<tokio::net::TcpListener>,
    epoch: Instant,
    stop: watch::Receiver<bool>,
) -> Option<(crate::metrics::Shared, JoinHandle<()>)> {
    let listener = listener?;
    let shared = crate::metrics::Shared::new(epoch);
    let rules = crate::metrics::HealthRules {
        stale_after: opts.metrics_stale_after,
        status_period: opts.status_period,
        bus_lease: opts.bus.as_ref().map(|b| std::time::Duration::from_micros(b.handover.lease_us)),
    };
    let task = tokio::spawn(crate::metrics::server::serve(listener, shared.clone(), rules, stop));
    Some((shared, task))
}

/// A site on the bus: its shared state, the queue to the publishing task,
/// and the tasks.
struct Bus {
    site: String,
    shared: crate::bus::shared::Shared,
    out: tokio::sync::mpsc::Sender<crate::bus::sink::Outgoing>,
    tasks: Vec<JoinHandle<()>>,
}

impl Bus {
    async fn stop(self) {
        drop(self.out);
        for t in self.tasks {
            let _ = tokio::time::timeout(std::time::Duration::from_secs(2), t).await;
        }
    }
}

/// Connect to the bus and start the ownership and publishing tasks.
async fn join_bus(b: &crate::bus::BusOptions, stop: watch::Receiver<bool>) -> anyhow::Result<Bus> {
    let client = crate::bus::connect(&b.url, &b.site).await?;
    let shared = crate::bus::shared::Shared::default();
    let (out, rx) = tokio::sync::mpsc::channel(crate::bus::sink::QUEUE);
    let owner = tokio::spawn(crate::bus::owner::run(client.clone(), b.bucket.clone(), b.site.clone(), b.handover, shared.clone(), stop));
    let publish = tokio::spawn(crate::bus::sink::run(client, rx, shared.clone()));
    tracing::info!(site = %b.site, url = %b.url, bucket = %b.bucket, "on the bus: sharing tracks with other sites");
    Ok(Bus { site: b.site.clone(), shared, out, tasks: vec![owner, publish] })
}

/// The link task on every link: the caller's socket serves the first
/// `udpin` link (named by its bound address), the service opens the others.
async fn spawn_links(
    opts: &ServiceOptions,
    socket: UdpSocket,
    link_opts: LinkTaskOptions,
) -> anyhow::Result<(link_task::LinkHandle, tokio::sync::mpsc::Receiver<crate::link::LinkEvent>)> {
    use crate::link::Endpoint;
    let mut links: Vec<(Endpoint, link_task::Role)> = opts.links.iter().map(|e| (e.clone(), link_task::Role::Vehicles)).collect();
    links.extend(opts.forward.iter().map(|e| (e.clone(), link_task::Role::Gcs)));
    // The bus link's transport is the relay, handed to the link task.
    let mut injected = std::collections::HashMap::new();
    if let Some(b) = &opts.bus {
        injected.insert(links.len(), crate::bus::relay::transport(b.url.clone(), b.site.clone()));
        links.push((Endpoint::Bus { url: b.url.clone(), site: b.site.clone() }, link_task::Role::Bus));
    }
    let first = opts.links.iter().position(|e| matches!(e, Endpoint::UdpIn(_)));
    let socket = match first {
        Some(i) => {
            let a = socket.local_addr().context("MAVLink socket has no local address")?;
            links[i].0 = Endpoint::UdpIn(crate::link::HostPort { host: a.ip().to_string(), port: a.port() });
            Some((u16::try_from(i).context("too many MAVLink links")?, socket))
        }
        None => None,
    };
    link_task::spawn_links(socket, links, injected, opts.link.clone(), link_opts).await
}

/// The publisher of the configured targets (and stdout).
fn publisher(opts: &ServiceOptions) -> anyhow::Result<Publisher> {
    let mut publisher = Publisher::new();
    for t in &opts.publish_targets {
        let sink = crate::publish::UdpSink::with_broadcast(*t, opts.publish_allow_broadcast).with_context(|| format!("publish target {t}"))?;
        publisher.add(Box::new(sink));
    }
    if opts.stdout {
        publisher.add(Box::new(crate::publish::StdoutSink));
    }
    Ok(publisher)
}

/// The front-end factory (one front end per vehicle, made on first contact)
/// and, for the in-process emulator, its truth listener task.
fn front_ends(
    opts: &ServiceOptions,
    truth: Option<UdpSocket>,
    epoch: Instant,
    epoch_unix_us: u64,
    mut stop: watch::Receiver<bool>,
) -> anyhow::Result<(FrontEndFactory, Option<JoinHandle<()>>)> {
    let FrontEndSpec { kind, timeout, snr_db, seed, impairments, gs_array_height_m } = opts.frontend.clone();
    Ok(match kind {
        FrontendKind::Sim => {
            let p = &opts.tracker;
            let mut emu = Emulator::new(opts.site, p.mount, p.upa, p.nu, snr_db, seed).map_err(|e| anyhow::anyhow!(e))?;
            // The in-process emulator is this array: its element pattern too.
            emu.fov = p.fov;
            emu.set_impairments(&impairments, gs_array_height_m).map_err(|e| anyhow::anyhow!(e))?;
            let emu = Arc::new(RwLock::new(emu));
            let truth = truth.context("the sim front end needs a truth socket")?;
            tracing::info!(addr = truth.local_addr().ok().map(tracing::field::display), "in-process front-end emulator: truth channel listening");
            let stopped = async move {
                let _ = stop.wait_for(|s| *s).await;
            };
            let task = tokio::spawn(truth_listener(truth, emu.clone(), epoch, stopped));
            let factory: FrontEndFactory = Arc::new(move |key: VehicleKey| {
                Ok(Box::new(EmulatorFrontEnd::new(emu.clone(), key.sysid, epoch, seed)) as Box<dyn FrontEnd + Send>)
            });
            (factory, Some(task))
        }
        FrontendKind::Udp(addr) => {
            let factory: FrontEndFactory = Arc::new(move |key: VehicleKey| {
                let fe = UdpFrontEnd::connect(addr, key, timeout, epoch, epoch_unix_us).with_context(|| format!("front end {addr}"))?;
                Ok(Box::new(fe) as Box<dyn FrontEnd + Send>)
            });
            (factory, None)
        }
    })
}
