//! Bounded memory while an unbounded stream of new sysids comes and goes (its own test binary, so the RSS it reads is the GS's and nothing else's).
//!
//! Run: `cargo test --release --test rel_memory -- --nocapture`
mod support;

use support::station::*;
use mavlink::dialects::common::*;
use support::faults::*;
use std::time::Duration;

fn rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmRSS:")).and_then(|l| l.split_whitespace().nth(1)?.parse().ok()))
        .unwrap_or(0)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn memory_stays_bounded_for_any_number_of_sysids() {
    let mut o = options();
    // Fast churn: lost after 5 × 4 ms, forgotten after 40 ms; table of 64.
    o.link.heartbeat_period = Duration::from_millis(4);
    o.link.evict_after = Duration::from_millis(40);
    o.status_period = Duration::from_millis(100);
    let (lat, lon, alt) = (o.site.lat_deg, o.site.lon_deg, o.site.alt_m);
    let gs = start(o).await;
    let sock = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let key = |i: u32| ((i % 255) as u8 + 1, (i / 255 % 256) as u8);
    let send_keys = |from: u32, to: u32| {
        let sock = &sock;
        let gs = gs.mavlink;
        async move {
            for i in from..to {
                let (sysid, compid) = key(i);
                let m = GLOBAL_POSITION_INT_DATA { time_boot_ms: 1000, lat: ((lat + 0.001) * 1e7) as i32, lon: (lon * 1e7) as i32, alt: ((alt + 100.0) * 1e3) as i32, relative_alt: 100_000, hdg: u16::MAX, ..Default::default() };
                let _ = sock.send_to(&frame(sysid, compid, 0, &MavMessage::GLOBAL_POSITION_INT(m)), gs).await;
                if i % 15 == 14 {
                    tokio::time::sleep(Duration::from_millis(10)).await;
                }
            }
        }
    };
    send_keys(0, 1_000).await;
    sleep_s(0.5).await;
    let rss_a = rss_kib();
    send_keys(1_000, 10_000).await;
    sleep_s(0.5).await;
    let rss_b = rss_kib();
    let status = gs.status.lock().unwrap().last().cloned().unwrap();
    let max_live = gs.status.lock().unwrap().iter().map(|s| s.vehicles.len()).max().unwrap_or(0);
    let s = gs.stop().await;
    let grown = rss_b as f64 - rss_a as f64;
    row(
        "rel_load: sysid churn, bounded memory",
        "GLOBAL_POSITION_INT from 10 000 distinct (sysid, compid), each once, ~1 300/s",
        "10 000 keys; table 64, lost after 20 ms, evicted after 40 ms",
        &format!("≤ {max_live} vehicles live at once; {} in the final summary ({} table_full)", s.vehicles.len(), status.rejections["table_full"]),
        &format!("RSS {rss_a} KiB after 1 000 keys → {rss_b} KiB after 10 000 ({:+.1} KiB per 1 000 keys)", grown / 9.0),
    );
    assert!(max_live <= 64);
    assert!(s.vehicles.len() <= 64 + uavbeam_station::service::MAX_FINISHED_SUMMARIES, "summary bounded: {}", s.vehicles.len());
    assert!(grown < 8_000.0, "RSS grew by {grown} KiB over 9 000 new keys");
}
