//! uavbeam-monitor — `uavbeam monitor`: the operator's live view of a ground station's published lines (`uavbeam gs --publish udpout:HOST:PORT`, or every site's from the bus) — a terminal view (ratatui), `--plain` blocks of `key=value` lines for logs and scripts, or the web dashboard (`--web`).
//!
//! Structure: [`state::MonitorState`] is pure (lines in with their receive
//! time, a [`state::MonitorView`] out); [`tui`] and [`plain`] render views,
//! [`terminal`] runs them, [`web`] serves the operator dashboard
//! (docs/dashboard.md) and [`source`] reads the UDP stream or the bus.
//! The socket is just bound and read, so the monitor outlives GS restarts
//! (a restart shows as uptime going backwards and is counted); a vehicle
//! without a beam line for `--stale-after` seconds shows "no data" instead
//! of its last numbers, and so does the GS header without a status line.
//!
//! The design: the monitor depends on `uavbeam-station`, never the other
//! way. The line schema is the station's `uavbeam_station::publish::schema`
//! (re-exported as `uavbeam_station::publish::*`): the one set of types the
//! publisher serialises and the monitor deserialises, so a new field is
//! declared once. The bus client (`bus::connect`, `bus::subjects`) and the
//! connection-string parsers (`config::udp_endpoint`, `config::bus_url`) are
//! the station's public API too. The station itself holds no terminal or
//! HTTP code (no ratatui, no axum).
pub mod plain;
pub mod source;
pub mod state;
pub mod terminal;
pub mod tui;
pub mod web;

pub use terminal::{run_plain, run_plain_from, run_tui, Input};

use anyhow::Context;
use state::MonitorConfig;
use std::io;
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::AtomicBool;
use std::time::Duration;

/// `uavbeam monitor` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct MonitorArgs {
    /// Where to receive the GS's lines, bound here: udpin:HOST:PORT (the GS's --publish target).
    // Kept raw and parsed in `run`, once logging is up, so that a deprecated
    // spelling's warning is seen (a `//` comment: clap shows `///` as help).
    #[arg(long, default_value = "udpin:127.0.0.1:9000")]
    pub listen: String,
    /// One block of key=value lines per interval instead of the terminal view.
    #[arg(long)]
    pub plain: bool,
    /// Plain output period (s).
    #[arg(long, default_value_t = 1.0)]
    pub interval: f64,
    /// A vehicle with no beam line for this long shows "no data" (s).
    #[arg(long = "stale-after", default_value_t = 2.0)]
    pub stale_after: f64,
    /// Seconds of gain history in the plot.
    #[arg(long, default_value_t = 10.0)]
    pub window: f64,
    /// Stop after this many seconds (default: until interrupted / q).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Serve the web dashboard here (HOST:PORT; port 0 picks one, printed
    /// on stderr) instead of the terminal view.
    #[arg(long, value_name = "HOST:PORT")]
    pub web: Option<String>,
    /// The fleet across sites from the bus (nats://HOST:PORT) instead of --listen:
    /// every site's beam commands and status lines (docs/bus.md).
    #[arg(long, value_name = "nats://HOST:PORT")]
    pub bus: Option<String>,
}

/// `udpin:HOST:PORT` (`udp:` as pymavlink; a bare `HOST:PORT` with a
/// deprecation warning) → a socket address.
pub fn parse_listen(s: &str) -> Result<SocketAddr, String> {
    let hp = uavbeam_station::config::udp_endpoint("--listen", uavbeam_station::config::Direction::In, s).map_err(|e| e.to_string())?;
    hp.resolve().map_err(|e| format!("{s:?}: {e}"))
}

impl MonitorArgs {
    pub fn config(&self) -> MonitorConfig {
        MonitorConfig { stale_after: self.stale_after, status_stale_after: self.stale_after + 1.0, window: self.window, ..MonitorConfig::default() }
    }
}

