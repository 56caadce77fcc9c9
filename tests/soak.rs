//! A 3-minute soak: `uavbeam gs` as its own process (the real binary), 8 simulated vehicles flying the default loiter, the tlog rotated at 1 MB; no frame lost across the rotated files, memory flat after the first minute, deadline misses ≤ 0.1 %, gain ≥ 0.999.
use std::time::Duration;
use uavbeam_sim::soak::{run, SoakOptions};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn three_minute_soak_with_8_vehicles() {
    let dir = std::env::temp_dir().join(format!("uavbeam-soak-test-{}", std::process::id()));
    let mut o = SoakOptions::new(env!("CARGO_BIN_EXE_uavbeam").into(), dir.clone(), 8, Duration::from_secs(180));
    o.tlog_rotate = Some("1MB".into());
    o.seed = 17;
    let r = run(&o).await.expect("soak");
    eprintln!(
        "soak: frames sent {} / in tlog {} in {} files; RSS {} → {} KiB ({:+.2} %); fds {} → {}; misses {} of {} blocks ({:.4} %); gain {:.5}; pilots/block {:.3}",
        r.frames_sent, r.frames_in_tlog, r.tlog_files.len(), r.rss_base_kib, r.rss_max_kib, r.rss_growth * 100.0, r.fds_first, r.fds_max,
        r.deadline_misses, r.blocks, r.miss_fraction * 100.0, r.gain_mean, r.pilots_per_block
    );
    assert_eq!(r.gs_exit, None, "the GS stopped early");
    // ≈ 71 frames/s per vehicle for 180 s.
    assert!(r.frames_sent > 8 * 60 * 180, "only {} frames sent", r.frames_sent);
    assert_eq!(r.frames_lost, 0, "sent {} but the tlog files hold {}", r.frames_sent, r.frames_in_tlog);
    assert!(r.tlog_files.len() >= 3, "1 MB rotation left {:?}", r.tlog_files);
    for f in &r.tlog_files {
        assert!(std::fs::metadata(f).expect("tlog").len() <= 1_000_000, "{f} over the rotation size");
    }
    assert!(r.samples.len() >= 17, "{} samples in 3 min", r.samples.len());
    assert!(r.rss_base_kib > 0 && r.rss_growth < 0.10, "RSS {} → {} KiB after the first minute", r.rss_base_kib, r.rss_max_kib);
    assert!(r.fds_max <= r.fds_first + 2, "fds {} → {}", r.fds_first, r.fds_max);
    // One block per vehicle per T_p = 10 ms, less the start-up.
    assert!(r.blocks > 8 * 90 * 180, "only {} blocks", r.blocks);
    assert!(r.miss_fraction <= 0.001, "{} misses in {} blocks", r.deadline_misses, r.blocks);
    assert!(r.gain_mean >= 0.999, "gain {}", r.gain_mean);
    let last = r.samples.last().expect("samples");
    assert!(last.gs_uptime_s > 170.0 && last.flight_time_s_max > 170.0, "uptime {} s, flight time {} s", last.gs_uptime_s, last.flight_time_s_max);
    assert!(dir.join("soak.svg").exists() && dir.join("soak.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}
