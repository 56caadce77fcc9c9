//! The synchronous terminal views' loops: read what an [`Input`] has (the bound UDP socket or a source's lines), feed the state, and render `--plain` blocks or the ratatui screen.
use crate::source;
use crate::state::{MonitorConfig, MonitorState};
use crate::{plain, tui};
use anyhow::Context;
use std::io::{self, Write};
use std::net::UdpSocket;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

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

