//! The live terminal view (ratatui): a GS header, one table row per vehicle, rejections by reason, and a plot of the gain over the last seconds.
//! [`draw`] renders a [`MonitorView`] into any ratatui frame (the tests use
//! `TestBackend`).
use super::state::{MonitorView, VehicleView};
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis, Block, Borders, Cell, Chart, Dataset, GraphType, Paragraph, Row, Table};
use ratatui::Frame;

const COLORS: [Color; 6] = [Color::Cyan, Color::Yellow, Color::Magenta, Color::Green, Color::LightRed, Color::LightBlue];

fn f(x: Option<f64>, prec: usize) -> String {
    match x {
        Some(v) if v.is_finite() => format!("{v:.prec$}"),
        _ => "-".into(),
    }
}

/// Column headers of the vehicle table.
pub const HEADERS: [&str; 18] = ["vehicle", "link", "blk/s", "gps ms", "scheme", "u", "v", "brg°", "elev°", "G pred", "G ach", "SE pred", "SE ach", "SE eff", "pilots", "air %", "iter", "comp µs"];

/// The cells of one vehicle row.
pub fn row_cells(v: &VehicleView) -> Vec<String> {
    let id = format!("{}/{}", v.sysid, v.compid);
    let link = v.link.clone().unwrap_or_else(|| "?".into());
    match &v.data {
        Some(b) => vec![
            id,
            link,
            format!("{:.0}", b.beams_per_s),
            f(b.gps_age_ms, 0),
            b.scheme.clone(),
            format!("{:+.4}", b.u),
            format!("{:+.4}", b.v),
            // Compass bearing / elevation of the estimate (u, v are the
            // array frame's).
            format!("{:.1}", b.bearing_deg),
            format!("{:.1}", b.elevation_deg),
            // A failed estimate's (fit-failed, at-edge) prediction is the
            // flight data's, not the scheme's: marked with `!`.
            match b.estimate.as_deref() {
                Some("fit-failed" | "at-edge") => format!("{}!", f(b.gain_pred, 4)),
                _ => f(b.gain_pred, 4),
            },
            f(b.gain_achieved, 4),
            f(b.se_pred, 2),
            f(b.se_achieved, 2),
            f(b.se_eff, 2),
            b.pilots.to_string(),
            f(b.overhead.map(|o| 100.0 * o), 1),
            b.iterations.to_string(),
            f(b.compute_us, 0),
        ],
        None => {
            let mut c = vec![id, link, String::new(), String::new(), format!("no data{}", v.beam_age_s.map_or(String::new(), |a| format!(" ({a:.0} s)")))];
            c.resize(HEADERS.len(), String::new());
            c
        }
    }
}

/// Draw the whole monitor.
pub fn draw(frame: &mut Frame, view: &MonitorView, listen: &str) {
    let [head, table, bottom, foot] = Layout::vertical([Constraint::Length(4), Constraint::Min(4), Constraint::Length(12), Constraint::Length(1)]).areas(frame.area());
    draw_header(frame, head, view, listen);
    draw_table(frame, table, view);
    let [rej, plot] = Layout::horizontal([Constraint::Length(30), Constraint::Min(20)]).areas(bottom);
    draw_rejections(frame, rej, view);
    draw_plot(frame, plot, view);
    frame.render_widget(Paragraph::new("q / Esc: quit").style(Style::default().fg(Color::DarkGray)), foot);
}

