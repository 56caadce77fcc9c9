//! Test harness: the ground station in process on ephemeral loopback ports, simulated vehicles from `uavbeam-sim`, a truth relay that records every SIM_STATE before forwarding it to the GS's front-end emulator (so tests can compare published beams with the truth), and a collector of the published JSON lines.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::net::UdpSocket;
use uavbeam_station::config::{Config, HostPort, Site};
use uavbeam_core::frames::ArrayFrame;
use uavbeam_core::geodesy::{Geodetic, LocalFrame};
use uavbeam_station::link::codec::{scan, Scanned};
use uavbeam_station::publish::{BeamCommand, Line, StatusLine};
use uavbeam_station::service::{self, FrontEndSpec, ServiceOptions, Sockets, Summary};
use uavbeam_station::clock::unix_time_us;
use uavbeam_sim::{FleetHandle, VehicleOptions};

/// A true direction sample: unix µs, (u, v).
pub type TruthUv = (u64, [f64; 2]);

pub struct Gs {
    pub mavlink: SocketAddr,
    pub truth_relay: SocketAddr,
    pub opts: ServiceOptions,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    join: tokio::task::JoinHandle<anyhow::Result<Summary>>,
    pub beams: Arc<Mutex<Vec<BeamCommand>>>,
    pub status: Arc<Mutex<Vec<StatusLine>>>,
    /// Truth (u, v) per sysid as the relay saw it.
    pub truth: Arc<Mutex<BTreeMap<u8, Vec<TruthUv>>>>,
}

/// Default options: the paper's settings, sim front end at 10 dB.
pub fn options() -> ServiceOptions {
    let cfg = Config::from_sources(None).expect("default config");
    let mut o = ServiceOptions::from_config(&cfg).expect("options");
    o.frontend = FrontEndSpec::sim(10.0, 11);
    o.publish_targets.clear();
    o.stdout = false;
    o
}

pub fn site(o: &ServiceOptions) -> Site {
    Site { lat_deg: o.site.lat_deg, lon_deg: o.site.lon_deg, alt_m: o.site.alt_m }
}

pub fn hp(a: SocketAddr) -> HostPort {
    HostPort::parse(&a.to_string()).expect("host:port")
}

/// Start the GS with `opts` (its publish target is added here).
pub async fn start(opts: ServiceOptions) -> Gs {
    start_with(opts, None).await
}

/// As [`start`]; with `external_truth`, the truth relay forwards to that
/// address (a separate front-end emulator) instead of the GS's in-process one.
pub async fn start_with(opts: ServiceOptions, external_truth: Option<SocketAddr>) -> Gs {
    launch(opts, external_truth, None).await
}

/// As [`start_with`], serving `/metrics` and `/healthz` on an ephemeral
/// loopback port (its address returned).
pub async fn start_serving_metrics(opts: ServiceOptions, external_truth: Option<SocketAddr>) -> (Gs, SocketAddr) {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    (launch(opts, external_truth, Some(listener)).await, addr)
}

async fn launch(mut opts: ServiceOptions, external_truth: Option<SocketAddr>, metrics: Option<tokio::net::TcpListener>) -> Gs {
    let mavlink = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let truth = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let sub = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let relay = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let (mav_addr, relay_addr) = (mavlink.local_addr().unwrap(), relay.local_addr().unwrap());
    let truth_addr = external_truth.unwrap_or_else(|| truth.local_addr().unwrap());
    let gs_truth = if external_truth.is_some() { None } else { Some(truth) };
    opts.publish_targets.push(sub.local_addr().unwrap());

    let beams = Arc::new(Mutex::new(Vec::new()));
    let status = Arc::new(Mutex::new(Vec::new()));
    let (b2, s2) = (beams.clone(), status.clone());
    tokio::spawn(async move {
        let mut buf = vec![0u8; 65536];
        while let Ok(n) = sub.recv(&mut buf).await {
            for line in String::from_utf8_lossy(&buf[..n]).lines() {
                match Line::parse(line) {
                    Ok(Line::Beam(b)) => b2.lock().unwrap().push(b),
                    Ok(Line::Status(s)) => s2.lock().unwrap().push(s),
                    Ok(Line::Block(_)) | Err(_) => {}
                }
            }
        }
    });

    let truth_log: Arc<Mutex<BTreeMap<u8, Vec<TruthUv>>>> = Arc::default();
    let t2 = truth_log.clone();
    let frame = LocalFrame::new(Geodetic::new(opts.site.lat_deg, opts.site.lon_deg, opts.site.alt_m).unwrap()).unwrap();
    let array: ArrayFrame = opts.tracker.mount.frame();
    tokio::spawn(async move {
        let mut buf = vec![0u8; 65536];
        while let Ok(n) = relay.recv(&mut buf).await {
            let now = unix_time_us();
            for item in scan(&buf[..n]) {
                if let Scanned::Frame(f) = item {
                    if let Ok(mavlink::dialects::common::MavMessage::SIM_STATE(s)) = f.parse() {
                        let g = Geodetic::new(s.lat_int as f64 * 1e-7, s.lon_int as f64 * 1e-7, s.alt as f64).unwrap();
                        if let Some((u, v)) = array.uv(&frame.to_enu(&g)) {
                            t2.lock().unwrap().entry(f.sysid).or_default().push((now, [u, v]));
                        }
                    }
                }
            }
            let _ = relay.send_to(&buf[..n], truth_addr).await;
        }
    });

    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let o2 = opts.clone();
    let join = tokio::spawn(service::run(o2, Sockets { mavlink, truth: gs_truth, metrics }, async {
        let _ = stop_rx.await;
    }));
    Gs { mavlink: mav_addr, truth_relay: relay_addr, opts, stop: Some(stop_tx), join, beams, status, truth: truth_log }
}