/// The `uavbeam monitor` command.
pub fn run(args: MonitorArgs) -> anyhow::Result<()> {
    if !(args.interval > 0.0 && args.stale_after > 0.0 && args.window > 0.0) {
        anyhow::bail!("--interval, --stale-after and --window must be positive");
    }
    let duration = args.duration.map(Duration::from_secs_f64);
    if let Some(url) = &args.bus {
        let url = uavbeam_station::config::bus_url("--bus", url).map_err(anyhow::Error::msg)?;
        return run_bus(&args, url, duration);
    }
    let addr = parse_listen(&args.listen).map_err(anyhow::Error::msg)?;
    let sock = UdpSocket::bind(addr).with_context(|| format!("cannot listen on udpin:{addr}"))?;
    let listen = format!("udpin:{}", sock.local_addr().unwrap_or(addr));
    if let Some(web) = &args.web {
        return web::run(web::Source::Udp(sock), listen, web_addr(web)?, args.config(), web::WebOptions::default(), duration);
    }
    if args.plain {
        eprintln!("monitor: listening on {listen}");
        let stop = AtomicBool::new(false);
        let mut out = io::stdout().lock();
        run_plain(&sock, &mut out, args.config(), Duration::from_secs_f64(args.interval), duration, &stop)?;
        Ok(())
    } else {
        run_tui(Input::Udp(&sock), &listen, args.config(), duration)
    }
}

/// `--web HOST:PORT` → the address to serve the dashboard on.
fn web_addr(web: &str) -> anyhow::Result<SocketAddr> {
    use std::net::ToSocketAddrs;
    web.to_socket_addrs().ok().and_then(|mut a| a.next()).ok_or_else(|| anyhow::anyhow!("--web {web:?}: expected HOST:PORT, e.g. 127.0.0.1:8080"))
}

/// `monitor --bus`: the fleet from the bus, in any of the views.
fn run_bus(args: &MonitorArgs, url: String, duration: Option<Duration>) -> anyhow::Result<()> {
    let what = format!("bus {url}");
    if let Some(web) = &args.web {
        return web::run(web::Source::Bus(url), what, web_addr(web)?, args.config(), web::WebOptions::default(), duration);
    }
    let rx = spawn_bus_reader(url)?;
    if args.plain {
        eprintln!("monitor: reading the fleet from {what}");
        let stop = AtomicBool::new(false);
        let mut out = io::stdout().lock();
        run_plain_from(Input::Lines(&rx), &mut out, args.config(), Duration::from_secs_f64(args.interval), duration, &stop)?;
        Ok(())
    } else {
        run_tui(Input::Lines(&rx), &what, args.config(), duration)
    }
}

/// The bus read on a thread and runtime of its own (the terminal views are
/// synchronous): its lines on the returned channel, once the runtime is up.
fn spawn_bus_reader(url: String) -> anyhow::Result<std::sync::mpsc::Receiver<source::Received>> {
    let (tx, rx) = std::sync::mpsc::sync_channel::<source::Received>(4096);
    let (atx, mut arx) = tokio::sync::mpsc::channel::<source::Received>(4096);
    let (ok_tx, ok_rx) = std::sync::mpsc::channel::<Result<(), String>>();
    std::thread::spawn(move || {
        let rt = match tokio::runtime::Builder::new_current_thread().enable_all().build() {
            Ok(rt) => rt,
            Err(e) => {
                let _ = ok_tx.send(Err(e.to_string()));
                return;
            }
        };
        rt.block_on(async move {
            let fwd = tokio::spawn(async move {
                while let Some(r) = arx.recv().await {
                    if tx.send(r).is_err() {
                        break;
                    }
                }
            });
            let _ = ok_tx.send(Ok(()));
            if let Err(e) = source::bus_lines(url, atx).await {
                tracing::error!("monitor: the bus source stopped: {e:#}");
            }
            let _ = fwd.await;
        });
    });
    ok_rx.recv().map_err(|_| anyhow::anyhow!("bus reader did not start"))?.map_err(anyhow::Error::msg)?;
    Ok(rx)
}
