//! `--plain`: one block of `key=value` lines per interval, for logs and scripts.
//! The first line of a block starts with `t=` (seconds since the monitor started) and
//! describes the GS; one `vehicle=` line per vehicle follows, then one `link_name=` line
//! per MAVLink link the GS reports. Missing numbers print as `-`; a stale GS or vehicle
//! prints `no-data` instead of numbers. Angles are named by frame: `az_array_deg` /
//! `el_array_deg` in the array frame, `bearing_deg` / `elevation_deg` seen from the site.
use crate::state::{BeamView, MonitorView, SiteView, VehicleView};
use uavbeam_station::publish::LinkLine;
use std::fmt::Write as _;

fn opt(x: Option<f64>, prec: usize) -> String {
    match x {
        Some(v) if v.is_finite() => format!("{v:.prec$}"),
        _ => "-".into(),
    }
}

fn num(x: f64, prec: usize) -> String {
    opt(Some(x), prec)
}

/// A value safe for `key=value` splitting: no whitespace, never empty.
fn word(s: &str) -> String {
    if s.is_empty() {
        "-".into()
    } else {
        s.split_whitespace().collect::<Vec<_>>().join("_")
    }
}

/// Render a view as text lines (each ends with a newline).
pub fn render(view: &MonitorView) -> String {
    let mut o = String::new();
    gs_line(&mut o, view);
    for s in &view.gs.sites {
        site_line(&mut o, s);
    }
    for v in &view.vehicles {
        vehicle_line(&mut o, v);
    }
    for l in view.gs.status.iter().flat_map(|s| &s.links) {
        link_line(&mut o, l);
    }
    o
}

/// The block's first line: the monitor's time and the GS.
fn gs_line(o: &mut String, view: &MonitorView) {
    let g = &view.gs;
    let _ = write!(o, "t={:.1}", view.now);
    match &g.status {
        Some(s) => {
            let r = &s.rates;
            let rej = if s.rejections.is_empty() { "none".to_string() } else { s.rejections.iter().map(|(k, n)| format!("{k}:{n}")).collect::<Vec<_>>().join(",") };
            let _ = write!(
                o,
                " gs=up status_age_s={} uptime_s={:.1} datagrams_per_s={:.1} frames_per_s={:.1} position_per_s={:.1} attitude_per_s={:.1} rejected_per_s={:.1} blocks_per_s={:.1} pilots_per_s={:.1} pilot_airtime={:.4} deadline_misses={} publish_errors={} rejected={} links={}",
                opt(g.status_age_s, 1),
                s.uptime_s,
                r.datagrams_per_s, r.frames_per_s, r.position_per_s, r.attitude_per_s, r.rejected_per_s, r.blocks_per_s, r.pilots_per_s, r.pilot_airtime, s.deadline_misses, s.publish_errors, rej, s.links.len()
            );
            if let Some(a) = &g.air {
                let _ = write!(o, " rf_chains={} air_pilots={:.4} air_data={:.4} air_idle={:.4} air_refused={}", a.rf_chains, a.pilots, a.data, a.idle, a.vehicles_refused);
            }
        }
        None => {
            let _ = write!(o, " gs=no-data status_age_s={}", opt(g.status_age_s, 1));
        }
    }
    let _ = writeln!(o, " restarts={} vehicles={} live={} lines={} bad_lines={}", g.restarts, view.vehicles.len(), view.vehicles.iter().filter(|v| v.data.is_some()).count(), g.lines, g.bad_lines);
}

/// One site of the fleet (`--bus`).
fn site_line(o: &mut String, s: &SiteView) {
    let _ = writeln!(
        o,
        "site={} live={} status_age_s={:.1} uptime_s={:.1} bus={} serving={} standby={} handovers_in={} handovers_out={} takeovers={} deadline_misses={}",
        word(&s.site), s.live, s.status_age_s, s.uptime_s, if s.connected { "connected" } else { "disconnected" }, s.serving, s.standby, s.handovers_in, s.handovers_out, s.takeovers, s.deadline_misses
    );
}

