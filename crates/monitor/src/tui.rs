//! The live terminal view (ratatui): a GS header, the MAVLink links, one row per vehicle, rejections by reason, and a plot of the gain over the last seconds.
//! [`draw`] renders a [`MonitorView`] into any ratatui frame (the tests use
//! `TestBackend`). Every line is composed to fit the frame: tables keep their
//! columns by rank until the width is used up, so an 80×24 terminal shows the
//! essentials and a wider one the rest; header segments drop the same way.
use crate::state::{MonitorView, VehicleView};
use uavbeam_station::publish::LinkLine;
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis, Block, Borders, Chart, Dataset, GraphType, Paragraph};
use ratatui::Frame;

const COLORS: [Color; 6] = [Color::Cyan, Color::Yellow, Color::Magenta, Color::Green, Color::LightRed, Color::LightBlue];

/// What the footer says about the angle columns' frames.
pub const SITE_FRAME_NOTE: &str = "brg°/elev°: from the site (compass bearing, above the horizon)";
pub const ARRAY_FRAME_NOTE: &str = "az°/el° arr: array frame";

fn f(x: Option<f64>, prec: usize) -> String {
    match x {
        Some(v) if v.is_finite() => format!("{v:.prec$}"),
        _ => "-".into(),
    }
}

fn width_of(s: &str) -> usize {
    s.chars().count()
}

/// `s` cut to `w` characters.
fn clip(s: &str, w: usize) -> String {
    s.chars().take(w).collect()
}

/// One table column: header, rank (0 is the last to go on a narrow screen),
/// alignment, and its cell for a row (`None`: nothing to show, e.g. no beam data).
pub struct Column<T> {
    pub header: &'static str,
    pub rank: u8,
    pub right: bool,
    pub cell: fn(&T) -> Option<String>,
}

fn col<T>(header: &'static str, rank: u8, right: bool, cell: fn(&T) -> Option<String>) -> Column<T> {
    Column { header, rank, right, cell }
}

/// The indices of the items `(rank, width)` that fit in `width` with `gap`
/// columns between neighbours, taken by rank (one too wide is skipped, a
/// narrower one after it may still fit), in their given order.
pub fn fit(items: &[(u8, usize)], width: usize, gap: usize) -> Vec<usize> {
    let mut order: Vec<usize> = (0..items.len()).collect();
    order.sort_by_key(|&i| (items[i].0, i));
    let mut used = 0usize;
    let mut keep = Vec::new();
    for i in order {
        let need = items[i].1 + if keep.is_empty() { 0 } else { gap };
        if used + need <= width {
            used += need;
            keep.push(i);
        }
    }
    keep.sort_unstable();
    keep
}

/// The segments `(rank, text)` that fit in `width`, joined by `sep`.
pub fn fit_segments(segs: &[(u8, String)], width: usize, sep: &str) -> String {
    let items: Vec<(u8, usize)> = segs.iter().map(|(r, s)| (*r, width_of(s))).collect();
    fit(&items, width, width_of(sep)).iter().map(|&i| segs[i].1.as_str()).collect::<Vec<_>>().join(sep)
}

/// A table laid out for `width`: the header line, one line per row, and the
/// headers shown. Rows whose cells are all `None` from column `blank_from` on
/// show `note(row)` across those columns instead.
struct Table {
    header: String,
    rows: Vec<String>,
    shown: Vec<&'static str>,
}

fn layout<T>(cols: &[Column<T>], rows: &[T], width: usize, blank_from: usize, note: impl Fn(&T) -> String) -> Table {
    let cells: Vec<Vec<Option<String>>> = rows.iter().map(|r| cols.iter().map(|c| (c.cell)(r)).collect()).collect();
    let widths: Vec<usize> = cols
        .iter()
        .enumerate()
        .map(|(j, c)| cells.iter().filter_map(|r| r[j].as_deref()).map(width_of).fold(width_of(c.header), usize::max))
        .collect();
    let keep = fit(&cols.iter().zip(&widths).map(|(c, w)| (c.rank, *w)).collect::<Vec<_>>(), width, 1);
    let pad = |s: &str, w: usize, right: bool| if right { format!("{s:>w$}") } else { format!("{s:<w$}") };
    let header = keep.iter().map(|&j| pad(cols[j].header, widths[j], cols[j].right)).collect::<Vec<_>>().join(" ");
    let lines = cells
        .iter()
        .zip(rows)
        .map(|(r, row)| {
            let blank = keep.iter().filter(|&&j| j >= blank_from).all(|&j| r[j].is_none()) && keep.iter().any(|&j| j >= blank_from);
            let mut parts: Vec<String> = keep.iter().filter(|&&j| !blank || j < blank_from).map(|&j| pad(r[j].as_deref().unwrap_or(""), widths[j], cols[j].right)).collect();
            if blank {
                let span: usize = keep.iter().filter(|&&j| j >= blank_from).map(|&j| widths[j] + 1).sum::<usize>() - 1;
                parts.push(clip(&note(row), span));
            }
            parts.join(" ").trim_end().to_string()
        })
        .collect();
    Table { header: header.trim_end().to_string(), rows: lines, shown: keep.iter().map(|&j| cols[j].header).collect() }
}

