//! `uavbeam-sim demo --sites N --bus nats://…`: a corridor of N ground-station sites in one process, each its own `uavbeam gs` service with its own front-end emulator, sharing tracks over a real NATS server, and vehicles flying the corridor mission past them — who serves each vehicle, the handovers and the gain, live and in a summary.
use crate::demo::DemoOptions;
use crate::fleet::{spawn_vehicles, VehicleOptions};
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::Write;
use std::time::{Duration, Instant};
use tokio::net::UdpSocket;
use uavbeam_core::geodesy::LocalFrame;
use uavbeam_station::bus::BusOptions;
use uavbeam_station::config::{Config, HostPort, Site};
use uavbeam_station::publish::Line;
use uavbeam_station::service::{self, FrontEndSpec, ServiceOptions, Sockets};

/// Distance between neighbouring sites along the corridor (m).
pub const SPACING_M: f64 = 600.0;
/// The vehicles' speed along the corridor (km/h).
pub const SPEED_KMH: f64 = 150.0;

/// One site's share of the service.
#[derive(Debug, Clone, Serialize)]
pub struct SiteRow {
    pub site: String,
    pub east_m: f64,
    pub blocks_served: u64,
    pub gain_mean: f64,
}

/// One vehicle across the sites.
#[derive(Debug, Clone, Serialize)]
pub struct FleetRow {
    pub sysid: u8,
    pub blocks: u64,
    pub gain_mean: f64,
    /// Serving-site changes, and the most blocks without a serve at one.
    pub handovers: u64,
    pub max_handover_gap_blocks: u64,
    /// Pairs of blocks of different sites less than a block apart.
    pub double_served: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct SitesSummary {
    pub sites: Vec<SiteRow>,
    pub vehicles: Vec<FleetRow>,
    pub seconds: f64,
}

/// Run the corridor; `bus` must answer (a clear error otherwise).
pub async fn run_sites(o: DemoOptions, n: usize, bus: &str) -> anyhow::Result<SitesSummary> {
    anyhow::ensure!((2..=26).contains(&n), "--sites {n}: expected 2..=26");
    // Refuse before anything starts when no server answers.
    let probe = uavbeam_station::bus::connect(bus, "demo").await?;
    drop(probe);
    let cfg = Config::from_sources(None)?;
    let base = ServiceOptions::from_config(&cfg)?;
    let frame = LocalFrame::new(base.site).map_err(|e| anyhow::anyhow!("site: {e}"))?;
    let view = UdpSocket::bind("127.0.0.1:0").await?;
    let bucket = "uavbeam_demo".to_string();
    let mut gss = Vec::new();
    let (mut radios, mut truths) = (Vec::new(), Vec::new());
    let mut rows = Vec::new();
    for i in 0..n {
        let mut opts = base.clone();
        let east = SPACING_M * i as f64;
        opts.site = frame.to_geodetic(&nalgebra::Vector3::new(east, 0.0, 0.0));
        opts.scheme = o.scheme.clone();
        opts.frontend = FrontEndSpec::Sim { snr_db: o.snr_db, seed: o.seed + i as u64 };
        opts.tracker.nominal_snr_db = o.snr_db;
        opts.tracker.gps_sigma_h = o.gps_sigma;
        opts.stdout = false;
        // Two cores for every site: one worker each.
        opts.workers = 1;
        opts.publish_targets = vec![view.local_addr()?];
        opts.publish_targets.extend(o.publish.iter().copied());
        let id = format!("site-{}", (b'a' + i as u8) as char);
        opts.bus = Some(BusOptions { url: bus.to_string(), site: id.clone(), bucket: bucket.clone(), handover: cfg.bus.handover });
        let mavlink = UdpSocket::bind("127.0.0.1:0").await?;
        let truth = UdpSocket::bind("127.0.0.1:0").await?;
        radios.push(mavlink.local_addr()?);
        truths.push(truth.local_addr()?);
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let gs = tokio::spawn(service::run(opts, Sockets { mavlink, truth: Some(truth) }, async {
            let _ = stop_rx.await;
        }));
        gss.push((stop_tx, gs));
        rows.push(SiteRow { site: id, east_m: east, blocks_served: 0, gain_mean: 0.0 });
    }
    let hp = |a: std::net::SocketAddr| HostPort::parse(&a.to_string()).map_err(anyhow::Error::msg);
    // One radio, at the first site: the others track from its relay.
    let site0 = Site { lat_deg: base.site.lat_deg, lon_deg: base.site.lon_deg, alt_m: base.site.alt_m };
    let mut v = VehicleOptions::new(hp(radios[0])?, site0);
    v.truth = Some(hp(truths[0])?);
    v.truth_also = truths[1..].iter().map(|a| hp(*a)).collect::<anyhow::Result<_>>()?;
    v.vehicles = o.vehicles.max(1);
    v.seed = o.seed;
    v.bind_ip = Some("127.0.0.1".parse()?);
    v.params.gps.sigma_h_m = o.gps_sigma;
    v.params.egi.sigma_pos_h_m = o.egi_sigma;
    v.params.egi.sigma_att_deg = o.att_sigma_deg;
    let m = &mut v.params.mission;
    m.pattern = uavbeam_core::mission::PatternKind::Corridor;
    m.start_m = [0.0, 30.0];
    m.end_m = [SPACING_M * n as f64 + 2_000.0, 30.0];
    m.turn_back = false;
    m.speed_kmh = Some(SPEED_KMH);
    v.params.motion.initial_heading_deg = Some(0.0);
    v.params.motion.start_xy_min_m = 10.0;
    v.params.motion.start_xy_max_m = 20.0;
    let fleet = spawn_vehicles(v).await?;

    let t0 = Instant::now();
    let end = t0 + Duration::from_secs_f64(o.seconds);
    let mut buf = vec![0u8; 65536];
    // Per vehicle: (t_us, site, gain) of every served block.
    let mut served: BTreeMap<u8, Vec<(u64, String, Option<f64>)>> = BTreeMap::new();
    let mut next_print = t0 + Duration::from_secs(1);
    if o.live {
        eprintln!("demo: {n} sites {SPACING_M} m apart on {bus}, {} vehicle(s) flying the corridor east at {SPEED_KMH} km/h, scheme {}, {} s", o.vehicles.max(1), o.scheme, o.seconds);
    }
    while Instant::now() < end {
        let wait = next_print.min(end).saturating_duration_since(Instant::now());
        if let Ok(Ok(k)) = tokio::time::timeout(wait, view.recv(&mut buf)).await {
            for line in String::from_utf8_lossy(&buf[..k]).lines() {
                if let Ok(Line::Beam(b)) = Line::parse(line) {
                    served.entry(b.sysid).or_default().push((b.t_us, b.site.unwrap_or_default(), b.gain_achieved));
                }
            }
        }
        if Instant::now() >= next_print {
            if o.live {
                let mut err = std::io::stderr().lock();
                let since = uavbeam_station::link::tlog::unix_time_us().saturating_sub(1_000_000);
                for (sysid, s) in &served {
                    let last: Vec<_> = s.iter().filter(|x| x.0 >= since).collect();
                    let g: Vec<f64> = last.iter().filter_map(|x| x.2).collect();
                    let site = last.last().map_or("-", |x| x.1.as_str());
                    let _ = writeln!(err, "  t={:>5.1}s  vehicle {sysid:>3}  served by {site:<7} gain {:.4}  ({} blocks/s)", t0.elapsed().as_secs_f64(), g.iter().sum::<f64>() / g.len().max(1) as f64, last.len());
                }
            }
            next_print += Duration::from_secs(1);
        }
    }
    fleet.stop().await?;
    for (stop, gs) in gss {
        let _ = stop.send(());
        gs.await??;
    }
    let tp = base.pilot_period.as_micros() as u64;
    let mut vehicles = Vec::new();
    for (sysid, mut s) in served {
        s.sort_by_key(|x| x.0);
        let g: Vec<f64> = s.iter().filter_map(|x| x.2).collect();
        let (mut handovers, mut max_gap, mut double) = (0, 0, 0);
        for w in s.windows(2) {
            if w[1].1 != w[0].1 {
                handovers += 1;
                max_gap = max_gap.max(((w[1].0 - w[0].0) as f64 / tp as f64).round() as u64 - 1);
            }
        }
        for (i, x) in s.iter().enumerate() {
            double += s[i + 1..].iter().take_while(|y| y.0 < x.0 + tp - 50).filter(|y| y.1 != x.1).count() as u64;
        }
        for r in rows.iter_mut() {
            let mine: Vec<f64> = s.iter().filter(|x| x.1 == r.site).filter_map(|x| x.2).collect();
            r.blocks_served += s.iter().filter(|x| x.1 == r.site).count() as u64;
            r.gain_mean = mine.iter().sum::<f64>() / mine.len().max(1) as f64;
        }
        vehicles.push(FleetRow { sysid, blocks: s.len() as u64, gain_mean: g.iter().sum::<f64>() / g.len().max(1) as f64, handovers, max_handover_gap_blocks: max_gap, double_served: double });
    }
    Ok(SitesSummary { sites: rows, vehicles, seconds: o.seconds })
}

/// The summary as text.
pub fn summary_table(s: &SitesSummary) -> String {
    let mut out = format!("{:<8} {:>8} {:>14} {:>10}\n", "site", "east_m", "blocks_served", "gain_mean");
    for r in &s.sites {
        out += &format!("{:<8} {:>8.0} {:>14} {:>10.4}\n", r.site, r.east_m, r.blocks_served, r.gain_mean);
    }
    out += &format!("{:>5} {:>8} {:>10} {:>10} {:>15} {:>14}\n", "sysid", "blocks", "gain_mean", "handovers", "max_gap_blocks", "double_served");
    for v in &s.vehicles {
        out += &format!("{:>5} {:>8} {:>10.4} {:>10} {:>15} {:>14}\n", v.sysid, v.blocks, v.gain_mean, v.handovers, v.max_handover_gap_blocks, v.double_served);
    }
    out += "blocks_served: beam commands a site published; max_gap_blocks: most blocks without a serve at one handover; double_served: pairs of blocks of two sites less than a block apart.\n";
    out
}