impl Gs {
    /// Vehicle options pointed at this GS (telemetry) and its truth relay.
    pub fn vehicle_options(&self, sysid: u8, n: u8, seed: u64) -> VehicleOptions {
        let mut v = VehicleOptions::new(hp(self.mavlink), site(&self.opts));
        v.truth = Some(hp(self.truth_relay));
        v.sysid = sysid;
        v.vehicles = n;
        v.seed = seed;
        v.bind_ip = Some("127.0.0.1".parse().unwrap());
        // These tests' geometry (a start 10–100 m from the site, motion
        // parameters such as a UAV below the array) is the paper's free
        // flight's, not the default mission's.
        v.params.mission.pattern = uavbeam_core::mission::PatternKind::Free;
        v
    }

    pub async fn stop(mut self) -> Summary {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        self.join.await.expect("service task").expect("service ran")
    }

    pub fn beams_of(&self, sysid: u8) -> Vec<BeamCommand> {
        self.beams.lock().unwrap().iter().filter(|b| b.sysid == sysid).cloned().collect()
    }

    /// The truth (u, v) of `sysid` at unix time `t_us` (linear interpolation).
    pub fn truth_at(&self, sysid: u8, t_us: u64) -> Option<[f64; 2]> {
        let log = self.truth.lock().unwrap();
        let s = log.get(&sysid)?;
        let i = s.iter().position(|(t, _)| *t >= t_us)?;
        if i == 0 {
            return None;
        }
        let ((ta, a), (tb, b)) = (s[i - 1], s[i]);
        let w = if tb > ta { (t_us - ta) as f64 / (tb - ta) as f64 } else { 0.0 };
        Some([a[0] + (b[0] - a[0]) * w, a[1] + (b[1] - a[1]) * w])
    }

    /// Achieved gains of `sysid`'s beams in [from, to] µs.
    pub fn gains(&self, sysid: u8, from_us: u64, to_us: u64) -> Vec<f64> {
        self.beams_of(sysid).iter().filter(|b| b.t_us >= from_us && b.t_us <= to_us).filter_map(|b| b.gain_achieved).collect()
    }

    /// Largest |(û, v̂) − (u, v)| over the beams of `sysid` in [from, to] µs.
    pub fn max_error(&self, sysid: u8, from_us: u64, to_us: u64) -> (f64, usize) {
        let mut worst: f64 = 0.0;
        let mut n = 0;
        for b in self.beams_of(sysid).iter().filter(|b| b.t_us >= from_us && b.t_us <= to_us) {
            if let Some(t) = self.truth_at(sysid, b.t_us) {
                worst = worst.max((b.u - t[0]).abs().max((b.v - t[1]).abs()));
                n += 1;
            }
        }
        (worst, n)
    }
}

pub async fn spawn(v: VehicleOptions) -> FleetHandle {
    uavbeam_sim::spawn_vehicles(v).await.expect("vehicles")
}

pub async fn sleep_s(s: f64) {
    tokio::time::sleep(Duration::from_secs_f64(s)).await;
}
