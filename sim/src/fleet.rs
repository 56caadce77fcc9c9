//! The thin tokio runner around [`SimVehicle`]: one task per vehicle, each with its own telemetry socket (so its own source port, as separate airframes would have) and its own truth-channel socket.

use crate::vehicle::{vehicle_seed, Dest, Faults, Outgoing, SimVehicle, VehicleStats};
use crate::world::VehicleParams;
use anyhow::Context;
use serde::Serialize;
use std::future::Future;
use std::net::{IpAddr, Ipv4Addr, Ipv6Addr, SocketAddr};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::net::UdpSocket;
use tokio::sync::watch;
use tokio::task::JoinHandle;
use tokio::time::Instant;
use uavbeam_station::config::{HostPort, Site};
use uavbeam_core::geodesy::Geodetic;

/// Options of [`run_vehicles`] / [`spawn_vehicles`] (the `vehicle` subcommand).
#[derive(Debug, Clone)]
pub struct VehicleOptions {
    /// The ground station's MAVLink address (`--gcs udpout:HOST:PORT`).
    pub gcs: HostPort,
    /// The truth-channel address (`--truth udpout:HOST:PORT`); `None` = no
    /// truth channel.
    pub truth: Option<HostPort>,
    /// Other sites' truth channels (`--truth-also`, the multi-site world):
    /// they get SIM_STATE only — UA_HAT, the UAV's own beam, points at the
    /// first site, so theirs is taken as aligned.
    pub truth_also: Vec<HostPort>,
    /// The GS array reference element (`--site`).
    pub site: Site,
    /// Sysid of the first vehicle (`--sysid`).
    pub sysid: u8,
    /// Number of vehicles (`--vehicles`): sysids `sysid ..= sysid + n − 1`.
    pub vehicles: u8,
    /// Run seed (`--seed`); each vehicle derives its own with [`vehicle_seed`].
    pub seed: u64,
    pub params: VehicleParams,
    pub faults: Faults,
    /// Stop after this long (`--duration`); `None` = until shut down.
    pub duration: Option<Duration>,
    /// Local IP to bind the vehicles' sockets to (ephemeral ports); default:
    /// the unspecified address of the GS address's family.
    pub bind_ip: Option<IpAddr>,
}

impl VehicleOptions {
    /// One vehicle, sysid 1, seed 0, default world, no faults, no truth channel.
    pub fn new(gcs: HostPort, site: Site) -> Self {
        Self {
            gcs,
            truth: None,
            truth_also: Vec::new(),
            site,
            sysid: 1,
            vehicles: 1,
            seed: 0,
            params: VehicleParams::default(),
            faults: Faults::default(),
            duration: None,
            bind_ip: None,
        }
    }
}

/// The sockets of one running vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct VehicleInfo {
    pub sysid: u8,
    /// Source address of its telemetry (what the GS sees).
    pub gcs_local: SocketAddr,
    /// Source address of its truth channel.
    pub truth_local: Option<SocketAddr>,
}

/// Final (or live) state of one vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VehicleReport {
    pub info: VehicleInfo,
    pub stats: VehicleStats,
    pub send_errors: u64,
    pub recv_errors: u64,
    /// Seconds run.
    pub elapsed_s: f64,
}

/// A running fleet. Dropping the handle stops the vehicles (as does
/// [`FleetHandle::stop`], which also collects their reports).
#[derive(Debug)]
pub struct FleetHandle {
    vehicles: Vec<VehicleInfo>,
    live: Arc<Mutex<Vec<VehicleReport>>>,
    stop: watch::Sender<bool>,
    joins: Vec<JoinHandle<anyhow::Result<VehicleReport>>>,
}

impl FleetHandle {
    /// The vehicles and their local addresses.
    pub fn vehicles(&self) -> &[VehicleInfo] {
        &self.vehicles
    }

    /// Live counters.
    pub fn snapshot(&self) -> Vec<VehicleReport> {
        match self.live.lock() {
            Ok(v) => v.clone(),
            Err(p) => p.into_inner().clone(),
        }
    }

    /// Stop every vehicle and collect the reports.
    pub async fn stop(self) -> anyhow::Result<Vec<VehicleReport>> {
        let _ = self.stop.send(true);
        self.join().await
    }

    /// Wait until every vehicle has finished (only returns by itself with a
    /// `duration`).
    pub async fn join(self) -> anyhow::Result<Vec<VehicleReport>> {
        let r = join_all(self.joins).await;
        // Keep the stop sender alive until every task has ended.
        drop(self.stop);
        r
    }
}

async fn join_all(
    joins: Vec<JoinHandle<anyhow::Result<VehicleReport>>>,
) -> anyhow::Result<Vec<VehicleReport>> {
    let mut out = Vec::with_capacity(joins.len());
    for j in joins {
        out.push(j.await.context("vehicle task panicked")??);
    }
    Ok(out)
}

async fn resolve(hp: &HostPort, what: &str) -> anyhow::Result<SocketAddr> {
    tokio::net::lookup_host(hp.to_string())
        .await
        .with_context(|| format!("cannot resolve {what} address {hp}"))?
        .next()
        .with_context(|| format!("{what} address {hp}: no address"))
}

