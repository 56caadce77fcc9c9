//! Several ground-station sites on one machine: a real `nats-server -js` on a free loopback port, `uavbeam gs` processes with `--bus`, a cuttable TCP proxy to the bus, a UDP tee (one vehicle heard by several sites' radios), a simulated vehicle flying east along the sites, and the beam lines every site publishes.
use super::prerequisites::missing;
use super::station::hp;
use serde_json::Value;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use uavbeam_core::geodesy::{Geodetic, LocalFrame};
use uavbeam_station::config::Site;

/// The default site (config/default.toml): the first site of a corridor.
pub const SITE0: (f64, f64, f64) = (-35.363261, 149.165230, 609.0);

/// The pilot period (µs) the sites run at.
pub const TP_US: u64 = 10_000;

/// A free loopback port (bound and released).
pub fn free_port() -> u16 {
    let s = std::net::TcpListener::bind("127.0.0.1:0").expect("port");
    s.local_addr().expect("addr").port()
}

pub fn free_udp_port() -> u16 {
    UdpSocket::bind("127.0.0.1:0").expect("port").local_addr().expect("addr").port()
}

/// The path of `nats-server`, or `None` after [`missing`].
pub fn nats_server_bin() -> Option<PathBuf> {
    for dir in std::env::var("PATH").unwrap_or_default().split(':').chain(["/usr/sbin", "/usr/bin"]) {
        let p = Path::new(dir).join("nats-server");
        if p.is_file() {
            return Some(p);
        }
    }
    missing("nats-server not found (Debian: apt-get install nats-server; .ci/run installs it)")
}

/// A `nats-server -js` with its store in a temporary directory.
pub struct Nats {
    bin: PathBuf,
    pub port: u16,
    store: PathBuf,
    child: Option<Child>,
}

