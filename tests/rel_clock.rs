//! Telemetry clocks (issue #13 part 1): one future-stamped frame, or a vehicle clock that steps and stays, must not blind the link for more than a second; sans-I/O through `LinkState::on_datagram`, plus one loopback run through the real service.
//!
//! Run: `cargo test --release --test rel_clock -- --nocapture`
//! (prints one `ROW |` line per case for docs/RELIABILITY.md).
mod support;

use mavlink::dialects::common::*;
use mavlink::MavHeader;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::net::SocketAddr;
use std::time::Duration;
use support::faults::{row, Mode, Proxy};
use support::station::*;
use uavbeam_station::link::codec::encode_v2;
use uavbeam_station::link::{LinkConfig, LinkEvent, LinkState};
use uavbeam_station::clock::unix_time_us;

const HONEST: &str = "10.0.0.1:14550";
const OTHER: &str = "10.0.0.9:14550";
/// Vehicle boot time at GS receive time 0, ms.
const BOOT0: i64 = 100_000;
/// When the fault is injected (GS time, ms).
const T_INJ: u64 = 10_000;
const T_END: u64 = 20_000;

fn addr(s: &str) -> SocketAddr {
    s.parse().unwrap()
}

fn gpi(t: u32) -> MavMessage {
    MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
        time_boot_ms: t,
        lat: -353_632_610,
        lon: 1_491_652_300,
        alt: 700_000,
        relative_alt: 100_000,
        hdg: u16::MAX,
        ..Default::default()
    })
}

fn att(t: u32) -> MavMessage {
    MavMessage::ATTITUDE(ATTITUDE_DATA { time_boot_ms: t, roll: 0.1, pitch: -0.05, yaw: 1.0, ..Default::default() })
}

fn frame(m: &MavMessage) -> Vec<u8> {
    encode_v2(MavHeader { system_id: 1, component_id: 1, sequence: 0 }, m, None).unwrap()
}

#[derive(Debug, Clone, Copy)]
enum Fault {
    /// One frame of this stream (`true` = attitude) stamped `ms` ahead, from another host.
    OneAhead { attitude: bool, ms: i64 },
    /// From `T_INJ` on, the vehicle clock reads `ms` more (− = stepped back), both streams.
    Step { ms: i64 },
    /// From `T_INJ` to `T_INJ + 3 s`, every frame stamped alternately +600 / +1400 ms
    /// (a clock that never settles: nothing to re-base on).
    Scrambled,
    /// For 5 s from `T_INJ`, another host sends ATTITUDE and positions at
    /// 50 Hz stamped a consistent `ms` off the vehicle clock, between the honest frames.
    Interleaved { ms: i64 },
}

struct Outcome {
    honest_after: usize,
    rejected_after: usize,
    /// Last rejected honest frame − injection time, ms (0: none rejected).
    recovery_ms: u64,
    counts: String,
    steps: u64,
    reboots: u64,
    /// Largest `rejecting_ms` and whether the status said "rejecting" (sampled every 100 ms).
    flagged: bool,
    max_rejecting_ms: u64,
    /// Status after the end.
    clock_at_end: &'static str,
}

