//! `uavbeam bench bus`: what one `nats-server` sustains for the multi-site bus — track-record renewals by compare-and-swap (1,000 vehicles × 10 Hz by default) against plain puts, and the latency of a beam command from publish to subscriber against loopback UDP, measured in the same run.
use serde::Serialize;
use std::time::{Duration, Instant};
use uavbeam_core::stats::percentile_sorted;
use uavbeam_core::handover::{decide, Action, Candidacy, Candidate, HandoverParams, SharedEstimate};
use uavbeam_station::bus::{owner, subjects};
use uavbeam_station::clock::unix_time_us;

/// Median, p99 and max of samples (µs).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Spread {
    pub n: usize,
    pub median_us: f64,
    pub p99_us: f64,
    pub max_us: f64,
}

/// Percentiles by the core's one definition ([`percentile_sorted`]).
fn spread(mut v: Vec<f64>) -> Spread {
    v.sort_by(f64::total_cmp);
    let (Some(median_us), Some(p99_us), Some(&max_us)) = (percentile_sorted(&v, 50.0), percentile_sorted(&v, 99.0), v.last()) else {
        return Spread::default();
    };
    Spread { n: v.len(), median_us, p99_us, max_us }
}

#[derive(Debug, Clone, Serialize)]
pub struct KvRow {
    /// "cas-renew" (what the sites do) or "put" (the baseline: no revision check).
    pub kind: &'static str,
    pub offered_per_s: f64,
    pub achieved_per_s: f64,
    pub errors: u64,
    pub conflicts: u64,
    /// One write's round trip.
    pub latency: Spread,
    /// Ticks that took longer than their period (the rate could not be held).
    pub late_ticks: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct BusBenchReport {
    pub url: String,
    pub vehicles: u32,
    pub rate_hz: f64,
    pub seconds: f64,
    pub kv: Vec<KvRow>,
    /// Beam-command lines, publish → subscriber (µs), and the same over loopback UDP.
    pub beam_latency_bus: Spread,
    pub beam_latency_udp: Spread,
    pub beam_lines_per_s: f64,
}

fn estimate() -> SharedEstimate {
    SharedEstimate { t_unix_us: 0, lat_deg: -35.36, lon_deg: 149.17, alt_m: 784.0, vel_ned_mps: [0.0, 27.0, 0.0], pos_sigma_m: 2.0, bearing_deg: 90.0, elevation_deg: 20.0, angle_std_deg: None, gain_pred: 0.999 }
}

/// Renew `vehicles` records `rate_hz` times a second for `seconds`, all of a
/// tick's writes together (as the ownership task does).
async fn kv_rate(store: &async_nats::jetstream::kv::Store, vehicles: u32, rate_hz: f64, seconds: f64, cas: bool) -> anyhow::Result<KvRow> {
    let p = HandoverParams::default();
    let keys: Vec<String> = (0..vehicles).map(|i| format!("v{}_{}", i / 256 + 1, i % 256)).collect();
    // The records (and revisions) to start from.
    let mut revs = Vec::with_capacity(keys.len());
    let mut records = Vec::with_capacity(keys.len());
    for k in &keys {
        let a = decide("bench", unix_time_us(), &Candidate { score_db: Some(10.0), estimate: estimate() }, None, &mut Candidacy::default(), &p);
        let Action::Create(r) = &a else { anyhow::bail!("no create") };
        let bytes = serde_json::to_vec(r)?;
        revs.push(store.put(k, bytes.into()).await?);
        records.push(r.clone());
    }
    let period = Duration::from_secs_f64(1.0 / rate_hz);
    let t0 = Instant::now();
    let (mut ok, mut errors, mut conflicts, mut late) = (0u64, 0u64, 0u64, 0u64);
    let mut lat = Vec::new();
    let mut next = Instant::now();
    let mut cand = vec![Candidacy::default(); keys.len()];
    while t0.elapsed().as_secs_f64() < seconds {
        let now = unix_time_us();
        let tick = Instant::now();
        let futs = keys.iter().enumerate().map(|(i, k)| {
            let a = decide("bench", now, &Candidate { score_db: Some(10.0), estimate: estimate() }, Some((&records[i], revs[i])), &mut Candidacy { last_write_us: None, ..cand[i] }, &p);
            let rec = match &a {
                Action::Update { record, .. } => record.clone(),
                _ => records[i].clone(),
            };
            async move {
                let s = Instant::now();
                let r = if cas {
                    owner::write(store, k, &a).await
                } else {
                    match store.put(k, serde_json::to_vec(&rec).unwrap_or_default().into()).await {
                        Ok(r) => owner::Written::Ok(r),
                        Err(e) => owner::Written::Failed(e.to_string()),
                    }
                };
                (r, rec, s.elapsed())
            }
        });
        let results = futures_util::future::join_all(futs).await;
        for (i, (r, rec, took)) in results.into_iter().enumerate() {
            lat.push(took.as_secs_f64() * 1e6);
            match r {
                owner::Written::Ok(rev) => {
                    ok += 1;
                    revs[i] = rev;
                    records[i] = rec;
                }
                owner::Written::Conflict => conflicts += 1,
                owner::Written::Failed(_) => errors += 1,
            }
        }
        cand.iter_mut().for_each(|c| c.last_write_us = Some(now));
        next += period;
        let now_i = Instant::now();
        if now_i > next {
            late += 1;
            next = now_i;
        } else {
            tokio::time::sleep(next - now_i).await;
        }
        let _ = tick;
    }
    let el = t0.elapsed().as_secs_f64();
    Ok(KvRow { kind: if cas { "cas-renew" } else { "put" }, offered_per_s: vehicles as f64 * rate_hz, achieved_per_s: ok as f64 / el, errors, conflicts, latency: spread(lat), late_ticks: late })
}

/// A beam command's size on the wire (what a site publishes every block).
fn beam_line(t_us: u64) -> String {
    let codes = vec!["3"; 64].join(",");
    format!("{{\"type\":\"beam\",\"schema\":3,\"t_us\":{t_us},\"sysid\":1,\"compid\":1,\"k\":1,\"scheme\":\"flank-track\",\"u\":0.1,\"v\":0.2,\"phase_codes\":[{codes}],\"site\":\"bench\"}}")
}

fn t_of(payload: &[u8]) -> Option<u64> {
    let s = std::str::from_utf8(payload).ok()?;
    let i = s.find("\"t_us\":")? + 7;
    s[i..].split(|c: char| !c.is_ascii_digit()).next()?.parse().ok()
}

async fn bus_latency(client: &async_nats::Client, lines_per_s: f64, seconds: f64) -> anyhow::Result<Spread> {
    use futures_util::StreamExt;
    let mut sub = client.subscribe("uavbeam.bench.beam.>").await?;
    client.flush().await?;
    let n = (lines_per_s * seconds) as usize;
    let pubc = client.clone();
    let sender = tokio::spawn(async move {
        let period = Duration::from_secs_f64(1.0 / lines_per_s);
        let mut next = Instant::now();
        for _ in 0..n {
            let _ = pubc.publish(subjects::beam("bench", uavbeam_core::vehicle::VehicleKey { sysid: 1, compid: 1 }), beam_line(unix_time_us()).into()).await;
            next += period;
            let now = Instant::now();
            if next > now {
                tokio::time::sleep(next - now).await;
            }
        }
        let _ = pubc.flush().await;
    });
    let mut lat = Vec::with_capacity(n);
    while lat.len() < n {
        match tokio::time::timeout(Duration::from_secs(2), sub.next()).await {
            Ok(Some(m)) => {
                if let Some(t) = t_of(&m.payload) {
                    lat.push(unix_time_us().saturating_sub(t) as f64);
                }
            }
            _ => break,
        }
    }
    let _ = sender.await;
    Ok(spread(lat))
}

fn udp_latency(lines_per_s: f64, seconds: f64) -> anyhow::Result<Spread> {
    let rx = std::net::UdpSocket::bind("127.0.0.1:0")?;
    rx.set_read_timeout(Some(Duration::from_secs(2)))?;
    let to = rx.local_addr()?;
    let n = (lines_per_s * seconds) as usize;
    let sender = std::thread::spawn(move || -> std::io::Result<()> {
        let tx = std::net::UdpSocket::bind("127.0.0.1:0")?;
        let period = Duration::from_secs_f64(1.0 / lines_per_s);
        let mut next = Instant::now();
        for _ in 0..n {
            tx.send_to(beam_line(unix_time_us()).as_bytes(), to)?;
            next += period;
            let now = Instant::now();
            if next > now {
                std::thread::sleep(next - now);
            }
        }
        Ok(())
    });
    let mut buf = vec![0u8; 65536];
    let mut lat = Vec::with_capacity(n);
    while lat.len() < n {
        let Ok(k) = rx.recv(&mut buf) else { break };
        if let Some(t) = t_of(&buf[..k]) {
            lat.push(unix_time_us().saturating_sub(t) as f64);
        }
    }
    let _ = sender.join();
    Ok(spread(lat))
}

/// Run the bus benchmark against the server at `url`.
pub fn run(url: &str, vehicles: u32, rate_hz: f64, seconds: f64, lines_per_s: f64) -> anyhow::Result<BusBenchReport> {
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build()?;
    rt.block_on(async {
        let client = uavbeam_station::bus::connect(url, "bench").await?;
        let js = async_nats::jetstream::new(client.clone());
        let bucket = format!("bench_{}", std::process::id());
        let store = owner::bucket(&js, &bucket).await?;
        let cas = kv_rate(&store, vehicles, rate_hz, seconds, true).await?;
        let put = kv_rate(&store, vehicles, rate_hz, seconds, false).await?;
        let _ = js.delete_stream(format!("KV_{bucket}")).await;
        let beam_latency_bus = bus_latency(&client, lines_per_s, seconds).await?;
        let beam_latency_udp = udp_latency(lines_per_s, seconds)?;
        Ok(BusBenchReport { url: url.to_string(), vehicles, rate_hz, seconds, kv: vec![cas, put], beam_latency_bus, beam_latency_udp, beam_lines_per_s: lines_per_s })
    })
}

impl BusBenchReport {
    pub fn table(&self) -> String {
        let mut s = format!("bus benchmark on {} ({} vehicles × {} Hz, {} s each)\n", self.url, self.vehicles, self.rate_hz, self.seconds);
        s += "writes      offered/s  achieved/s  errors  conflicts  late ticks  latency median / p99 / max (µs)\n";
        for r in &self.kv {
            s += &format!(
                "{:<10} {:>10.0} {:>11.0} {:>7} {:>10} {:>11}  {:.0} / {:.0} / {:.0}\n",
                r.kind, r.offered_per_s, r.achieved_per_s, r.errors, r.conflicts, r.late_ticks, r.latency.median_us, r.latency.p99_us, r.latency.max_us
            );
        }
        if let [cas, put] = &self.kv[..] {
            s += &format!("cas-renew / put: rate {:.2}, median latency {:.2}\n", cas.achieved_per_s / put.achieved_per_s.max(1e-9), cas.latency.median_us / put.latency.median_us.max(1e-9));
        }
        let (b, u) = (&self.beam_latency_bus, &self.beam_latency_udp);
        s += &format!(
            "beam command publish → subscriber at {:.0} lines/s: bus median {:.0} µs, p99 {:.0} µs ({} lines); loopback UDP median {:.0} µs, p99 {:.0} µs; ratio bus/UDP median {:.1}, p99 {:.1}\n",
            self.beam_lines_per_s, b.median_us, b.p99_us, b.n, u.median_us, u.p99_us, b.median_us / u.median_us.max(1e-9), b.p99_us / u.p99_us.max(1e-9)
        );
        s
    }
}