/// The vehicle table's columns in display order: first what the status line
/// says (link, loss, message rates), then what the beam commands say
/// ([`VEHICLE_BEAM_FROM`] on).
pub fn vehicle_columns() -> Vec<Column<VehicleView>> {
    fn beam(v: &VehicleView, g: impl Fn(&crate::state::BeamView) -> String) -> Option<String> {
        v.data.as_ref().map(g)
    }
    vec![
        col("vehicle", 0, false, |v| Some(format!("{}/{}", v.sysid, v.compid))),
        col("link", 1, false, |v| Some(v.link.clone().unwrap_or_else(|| "?".into()))),
        col("via", 15, false, |v| Some(v.via.clone().unwrap_or_else(|| "-".into()))),
        col("loss %", 8, true, |v| Some(f(v.loss.map(|l| 100.0 * l), 1))),
        col("pos/s", 9, true, |v| Some(f(v.position_per_s, 1))),
        col("att/s", 10, true, |v| Some(f(v.attitude_per_s, 1))),
        // From here on: the beam commands.
        col("range m", 3, true, |v| beam(v, |b| f(Some(b.range_m), 0))),
        col("alt m", 4, true, |v| beam(v, |b| f(Some(b.command.alt_m), 0))),
        // The estimate seen from the site (compass frame); the steered
        // direction in the array frame is az°/el° arr further right.
        col("brg°", 5, true, |v| beam(v, |b| f(Some(b.command.bearing_deg), 1))),
        col("elev°", 6, true, |v| beam(v, |b| f(Some(b.command.elevation_deg), 1))),
        // A failed estimate's (fit-failed, at-edge) prediction is the
        // flight data's, not the scheme's: marked with `!`.
        col("G pred", 7, true, |v| {
            beam(v, |b| match b.command.estimate.as_deref() {
                Some("fit-failed" | "at-edge") => format!("{}!", f(b.command.gain_pred, 4)),
                _ => f(b.command.gain_pred, 4),
            })
        }),
        col("G ach", 2, true, |v| beam(v, |b| f(b.command.gain_achieved, 4))),
        col("scheme", 11, false, |v| beam(v, |b| b.command.scheme.clone())),
        col("pilots", 12, true, |v| beam(v, |b| b.command.pilots.to_string())),
        col("air %", 22, true, |v| beam(v, |b| f(b.command.overhead.map(|o| 100.0 * o), 1))),
        col("SE pred", 19, true, |v| beam(v, |b| f(b.command.se_pred, 2))),
        col("SE ach", 18, true, |v| beam(v, |b| f(b.command.se_achieved, 2))),
        col("SE eff", 23, true, |v| beam(v, |b| f(b.se_eff, 2))),
        col("share %", 24, true, |v| beam(v, |b| f(b.command.share.map(|s| 100.0 * s), 1))),
        col("thr", 24, true, |v| beam(v, |b| f(b.command.throughput, 2))),
        col("lat°", 13, true, |v| beam(v, |b| f(Some(b.command.lat_deg), 6))),
        col("lon°", 14, true, |v| beam(v, |b| f(Some(b.command.lon_deg), 6))),
        col("up m", 25, true, |v| beam(v, |b| f(Some(b.command.enu_m[2]), 0))),
        col("az° arr", 16, true, |v| beam(v, |b| f(Some(b.command.az_array_deg), 1))),
        col("el° arr", 17, true, |v| beam(v, |b| f(Some(b.command.el_array_deg), 1))),
        col("u", 28, true, |v| beam(v, |b| format!("{:+.4}", b.command.u))),
        col("v", 29, true, |v| beam(v, |b| format!("{:+.4}", b.command.v))),
        col("estimate", 24, false, |v| beam(v, |b| b.command.estimate.clone().unwrap_or_else(|| "-".into()))),
        col("iter", 27, true, |v| beam(v, |b| b.command.iterations.to_string())),
        col("comp µs", 26, true, |v| beam(v, |b| f(b.command.compute_us, 0))),
        col("gps ms", 21, true, |v| beam(v, |b| f(b.command.gps_age_ms, 0))),
        col("cmd/s", 20, true, |v| beam(v, |b| format!("{:.0}", b.beam_commands_per_s))),
        // The fleet view (`--bus`): the serving site and its lease.
        col("site", 30, false, |v| Some(v.site.clone().unwrap_or_else(|| "-".into()))),
        col("lease ms", 31, true, |v| Some(v.lease_age_ms.map_or("-".into(), |a| a.to_string()))),
    ]
}

