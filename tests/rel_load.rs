//! Load: a flood of junk datagrams while tracking, against a clean twin GS (bounded memory under sysid churn is in tests/rel_memory.rs).
//!
//! Run: `cargo test --release --test rel_load -- --nocapture`
mod support;

use support::station::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use support::faults::*;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use uavbeam_station::clock::unix_time_us;

/// Send junk to `to` at `rate` datagrams/s from another local port until `stop`.
fn flood(to: std::net::SocketAddr, rate: u64, stop: Arc<AtomicBool>, sent: Arc<AtomicU64>) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        // A pool of junk: random bytes, and random bytes behind a MAVLink 2
        // start marker (so the framing code works, not only the noise path).
        let pool: Vec<Vec<u8>> = (0..1024)
            .map(|i| {
                let len = rng.random_range(20..120);
                let mut d: Vec<u8> = (0..len).map(|_| rng.random::<u8>()).collect();
                if i % 2 == 0 {
                    d[0] = 0xFD;
                }
                d
            })
            .collect();
        let t0 = Instant::now();
        let mut n = 0u64;
        while !stop.load(Ordering::Relaxed) {
            let due = (t0.elapsed().as_secs_f64() * rate as f64) as u64;
            while n < due {
                let _ = sock.send_to(&pool[(n % 1024) as usize], to);
                n += 1;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        sent.store(n, Ordering::Relaxed);
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn junk_flood_of_100k_datagrams_per_s_does_not_hurt_tracking() {
    let mut o = options();
    o.status_period = Duration::from_millis(200);
    let clean = start(o.clone()).await;
    let gs = start(o).await;
    let fc = spawn(clean.vehicle_options(1, 1, 5)).await;
    let fa = spawn(gs.vehicle_options(1, 1, 5)).await;
    sleep_s(1.5).await;
    let (stop, sent) = (Arc::new(AtomicBool::new(false)), Arc::new(AtomicU64::new(0)));
    let t0 = unix_time_us();
    let before = rejections(&gs.status);
    let h = flood(gs.mavlink, 100_000, stop.clone(), sent.clone());
    sleep_s(5.0).await;
    stop.store(true, Ordering::Relaxed);
    h.join().unwrap();
    let t1 = unix_time_us();
    let secs = (t1 - t0) as f64 * 1e-6;
    sleep_s(0.5).await;
    let d = delta(&before, &rejections(&gs.status));
    let rates: Vec<f64> = gs.status.lock().unwrap().iter().filter(|s| s.t_us > t0 + 500_000 && s.t_us < t1).map(|s| s.rates.datagrams_per_s).collect();
    fc.stop().await.unwrap();
    fa.stop().await.unwrap();
    let (bc, ba) = (clean.beams.lock().unwrap().clone(), gs.beams.lock().unwrap().clone());
    let (err, n) = gs.max_error(1, t0, t1);
    let sc = clean.stop().await;
    let sa = gs.stop().await;
    let (hc, ha) = (&sc.vehicles[0], &sa.vehicles[0]);
    let (gc, _) = window_gain(&bc, 1, t0, t1);
    let (ga, na) = window_gain(&ba, 1, t0, t1);
    let sent = sent.load(Ordering::Relaxed);
    let junk_seen: u64 = d.values().sum();
    let mean_rate = rates.iter().sum::<f64>() / rates.len().max(1) as f64;
    eprintln!("clean {sc:?}\nflooded {sa:?}\n{d:?}");
    row(
        "rel_load: junk flood",
        "random datagrams (20–120 B, half behind a 0xFD marker) from another local port",
        &format!("{sent} in {secs:.1} s = {:.0}/s", sent as f64 / secs),
        &format!("{junk_seen} junk regions rejected ({:.0} % of sent; GS read {mean_rate:.0} datagrams/s); honest msgs used {} vs clean {}", 100.0 * junk_seen as f64 / sent as f64, ha.msgs_in, hc.msgs_in),
        &format!("gain {ga:.5} ({na} beams) vs clean {gc:.5}; |uv err| ≤ {err:.4}; misses {} vs clean {} ({} vs {} blocks)", ha.deadline_misses, hc.deadline_misses, ha.block.blocks, hc.block.blocks),
    );
    assert!(sent as f64 / secs > 80_000.0, "flood rate {}", sent as f64 / secs);
    assert!(ga >= 0.99 * gc, "gain {ga} vs {gc}");
    assert!(n > 300 && err < 0.01, "{err} over {n}");
    assert!(ha.msgs_in as f64 >= 0.9 * hc.msgs_in as f64, "honest telemetry lost under the flood: {} vs {}", ha.msgs_in, hc.msgs_in);
    let tol = (hc.block.blocks / 50).max(5);
    assert!(ha.deadline_misses <= hc.deadline_misses + tol, "misses {} vs clean {}", ha.deadline_misses, hc.deadline_misses);
}