fn unspecified_for(addr: &SocketAddr) -> IpAddr {
    match addr {
        SocketAddr::V4(_) => IpAddr::V4(Ipv4Addr::UNSPECIFIED),
        SocketAddr::V6(_) => IpAddr::V6(Ipv6Addr::UNSPECIFIED),
    }
}

/// Where the vehicles send: the GS, the first site's truth channel, the other sites'.
struct Targets {
    gcs: SocketAddr,
    truth: Option<SocketAddr>,
    truth_also: Vec<SocketAddr>,
}

/// Sysids `sysid ..= sysid + vehicles − 1` must fit in 1..=255.
fn check_sysids(opts: &VehicleOptions) -> anyhow::Result<()> {
    anyhow::ensure!(opts.vehicles >= 1, "--vehicles must be at least 1");
    anyhow::ensure!(opts.sysid >= 1, "--sysid must be 1..=255");
    let last = u16::from(opts.sysid) + u16::from(opts.vehicles) - 1;
    anyhow::ensure!(
        last <= 255,
        "--sysid {} with --vehicles {} needs sysids up to {last} (max 255)",
        opts.sysid,
        opts.vehicles
    );
    Ok(())
}

async fn resolve_targets(opts: &VehicleOptions) -> anyhow::Result<Targets> {
    let gcs = resolve(&opts.gcs, "--gcs").await?;
    let truth = match &opts.truth {
        Some(hp) => Some(resolve(hp, "--truth").await?),
        None => None,
    };
    let mut truth_also = Vec::with_capacity(opts.truth_also.len());
    for hp in &opts.truth_also {
        truth_also.push(resolve(hp, "--truth-also").await?);
    }
    anyhow::ensure!(truth_also.is_empty() || truth.is_some(), "--truth-also needs --truth");
    Ok(Targets { gcs, truth, truth_also })
}

/// One vehicle, built with its sockets bound: not started yet.
struct Bound {
    v: SimVehicle,
    gcs_sock: UdpSocket,
    truth: Option<(UdpSocket, SocketAddr)>,
    info: VehicleInfo,
}

async fn bind_vehicle(opts: &VehicleOptions, site: Geodetic, sysid: u8, t: &Targets) -> anyhow::Result<Bound> {
    let v = SimVehicle::new(site, sysid, opts.params.clone(), opts.faults.clone(), vehicle_seed(opts.seed, sysid))
        .map_err(|e| anyhow::anyhow!("vehicle {sysid}: {e}"))?;
    let ip = opts.bind_ip.unwrap_or_else(|| unspecified_for(&t.gcs));
    let gcs_sock = UdpSocket::bind(SocketAddr::new(ip, 0))
        .await
        .with_context(|| format!("vehicle {sysid}: cannot bind a UDP socket on {ip}"))?;
    let truth = match t.truth {
        Some(addr) => {
            let ip = opts.bind_ip.unwrap_or_else(|| unspecified_for(&addr));
            let s = UdpSocket::bind(SocketAddr::new(ip, 0))
                .await
                .with_context(|| format!("vehicle {sysid}: cannot bind the truth socket"))?;
            Some((s, addr))
        }
        None => None,
    };
    let info = VehicleInfo {
        sysid,
        gcs_local: gcs_sock.local_addr()?,
        truth_local: truth.as_ref().map(|(s, _)| s.local_addr()).transpose()?,
    };
    tracing::info!(sysid, local = %info.gcs_local, gcs = %t.gcs, truth = t.truth.map(tracing::field::display), "vehicle up");
    Ok(Bound { v, gcs_sock, truth, info })
}

/// Build the vehicles, bind their sockets and start them.
pub async fn spawn_vehicles(opts: VehicleOptions) -> anyhow::Result<FleetHandle> {
    check_sysids(&opts)?;
    let site = Geodetic::new(opts.site.lat_deg, opts.site.lon_deg, opts.site.alt_m)
        .map_err(|e| anyhow::anyhow!("--site: {e}"))?;
    let targets = resolve_targets(&opts).await?;
    let (stop, stop_rx) = watch::channel(false);
    let start = Instant::now();
    let mut bound = Vec::new();
    for i in 0..opts.vehicles {
        bound.push(bind_vehicle(&opts, site, opts.sysid + i, &targets).await?);
    }
    let vehicles: Vec<VehicleInfo> = bound.iter().map(|b| b.info).collect();
    let live = Arc::new(Mutex::new(
        vehicles
            .iter()
            .map(|&info| VehicleReport { info, stats: VehicleStats::default(), send_errors: 0, recv_errors: 0, elapsed_s: 0.0 })
            .collect::<Vec<_>>(),
    ));
    let joins = bound
        .into_iter()
        .enumerate()
        .map(|(idx, b)| {
            let task = VehicleTask {
                v: b.v,
                gcs_sock: b.gcs_sock,
                gcs: targets.gcs,
                truth: b.truth,
                truth_also: targets.truth_also.clone(),
                info: b.info,
                start,
                end: opts.duration,
                live: live.clone(),
                idx,
                send_errors: 0,
                recv_errors: 0,
            };
            tokio::spawn(task.run(stop_rx.clone()))
        })
        .collect();
    Ok(FleetHandle { vehicles, live, stop, joins })
}

