//! `uavbeam monitor --listen udpin:HOST:PORT`: subscribe to a ground station's published lines (`uavbeam gs --publish udpout:HOST:PORT`) and show them live — a terminal view (ratatui), or with `--plain` one block of `key=value` lines per second for logs and scripts.
//!
//! Structure: [`state::MonitorState`] is pure (lines in with their receive
//! time, a [`state::MonitorView`] out); [`tui`] and [`plain`] render views.
//! The socket is just bound and read, so the monitor outlives GS restarts
//! (a restart shows as uptime going backwards and is counted); a vehicle
//! without a beam line for `--stale-after` seconds shows "no data" instead
//! of its last numbers, and so does the GS header without a status line.
//! With `--web HOST:PORT` the monitor serves the operator dashboard
//! ([`web`], docs/dashboard.md) instead of the terminal view.
pub mod plain;
pub mod source;
pub mod state;
pub mod tui;
pub mod web;

use anyhow::Context;
use state::{MonitorConfig, MonitorState};
use std::io::{self, Write};
use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// `uavbeam monitor` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct MonitorArgs {
    /// Where to receive the GS's lines, bound here: udpin:HOST:PORT (the GS's --publish target).
    /// Raw: parsed in [`run`], once logging is up, so a deprecated spelling's
    /// warning is seen.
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
    let hp = crate::config::udp_endpoint("--listen", crate::config::Direction::In, s).map_err(|e| e.to_string())?;
    hp.resolve().map_err(|e| format!("{s:?}: {e}"))
}

impl MonitorArgs {
    pub fn config(&self) -> MonitorConfig {
        MonitorConfig { stale_after: self.stale_after, status_stale_after: self.stale_after + 1.0, window: self.window, ..MonitorConfig::default() }
    }
}

/// Where the terminal views read lines: the bound UDP socket, or the
/// lines a source task delivers (the bus).
#[derive(Clone, Copy)]
pub enum Input<'a> {
    Udp(&'a UdpSocket),
    Lines(&'a std::sync::mpsc::Receiver<source::Received>),
}

/// Read every line waiting (or until `deadline`), feeding the state.
fn pump(input: Input<'_>, state: &mut MonitorState, epoch: Instant, deadline: Instant, buf: &mut [u8]) -> io::Result<()> {
    let sock = match input {
        Input::Udp(s) => s,
        Input::Lines(rx) => {
            loop {
                let now = Instant::now();
                if now >= deadline {
                    return Ok(());
                }
                match rx.recv_timeout(deadline - now) {
                    Ok(r) => {
                        let t = r.at.saturating_duration_since(epoch).as_secs_f64();
                        state.ingest_text_from(t, &r.text, r.site.as_deref());
                    }
                    Err(std::sync::mpsc::RecvTimeoutError::Timeout) => return Ok(()),
                    Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => return Err(io::Error::other("the bus source stopped")),
                }
            }
        }
    };
    loop {
        let now = Instant::now();
        if now >= deadline {
            return Ok(());
        }
        sock.set_read_timeout(Some((deadline - now).max(Duration::from_millis(1))))?;
        match sock.recv_from(buf) {
            Ok((n, _)) => {
                let t = epoch.elapsed().as_secs_f64();
                state.ingest_text(t, &String::from_utf8_lossy(&buf[..n]));
            }
            Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut | io::ErrorKind::Interrupted) => return Ok(()),
            // ICMP port-unreachable echoes etc.: not fatal for a listener.
            Err(e) if e.kind() == io::ErrorKind::ConnectionRefused || e.kind() == io::ErrorKind::ConnectionReset => {}
            Err(e) => return Err(e),
        }
    }
}

/// Plain mode on a bound socket: a block of lines every `interval` to `out`
/// until `stop` is set or `duration` has passed.
pub fn run_plain(sock: &UdpSocket, out: &mut dyn Write, cfg: MonitorConfig, interval: Duration, duration: Option<Duration>, stop: &AtomicBool) -> io::Result<()> {
    run_plain_from(Input::Udp(sock), out, cfg, interval, duration, stop)
}