impl Nats {
    pub fn start(tag: &str) -> Option<Nats> {
        let bin = nats_server_bin()?;
        let store = std::env::temp_dir().join(format!("uavbeam-nats-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&store);
        let mut n = Nats { bin, port: free_port(), store, child: None };
        n.spawn();
        Some(n)
    }

    fn spawn(&mut self) {
        let child = Command::new(&self.bin)
            .args(["-js", "-a", "127.0.0.1", "-p", &self.port.to_string(), "-sd"])
            .arg(&self.store)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("start nats-server");
        self.child = Some(child);
        let t0 = Instant::now();
        while TcpStream::connect(("127.0.0.1", self.port)).is_err() {
            assert!(t0.elapsed() < Duration::from_secs(10), "nats-server did not listen on {}", self.port);
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    pub fn url(&self) -> String {
        format!("nats://127.0.0.1:{}", self.port)
    }

    /// Stop the server (SIGKILL) and start it again on the same port and store after `down`.
    pub fn restart(&mut self, down: Duration) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
        std::thread::sleep(down);
        self.spawn();
    }
}

impl Drop for Nats {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
        let _ = std::fs::remove_dir_all(&self.store);
    }
}

/// A TCP proxy in front of the bus that can cut every connection and
/// refuse new ones (a site cut off from the bus), and restore them.
pub struct Proxy {
    pub port: u16,
    cut: Arc<AtomicBool>,
    conns: Arc<Mutex<Vec<TcpStream>>>,
    stop: Arc<AtomicBool>,
}

impl Proxy {
    pub fn start(target: u16) -> Proxy {
        let l = TcpListener::bind("127.0.0.1:0").expect("proxy bind");
        let port = l.local_addr().expect("addr").port();
        l.set_nonblocking(true).expect("nonblocking");
        let cut = Arc::new(AtomicBool::new(false));
        let stop = Arc::new(AtomicBool::new(false));
        let conns: Arc<Mutex<Vec<TcpStream>>> = Arc::default();
        let (c2, s2, k2) = (cut.clone(), stop.clone(), conns.clone());
        std::thread::spawn(move || {
            while !s2.load(Ordering::Relaxed) {
                match l.accept() {
                    Ok((client, _)) => {
                        if c2.load(Ordering::Relaxed) {
                            drop(client);
                            continue;
                        }
                        let _ = client.set_nonblocking(false);
                        let Ok(server) = TcpStream::connect(("127.0.0.1", target)) else { continue };
                        for (mut a, mut b) in [(client.try_clone().expect("clone"), server.try_clone().expect("clone")), (server.try_clone().expect("clone"), client.try_clone().expect("clone"))] {
                            std::thread::spawn(move || {
                                let mut buf = [0u8; 16384];
                                while let Ok(n) = a.read(&mut buf) {
                                    if n == 0 || b.write_all(&buf[..n]).is_err() {
                                        break;
                                    }
                                }
                                let _ = b.shutdown(std::net::Shutdown::Both);
                            });
                        }
                        if let Ok(mut v) = k2.lock() {
                            v.push(client);
                            v.push(server);
                        }
                    }
                    Err(_) => std::thread::sleep(Duration::from_millis(5)),
                }
            }
        });
        Proxy { port, cut, conns, stop }
    }

    pub fn url(&self) -> String {
        format!("nats://127.0.0.1:{}", self.port)
    }

    /// Close every connection and refuse new ones.
    pub fn cut(&self) {
        self.cut.store(true, Ordering::Relaxed);
        if let Ok(mut v) = self.conns.lock() {
            for c in v.drain(..) {
                let _ = c.shutdown(std::net::Shutdown::Both);
            }
        }
    }

    pub fn restore(&self) {
        self.cut.store(false, Ordering::Relaxed);
    }
}

impl Drop for Proxy {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        self.cut();
    }
}

/// The geodetic position of a site `east_m` east of [`SITE0`] (same height).
pub fn site_east(east_m: f64) -> Geodetic {
    let o = Geodetic::new(SITE0.0, SITE0.1, SITE0.2).expect("site");
    LocalFrame::new(o).expect("frame").to_geodetic(&nalgebra::Vector3::new(east_m, 0.0, 0.0))
}

/// One `uavbeam gs` process on the bus.
pub struct SiteGs {
    pub id: String,
    pub mavlink: u16,
    pub truth: u16,
    pub log: PathBuf,
    child: Option<Child>,
}

impl SiteGs {
    /// Start site `id` at `at`, publishing to `publish`, on `bus`; returns
    /// once it has opened the track bucket.
    pub fn start(id: &str, at: Geodetic, publish: SocketAddr, bus: &str, tag: &str) -> SiteGs {
        let (mavlink, truth) = (free_udp_port(), free_udp_port());
        let log = std::env::temp_dir().join(format!("uavbeam-site-{tag}-{id}-{}.log", std::process::id()));
        let err = std::fs::File::create(&log).expect("log file");
        let child = Command::new(env!("CARGO_BIN_EXE_uavbeam"))
            .args(["gs", "--site", &format!("{:.9},{:.9},{:.3}", at.lat_deg, at.lon_deg, at.alt_m)])
            .args(["--mavlink", &format!("udpin:127.0.0.1:{mavlink}"), "--truth", &format!("udpin:127.0.0.1:{truth}")])
            .args(["--publish", &format!("udpout:{publish}"), "--bus", bus, "--site-id", id])
            .env("RUST_LOG", "info")
            .env("NO_COLOR", "1")
            .env_remove("UAVBEAM_CONFIG")
            .stdout(Stdio::null())
            .stderr(err)
            .spawn()
            .expect("start uavbeam gs");
        let gs = SiteGs { id: id.to_string(), mavlink, truth, log, child: Some(child) };
        gs.wait_log("track bucket open", Duration::from_secs(20));
        gs
    }