/// Honest 20 Hz positions and 50 Hz attitude with 0–15 ms transit jitter
/// (seeded), and the fault.
fn run(fault: Fault, seed: u64) -> Outcome {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // (rx ms, honest, from, bytes)
    let mut frames: Vec<(u64, bool, &str, Vec<u8>)> = Vec::new();
    // `period`: the stream's, so a scrambled clock alternates within each stream.
    let vclock = |send: u64, period: u64, f: Fault| -> i64 {
        let shift = match f {
            Fault::Step { ms } if send >= T_INJ => ms,
            Fault::Scrambled if (T_INJ..T_INJ + 3000).contains(&send) => {
                if (send / period).is_multiple_of(2) {
                    600
                } else {
                    1400
                }
            }
            _ => 0,
        };
        BOOT0 + send as i64 + shift
    };
    for send in (1000..T_END).step_by(10) {
        if send.is_multiple_of(50) {
            let t = vclock(send, 50, fault) as u32;
            frames.push((send + rng.random_range(0..=15), true, HONEST, frame(&gpi(t))));
        }
        if send.is_multiple_of(20) {
            let t = vclock(send, 20, fault) as u32;
            frames.push((send + rng.random_range(0..=15), true, HONEST, frame(&att(t))));
        }
    }
    if let Fault::OneAhead { attitude, ms } = fault {
        let t = (vclock(T_INJ, 1, fault) + ms) as u32;
        let m = if attitude { att(t) } else { gpi(t) };
        frames.push((T_INJ, false, OTHER, frame(&m)));
    }
    if let Fault::Interleaved { ms } = fault {
        for send in (T_INJ..T_INJ + 5000).step_by(20) {
            let t = (vclock(send, 1, fault) + ms) as u32;
            // From the vehicle's own address (a modem-side injector: the
            // worst case, nothing tells them apart by source).
            frames.push((send + 7, false, HONEST, frame(&att(t))));
            frames.push((send + 9, false, HONEST, frame(&gpi(t))));
        }
    }
    frames.sort_by_key(|f| (f.0, !f.1));
    let mut s = LinkState::new(LinkConfig::default());
    let (mut honest_after, mut rejected_after, mut last_rejected) = (0, 0, None);
    let (mut flagged, mut max_rejecting_ms, mut next_status) = (false, 0, 0);
    for (rx, honest, from, bytes) in &frames {
        while next_status <= *rx {
            if let Some(v) = s.vehicle_status(Duration::from_millis(next_status)).first() {
                flagged |= v.clock == "rejecting";
                max_rejecting_ms = max_rejecting_ms.max(v.rejecting_ms);
            }
            next_status += 100;
        }
        let ev = s.on_datagram(Duration::from_millis(*rx), addr(from), bytes);
        if *honest && *rx >= T_INJ {
            honest_after += 1;
            if !ev.iter().any(|e| matches!(e, LinkEvent::Telemetry { .. })) {
                rejected_after += 1;
                last_rejected = Some(*rx);
            }
        }
    }
    let c = s.counters();
    let counts = c
        .rejected
        .iter()
        .filter(|(_, n)| **n > 0)
        .map(|(k, n)| format!("{k} {n}"))
        .collect::<Vec<_>>()
        .join(", ");
    let end = s.vehicle_status(Duration::from_millis(T_END + 20));
    Outcome {
        honest_after,
        rejected_after,
        recovery_ms: last_rejected.map_or(0, |r| r - T_INJ),
        counts: if counts.is_empty() { "nothing rejected".into() } else { counts },
        steps: c.clock_steps,
        reboots: c.reboots,
        flagged,
        max_rejecting_ms,
        clock_at_end: end.first().map_or("none", |v| v.clock),
    }
}

fn report(name: &str, injected: &str, o: &Outcome) {
    row(
        &format!("rel_clock: {name}"),
        injected,
        "",
        &format!(
            "{}; honest frames rejected after it {}/{}; clock steps {}; reboots {}; status flag {}",
            o.counts,
            o.rejected_after,
            o.honest_after,
            o.steps,
            o.reboots,
            if o.flagged { "raised" } else { "not raised" }
        ),
        &format!("recovery {} ms", o.recovery_ms),
    );
}

#[test]
fn one_future_stamped_frame_blinds_nothing() {
    for (name, attitude, ms) in [
        ("ATTITUDE +1.02 s", true, 1020),
        ("ATTITUDE +1.9 s", true, 1900),
        ("GLOBAL_POSITION_INT +1.5 s", false, 1500),
        ("ATTITUDE +1 h", true, 3_600_000),
    ] {
        let o = run(Fault::OneAhead { attitude, ms }, 1);
        report(&format!("one frame {name}"), &format!("one unsigned {name} ahead of the vehicle clock, from another host, at t = 10 s"), &o);
        assert_eq!(o.rejected_after, 0, "{name}: {}", o.counts);
        assert!(o.counts.contains("clock_ahead 1"), "{name}: {}", o.counts);
        assert_eq!((o.steps, o.reboots), (0, 0), "{name}");
        assert!(!o.flagged, "{name}");
    }
}

#[test]
fn one_frame_inside_the_jitter_margin_blocks_at_most_the_margin() {
    // 0.2 s ahead is within `ahead_margin` (0.25 s, radio jitter): accepted,
    // so honest frames stamped before it are `out_of_order` until the clock
    // passes it.
    let o = run(Fault::OneAhead { attitude: true, ms: 200 }, 1);
    report("one frame ATTITUDE +0.2 s (inside the jitter margin)", "one unsigned ATTITUDE +0.2 s ahead, from another host, at t = 10 s", &o);
    assert!(o.recovery_ms <= 250, "recovery {} ms ({})", o.recovery_ms, o.counts);
    assert_eq!((o.steps, o.reboots), (0, 0));
}

