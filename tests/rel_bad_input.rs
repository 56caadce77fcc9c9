//! Bad-input matrix against the running service: two ground stations run side by side with the same simulated vehicle (same seed, same front-end seed): a clean one and an attacked one.
//! Each phase injects one kind of bad input into the attacked GS; the test checks that
//! it was counted under its reason, that nothing panicked, and that the honest
//! vehicle's achieved gain over the phase stays within 1 % of the clean GS's over the
//! same wall-clock window.
//!
//! Run: `cargo test --release --test rel_bad_input -- --nocapture`
//! (prints one `ROW |` line per phase for docs/RELIABILITY.md).
mod support;

use support::station::*;
use mavlink::dialects::common::*;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use support::faults::*;
use std::collections::BTreeMap;
use std::time::Duration;
use uavbeam_station::clock::unix_time_us;

const HONEST: u8 = 1;

struct Phase {
    name: &'static str,
    injected: String,
    t0: u64,
    t1: u64,
    d: BTreeMap<String, u64>,
}

/// Send `frames` paced at about 2 000 datagrams/s (well below what the GS
/// handles, so counts are exact even on a loaded machine).
async fn paced(p: &Proxy, frames: &[Vec<u8>]) {
    for (i, f) in frames.iter().enumerate() {
        p.inject(f).await;
        if i % 20 == 19 {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    }
}

async fn paced_from(sock: &tokio::net::UdpSocket, to: std::net::SocketAddr, frames: &[Vec<u8>]) {
    for (i, f) in frames.iter().enumerate() {
        let _ = sock.send_to(f, to).await;
        if i % 20 == 19 {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    }
}

fn gpi_msg(m: GLOBAL_POSITION_INT_DATA) -> MavMessage {
    MavMessage::GLOBAL_POSITION_INT(m)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_input_matrix() {
    let mut o = options();
    o.status_period = Duration::from_millis(100);
    // Link loss after 5 × 200 ms (the sysid-change case waits for it).
    o.link.heartbeat_period = Duration::from_millis(200);
    let clean = start(o.clone()).await;
    let gs = start(o).await;
    let pc = Proxy::start(clean.mavlink).await;
    let pa = Proxy::start(gs.mavlink).await;
    let mut vc = clean.vehicle_options(HONEST, 1, 5);
    vc.gcs = hp(pc.vehicle_side);
    let mut va = gs.vehicle_options(HONEST, 1, 5);
    va.gcs = hp(pa.vehicle_side);
    // A second vehicle (sysid 5) that will change its sysid to 6 mid-flight;
    // its truth is rewritten too, so the emulator knows vehicle 6.
    let pchg = Proxy::start(gs.mavlink).await;
    let tchg = Proxy::start(gs.truth_relay).await;
    let mut vchg = gs.vehicle_options(5, 1, 8);
    vchg.gcs = hp(pchg.vehicle_side);
    vchg.truth = Some(hp(tchg.vehicle_side));
    let fc = spawn(vc).await;
    let fa = spawn(va).await;
    let fchg = spawn(vchg).await;
    sleep_s(1.5).await;

    let attacker = tokio::net::UdpSocket::bind("127.0.0.1:0").await.unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let mut phases: Vec<Phase> = Vec::new();
    let last = |p: &Proxy| p.last_gpi(HONEST).expect("honest vehicle streams positions").1;

    for idx in 0..16 {
        let before = rejections(&gs.status);
        let t0 = unix_time_us();
        let (name, injected): (&'static str, String) = match idx {
            0 => {
                let n = 2000;
                let fr: Vec<Vec<u8>> = (0..n)
                    .map(|_| {
                        let len = rng.random_range(1..=280);
                        (0..len).map(|_| rng.random::<u8>()).collect()
                    })
                    .collect();
                paced_from(&attacker, gs.mavlink, &fr).await;
                ("random bytes", format!("{n} datagrams of 1–280 random bytes, other port"))
            }
            1 => {
                let n = 300;
                let fr: Vec<Vec<u8>> = (0..n)
                    .map(|i| {
                        let m = GLOBAL_POSITION_INT_DATA { time_boot_ms: last(&pa).time_boot_ms + 1, ..last(&pa) };
                        let f = frame(HONEST, 1, i as u8, &gpi_msg(m));
                        let cut = rng.random_range(1..f.len());
                        f[..cut].to_vec()
                    })
                    .collect();
                paced(&pa, &fr).await;
                ("truncated frames", format!("{n} GLOBAL_POSITION_INT cut at a random length, vehicle's address"))
            }
            2 => {
                let n = 20;
                let fr: Vec<Vec<u8>> = (0..n).map(|_| (0..65_507).map(|_| rng.random::<u8>()).collect()).collect();
                paced_from(&attacker, gs.mavlink, &fr).await;
                ("oversized datagrams", format!("{n} datagrams of 65 507 random bytes (UDP maximum), other port"))
            }
            3 => {
                let n = 300;
                let fr: Vec<Vec<u8>> = (0..n)
                    .map(|i| {
                        let mut f = frame(HONEST, 1, i as u8, &gpi_msg(GLOBAL_POSITION_INT_DATA { time_boot_ms: last(&pa).time_boot_ms + 1, ..last(&pa) }));
                        let at = rng.random_range(10..f.len() - 2);
                        f[at] ^= 1 << rng.random_range(0..8);
                        f
                    })
                    .collect();
                paced(&pa, &fr).await;
                ("CRC errors", format!("{n} GLOBAL_POSITION_INT with one payload bit flipped, vehicle's address"))
            }
            4 => {
                let n = 300;
                let fr: Vec<Vec<u8>> = (0..n).map(|_| raw_v2(HONEST, 0x00AB_CDEF, &[1, 2, 3, 4])).collect();
                paced(&pa, &fr).await;
                ("unknown message id", format!("{n} MAVLink 2 frames, id 0xABCDEF, vehicle's address"))
            }
            5 => {
                // Valid MAVLink 1 telemetry from another vehicle (accepted by
                // design) and MAVLink 1 frames with a bad CRC.
                let n = 100;
                let (lat, lon) = ((gs.opts.site.lat_deg + 0.002) * 1e7, gs.opts.site.lon_deg * 1e7);
                let mut fr = Vec::new();
                for i in 0..n {
                    let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA { autopilot: MavAutopilot::MAV_AUTOPILOT_PX4, mavtype: MavType::MAV_TYPE_QUADROTOR, ..HEARTBEAT_DATA::default() });
                    fr.push(frame_v1(97, 1, i as u8, &hb));
                    let m = GLOBAL_POSITION_INT_DATA { time_boot_ms: 1000 + 50 * i, lat: lat as i32, lon: lon as i32, alt: 700_000, relative_alt: 100_000, hdg: u16::MAX, ..Default::default() };
                    let mut bad = frame_v1(HONEST, 1, i as u8, &gpi_msg(m));
                    bad[8] ^= 0x40;
                    fr.push(bad);
                }
                paced_from(&attacker, gs.mavlink, &fr).await;
                ("MAVLink 1 frames", format!("{n} valid v1 HEARTBEAT (sysid 97) + {n} v1 GLOBAL_POSITION_INT with bad CRC, other port"))
            }
            6 => {
                let n = 300;
                let vals = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY];
                let fr: Vec<Vec<u8>> = (0..n)
                    .map(|i| {
                        let mut a = ATTITUDE_DATA { time_boot_ms: last(&pa).time_boot_ms + 1, ..ATTITUDE_DATA::default() };
                        let v = vals[i % 3];
                        match rng.random_range(0..6) {
                            0 => a.roll = v,
                            1 => a.pitch = v,
                            2 => a.yaw = v,
                            3 => a.rollspeed = v,
                            4 => a.pitchspeed = v,
                            _ => a.yawspeed = v,
                        }
                        frame(HONEST, 1, i as u8, &MavMessage::ATTITUDE(a))
                    })
                    .collect();
                paced(&pa, &fr).await;
                ("NaN / Inf fields", format!("{n} ATTITUDE with NaN/±Inf in a random field, vehicle's address"))
            }
            7 => {
                let n = 300;
                let fr: Vec<Vec<u8>> = (0..n)
                    .map(|i| {
                        let g = GLOBAL_POSITION_INT_DATA { time_boot_ms: last(&pa).time_boot_ms + 1, ..last(&pa) };
                        let msg = match i % 7 {
                            0 => gpi_msg(GLOBAL_POSITION_INT_DATA { lat: 910_000_000, ..g }),
                            1 => gpi_msg(GLOBAL_POSITION_INT_DATA { lon: -1_810_000_000, ..g }),
                            2 => gpi_msg(GLOBAL_POSITION_INT_DATA { alt: 40_000_000, ..g }),
                            3 => gpi_msg(GLOBAL_POSITION_INT_DATA { vz: 20_000, ..g }),
                            4 => gpi_msg(GLOBAL_POSITION_INT_DATA { hdg: 36_000, ..g }),
                            5 => MavMessage::ATTITUDE(ATTITUDE_DATA { time_boot_ms: g.time_boot_ms, pitch: 2.0, ..Default::default() }),
                            _ => MavMessage::ATTITUDE(ATTITUDE_DATA { time_boot_ms: g.time_boot_ms, rollspeed: 60.0, ..Default::default() }),
                        };
                        frame(HONEST, 1, i as u8, &msg)
                    })
                    .collect();
                paced(&pa, &fr).await;
                ("out-of-range fields", format!("{n}: lat 91°, lon −181°, alt 40 km, vz 200 m/s, hdg 360°, pitch 2 rad, roll rate 60 rad/s"))
            }
            8 => {
                let n = 300;
                let fr: Vec<Vec<u8>> = (0..n)
                    .map(|i| frame(HONEST, 1, i as u8, &gpi_msg(GLOBAL_POSITION_INT_DATA { lat: 0, lon: 0, time_boot_ms: last(&pa).time_boot_ms + 1, ..last(&pa) })))
                    .collect();
                paced(&pa, &fr).await;
                ("lat/lon 0/0", format!("{n} GLOBAL_POSITION_INT at 0°/0°, vehicle's address"))
            }
            9 => {
                // A GPS glitch: every 50 ms, between the real fixes, a fix
                // 1 km north with a fresh timestamp.
                let n = 40;
                for i in 0..n {
                    let g = last(&pa);
                    let m = GLOBAL_POSITION_INT_DATA { time_boot_ms: g.time_boot_ms + 25, lat: g.lat + 89_932, ..g };
                    pa.inject_msg(HONEST, 1, &gpi_msg(m)).await;
                    let _ = i;
                    tokio::time::sleep(Duration::from_millis(50)).await;
                }
                ("1 km position jump", format!("{n} GLOBAL_POSITION_INT 1 km north, fresh timestamps, interleaved with the real fixes, vehicle's address"))
            }
            10 => {
                let n = 200;
                let mut fr = Vec::new();
                for i in 0..n {
                    let g = last(&pa);
                    fr.push(frame(HONEST, 1, i as u8, &gpi_msg(GLOBAL_POSITION_INT_DATA { time_boot_ms: g.time_boot_ms.saturating_sub(500), ..g })));
                    if i % 10 == 9 {
                        paced(&pa, &fr).await;
                        fr.clear();
                        tokio::time::sleep(Duration::from_millis(20)).await;
                    }
                }
                ("time going backwards", format!("{n} GLOBAL_POSITION_INT stamped 500 ms before the latest fix, vehicle's address"))
            }
            11 => {
                let before = pa.stats();
                pa.set_mode(Mode::Duplicate);
                sleep_s(1.0).await;
                pa.set_mode(Mode::Pass);
                let dup = pa.stats().data_frames_duplicated - before.data_frames_duplicated;
                ("duplicated frames", format!("every datagram sent twice for 1 s ({dup} telemetry frames duplicated)"))
            }
            12 => {
                let before = pa.stats();
                pa.set_mode(Mode::Reorder);
                sleep_s(1.0).await;
                pa.set_mode(Mode::Pass);
                let sw = pa.stats().swapped - before.swapped;
                ("reordered frames", format!("datagrams swapped in pairs for 1 s ({sw} pairs)"))
            }
            13 => {
                pchg.set_mode(Mode::RewriteSysid(6));
                tchg.set_mode(Mode::RewriteSysid(6));
                sleep_s(1.6).await;
                ("vehicle changes sysid", "second vehicle's frames (and truth) re-encoded sysid 5 → 6 from here on".to_string())
            }
            14 => {
                // A second host claims to be the honest vehicle: 50 Hz
                // heartbeats and fixes 300 m off with fresh timestamps.
                let n = 50;
                for i in 0..n {
                    let g = last(&pa);
                    let hb = MavMessage::HEARTBEAT(HEARTBEAT_DATA { autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA, mavtype: MavType::MAV_TYPE_QUADROTOR, ..HEARTBEAT_DATA::default() });
                    let m = GLOBAL_POSITION_INT_DATA { time_boot_ms: g.time_boot_ms + 10, lat: g.lat + 26_980, ..g };
                    let _ = attacker.send_to(&frame(HONEST, 1, i as u8, &hb), gs.mavlink).await;
                    let _ = attacker.send_to(&frame(HONEST, 1, i as u8, &gpi_msg(m)), gs.mavlink).await;
                    tokio::time::sleep(Duration::from_millis(20)).await;
                }
                ("spoofed sysid (second source)", format!("{n} HEARTBEAT + {n} GLOBAL_POSITION_INT 300 m off claiming sysid {HONEST}, other port, 50 Hz"))
            }
            _ => {
                // A quiet phase: the baseline for the comparison itself.
                sleep_s(0.6).await;
                ("(no injection)", "nothing".to_string())
            }
        };
        sleep_s(0.4).await;
        let t1 = unix_time_us();
        let d = delta(&before, &rejections(&gs.status));
        eprintln!("phase {idx} {name}: {d:?}");
        phases.push(Phase { name, injected, t0, t1, d });
    }

    let status_end = gs.status.lock().unwrap().last().cloned().expect("status lines");
    let honest_line = status_end.vehicles.iter().find(|v| v.sysid == HONEST).expect("honest vehicle in status").clone();
    let v6 = status_end.vehicles.iter().find(|v| v.sysid == 6).cloned();
    let v5 = status_end.vehicles.iter().find(|v| v.sysid == 5).cloned();
    fc.stop().await.unwrap();
    fa.stop().await.unwrap();
    fchg.stop().await.unwrap();
    let (bc, ba) = (clean.beams.lock().unwrap().clone(), gs.beams.lock().unwrap().clone());
    let sc = clean.stop().await;
    let sa = gs.stop().await; // no panic: the service returns its summary
    eprintln!("clean {sc:?}\nattacked {sa:?}");

    let mut failures = Vec::new();
    for p in &phases {
        let (gc, nc) = window_gain(&bc, HONEST, p.t0, p.t1);
        let (ga, na) = window_gain(&ba, HONEST, p.t0, p.t1);
        let min_a = window_min_gain(&ba, HONEST, p.t0, p.t1);
        let counted: String = p.d.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", ");
        row(
            &format!("rel_bad_input: {}", p.name),
            &p.injected,
            "",
            if counted.is_empty() { "nothing rejected" } else { &counted },
            &format!("honest gain {ga:.5} ({na} beams, min {min_a:.4}) vs clean {gc:.5} ({nc})"),
        );
        if !(na > 20 && nc > 20 && ga >= 0.99 * gc) {
            failures.push(format!("{}: gain {ga} ({na}) vs clean {gc} ({nc})", p.name));
        }
    }
    let get = |i: usize, k: &str| phases[i].d.get(k).copied().unwrap_or(0);
    let total = |i: usize| phases[i].d.values().sum::<u64>();
    let mut check = |ok: bool, what: String| {
        if !ok {
            failures.push(what);
        }
    };
    check(total(0) >= 2000, format!("random: {:?}", phases[0].d));
    check(get(1, "truncated") == 300, format!("truncated: {:?}", phases[1].d));
    check(total(2) >= 20, format!("oversized: {:?}", phases[2].d));
    check(get(3, "bad_crc") == 300, format!("crc: {:?}", phases[3].d));
    check(get(4, "unknown_message") == 300, format!("unknown: {:?}", phases[4].d));
    check(get(5, "bad_crc") == 100, format!("v1: {:?}", phases[5].d));
    check(get(6, "non_finite") == 300, format!("nan: {:?}", phases[6].d));
    check(get(7, "out_of_range") == 300, format!("range: {:?}", phases[7].d));
    check(get(8, "no_fix") == 300, format!("0/0: {:?}", phases[8].d));
    check(get(9, "position_jump") == 40, format!("jump: {:?}", phases[9].d));
    check(get(10, "out_of_order") == 200, format!("backwards: {:?}", phases[10].d));
    check(get(11, "duplicate") >= 40, format!("duplicate: {:?}", phases[11].d));
    check(get(12, "out_of_order") >= 10, format!("reorder: {:?}", phases[12].d));
    check(get(14, "address_conflict") >= 45, format!("spoof: {:?}", phases[14].d));
    check(phases[15].d.is_empty(), format!("quiet phase rejected {:?}", phases[15].d));
    // The honest vehicle kept its reply address (the proxy's GS side).
    check(honest_line.addr == pa.gs_side.to_string(), format!("honest reply address {} (expected {})", honest_line.addr, pa.gs_side));
    // MAVLink 1 vehicle 97 was accepted as its own vehicle.
    check(sa.vehicles.iter().any(|v| v.sysid == 97) || status_end.vehicles.iter().any(|v| v.sysid == 97), "v1 vehicle 97 not seen".into());
    // The renamed vehicle is tracked under its new id; the old id is lost.
    let (g6, n6) = window_gain(&ba, 6, phases[13].t1 - 1_000_000, phases[15].t1);
    row("rel_bad_input: vehicle changes sysid (the renamed vehicle)", "sysid 5 → 6", "", &format!("sysid 6 link {:?}, sysid 5 link {:?}", v6.as_ref().map(|v| v.link.clone()), v5.as_ref().map(|v| v.link.clone())), &format!("sysid 6 gain {g6:.5} over {n6} beams"));
    check(v6.is_some_and(|v| v.link == "up") && n6 > 50 && g6 > 0.95, format!("sysid 6 not tracked: {n6} beams, gain {g6}"));
    check(v5.is_some_and(|v| v.link == "lost"), "sysid 5 not lost".into());
    // Overall: same deadline-miss behaviour and gain as the clean run.
    let hc = sc.vehicles.iter().find(|v| v.sysid == HONEST).unwrap();
    let ha = sa.vehicles.iter().find(|v| v.sysid == HONEST).unwrap();
    row(
        "rel_bad_input: whole run",
        "all 15 phases",
        &format!("{:.0} s", sa.uptime_s),
        &format!("{} frames rejected; honest msgs_rejected {}", sa.frames_rejected, ha.msgs_rejected),
        &format!("gain {:.5} vs clean {:.5}; misses {} vs clean {} ({} vs {} blocks)", ha.block.gain_mean, hc.block.gain_mean, ha.deadline_misses, hc.deadline_misses, ha.block.blocks, hc.block.blocks),
    );
    check(ha.block.gain_mean >= 0.99 * hc.block.gain_mean, format!("overall gain {} vs {}", ha.block.gain_mean, hc.block.gain_mean));
    assert!(failures.is_empty(), "failures:\n{}", failures.join("\n"));
}
