//! `uavbeam-sim demo --sites N --bus nats://…`: a corridor of N ground-station sites in one process, each its own `uavbeam gs` service with its own front-end emulator, sharing tracks over a real NATS server, and vehicles flying the corridor mission past them — who serves each vehicle, the handovers and the gain, live and in a summary.
use crate::demo::{host_port, watch_beams, DemoOptions};
use crate::fleet::spawn_vehicles;
use serde::Serialize;
use std::collections::BTreeMap;
use std::io::Write;
use std::net::SocketAddr;
use tokio::net::UdpSocket;
use uavbeam_core::geodesy::LocalFrame;
use uavbeam_core::handover::HandoverParams;
use uavbeam_station::bus::BusOptions;
use uavbeam_station::config::Config;
use uavbeam_station::publish::BeamCommand;
use uavbeam_station::service::{self, ServiceOptions, Sockets};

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

/// A site's service task and the sender that stops it.
type SiteTask = (tokio::sync::oneshot::Sender<()>, tokio::task::JoinHandle<anyhow::Result<service::Summary>>);

/// The corridor's sites, started: their services, radio and truth addresses, and summary rows.
struct Corridor {
    gss: Vec<SiteTask>,
    radios: Vec<SocketAddr>,
    truths: Vec<SocketAddr>,
    rows: Vec<SiteRow>,
}

/// Start `n` sites [`SPACING_M`] apart east of the configured site, each
/// its own service on the bus with its own front end, all publishing to `view`.
async fn start_sites(o: &DemoOptions, n: usize, bus: &str, base: &ServiceOptions, handover: HandoverParams, view: SocketAddr) -> anyhow::Result<Corridor> {
    let frame = LocalFrame::new(base.site).map_err(|e| anyhow::anyhow!("site: {e}"))?;
    let bucket = "uavbeam_demo".to_string();
    let mut c = Corridor { gss: Vec::new(), radios: Vec::new(), truths: Vec::new(), rows: Vec::new() };
    for i in 0..n {
        let mut opts = o.service(base, o.seed + i as u64, view);
        let east = SPACING_M * i as f64;
        opts.site = frame.to_geodetic(&nalgebra::Vector3::new(east, 0.0, 0.0));
        // Two cores for every site: one worker each.
        opts.workers = 1;
        let id = format!("site-{}", (b'a' + i as u8) as char);
        opts.bus = Some(BusOptions { url: bus.to_string(), site: id.clone(), bucket: bucket.clone(), handover });
        let mavlink = UdpSocket::bind("127.0.0.1:0").await?;
        let truth = UdpSocket::bind("127.0.0.1:0").await?;
        c.radios.push(mavlink.local_addr()?);
        c.truths.push(truth.local_addr()?);
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let gs = tokio::spawn(service::run(opts, Sockets { mavlink, truth: Some(truth), metrics: None }, async {
            let _ = stop_rx.await;
        }));
        c.gss.push((stop_tx, gs));
        c.rows.push(SiteRow { site: id, east_m: east, blocks_served: 0, gain_mean: 0.0 });
    }
    Ok(c)
}

/// Per vehicle: (t_us, site, gain) of every served block.
type Served = BTreeMap<u8, Vec<(u64, String, Option<f64>)>>;

/// Collect the served blocks for `o.seconds`, with a line per vehicle per second when live.
async fn watch_served(o: &DemoOptions, view: &UdpSocket) -> Served {
    let on_beam = |served: &mut Served, b: BeamCommand| served.entry(b.sysid).or_default().push((b.t_us, b.site.unwrap_or_default(), b.gain_achieved));
    let each_second = |served: &mut Served, t: f64| {
        if !o.live {
            return;
        }
        let mut err = std::io::stderr().lock();
        let since = uavbeam_station::clock::unix_time_us().saturating_sub(1_000_000);
        for (sysid, s) in served.iter() {
            let last: Vec<_> = s.iter().filter(|x| x.0 >= since).collect();
            let g: Vec<f64> = last.iter().filter_map(|x| x.2).collect();
            let site = last.last().map_or("-", |x| x.1.as_str());
            let _ = writeln!(err, "  t={t:>5.1}s  vehicle {sysid:>3}  served by {site:<7} gain {:.4}  ({} blocks/s)", g.iter().sum::<f64>() / g.len().max(1) as f64, last.len());
        }
    };
    let mut served = Served::new();
    watch_beams(view, o.seconds, &mut served, on_beam, each_second).await;
    served
}

/// Who served each vehicle: handovers, gaps, double serves (blocks of `tp_us`), and each site's share.
fn fleet_rows(served: Served, rows: &mut [SiteRow], tp: u64) -> Vec<FleetRow> {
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
    vehicles
}

/// Run the corridor; `bus` must answer (a clear error otherwise).
pub async fn run_sites(o: DemoOptions, n: usize, bus: &str) -> anyhow::Result<SitesSummary> {
    anyhow::ensure!((2..=26).contains(&n), "--sites {n}: expected 2..=26");
    // Refuse before anything starts when no server answers.
    let probe = uavbeam_station::bus::connect(bus, "demo").await?;
    drop(probe);
    let cfg = Config::from_sources(None)?;
    let base = ServiceOptions::from_config(&cfg)?;
    let view = UdpSocket::bind("127.0.0.1:0").await?;
    let mut c = start_sites(&o, n, bus, &base, cfg.bus.handover, view.local_addr()?).await?;
    // One radio, at the first site: the others track from its relay.
    let mut v = o.vehicles(c.radios[0], c.truths[0], base.site)?;
    v.truth_also = c.truths[1..].iter().map(|a| host_port(*a)).collect::<anyhow::Result<_>>()?;
    v.params.fly_corridor(SPACING_M * n as f64 + 2_000.0, SPEED_KMH);
    let fleet = spawn_vehicles(v).await?;
    if o.live {
        eprintln!("demo: {n} sites {SPACING_M} m apart on {bus}, {} vehicle(s) flying the corridor east at {SPEED_KMH} km/h, scheme {}, {} s", o.vehicles.max(1), o.scheme, o.seconds);
    }
    let served = watch_served(&o, &view).await;
    fleet.stop().await?;
    for (stop, gs) in c.gss.drain(..) {
        let _ = stop.send(());
        gs.await??;
    }
    let vehicles = fleet_rows(served, &mut c.rows, base.pilot_period.as_micros() as u64);
    Ok(SitesSummary { sites: c.rows, vehicles, seconds: o.seconds })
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