#[test]
fn one_frame_far_behind_is_a_reboot_that_blinds_nothing() {
    // More than `reboot_backstep` behind: the reboot path (immediate, as
    // before); the honest frames after it are taken up while the new time
    // base settles.
    let o = run(Fault::OneAhead { attitude: true, ms: -5000 }, 4);
    report("one frame ATTITUDE −5 s", "one unsigned ATTITUDE 5 s behind the vehicle clock, from another host, at t = 10 s", &o);
    assert_eq!((o.rejected_after, o.reboots, o.steps), (0, 1, 0), "{}", o.counts);
}

#[test]
fn consistent_frames_between_live_honest_ones_never_take_over() {
    for (name, ms) in [("+1.5 s", 1500), ("−1.5 s", -1500), ("−0.5 s", -500)] {
        let o = run(Fault::Interleaved { ms }, 5);
        report(&format!("injected clock {name} between honest frames"), &format!("from the vehicle's address: ATTITUDE + GLOBAL_POSITION_INT at 50 Hz for 5 s, stamped {name}"), &o);
        assert_eq!((o.rejected_after, o.steps, o.reboots), (0, 0, 0), "{name}: {}", o.counts);
    }
}

#[test]
fn a_clock_that_steps_and_stays_is_rebased_within_a_second() {
    for (name, ms) in [("back 1.5 s", -1500), ("forward 1.5 s", 1500), ("back 0.5 s", -500), ("forward 0.3 s", 300)] {
        let o = run(Fault::Step { ms }, 2);
        report(&format!("clock steps {name} and stays"), &format!("vehicle clock {ms:+} ms from t = 10 s, both streams"), &o);
        assert!(o.recovery_ms <= 1000, "{name}: recovery {} ms ({})", o.recovery_ms, o.counts);
        assert_eq!(o.reboots, 0, "{name}");
        assert!(!o.flagged, "{name}: flagged before recovery ({} ms)", o.max_rejecting_ms);
        assert_eq!(o.clock_at_end, "ok");
    }
}

#[test]
fn a_clock_that_never_settles_raises_the_flag_then_clears() {
    let o = run(Fault::Scrambled, 3);
    report("clock scrambled 3 s", "every frame stamped alternately +0.6 s / +1.4 s for 3 s", &o);
    assert!(o.flagged && o.max_rejecting_ms > 2000, "flag {} / {} ms ({})", o.flagged, o.max_rejecting_ms, o.counts);
    assert!(o.recovery_ms <= 3000 + 50, "recovery {} ms", o.recovery_ms);
    assert_eq!(o.clock_at_end, "ok");
}