fn draw_header(frame: &mut Frame, area: Rect, view: &MonitorView, listen: &str) {
    let g = &view.gs;
    let lines = match &g.status {
        Some(s) => {
            let r = &s.rates;
            vec![
                Line::from(vec![
                    Span::styled("GS up ", Style::default().fg(Color::Green).add_modifier(Modifier::BOLD)),
                    Span::raw(format!("{:.0} s   restarts {}   deadline misses {}   publish errors {}", s.uptime_s, g.restarts, s.deadline_misses, s.publish_errors)),
                ]),
                Line::from(format!(
                    "MAVLink {:.0} datagrams/s {:.0} frames/s   position {:.1}/s   attitude {:.1}/s   rejected {:.1}/s   blocks {:.0}/s   beams {:.0}/s   pilot air {:.1} %",
                    r.datagrams_per_s, r.frames_per_s, r.position_per_s, r.attitude_per_s, r.rejected_per_s, r.blocks_per_s, r.beams_per_s, 100.0 * r.pilot_airtime
                )),
            ]
        }
        None => vec![
            Line::from(Span::styled("GS: no data", Style::default().fg(Color::Red).add_modifier(Modifier::BOLD))),
            Line::from(match g.status_age_s {
                Some(a) => format!("last status line {a:.0} s ago   restarts {}", g.restarts),
                None => "no status line received yet".to_string(),
            }),
        ],
    };
    let title = format!(" uavbeam monitor — {listen} — {} lines ({} bad) ", g.lines, g.bad_lines);
    frame.render_widget(Paragraph::new(lines).block(Block::default().borders(Borders::ALL).title(title)), area);
}

fn draw_table(frame: &mut Frame, area: Rect, view: &MonitorView) {
    let header = Row::new(HEADERS.iter().map(|h| Cell::from(*h))).style(Style::default().add_modifier(Modifier::BOLD));
    let rows = view.vehicles.iter().enumerate().map(|(i, v)| {
        let style = if v.data.is_some() { Style::default().fg(COLORS[i % COLORS.len()]) } else { Style::default().fg(Color::DarkGray) };
        Row::new(row_cells(v).into_iter().map(Cell::from)).style(style)
    });
    let widths = [
        Constraint::Length(8),
        Constraint::Length(5),
        Constraint::Length(6),
        Constraint::Length(7),
        Constraint::Length(18),
        Constraint::Length(8),
        Constraint::Length(8),
        Constraint::Length(6),
        Constraint::Length(6),
        Constraint::Length(8),
        Constraint::Length(7),
        Constraint::Length(7),
        Constraint::Length(7),
        Constraint::Length(7),
        Constraint::Length(6),
        Constraint::Length(6),
        Constraint::Length(5),
        Constraint::Length(8),
    ];
    let title = format!(" vehicles ({}) ", view.vehicles.len());
    frame.render_widget(Table::new(rows, widths).header(header).block(Block::default().borders(Borders::ALL).title(title)), area);
}

fn draw_rejections(frame: &mut Frame, area: Rect, view: &MonitorView) {
    let lines: Vec<Line> = match &view.gs.status {
        Some(s) if s.rejections.is_empty() => vec![Line::from("none")],
        Some(s) => s.rejections.iter().map(|(k, n)| Line::from(format!("{k:<18}{n:>8}"))).collect(),
        None => vec![Line::from("no data")],
    };
    frame.render_widget(Paragraph::new(lines).block(Block::default().borders(Borders::ALL).title(" rejected (total) ")), area);
}

fn draw_plot(frame: &mut Frame, area: Rect, view: &MonitorView) {
    let window = view.vehicles.iter().flat_map(|v| v.gain_history.iter().map(|p| -p.0)).fold(10.0f64, f64::max).ceil();
    let lo = view.vehicles.iter().flat_map(|v| v.gain_history.iter().map(|p| p.1)).fold(1.0f64, f64::min);
    let lo = ((lo - 0.02) * 50.0).floor().max(0.0) / 50.0;
    let lo = lo.min(0.9);
    let datasets: Vec<Dataset> = view
        .vehicles
        .iter()
        .enumerate()
        .filter(|(_, v)| !v.gain_history.is_empty())
        .map(|(i, v)| {
            Dataset::default()
                .name(format!("{}/{}", v.sysid, v.compid))
                .marker(Marker::Braille)
                .graph_type(GraphType::Line)
                .style(Style::default().fg(COLORS[i % COLORS.len()]))
                .data(&v.gain_history)
        })
        .collect();
    let chart = Chart::new(datasets)
        .block(Block::default().borders(Borders::ALL).title(format!(" gain, last {window:.0} s (achieved if reported, else predicted) ")))
        .x_axis(Axis::default().bounds([-window, 0.0]).labels([format!("-{window:.0} s"), "now".to_string()]))
        .y_axis(Axis::default().bounds([lo, 1.0]).labels([format!("{lo:.2}"), "1.00".to_string()]));
    frame.render_widget(chart, area);
}
