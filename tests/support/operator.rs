//! A ground station on its own thread and a `uavbeam-sim` vehicle for the operator-tool tests (monitor, live-run replay), on ephemeral loopback ports.
//!
//! The GS runs in process (`service::run`, sim front end); the vehicle is
//! the simulator's own (telemetry to the GS, SIM_STATE to the front end's
//! truth port), driven from blocking test code.
use super::station::hp;
use uavbeam_sim::VehicleOptions;
use uavbeam_station::config::Site;
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use uavbeam_core::geodesy::Geodetic;
use uavbeam_station::service::{self, FrontEndSpec, ServiceOptions, Sockets, Summary};

/// Service options for tests: default config, sim front end, given publish targets.
pub fn gs_options(publish: Vec<SocketAddr>, tlog: Option<PathBuf>, seed: u64) -> ServiceOptions {
    let cfg = uavbeam_station::config::Config::from_sources(None).expect("default config");
    let mut o = ServiceOptions::from_config(&cfg).expect("options");
    o.frontend = FrontEndSpec::sim(10.0, seed);
    o.publish_targets = publish;
    o.tlog = tlog;
    o.workers = 1;
    o
}

/// A GS running on its own tokio runtime thread.
pub struct Gs {
    pub mavlink: SocketAddr,
    pub truth: SocketAddr,
    pub site: Geodetic,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    join: Option<std::thread::JoinHandle<anyhow::Result<Summary>>>,
}

impl Gs {
    pub fn start(opts: ServiceOptions) -> Gs {
        let site = opts.site;
        let (addr_tx, addr_rx) = std::sync::mpsc::channel();
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let join = std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
            rt.block_on(async move {
                let mavlink = tokio::net::UdpSocket::bind("127.0.0.1:0").await?;
                let truth = tokio::net::UdpSocket::bind("127.0.0.1:0").await?;
                addr_tx.send((mavlink.local_addr()?, truth.local_addr()?)).ok();
                service::run(opts, Sockets { mavlink, truth: Some(truth), metrics: None }, async {
                    let _ = stop_rx.await;
                })
                .await
            })
        });
        let (mavlink, truth) = addr_rx.recv_timeout(Duration::from_secs(10)).expect("GS sockets");
        Gs { mavlink, truth, site, stop: Some(stop_tx), join: Some(join) }
    }

    pub fn stop(mut self) -> Summary {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        self.join.take().expect("join").join().expect("GS thread").expect("GS ran")
    }
}

/// A `uavbeam-sim` vehicle flying (SPEC §3 motion) on its own runtime
/// thread until landed. Its GPS and velocity are exact (σ = 0), so a
/// recording of its telemetry is also a faithful record of its truth.
pub struct Vehicle {
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    join: Option<std::thread::JoinHandle<u64>>,
}

impl Vehicle {
    pub fn fly(sysid: u8, site: Geodetic, gcs: SocketAddr, truth: SocketAddr, seed: u64) -> Vehicle {
        let mut o = VehicleOptions::new(hp(gcs), Site { lat_deg: site.lat_deg, lon_deg: site.lon_deg, alt_m: site.alt_m });
        o.truth = Some(hp(truth));
        o.sysid = sysid;
        o.seed = seed;
        o.bind_ip = Some("127.0.0.1".parse().expect("ip"));
        // The paper's free flight near the site, which these tests (and the
        // replay of their recordings) are written for.
        o.params.mission.pattern = uavbeam_core::mission::PatternKind::Free;
        o.params.gps.sigma_h_m = 0.0;
        o.params.gps.vel_sigma_h_mps = 0.0;
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let join = std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().expect("vehicle runtime");
            rt.block_on(async move {
                let fleet = uavbeam_sim::spawn_vehicles(o).await.expect("vehicle");
                let _ = stopped.await;
                let reports = fleet.stop().await.expect("vehicle reports");
                reports.iter().map(|r| r.stats.positions + r.stats.attitudes + r.stats.heartbeats + r.stats.truth).sum()
            })
        });
        Vehicle { stop: Some(stop), join: Some(join) }
    }

    /// Stop flying; the number of messages the vehicle sent.
    pub fn land(mut self) -> u64 {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        self.join.take().map(|j| j.join().expect("vehicle thread")).unwrap_or(0)
    }
}

impl Drop for Vehicle {
    fn drop(&mut self) {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
    }
}

/// Collect every published line on a socket until `stop`.
pub fn collect_lines(sock: UdpSocket, stop: Arc<AtomicBool>) -> std::thread::JoinHandle<Vec<(Instant, String)>> {
    std::thread::spawn(move || {
        sock.set_read_timeout(Some(Duration::from_millis(100))).expect("timeout");
        let mut buf = vec![0u8; 65_536];
        let mut out = Vec::new();
        while !stop.load(Ordering::Relaxed) {
            if let Ok((n, _)) = sock.recv_from(&mut buf) {
                for l in String::from_utf8_lossy(&buf[..n]).lines() {
                    out.push((Instant::now(), l.to_string()));
                }
            }
        }
        out
    })
}