/// The first beam-command column of [`vehicle_columns`].
pub const VEHICLE_BEAM_FROM: usize = 6;

/// The MAVLink links table's columns.
pub fn link_columns() -> Vec<Column<LinkLine>> {
    vec![
        col("link", 0, false, |l| Some(l.name.clone())),
        col("kind", 7, false, |l| Some(l.kind.clone())),
        col("state", 1, false, |l| Some(l.state.clone())),
        col("peers", 4, true, |l| Some(l.peers.to_string())),
        col("loss %", 2, true, |l| Some(f(Some(100.0 * l.loss), 1))),
        col("seq lost", 3, true, |l| Some(l.seq_lost.to_string())),
        col("frames in", 5, true, |l| Some(l.frames_in.to_string())),
        col("frames out", 8, true, |l| Some(l.frames_out.to_string())),
        col("bytes in", 9, true, |l| Some(l.bytes_in.to_string())),
        col("errors", 6, true, |l| Some(l.errors.to_string())),
    ]
}

fn no_data(v: &VehicleView) -> String {
    format!("no data{}", v.beam_age_s.map_or(String::new(), |a| format!(" ({a:.0} s)")))
}

/// The vehicle table for an inner width: header line, rows, headers shown.
pub fn vehicle_table(view: &MonitorView, width: usize) -> (String, Vec<String>, Vec<&'static str>) {
    let t = layout(&vehicle_columns(), &view.vehicles, width, VEHICLE_BEAM_FROM, no_data);
    (t.header, t.rows, t.shown)
}

/// The links table for an inner width: header line, rows, headers shown.
pub fn link_table(links: &[LinkLine], width: usize) -> (String, Vec<String>, Vec<&'static str>) {
    let t = layout(&link_columns(), links, width, usize::MAX, |_| String::new());
    (t.header, t.rows, t.shown)
}

/// Draw the whole monitor.
pub fn draw(frame: &mut Frame, view: &MonitorView, listen: &str) {
    let area = frame.area();
    let links: &[LinkLine] = view.gs.status.as_ref().map_or(&[], |s| &s.links);
    let links_h = if links.is_empty() { 0 } else { (3 + links.len() as u16).min(7) };
    let rest = area.height.saturating_sub(4 + links_h + 1);
    let table_want = 3 + view.vehicles.len().max(1) as u16;
    // The plot gets what the tables leave, up to 12 rows; below 6 it is
    // unreadable, so it takes 6 if that still leaves the table 4.
    let mut bottom = rest.saturating_sub(table_want).min(12);
    if bottom < 6 {
        bottom = if rest >= 10 { 6 } else { 0 };
    }
    let [head, link_area, table, bottom_area, foot] =
        Layout::vertical([Constraint::Length(4), Constraint::Length(links_h), Constraint::Min(0), Constraint::Length(bottom), Constraint::Length(1)]).areas(area);
    draw_header(frame, head, view, listen);
    if links_h > 0 {
        draw_links(frame, link_area, links);
    }
    let shown = draw_table(frame, table, view);
    if bottom > 0 {
        let [rej, plot] = Layout::horizontal([Constraint::Length(30), Constraint::Min(20)]).areas(bottom_area);
        draw_rejections(frame, rej, view);
        draw_plot(frame, plot, view);
    }
    let mut notes = vec![(1, "q/Esc: quit".to_string())];
    if shown.iter().any(|h| matches!(*h, "brg°" | "elev°")) {
        notes.push((0, SITE_FRAME_NOTE.to_string()));
    }
    if shown.iter().any(|h| h.ends_with(" arr")) {
        notes.push((2, ARRAY_FRAME_NOTE.to_string()));
    }
    let text = fit_segments(&notes, foot.width as usize, "   ");
    frame.render_widget(Paragraph::new(text).style(Style::default().fg(Color::DarkGray)), foot);
}