/// [`run_plain`] on any [`Input`].
pub fn run_plain_from(input: Input<'_>, out: &mut dyn Write, cfg: MonitorConfig, interval: Duration, duration: Option<Duration>, stop: &AtomicBool) -> io::Result<()> {
    let epoch = Instant::now();
    let mut state = MonitorState::new(cfg);
    let mut buf = vec![0u8; 65_536];
    let mut next = epoch + interval;
    let end = duration.map(|d| epoch + d);
    while !stop.load(Ordering::Relaxed) {
        let deadline = match end {
            Some(e) => next.min(e),
            None => next,
        };
        // Wake at least every 200 ms to look at `stop`.
        pump(input, &mut state, epoch, deadline.min(Instant::now() + Duration::from_millis(200)), &mut buf)?;
        let now = Instant::now();
        if now >= next {
            let view = state.view(epoch.elapsed().as_secs_f64());
            out.write_all(plain::render(&view).as_bytes())?;
            out.flush()?;
            while next <= now {
                next += interval;
            }
        }
        if end.is_some_and(|e| now >= e) {
            break;
        }
    }
    Ok(())
}

/// The terminal view on a bound socket, until q/Esc/Ctrl-C or `duration`.
pub fn run_tui(input: Input<'_>, listen: &str, cfg: MonitorConfig, duration: Option<Duration>) -> anyhow::Result<()> {
    use ratatui::crossterm::event::{self, Event, KeyCode, KeyEventKind, KeyModifiers};
    let mut terminal = ratatui::try_init().context("cannot start the terminal view (try --plain)")?;
    let epoch = Instant::now();
    let mut state = MonitorState::new(cfg);
    let mut buf = vec![0u8; 65_536];
    let result = (|| -> anyhow::Result<()> {
        loop {
            pump(input, &mut state, epoch, Instant::now() + Duration::from_millis(100), &mut buf)?;
            let view = state.view(epoch.elapsed().as_secs_f64());
            terminal.draw(|f| tui::draw(f, &view, listen))?;
            while event::poll(Duration::ZERO)? {
                if let Event::Key(k) = event::read()? {
                    let ctrl_c = k.code == KeyCode::Char('c') && k.modifiers.contains(KeyModifiers::CONTROL);
                    if k.kind == KeyEventKind::Press && (matches!(k.code, KeyCode::Char('q') | KeyCode::Esc) || ctrl_c) {
                        return Ok(());
                    }
                }
            }
            if duration.is_some_and(|d| epoch.elapsed() >= d) {
                return Ok(());
            }
        }
    })();
    ratatui::restore();
    result
}

/// The `uavbeam monitor` command.
pub fn run(args: MonitorArgs) -> anyhow::Result<()> {
    if !(args.interval > 0.0 && args.stale_after > 0.0 && args.window > 0.0) {
        anyhow::bail!("--interval, --stale-after and --window must be positive");
    }
    let duration = args.duration.map(Duration::from_secs_f64);
    if let Some(url) = &args.bus {
        let url = crate::config::bus_url("--bus", url).map_err(anyhow::Error::msg)?;
        return run_bus(&args, url, duration);
    }
    let addr = parse_listen(&args.listen).map_err(anyhow::Error::msg)?;
    let sock = UdpSocket::bind(addr).with_context(|| format!("cannot listen on udpin:{addr}"))?;
    let listen = format!("udpin:{}", sock.local_addr().unwrap_or(addr));
    if let Some(web) = &args.web {
        use std::net::ToSocketAddrs;
        let web_addr = web
            .to_socket_addrs()
            .ok()
            .and_then(|mut a| a.next())
            .ok_or_else(|| anyhow::anyhow!("--web {web:?}: expected HOST:PORT, e.g. 127.0.0.1:8080"))?;
        return web::run(web::Source::Udp(sock), listen, web_addr, args.config(), web::WebOptions::default(), duration);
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

/// `monitor --bus`: the fleet from the bus, in any of the views.
fn run_bus(args: &MonitorArgs, url: String, duration: Option<Duration>) -> anyhow::Result<()> {
    let what = format!("bus {url}");
    if let Some(web) = &args.web {
        use std::net::ToSocketAddrs;
        let web_addr = web.to_socket_addrs().ok().and_then(|mut a| a.next()).ok_or_else(|| anyhow::anyhow!("--web {web:?}: expected HOST:PORT, e.g. 127.0.0.1:8080"))?;
        return web::run(web::Source::Bus(url), what, web_addr, args.config(), web::WebOptions::default(), duration);
    }
    // The terminal views are synchronous: the bus is read on a runtime of its own.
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