    pub fn log_text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    pub fn wait_log(&self, what: &str, within: Duration) {
        let t0 = Instant::now();
        while !self.log_text().contains(what) {
            assert!(t0.elapsed() < within, "site {} never logged {what:?}:\n{}", self.id, self.log_text());
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// SIGKILL: no goodbye to the bus.
    pub fn kill(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Drop for SiteGs {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            // SIGTERM: an orderly stop.
            unsafe { libc::kill(c.id() as i32, libc::SIGTERM) };
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_secs(5) {
                if let Ok(Some(_)) = c.try_wait() {
                    break;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
        let _ = std::fs::remove_file(&self.log);
    }
}

/// A UDP tee: what the vehicle sends reaches every site (several radios
/// hear it); what any site sends reaches the vehicle.
pub struct Tee {
    pub port: u16,
    stop: Arc<AtomicBool>,
}

impl Tee {
    pub fn start(sites: Vec<SocketAddr>) -> Tee {
        let sock = UdpSocket::bind("127.0.0.1:0").expect("tee bind");
        let port = sock.local_addr().expect("addr").port();
        sock.set_read_timeout(Some(Duration::from_millis(50))).expect("timeout");
        let stop = Arc::new(AtomicBool::new(false));
        let s2 = stop.clone();
        std::thread::spawn(move || {
            let mut vehicle: Option<SocketAddr> = None;
            let mut buf = [0u8; 65536];
            while !s2.load(Ordering::Relaxed) {
                let Ok((n, from)) = sock.recv_from(&mut buf) else { continue };
                if sites.contains(&from) {
                    if let Some(v) = vehicle {
                        let _ = sock.send_to(&buf[..n], v);
                    }
                } else {
                    vehicle = Some(from);
                    for s in &sites {
                        let _ = sock.send_to(&buf[..n], s);
                    }
                }
            }
        });
        Tee { port, stop }
    }
}

impl Drop for Tee {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// A simulated vehicle (its own runtime thread) flying the corridor mission
/// east from near [`SITE0`] at `speed_kmh`, 200 m up: telemetry to `gcs`, truth to every
/// site's front end (`truth[0]` gets UA_HAT too).
pub struct Flight {
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    join: Option<std::thread::JoinHandle<()>>,
}

impl Flight {
    pub fn east(gcs: u16, truth: &[u16], speed_kmh: f64, seed: u64) -> Flight {
        let a = |p: u16| -> SocketAddr { SocketAddr::from(([127, 0, 0, 1], p)) };
        let mut o = uavbeam_sim::VehicleOptions::new(hp(a(gcs)), Site { lat_deg: SITE0.0, lon_deg: SITE0.1, alt_m: SITE0.2 });
        o.truth = Some(hp(a(truth[0])));
        o.truth_also = truth[1..].iter().map(|&p| hp(a(p))).collect();
        o.seed = seed;
        o.bind_ip = Some("127.0.0.1".parse().expect("ip"));
        // The corridor mission (the sim's, as `demo --sites` flies it), at
        // `speed_kmh` from the start.
        o.params.fly_corridor(5_000.0, speed_kmh);
        let m = &mut o.params.motion;
        m.initial_speed_kmh = Some(speed_kmh);
        m.mean_speed_kmh = speed_kmh;
        m.min_speed_kmh = speed_kmh - 5.0;
        m.max_speed_kmh = speed_kmh + 5.0;
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let join = std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_current_thread().enable_all().build().expect("vehicle runtime");
            rt.block_on(async move {
                let fleet = uavbeam_sim::spawn_vehicles(o).await.expect("vehicle");
                let _ = stopped.await;
                let _ = fleet.stop().await;
            })
        });
        Flight { stop: Some(stop), join: Some(join) }
    }

    pub fn land(mut self) {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        if let Some(j) = self.join.take() {
            let _ = j.join();
        }
    }
}

impl Drop for Flight {
    fn drop(&mut self) {
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
    }
}

/// A served block as a site published it.
#[derive(Debug, Clone)]
pub struct Served {
    pub t_us: u64,
    pub site: String,
    pub gain: Option<f64>,
    /// Receive time at the collector (s since it started).
    pub rx: f64,
}

/// Collect beam commands (and status lines) from every site on one socket.
pub struct Lines {
    pub addr: SocketAddr,
    pub epoch: Instant,
    beams: Arc<Mutex<Vec<Served>>>,
    status: Arc<Mutex<Vec<Value>>>,
    stop: Arc<AtomicBool>,
}

impl Lines {
    pub fn start() -> Lines {
        let sock = UdpSocket::bind("127.0.0.1:0").expect("collector");
        let addr = sock.local_addr().expect("addr");
        sock.set_read_timeout(Some(Duration::from_millis(50))).expect("timeout");
        let epoch = Instant::now();
        let beams: Arc<Mutex<Vec<Served>>> = Arc::default();
        let status: Arc<Mutex<Vec<Value>>> = Arc::default();
        let stop: Arc<AtomicBool> = Arc::default();
        let (b2, s2, k2) = (beams.clone(), status.clone(), stop.clone());
        std::thread::spawn(move || {
            let mut buf = vec![0u8; 65536];
            while !k2.load(Ordering::Relaxed) {
                let Ok((n, _)) = sock.recv_from(&mut buf) else { continue };
                let Ok(v) = serde_json::from_slice::<Value>(&buf[..n]) else { continue };
                match v["type"].as_str() {
                    Some("beam") => {
                        let s = Served {
                            t_us: v["t_us"].as_u64().unwrap_or(0),
                            site: v["site"].as_str().unwrap_or("").to_string(),
                            gain: v["gain_achieved"].as_f64(),
                            rx: epoch.elapsed().as_secs_f64(),
                        };
                        if let Ok(mut b) = b2.lock() {
                            b.push(s);
                        }
                    }
                    Some("status") => {
                        if let Ok(mut s) = s2.lock() {
                            s.push(v);
                        }
                    }
                    _ => {}
                }
            }
        });
        Lines { addr, epoch, beams, status, stop }
    }

    pub fn beams(&self) -> Vec<Served> {
        let mut v = self.beams.lock().map(|b| b.clone()).unwrap_or_default();
        v.sort_by_key(|s| s.t_us);
        v
    }

    pub fn status(&self) -> Vec<Value> {
        self.status.lock().map(|s| s.clone()).unwrap_or_default()
    }

    /// Wait until a block served by `site` has arrived (within `within`).
    pub fn wait_served_by(&self, site: &str, within: Duration) {
        let t0 = Instant::now();
        while !self.beams.lock().map(|b| b.iter().any(|s| s.site == site)).unwrap_or(false) {
            assert!(t0.elapsed() < within, "no block served by {site} within {within:?}");
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Lines {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// What the served blocks say about service continuity.
#[derive(Debug, Clone, Default)]
pub struct Continuity {
    /// Blocks served, and by whom (in order of first service).
    pub blocks: usize,
    /// Pairs of blocks from different sites whose periods overlap (a double serve).
    pub double_served: usize,
    /// Changes of the serving site: (time µs, from, to, missing blocks
    /// between the old site's last and the new site's first block, the new
    /// site's first achieved gain).
    pub handovers: Vec<(u64, String, String, u64, Option<f64>)>,
    /// Blocks missing between blocks of the same site (a site's own misses).
    pub missing_same_site: u64,
    pub mean_gain: f64,
}

/// Continuity of the served blocks (sorted by time), blocks of `TP_US`.
pub fn continuity(b: &[Served]) -> Continuity {
    let mut c = Continuity { blocks: b.len(), ..Continuity::default() };
    let gains: Vec<f64> = b.iter().filter_map(|s| s.gain).collect();
    c.mean_gain = gains.iter().sum::<f64>() / gains.len().max(1) as f64;
    // A block occupies [t, t + Tp): two sites' blocks overlap when their
    // starts are less than Tp apart (a small tolerance for rounding).
    for (i, x) in b.iter().enumerate() {
        for y in &b[i + 1..] {
            if y.t_us >= x.t_us + TP_US - 50 {
                break;
            }
            if y.site != x.site {
                c.double_served += 1;
            }
        }
    }
    for w in b.windows(2) {
        let gap = w[1].t_us.saturating_sub(w[0].t_us);
        let missing = ((gap as f64 / TP_US as f64).round() as u64).saturating_sub(1);
        if w[1].site != w[0].site {
            c.handovers.push((w[1].t_us, w[0].site.clone(), w[1].site.clone(), missing, w[1].gain));
        } else {
            c.missing_same_site += missing;
        }
    }
    c
}