/// One vehicle: its link, then its beam numbers or `no-data`.
fn vehicle_line(o: &mut String, v: &VehicleView) {
    let _ = write!(
        o,
        "vehicle={}/{}{} link={} silent_ms={} via={} seq_lost={} loss={} position_per_s={} attitude_per_s={}",
        v.sysid,
        v.compid,
        match (&v.site, &v.owner) {
            (None, None) => String::new(),
            (site, owner) => format!(" site={} owner={} lease_age_ms={}", word(site.as_deref().unwrap_or("-")), word(owner.as_deref().unwrap_or("-")), v.lease_age_ms.map_or("-".into(), |a| a.to_string())),
        },
        v.link.as_deref().unwrap_or("-"),
        v.silent_ms.map_or("-".into(), |s| s.to_string()),
        word(v.via.as_deref().unwrap_or("")),
        v.seq_lost.map_or("-".into(), |s| s.to_string()),
        opt(v.loss, 4),
        opt(v.position_per_s, 1),
        opt(v.attitude_per_s, 1),
    );
    if !v.flags.is_empty() {
        let _ = write!(o, " flags={}", v.flags.join(","));
    }
    if let Some(c) = v.calibration.as_ref().filter(|c| c.fits > 0) {
        let _ = write!(
            o,
            " cal_offset_enu_m={:.2},{:.2},{:.2} cal_latency_ms={:.0} cal_mount_deg={:.2},{:.2},{:.2} cal_mount_sigma_deg={:.2},{:.2},{:.2} cal_nis={:.2} cal_fits={}",
            c.offset_enu_m[0], c.offset_enu_m[1], c.offset_enu_m[2], c.latency_ms, c.mount_deg[0], c.mount_deg[1], c.mount_deg[2],
            c.mount_sigma_deg[0], c.mount_sigma_deg[1], c.mount_sigma_deg[2], c.nis, c.fits
        );
    }
    match &v.data {
        Some(b) => beam_fields(o, v, b),
        None => {
            let _ = writeln!(o, " no-data beam_age_s={}", opt(v.beam_age_s, 1));
        }
    }
}

/// The beam numbers of a live vehicle (the rest of its line).
fn beam_fields(o: &mut String, v: &VehicleView, b: &BeamView) {
    let c = &b.command;
    let _ = writeln!(
        o,
        " scheme={} k={} beam_age_s={} beam_commands_per_s={:.1} gps_age_ms={} range_m={} alt_m={} lat_deg={} lon_deg={} enu_m={},{},{} u={:.4} v={:.4} az_array_deg={:.2} el_array_deg={:.2} bearing_deg={:.2} elevation_deg={:.2} gain_pred={} estimate={} gain={} gain_1s={} se_pred={} se={} se_eff={} share={} throughput={} pilots={} rounds={} overhead={} iterations={} compute_us={}",
        c.scheme,
        c.k,
        opt(v.beam_age_s, 2),
        b.beam_commands_per_s,
        opt(c.gps_age_ms, 0),
        num(b.range_m, 1),
        num(c.alt_m, 1),
        num(c.lat_deg, 7),
        num(c.lon_deg, 7),
        num(c.enu_m[0], 1),
        num(c.enu_m[1], 1),
        num(c.enu_m[2], 1),
        c.u,
        c.v,
        c.az_array_deg,
        c.el_array_deg,
        c.bearing_deg,
        c.elevation_deg,
        opt(c.gain_pred, 4),
        c.estimate.as_deref().unwrap_or("-"),
        opt(c.gain_achieved, 4),
        opt(b.gain_mean_1s, 4),
        opt(c.se_pred, 2),
        opt(c.se_achieved, 2),
        opt(b.se_eff, 2),
        opt(c.share, 4),
        opt(c.throughput, 3),
        c.pilots,
        c.rounds.map_or("-".into(), |r| r.to_string()),
        opt(c.overhead, 4),
        c.iterations,
        opt(c.compute_us, 0),
    );
}

/// One MAVLink link the GS reports.
fn link_line(o: &mut String, l: &LinkLine) {
    let _ = writeln!(
        o,
        "link_name={} kind={} state={} peers={} frames_in={} frames_out={} bytes_in={} errors={} seq_lost={} loss={}",
        word(&l.name),
        word(&l.kind),
        word(&l.state),
        l.peers,
        l.frames_in,
        l.frames_out,
        l.bytes_in,
        l.errors,
        l.seq_lost,
        num(l.loss, 4)
    );
}

/// Parse a `key=value` line back into pairs (for scripts and tests).
pub fn fields(line: &str) -> std::collections::BTreeMap<String, String> {
    line.split_whitespace()
        .filter_map(|kv| kv.split_once('=').map(|(k, v)| (k.to_string(), v.to_string())).or_else(|| Some((kv.to_string(), String::new()))))
        .collect()
}
