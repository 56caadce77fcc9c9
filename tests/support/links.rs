//! The ground station in process on several MAVLink links (the first a loopback UDP socket, the others opened by the service), pymavlink vehicles and GCSs on any connection string (tests/python/link_vehicle.py, link_gcs.py), and the published lines they produce (tests/link_*.rs).
#![allow(dead_code)]

use std::net::SocketAddr;
use std::path::Path;
use std::process::{Command, Output};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::net::UdpSocket;
use uavbeam_station::config::HostPort;
use uavbeam_station::link::Endpoint;
use uavbeam_station::publish::{BeamCommand, Line, StatusLine};
use uavbeam_station::service::{self, ServiceOptions, Sockets, Summary};

/// A free loopback port (bound, read, released: another process may race
/// for it, which no other test here does).
pub fn free_tcp_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

pub fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

pub fn lo(port: u16) -> HostPort {
    HostPort { host: "127.0.0.1".into(), port }
}

pub struct LinkGs {
    /// The first (UDP) link's address.
    pub udp: SocketAddr,
    pub truth: SocketAddr,
    pub site: String,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    join: tokio::task::JoinHandle<anyhow::Result<Summary>>,
    pub beams: Arc<Mutex<Vec<BeamCommand>>>,
    pub status: Arc<Mutex<Vec<StatusLine>>>,
}

/// Start the GS: a UDP link on loopback first, then `more` vehicle links,
/// and `forward` GCS links; status lines every 500 ms.
pub async fn start(more: Vec<Endpoint>, forward: Vec<Endpoint>) -> LinkGs {
    let mut opts: ServiceOptions = super::station::options();
    let mavlink = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let truth = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let sub = UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let (udp, truth_addr) = (mavlink.local_addr().unwrap(), truth.local_addr().unwrap());
    opts.links = std::iter::once(Endpoint::UdpIn(lo(0))).chain(more).collect();
    opts.forward = forward;
    opts.publish_targets = vec![sub.local_addr().unwrap()];
    opts.status_period = Duration::from_millis(500);
    let site = format!("{},{},{}", opts.site.lat_deg, opts.site.lon_deg, opts.site.alt_m);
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
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let join = tokio::spawn(service::run(opts, Sockets { mavlink, truth: Some(truth), metrics: None }, async {
        let _ = stop_rx.await;
    }));
    LinkGs { udp, truth: truth_addr, site, stop: Some(stop_tx), join, beams, status }
}

impl LinkGs {
    /// Run tests/python/link_vehicle.py as `sysid` on `connect` for `secs`.
    pub fn vehicle(&self, py: &Path, sysid: u8, connect: &str, secs: f64, seed: u64) -> tokio::task::JoinHandle<Output> {
        let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/python/link_vehicle.py");
        let args: Vec<String> = vec![
            script.into(),
            "--connect".into(),
            connect.into(),
            "--truth".into(),
            self.truth.to_string(),
            format!("--site={}", self.site),
            "--sysid".into(),
            sysid.to_string(),
            "--duration".into(),
            secs.to_string(),
            "--seed".into(),
            seed.to_string(),
        ];
        let py = py.to_path_buf();
        tokio::task::spawn_blocking(move || Command::new(py).args(&args).output().expect("run the pymavlink vehicle"))
    }

    pub async fn stop(mut self) -> Summary {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        self.join.await.expect("service task").expect("service ran")
    }

    /// Achieved gains of `sysid`'s beams.
    pub fn gains(&self, sysid: u8) -> Vec<f64> {
        self.beams.lock().unwrap().iter().filter(|b| b.sysid == sysid).filter_map(|b| b.gain_achieved).collect()
    }

    pub fn last_status(&self) -> StatusLine {
        self.status.lock().unwrap().last().cloned().expect("a status line")
    }

    /// The last status line that lists vehicle `sysid`.
    pub fn last_with(&self, sysid: u8) -> Option<StatusLine> {
        self.status.lock().unwrap().iter().rev().find(|s| s.vehicles.iter().any(|v| v.sysid == sysid)).cloned()
    }
}

pub fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

/// A script's JSON report (its last stdout line), its stderr shown on failure.
pub fn report(out: &Output, what: &str) -> serde_json::Value {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{what} failed: {stderr}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let last = stdout.lines().last().unwrap_or_default();
    serde_json::from_str(last).unwrap_or_else(|e| panic!("{what} report {last:?}: {e}; stderr {stderr}"))
}
