//! The replay's report: what was read and chosen, the per-scheme table, CSV files and SVG plots.
use super::run::{BlockOut, Prepared, SchemeRun};
use super::args::ReplayArgs;
use super::result::{Loaded, ReplayResult};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// `YYYY-MM-DD HH:MM:SS UTC` of a Unix time in µs.
pub fn utc(unix_us: u64) -> String {
    let t = std::time::UNIX_EPOCH + std::time::Duration::from_secs(unix_us / 1_000_000);
    // RFC 3339 `YYYY-MM-DDTHH:MM:SSZ`, written the way the replay's text reads.
    let s = humantime::format_rfc3339_seconds(t).to_string();
    format!("{} UTC", s.trim_end_matches('Z').replacen('T', " ", 1))
}

/// What the replay read and chose (printed before running).
pub fn setup_text(args: &ReplayArgs, l: &Loaded) -> String {
    let s = l.flight.summary();
    let p = &l.prepared;
    let i = &p.installation;
    let mut o = String::new();
    let _ = writeln!(o, "replay {}", args.file.display());
    let _ = writeln!(o, "  log: {:.1} s from {}; vehicle {}", s.duration_s, utc(s.start_unix_us), s.vehicle);
    let rej = |m: &std::collections::BTreeMap<String, u64>| m.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", ");
    let _ = writeln!(
        o,
        "  telemetry: {} GLOBAL_POSITION_INT ({} accepted; rejected: {}), {} ATTITUDE ({} accepted)",
        s.position_msgs,
        s.fixes,
        if s.rejected.is_empty() { "none".into() } else { rej(&s.rejected) },
        s.attitude_msgs,
        s.attitudes
    );
    let _ = writeln!(
        o,
        "  tlog: {} corrupt frames skipped, {} resyncs ({} bytes), {} frames of non-common messages, {} parse errors, truncated tail {} bytes, {} records re-ordered by timestamp",
        s.corrupt_frames, s.resyncs, s.skipped_bytes, s.unknown_frames, s.parse_errors, s.truncated_tail_bytes, s.backwards_records
    );
    for r in &s.reboots_at_s {
        let _ = writeln!(o, "  reboot at {r:.1} s: time_boot_ms restarted (new time base, track kept)");
    }
    for (lost, back) in &s.link_lost {
        match back {
            Some(b) => {
                let _ = writeln!(o, "  telemetry lost at {lost:.1} s, restored at {b:.1} s");
            }
            None => {
                let _ = writeln!(o, "  telemetry lost at {lost:.1} s, not restored");
            }
        }
    }
    if p.fixes_without_altitude > 0 {
        let _ = writeln!(
            o,
            "  {} fixes without an altitude datum (alt MSL = relative alt before the GPS altitude is set) dropped",
            p.fixes_without_altitude
        );
    }
    for (v, n) in &s.other_vehicles {
        let _ = writeln!(o, "  (another vehicle {v} has {n} fixes: not replayed; --sysid picks)");
    }
    let _ = writeln!(o, "  site: {:.7}, {:.7}, {:.2} m: {}", i.site_lat_deg, i.site_lon_deg, i.site_alt_m, i.site_source);
    let _ = writeln!(o, "  boresight: azimuth {:.1}°, elevation {:.1}°: {}", i.boresight_az_deg, i.boresight_el_deg, i.boresight_source);
    let _ = writeln!(
        o,
        "  blocks: every {:.0} ms from {:.2} s (first fix received) to {:.2} s (last fix): {} per scheme; schemes: {}",
        l.settings.pilot_period_s * 1e3,
        p.t_start,
        p.t_end,
        p.blocks,
        l.schemes.join(", ")
    );
    let _ = writeln!(
        o,
        "  SNR {} dB, GPS noise {} m, seed {}, predictor {:?}, FoV ±{}°, min range {} m, min elevation {}°",
        l.settings.snr_db,
        l.settings.gps_noise_m,
        l.settings.seed,
        l.settings.tracker.predictor,
        l.settings.fov_deg,
        l.settings.min_range_m,
        l.settings.tracker.min_elevation_deg
    );
    o
}

/// The per-scheme table's columns (their meanings: `uavbeam_core::legend`).
pub const COLUMNS: [&str; 12] = ["scheme", "blocks", "gain", "gain_p5", "SE", "SE_eff", "err_deg", "pilots", "rounds", "air_%", "fallback", "compute_us"];