/// Run the vehicles until `shutdown` resolves or `opts.duration` has passed.
pub async fn run_vehicles(
    opts: VehicleOptions,
    shutdown: impl Future<Output = ()>,
) -> anyhow::Result<Vec<VehicleReport>> {
    let FleetHandle { stop, joins, .. } = spawn_vehicles(opts).await?;
    let mut all = std::pin::pin!(join_all(joins));
    tokio::select! {
        r = &mut all => r,
        () = shutdown => {
            let _ = stop.send(true);
            all.await
        }
    }
}

/// The SIM_STATE frames of a truth datagram (what another site's front end may use).
fn sim_state_only(bytes: &[u8]) -> Vec<u8> {
    use uavbeam_station::link::codec::{scan, Scanned};
    scan(bytes)
        .filter_map(|i| match i {
            Scanned::Frame(f) if f.msg_id == crate::vehicle::MSG_SIM_STATE => Some(f.bytes.to_vec()),
            _ => None,
        })
        .flatten()
        .collect()
}

struct VehicleTask {
    v: SimVehicle,
    gcs_sock: UdpSocket,
    gcs: SocketAddr,
    truth: Option<(UdpSocket, SocketAddr)>,
    truth_also: Vec<SocketAddr>,
    info: VehicleInfo,
    start: Instant,
    end: Option<Duration>,
    live: Arc<Mutex<Vec<VehicleReport>>>,
    idx: usize,
    send_errors: u64,
    recv_errors: u64,
}

impl VehicleTask {
    async fn send(&mut self, out: Vec<Outgoing>) {
        for o in out {
            let r = match (o.dest, &self.truth) {
                (Dest::Gcs, _) => self.gcs_sock.send_to(&o.bytes, self.gcs).await,
                (Dest::Truth, Some((s, addr))) => {
                    if !self.truth_also.is_empty() {
                        let state = sim_state_only(&o.bytes);
                        for a in &self.truth_also {
                            if s.send_to(&state, a).await.is_err() {
                                self.send_errors += 1;
                            }
                        }
                    }
                    s.send_to(&o.bytes, addr).await
                }
                (Dest::Truth, None) => continue,
            };
            if let Err(e) = r {
                if self.send_errors == 0 {
                    tracing::warn!(sysid = self.info.sysid, error = %e, dest = ?o.dest, "send failed (further failures counted silently)");
                }
                self.send_errors += 1;
            }
        }
    }

    fn report(&self) -> VehicleReport {
        VehicleReport {
            info: self.info,
            stats: *self.v.stats(),
            send_errors: self.send_errors,
            recv_errors: self.recv_errors,
            elapsed_s: self.start.elapsed().as_secs_f64(),
        }
    }

    fn publish(&self) {
        let r = self.report();
        let mut g = match self.live.lock() {
            Ok(g) => g,
            Err(p) => p.into_inner(),
        };
        if let Some(slot) = g.get_mut(self.idx) {
            *slot = r;
        }
    }

    async fn run(mut self, mut stop: watch::Receiver<bool>) -> anyhow::Result<VehicleReport> {
        let mut buf = vec![0u8; 65_536];
        let mut last_publish = Duration::ZERO;
        loop {
            let now = self.start.elapsed();
            let now = self.end.map_or(now, |e| now.min(e));
            let out = self.v.poll(now);
            self.send(out).await;
            if self.end.is_some_and(|e| now >= e) || *stop.borrow() {
                break;
            }
            if now.saturating_sub(last_publish) >= Duration::from_millis(100) {
                self.publish();
                last_publish = now;
            }
            let mut wake = self.v.next_deadline();
            if let Some(e) = self.end {
                wake = wake.min(e);
            }
            let wake_at = self
                .start
                .checked_add(wake)
                .unwrap_or_else(|| Instant::now() + Duration::from_secs(3600));
            tokio::select! {
                r = stop.changed() => {
                    if r.is_err() || *stop.borrow() {
                        break;
                    }
                }
                r = self.gcs_sock.recv_from(&mut buf) => match r {
                    Ok((n, _src)) => {
                        let now = self.start.elapsed();
                        let mut out = self.v.poll(now);
                        out.extend(self.v.on_datagram(now, &buf[..n]));
                        self.send(out).await;
                    }
                    Err(e) => {
                        self.recv_errors += 1;
                        tracing::debug!(sysid = self.info.sysid, error = %e, "recv failed");
                        tokio::time::sleep(Duration::from_millis(1)).await;
                    }
                },
                () = tokio::time::sleep_until(wake_at) => {}
            }
        }
        self.publish();
        let r = self.report();
        tracing::info!(sysid = r.info.sysid, stats = %r.stats, send_errors = r.send_errors, "vehicle stopped");
        Ok(r)
    }
}