/// Through the real service: one future-stamped ATTITUDE and one
/// GLOBAL_POSITION_INT do not stop the beams; a scrambled clock raises the
/// status flag while it lasts; a clock stepping back 1.5 s is re-based.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn loopback_future_frame_and_flag() {
    let mut o = options();
    o.status_period = Duration::from_millis(100);
    let gs = start(o).await;
    let pa = Proxy::start(gs.mavlink).await;
    let mut va = gs.vehicle_options(1, 1, 5);
    va.gcs = hp(pa.vehicle_side);
    let fleet = spawn(va).await;
    sleep_s(2.0).await;
    let gain = |from: u64, to: u64| {
        let g = gs.gains(1, from, to);
        (g.iter().sum::<f64>() / g.len().max(1) as f64, g.len())
    };
    let rates = |from: u64, to: u64| -> (f64, f64, usize) {
        let st = gs.status.lock().unwrap();
        let w: Vec<_> = st.iter().filter(|s| s.t_us >= from && s.t_us <= to).collect();
        let min_pos = w.iter().map(|s| s.rates.position_per_s).fold(f64::INFINITY, f64::min);
        let min_att = w.iter().map(|s| s.rates.attitude_per_s).fold(f64::INFINITY, f64::min);
        (min_pos, min_att, w.len())
    };
    let flag = |from: u64, to: u64| -> (bool, u64) {
        let st = gs.status.lock().unwrap();
        let mut raised = false;
        let mut longest = 0;
        for s in st.iter().filter(|s| s.t_us >= from && s.t_us <= to) {
            if let Some(v) = s.vehicles.iter().find(|v| v.sysid == 1) {
                raised |= v.clock == "rejecting";
                longest = longest.max(v.rejecting_ms);
            }
        }
        (raised, longest)
    };
    let clock_ahead = || support::faults::rejections(&gs.status).get("clock_ahead").copied().unwrap_or(0);

    // 1. Baseline, then one future-stamped ATTITUDE (+1.9 s) and one
    // GLOBAL_POSITION_INT (+1.5 s) from the vehicle's own address.
    let t0 = unix_time_us();
    sleep_s(1.5).await;
    let t1 = unix_time_us();
    let g = pa.last_gpi(1).expect("positions").1;
    pa.inject_msg(1, 1, &att(g.time_boot_ms + 1900)).await;
    pa.inject_msg(1, 1, &MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA { time_boot_ms: g.time_boot_ms + 1500, ..g })).await;
    sleep_s(2.0).await;
    let t2 = unix_time_us();
    let (g_before, n_before) = gain(t0, t1);
    let (g_after, n_after) = gain(t1, t2);
    let (pos, attr, lines) = rates(t1 + 200_000, t2);
    let ahead = clock_ahead();
    let (raised1, _) = flag(t1, t2);
    row(
        "rel_clock: loopback, one ATTITUDE +1.9 s and one GLOBAL_POSITION_INT +1.5 s",
        "two future-stamped frames through the vehicle's address",
        "",
        &format!("clock_ahead {ahead}; slowest status period after: positions {pos:.0}/s, attitude {attr:.0}/s ({lines} lines); flag {}", if raised1 { "raised" } else { "not raised" }),
        &format!("gain {g_after:.5} ({n_after} beams) vs before {g_before:.5} ({n_before})"),
    );

    // 2. A clock that never settles for 2.5 s: the flag is raised.
    pa.set_mode(Mode::ShiftTime([600, 1400]));
    let t3 = unix_time_us();
    sleep_s(2.5).await;
    pa.set_mode(Mode::Pass);
    let t4 = unix_time_us();
    sleep_s(1.0).await;
    let t5 = unix_time_us();
    let (raised2, longest2) = flag(t3, t4 + 100_000);
    let (cleared, _) = flag(t4 + 300_000, t5);
    let (pos5, att5, _) = rates(t4 + 300_000, t5);
    row(
        "rel_clock: loopback, clock scrambled 2.5 s",
        "proxy restamps every frame alternately +0.6 s / +1.4 s",
        "2.5 s",
        &format!("status clock \"rejecting\" {} (longest {longest2} ms); after: flag {}, positions {pos5:.0}/s, attitude {att5:.0}/s", if raised2 { "raised" } else { "not raised" }, if cleared { "still raised" } else { "cleared" }),
        &format!("gain after {:.5}", gain(t4 + 300_000, t5).0),
    );

    // 3. The clock steps back 1.5 s and stays.
    pa.set_mode(Mode::ShiftTime([-1500, -1500]));
    let t6 = unix_time_us();
    sleep_s(2.0).await;
    let t7 = unix_time_us();
    let first_ok = {
        let st = gs.status.lock().unwrap();
        st.iter().filter(|s| s.t_us > t6 + 100_000 && s.t_us <= t7).find(|s| s.rates.position_per_s > 0.0 && s.rates.attitude_per_s > 0.0).map(|s| s.t_us - t6)
    };
    let (raised3, _) = flag(t6, t7);
    let (pos7, att7, _) = rates(t6 + 1_100_000, t7);
    let (g7, n7) = gain(t6 + 1_100_000, t7);
    row(
        "rel_clock: loopback, clock steps back 1.5 s and stays",
        "proxy restamps every frame −1.5 s from here on",
        "",
        &format!("both rates > 0 again {} ms after the step (100 ms status periods); flag {}; from 1.1 s on: positions {pos7:.0}/s, attitude {att7:.0}/s", first_ok.map_or(-1, |d| (d / 1000) as i64), if raised3 { "raised" } else { "not raised" }),
        &format!("gain {g7:.5} ({n7} beams)"),
    );

    fleet.stop().await.unwrap();
    let _ = gs.stop().await;
    assert_eq!(ahead, 2, "both future-stamped frames rejected as clock_ahead");
    assert!(n_after > 20 && g_after >= 0.99 * g_before, "gain {g_after} ({n_after}) vs {g_before} ({n_before})");
    assert!(pos > 0.0 && attr > 0.0 && !raised1, "telemetry after the future frames: pos {pos}/s att {attr}/s flag {raised1}");
    assert!(raised2 && longest2 > 1000, "flag during the scrambled clock: {raised2} {longest2} ms");
    assert!(!cleared && pos5 > 0.0 && att5 > 0.0, "after the scrambled clock: flag {cleared}, {pos5}/s {att5}/s");
    assert!(first_ok.is_some_and(|d| d <= 1_100_000), "step back: rates again after {first_ok:?} µs");
    assert!(pos7 > 0.0 && att7 > 0.0 && n7 > 20, "after the step: {pos7}/s {att7}/s, {n7} beams");
}