/// The per-scheme table and the skip counts.
pub fn table_text(r: &ReplayResult) -> String {
    let mut o = String::new();
    let c = COLUMNS;
    let _ = writeln!(
        o,
        "{:<18} {:>7} {:>9} {:>8} {:>8} {:>8} {:>8} {:>7} {:>6} {:>8} {:>8} {:>10}",
        c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8], c[9], c[10], c[11]
    );
    for row in &r.rows {
        let _ = writeln!(
            o,
            "{:<18} {:>7} {:>9.5} {:>8.4} {:>8.3} {:>8.3} {:>8.3} {:>7.1} {:>6.2} {:>8.2} {:>8} {:>10.0}",
            row.scheme, row.blocks, row.gain_mean, row.gain_p5, row.se_mean, row.se_eff_mean, row.err_deg_mean, row.pilots_mean, row.rounds_mean, 100.0 * row.overhead_mean, row.fallbacks, row.compute_us_median
        );
    }
    for row in r.rows.iter().filter(|r| r.fallbacks > 0) {
        let why: Vec<String> = row.fallback_reasons.iter().map(|(k, n)| format!("{k} {n}")).collect();
        let _ = writeln!(o, "  {} fallbacks: {}", row.scheme, why.join(", "));
    }
    // What the beams rested on besides a trusted measurement (the integrity
    // checks' fallbacks — inconsistent, low-snr, … — are not rejections).
    for row in &r.rows {
        let other: Vec<String> = row.estimates.iter().filter(|(k, _)| k.as_str() != "measured").map(|(k, n)| format!("{k} {n}")).collect();
        if !other.is_empty() {
            let _ = writeln!(o, "  {} beams not on a measured estimate: {}", row.scheme, other.join(", "));
        }
    }
    let k = &r.skipped;
    let _ = writeln!(
        o,
        "blocks: {} per scheme; skipped {}: below min elevation {}, outside FoV {}, too close {}, dropout (no truth) {}, no fix yet {}, front end {}",
        r.blocks_total,
        k.total(),
        k.below_min_elevation,
        k.outside_fov,
        k.too_close,
        k.truth_gap,
        k.no_fix,
        k.front_end
    );
    let _ = writeln!(o, "{}", uavbeam_core::legend::legend(&COLUMNS));
    let _ = writeln!(o, "wall time {:.1} s", r.wall_s);
    o
}

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow::anyhow!("plot: {e}")
}

/// Mean gain per 1-s bin of run blocks: (bin start, mean).
pub fn per_second(blocks: &[BlockOut], t0: f64) -> Vec<(f64, f64)> {
    let mut bins: std::collections::BTreeMap<i64, (f64, u32)> = Default::default();
    for b in blocks.iter().filter(|b| b.gain.is_finite()) {
        let e = bins.entry(((b.t - t0).floor()) as i64).or_default();
        e.0 += b.gain;
        e.1 += 1;
    }
    bins.into_iter().map(|(s, (sum, n))| (t0 + s as f64, sum / n as f64)).collect()
}