fn draw_header(frame: &mut Frame, area: Rect, view: &MonitorView, listen: &str) {
    let g = &view.gs;
    let inner = area.width.saturating_sub(2) as usize;
    let lines = match &g.status {
        Some(s) => {
            let r = &s.rates;
            const UP: &str = "GS up ";
            // The GS's own numbers on the first line, MAVLink input on the second.
            let first = [
                (0, format!("{:.0} s", s.uptime_s)),
                (2, format!("blocks {:.0}/s", r.blocks_per_s)),
                (3, format!("pilots {:.0}/s", r.pilots_per_s)),
                (5, format!("pilot air {:.1} %", 100.0 * r.pilot_airtime)),
                (1, format!("deadline misses {}", s.deadline_misses)),
                (4, format!("restarts {}", g.restarts)),
                (6, format!("publish errors {}", s.publish_errors)),
            ];
            let rates = [
                (0, format!("MAVLink {:.0} frames/s", r.frames_per_s)),
                (1, format!("position {:.1}/s", r.position_per_s)),
                (2, format!("attitude {:.1}/s", r.attitude_per_s)),
                (3, format!("rejected {:.1}/s", r.rejected_per_s)),
                (4, format!("{:.0} datagrams/s", r.datagrams_per_s)),
            ];
            vec![
                Line::from(vec![
                    Span::styled(UP, Style::default().fg(Color::Green).add_modifier(Modifier::BOLD)),
                    Span::raw(fit_segments(&first, inner.saturating_sub(UP.len()), "   ")),
                ]),
                Line::from(fit_segments(&rates, inner, "   ")),
            ]
        }
        None => vec![
            Line::from(Span::styled("GS: no data", Style::default().fg(Color::Red).add_modifier(Modifier::BOLD))),
            Line::from(clip(
                &match g.status_age_s {
                    Some(a) => format!("last status line {a:.0} s ago   restarts {}", g.restarts),
                    None => "no status line received yet".to_string(),
                },
                inner,
            )),
        ],
    };
    let full = format!(" uavbeam monitor — {listen} — {} lines ({} bad) ", g.lines, g.bad_lines);
    let title = if width_of(&full) <= inner { full } else { clip(&format!(" uavbeam monitor — {listen} "), inner) };
    frame.render_widget(Paragraph::new(lines).block(Block::default().borders(Borders::ALL).title(title)), area);
}

fn draw_links(frame: &mut Frame, area: Rect, links: &[LinkLine]) {
    let (header, rows, _) = link_table(links, area.width.saturating_sub(2) as usize);
    let mut lines = vec![Line::styled(header, Style::default().add_modifier(Modifier::BOLD))];
    lines.extend(links.iter().zip(rows).map(|(l, r)| {
        let style = if l.state == "up" || l.state == "listening" { Style::default() } else { Style::default().fg(Color::Yellow) };
        Line::styled(r, style)
    }));
    let title = format!(" MAVLink links ({}) ", links.len());
    frame.render_widget(Paragraph::new(lines).block(Block::default().borders(Borders::ALL).title(title)), area);
}

/// Draws the vehicle table; returns the headers shown.
fn draw_table(frame: &mut Frame, area: Rect, view: &MonitorView) -> Vec<&'static str> {
    let (header, rows, shown) = vehicle_table(view, area.width.saturating_sub(2) as usize);
    let mut lines = vec![Line::styled(header, Style::default().add_modifier(Modifier::BOLD))];
    lines.extend(view.vehicles.iter().zip(rows).enumerate().map(|(i, (v, r))| {
        let style = if v.data.is_some() { Style::default().fg(COLORS[i % COLORS.len()]) } else { Style::default().fg(Color::DarkGray) };
        Line::styled(r, style)
    }));
    let title = format!(" vehicles ({}) ", view.vehicles.len());
    frame.render_widget(Paragraph::new(lines).block(Block::default().borders(Borders::ALL).title(title)), area);
    shown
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
    let inner = area.width.saturating_sub(2) as usize;
    let long = format!(" gain, last {window:.0} s (achieved if reported, else predicted) ");
    let title = if width_of(&long) <= inner { long } else { format!(" gain, last {window:.0} s ") };
    let chart = Chart::new(datasets)
        .block(Block::default().borders(Borders::ALL).title(title))
        .x_axis(Axis::default().bounds([-window, 0.0]).labels([format!("-{window:.0} s"), "now".to_string()]))
        .y_axis(Axis::default().bounds([lo, 1.0]).labels([format!("{lo:.2}"), "1.00".to_string()]));
    frame.render_widget(chart, area);
}
