//! A small in-test vehicle and ground station for the operator-tool tests:
//! the GS runs in process (`service::run`, sim front end) on ephemeral
//! loopback ports; the vehicle flies a circle, sending GLOBAL_POSITION_INT
//! (20 Hz) + ATTITUDE (50 Hz) + HEARTBEAT to the GS and SIM_STATE (100 Hz,
//! degE7 lat_int/lon_int) to the front end's truth port.
#![allow(dead_code)]
use mavlink::dialects::common::*;
use mavlink::{MavHeader, MavlinkVersion};
use nalgebra::Vector3;
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use uavbeam_core::geodesy::{Geodetic, LocalFrame};
use uavbeam_station::service::{self, FrontEndSpec, ServiceOptions, Sockets, Summary};

/// Service options for tests: default config, sim front end, given publish targets.
pub fn gs_options(publish: Vec<SocketAddr>, tlog: Option<PathBuf>, seed: u64) -> ServiceOptions {
    let cfg = uavbeam_station::config::Config::from_sources(None).expect("default config");
    let mut o = ServiceOptions::from_config(&cfg).expect("options");
    o.frontend = FrontEndSpec::Sim { snr_db: 10.0, seed };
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
                service::run(opts, Sockets { mavlink, truth: Some(truth) }, async {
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

/// The vehicle's flight: a circle around (cx, cy) at `height` above the site.
#[derive(Debug, Clone, Copy)]
pub struct Circle {
    pub centre: [f64; 2],
    pub radius: f64,
    pub height: f64,
    pub speed: f64,
}

impl Default for Circle {
    fn default() -> Self {
        Circle { centre: [30.0, 40.0], radius: 25.0, height: 60.0, speed: 10.0 }
    }
}

impl Circle {
    /// Position, velocity (ENU) and attitude (roll, pitch, yaw) at t.
    pub fn state(&self, t: f64) -> (Vector3<f64>, Vector3<f64>, [f64; 3]) {
        let w = self.speed / self.radius;
        let a = w * t;
        let pos = Vector3::new(self.centre[0] + self.radius * a.cos(), self.centre[1] + self.radius * a.sin(), self.height);
        let vel = Vector3::new(-self.speed * a.sin(), self.speed * a.cos(), 0.0);
        let yaw = vel.x.atan2(vel.y);
        // Left (CCW) turn: left wing down = negative roll.
        let roll = -(self.speed * w / 9.81).atan();
        (pos, vel, [roll, 0.0, yaw])
    }
}

fn frame(sysid: u8, seq: u8, msg: &MavMessage) -> Vec<u8> {
    let h = MavHeader { system_id: u32::from(sysid), component_id: 1, sequence: seq };
    let mut out = Vec::new();
    mavlink::write_versioned_msg(&mut out, MavlinkVersion::V2, h, msg).expect("encode");
    out
}

/// Fly until stopped, in a thread.
pub struct Vehicle {
    stop: Arc<AtomicBool>,
    join: Option<std::thread::JoinHandle<u64>>,
}

impl Vehicle {
    pub fn fly(sysid: u8, site: Geodetic, gcs: SocketAddr, truth: SocketAddr, path: Circle) -> Vehicle {
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let join = std::thread::spawn(move || {
            let sock = UdpSocket::bind("127.0.0.1:0").expect("vehicle socket");
            let lf = LocalFrame::new(site).expect("site");
            let start = Instant::now();
            let mut seq = 0u8;
            let mut sent = 0u64;
            let mut tick = 0u64;
            while !s.load(Ordering::Relaxed) {
                let t = tick as f64 * 0.01;
                let due = start + Duration::from_secs_f64(t);
                if let Some(d) = due.checked_duration_since(Instant::now()) {
                    std::thread::sleep(d);
                }
                let (pos, vel, [roll, pitch, yaw]) = path.state(t);
                let g = lf.to_geodetic(&pos);
                let ms = (t * 1000.0).round() as u32 + 1000;
                let mut send = |to: SocketAddr, msg: MavMessage| {
                    seq = seq.wrapping_add(1);
                    let _ = sock.send_to(&frame(sysid, seq, &msg), to);
                    sent += 1;
                };
                let sim = SIM_STATE_DATA {
                    roll: roll as f32,
                    pitch: pitch as f32,
                    yaw: yaw as f32,
                    lat: g.lat_deg as f32,
                    lon: g.lon_deg as f32,
                    alt: g.alt_m as f32,
                    vn: vel.y as f32,
                    ve: vel.x as f32,
                    vd: -vel.z as f32,
                    lat_int: (g.lat_deg * 1e7).round() as i32,
                    lon_int: (g.lon_deg * 1e7).round() as i32,
                    ..Default::default()
                };
                send(truth, MavMessage::SIM_STATE(sim));
                if tick.is_multiple_of(100) {
                    send(
                        gcs,
                        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                            custom_mode: 0,
                            mavtype: MavType::MAV_TYPE_QUADROTOR,
                            autopilot: MavAutopilot::MAV_AUTOPILOT_GENERIC,
                            base_mode: MavModeFlag::empty(),
                            system_status: MavState::MAV_STATE_ACTIVE,
                            mavlink_version: 3,
                        }),
                    );
                }
                if tick.is_multiple_of(5) {
                    send(
                        gcs,
                        MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
                            time_boot_ms: ms,
                            lat: (g.lat_deg * 1e7).round() as i32,
                            lon: (g.lon_deg * 1e7).round() as i32,
                            alt: (g.alt_m * 1e3).round() as i32,
                            relative_alt: (pos.z * 1e3).round() as i32,
                            vx: (vel.y * 100.0).round() as i16,
                            vy: (vel.x * 100.0).round() as i16,
                            vz: (-vel.z * 100.0).round() as i16,
                            hdg: ((yaw.to_degrees().rem_euclid(360.0)) * 100.0).round() as u16 % 36_000,
                        }),
                    );
                }
                if tick.is_multiple_of(2) {
                    send(gcs, MavMessage::ATTITUDE(ATTITUDE_DATA { time_boot_ms: ms, roll: roll as f32, pitch: pitch as f32, yaw: yaw as f32, ..Default::default() }));
                }
                tick += 1;
            }
            sent
        });
        Vehicle { stop, join: Some(join) }
    }

    pub fn land(mut self) -> u64 {
        self.stop.store(true, Ordering::Relaxed);
        self.join.take().map(|j| j.join().expect("vehicle thread")).unwrap_or(0)
    }
}

impl Drop for Vehicle {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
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