/// Write summary.csv, gain_per_second.csv, track.svg and gain.svg.
pub fn write_all(dir: &Path, r: &ReplayResult, p: &Prepared, runs: &[SchemeRun]) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
    let mut files = Vec::new();
    let summary = dir.join("summary.csv");
    let mut s = String::from("scheme,blocks,gain_mean,gain_p5,se_mean,se_eff_mean,err_deg_mean,pilots_mean,rounds_mean,overhead_mean,iterations_mean,fallbacks,compute_us_median\n");
    for row in &r.rows {
        let _ = writeln!(
            s,
            "{},{},{:.6},{:.6},{:.5},{:.5},{:.5},{:.3},{:.3},{:.5},{:.4},{},{:.1}",
            row.scheme, row.blocks, row.gain_mean, row.gain_p5, row.se_mean, row.se_eff_mean, row.err_deg_mean, row.pilots_mean, row.rounds_mean, row.overhead_mean, row.iterations_mean, row.fallbacks, row.compute_us_median
        );
    }
    std::fs::write(&summary, s)?;
    files.push(summary);

    let series: Vec<(String, Vec<(f64, f64)>)> = runs.iter().map(|run| (run.row.scheme.clone(), per_second(&run.blocks, p.t_start))).collect();
    let per = dir.join("gain_per_second.csv");
    let mut keys: Vec<i64> = series.iter().flat_map(|(_, v)| v.iter().map(|(t, _)| (t - p.t_start).round() as i64)).collect();
    keys.sort_unstable();
    keys.dedup();
    let mut s = String::from("t_s");
    for (name, _) in &series {
        let _ = write!(s, ",{name}");
    }
    s.push('\n');
    let maps: Vec<std::collections::HashMap<i64, f64>> = series.iter().map(|(_, v)| v.iter().map(|(t, g)| ((t - p.t_start).round() as i64, *g)).collect()).collect();
    for k in &keys {
        let _ = write!(s, "{:.0}", p.t_start + *k as f64);
        for m in &maps {
            match m.get(k) {
                Some(g) => {
                    let _ = write!(s, ",{g:.6}");
                }
                None => s.push(','),
            }
        }
        s.push('\n');
    }
    std::fs::write(&per, s)?;
    files.push(per);

    let track = dir.join("track.svg");
    plot_track(&track, r, p).map_err(|e| anyhow::anyhow!("{}: {e}", track.display()))?;
    files.push(track);
    let gain = dir.join("gain.svg");
    plot_gain(&gain, r, p, runs, &series).map_err(|e| anyhow::anyhow!("{}: {e}", gain.display()))?;
    files.push(gain);
    Ok(files)
}

fn span(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v.filter(|x| x.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    if lo <= hi {
        let pad = ((hi - lo) * 0.05).max(0.5);
        (lo - pad, hi + pad)
    } else {
        (0.0, 1.0)
    }
}

/// Plan view of the track (site at the origin, boresight drawn) and height
/// above the site over time; the blocks that ran are highlighted.
fn plot_track(path: &Path, r: &ReplayResult, p: &Prepared) -> anyhow::Result<()> {
    let knots = p.truth.knots();
    let ran: Vec<f64> = Vec::new();
    let _ = ran;
    let root = SVGBackend::new(path, (1200, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (top, body) = root.split_vertically(36);
    top.draw_text(&format!("Replayed track: {}", short(&r.replay)), &("sans-serif", 18).into_font().color(&BLACK), (10, 8)).map_err(err)?;
    let (left, right) = body.split_horizontally(560);

    // Plan view, equal scales.
    let (xs, ys) = (span(knots.iter().map(|k| k.pos.x).chain([0.0])), span(knots.iter().map(|k| k.pos.y).chain([0.0])));
    let half = ((xs.1 - xs.0).max(ys.1 - ys.0)) / 2.0;
    let (cx, cy) = ((xs.0 + xs.1) / 2.0, (ys.0 + ys.1) / 2.0);
    let mut chart = ChartBuilder::on(&left)
        .caption("plan view (m from the GS array)", ("sans-serif", 14))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(cx - half..cx + half, cy - half..cy + half)
        .map_err(err)?;
    chart.configure_mesh().x_desc("east (m)").y_desc("north (m)").light_line_style(RGBColor(235, 235, 235)).draw().map_err(err)?;
    let min_el = r.settings.min_elevation_deg.to_radians().sin();
    let visible = |k: &super::truth::Knot| k.pos.norm() > 0.0 && k.pos.z / k.pos.norm() > min_el;
    chart
        .draw_series(knots.iter().filter(|k| !visible(k)).map(|k| Circle::new((k.pos.x, k.pos.y), 2, RGBColor(190, 190, 190).filled())))
        .map_err(err)?
        .label("below min elevation (on the ground)")
        .legend(|(x, y)| Circle::new((x + 8, y), 3, RGBColor(190, 190, 190).filled()));
    chart
        .draw_series(knots.iter().filter(|k| visible(k)).map(|k| Circle::new((k.pos.x, k.pos.y), 2, RGBColor(31, 119, 180).filled())))
        .map_err(err)?
        .label("fixes in view")
        .legend(|(x, y)| Circle::new((x + 8, y), 3, RGBColor(31, 119, 180).filled()));
    chart
        .draw_series(std::iter::once(TriangleMarker::new((0.0, 0.0), 8, RGBColor(214, 39, 40).filled())))
        .map_err(err)?
        .label("GS array")
        .legend(|(x, y)| TriangleMarker::new((x + 8, y), 5, RGBColor(214, 39, 40).filled()));
    let b = p.installation.boresight_enu();
    let bh = b.xy();
    if bh.norm() > 1e-6 {
        let l = half * 0.6;
        let d = bh / bh.norm() * l;
        chart
            .draw_series(std::iter::once(PathElement::new(vec![(0.0, 0.0), (d.x, d.y)], ShapeStyle { color: RGBColor(214, 39, 40).to_rgba(), filled: false, stroke_width: 2 })))
            .map_err(err)?
            .label(format!("boresight az {:.0}° el {:.0}°", p.installation.boresight_az_deg, p.installation.boresight_el_deg))
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], RGBColor(214, 39, 40)));
    }
    chart.configure_series_labels().position(SeriesLabelPosition::UpperLeft).label_font(("sans-serif", 11)).background_style(WHITE.mix(0.85)).border_style(RGBColor(180, 180, 180)).draw().map_err(err)?;

    // Height above the array and range over time.
    let ts = span(knots.iter().map(|k| k.t));
    let hs = span(knots.iter().flat_map(|k| [k.pos.z, k.pos.norm()]));
    let mut chart = ChartBuilder::on(&right)
        .caption("height above the array and range", ("sans-serif", 14))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(ts.0..ts.1, hs.0.min(0.0)..hs.1)
        .map_err(err)?;
    chart.configure_mesh().x_desc("log time (s)").y_desc("m").light_line_style(RGBColor(235, 235, 235)).draw().map_err(err)?;
    chart
        .draw_series(LineSeries::new(knots.iter().map(|k| (k.t, k.pos.z)), RGBColor(31, 119, 180)))
        .map_err(err)?
        .label("height")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], RGBColor(31, 119, 180)));
    chart
        .draw_series(LineSeries::new(knots.iter().map(|k| (k.t, k.pos.norm())), RGBColor(255, 127, 14)))
        .map_err(err)?
        .label("range")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], RGBColor(255, 127, 14)));
    chart.configure_series_labels().position(SeriesLabelPosition::UpperLeft).label_font(("sans-serif", 11)).background_style(WHITE.mix(0.85)).border_style(RGBColor(180, 180, 180)).draw().map_err(err)?;
    root.present().map_err(err)?;
    Ok(())
}

fn short(path: &str) -> &str {
    path.rsplit('/').next().unwrap_or(path)
}

/// How a scheme is drawn in the gain figure: its palette colour, marker
/// shape and line style (every registered scheme differs in all three).
fn scheme_style(name: &str) -> (RGBColor, crate::palette::Marker, crate::palette::Line) {
    let c = crate::palette::scheme(name).unwrap_or_else(|| crate::palette::label(name));
    let m = crate::palette::marker(name).unwrap_or(crate::palette::Marker::Circle);
    let l = crate::palette::line(name).unwrap_or(crate::palette::Line::Solid);
    (c, m, l)
}

/// Split a time series where consecutive points are more than `gap` apart
/// (no line is drawn across the parked or dropped-out stretches).
fn runs_of(pts: &[(f64, f64)], gap: f64) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    for &p in pts {
        match out.last_mut() {
            Some(run) if run.last().is_some_and(|q| p.0 - q.0 <= gap) => run.push(p),
            _ => out.push(vec![p]),
        }
    }
    out
}

/// Smallest gain loss drawn on the log axis (a scheme at G = 1 sits on it).
const LOSS_FLOOR: f64 = 1e-6;

/// Gain per second for every scheme (linear, then its loss 1 − G on a log
/// axis, where the schemes near G = 1 separate by decades), and a
/// block-level zoom on the 20 s where gps-only is worst (showing the
/// prediction between ~2.7 Hz fixes); one legend for the figure, each
/// scheme with its own colour, marker and line style.
fn plot_gain(path: &Path, r: &ReplayResult, p: &Prepared, runs: &[SchemeRun], series: &[(String, Vec<(f64, f64)>)]) -> anyhow::Result<()> {
    let (w, h) = (1200u32, 1180u32);
    let root = SVGBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (top, body) = root.split_vertically(36);
    top.draw_text(
        &format!("Achieved gain over the replayed flight ({}; SNR {} dB, GPS noise {} m, seed {})", short(&r.replay), r.settings.snr_db, r.settings.gps_noise_m, r.settings.seed),
        &("sans-serif", 16).into_font().color(&BLACK),
        (10, 8),
    )
    .map_err(err)?;
    let legend_rows = series.len().div_ceil(5).max(1) as u32;
    let (body, strip) = body.split_vertically(h - 36 - 20 * legend_rows - 20);
    let (upper, rest) = body.split_vertically(350);
    let (middle, lower) = rest.split_vertically(390);
    let ts = span(series.iter().flat_map(|(_, v)| v.iter().map(|x| x.0)));
    gain_panel(&upper, series, ts)?;
    loss_panel(&middle, series, ts)?;
    zoom_panel(&lower, p, runs, series)?;
    legend(&strip, series, w)?;
    root.present().map_err(err)?;
    Ok(())
}

/// A drawing area of the SVG figure.
type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

/// (a): the mean gain per second of every scheme.
fn gain_panel(area: &Area<'_>, series: &[(String, Vec<(f64, f64)>)], ts: (f64, f64)) -> anyhow::Result<()> {
    let gmin = series.iter().flat_map(|(_, v)| v.iter().map(|x| x.1)).fold(1.0f64, f64::min).max(0.0);
    let mut chart = ChartBuilder::on(area)
        .caption("(a) mean gain per second (blocks that ran)", ("sans-serif", 14))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(ts.0..ts.1, (gmin - 0.02).max(0.0)..1.005)
        .map_err(err)?;
    chart.configure_mesh().x_desc("log time (s)").y_desc("gain").light_line_style(RGBColor(235, 235, 235)).draw().map_err(err)?;
    // Baselines last, so they stay visible on top of the near-1 curves.
    for (name, pts) in series.iter().rev() {
        let (c, m, _) = scheme_style(name);
        chart.draw_series(pts.iter().map(|&(t, g)| crate::palette::marker_element(m, (t, g), 2, c))).map_err(err)?;
    }
    Ok(())
}

/// (b): the same seconds as loss 1 − G, log scale.
fn loss_panel(area: &Area<'_>, series: &[(String, Vec<(f64, f64)>)], ts: (f64, f64)) -> anyhow::Result<()> {
    let loss = |g: f64| (1.0 - g).max(LOSS_FLOOR);
    let lmax = series.iter().flat_map(|(_, v)| v.iter().map(|x| loss(x.1))).fold(LOSS_FLOOR * 10.0, f64::max).min(1.0);
    let mut chart = ChartBuilder::on(area)
        .caption(format!("(b) gain loss 1 − G per second, log scale (where the schemes near G = 1 separate; floor {LOSS_FLOOR:.0e})"), ("sans-serif", 14))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(ts.0..ts.1, (LOSS_FLOOR * 0.7..lmax * 1.5).log_scale())
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("log time (s)")
        .y_desc("1 − gain")
        .y_label_formatter(&|y: &f64| format!("{y:.0e}"))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(err)?;
    for (name, pts) in series.iter().rev() {
        let (c, m, line) = scheme_style(name);
        let style = ShapeStyle { color: c.mix(0.6), filled: false, stroke_width: 1 };
        for run in runs_of(&pts.iter().map(|&(t, g)| (t, loss(g))).collect::<Vec<_>>(), 1.5) {
            match line {
                crate::palette::Line::Solid => chart.draw_series(LineSeries::new(run, style)).map_err(err)?,
                crate::palette::Line::Dashed(a, b) => chart.draw_series(DashedLineSeries::new(run, a, b, style)).map_err(err)?,
            };
        }
        chart.draw_series(pts.iter().map(|&(t, g)| crate::palette::marker_element(m, (t, loss(g)), 2, c))).map_err(err)?;
    }
    Ok(())
}

/// The 20 s window with gps-only's lowest mean gain per second (the
/// replay's start when it has none that long).
fn worst_window(series: &[(String, Vec<(f64, f64)>)], t_start: f64) -> std::ops::Range<f64> {
    let gps = series.iter().find(|(n, _)| n == "gps-only").map(|(_, v)| v.clone()).unwrap_or_default();
    let start = (0..gps.len())
        .filter_map(|i| {
            let w: Vec<f64> = gps.iter().filter(|(t, _)| *t >= gps[i].0 && *t < gps[i].0 + 20.0).map(|x| x.1).collect();
            (w.len() >= 15).then(|| (gps[i].0, w.iter().sum::<f64>() / w.len() as f64))
        })
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|x| x.0)
        .unwrap_or(t_start);
    start..start + 20.0
}

/// (c): every block of gps-only and gpr-hybrid in [`worst_window`], with
/// ticks at the fixes received.
fn zoom_panel(area: &Area<'_>, p: &Prepared, runs: &[SchemeRun], series: &[(String, Vec<(f64, f64)>)]) -> anyhow::Result<()> {
    let window = worst_window(series, p.t_start);
    let shown: Vec<&SchemeRun> = runs.iter().filter(|r| r.row.scheme == "gps-only" || r.row.scheme == "gpr-hybrid").collect();
    let pts: Vec<(String, Vec<(f64, f64)>)> = shown.iter().map(|r| (r.row.scheme.clone(), r.blocks.iter().filter(|b| window.contains(&b.t) && b.gain.is_finite()).map(|b| (b.t, b.gain)).collect())).collect();
    let zmin = pts.iter().flat_map(|(_, v)| v.iter().map(|x| x.1)).fold(1.0f64, f64::min).max(0.0);
    let fixes: Vec<f64> = p.events.iter().filter_map(|(rx, e)| matches!(e, uavbeam_core::tracker::TrackerEvent::Fix(_)).then_some(*rx)).filter(|t| window.contains(t)).collect();
    let names: Vec<&str> = pts.iter().map(|(n, _)| n.as_str()).collect();
    let mut chart = ChartBuilder::on(area)
        .caption(format!("(c) every block of {}, {:.0}–{:.0} s (ticks: fixes received)", names.join(" and "), window.start, window.end), ("sans-serif", 14))
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(window.start..window.end, (zmin - 0.02).max(0.0)..1.005)
        .map_err(err)?;
    chart.configure_mesh().x_desc("log time (s)").y_desc("gain").light_line_style(RGBColor(235, 235, 235)).draw().map_err(err)?;
    let base = (zmin - 0.02).max(0.0);
    chart
        .draw_series(fixes.iter().map(|&t| PathElement::new(vec![(t, base), (t, base + (1.005 - base) * 0.04)], RGBColor(0, 0, 0))))
        .map_err(err)?;
    for (name, v) in &pts {
        let (c, _, line) = scheme_style(name);
        let style = ShapeStyle { color: c.to_rgba(), filled: false, stroke_width: 1 };
        for run in runs_of(v, 0.05) {
            match line {
                crate::palette::Line::Solid => chart.draw_series(LineSeries::new(run, style)).map_err(err)?,
                crate::palette::Line::Dashed(a, b) => chart.draw_series(DashedLineSeries::new(run, a, b, style)).map_err(err)?,
            };
        }
    }
    Ok(())
}

/// One legend for the three panels: colour, marker and line style.
fn legend(strip: &Area<'_>, series: &[(String, Vec<(f64, f64)>)], w: u32) -> anyhow::Result<()> {
    let col_w = (w as i32 - 40) / 5;
    for (i, (name, _)) in series.iter().enumerate() {
        let (c, m, line) = scheme_style(name);
        let (x, y) = (20 + (i % 5) as i32 * col_w, 10 + (i / 5) as i32 * 20);
        let style = ShapeStyle { color: c.to_rgba(), filled: false, stroke_width: 2 };
        match line {
            crate::palette::Line::Solid => strip.draw(&PathElement::new(vec![(x, y), (x + 30, y)], style)).map_err(err)?,
            crate::palette::Line::Dashed(a, b) => {
                let (a, b) = (a as i32, b as i32);
                let mut x0 = x;
                while x0 < x + 30 {
                    strip.draw(&PathElement::new(vec![(x0, y), ((x0 + a).min(x + 30), y)], style)).map_err(err)?;
                    x0 += a + b;
                }
            }
        }
        strip.draw(&crate::palette::marker_element(m, (x + 15, y), 4, c)).map_err(err)?;
        strip.draw_text(name, &("sans-serif", 13).into_font().color(&BLACK), (x + 40, y - 7)).map_err(err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #[test]
    fn utc_formatting() {
        assert_eq!(super::utc(0), "1970-01-01 00:00:00 UTC");
        assert_eq!(super::utc(1_436_056_003_484_195), "2015-07-05 00:26:43 UTC");
        assert_eq!(super::utc(951_782_400_000_000), "2000-02-29 00:00:00 UTC");
    }
}
