//! SimVehicle without sockets: stream rates, SET_MESSAGE_INTERVAL and its COMMAND_ACK, reboot, GPS outage, loss statistics, the truth channel's SIM_STATE precision, and the ground station's own link layer accepting everything the vehicle sends.

use mavlink::dialects::common::*;
use mavlink::MavHeader;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use std::net::SocketAddr;
use std::time::Duration;
use uavbeam_core::frames::departure_cosine_enu;
use uavbeam_core::geodesy::{Geodetic, LocalFrame};
use uavbeam_station::link::codec::{self, Scanned};
use uavbeam_station::link::{LinkConfig, LinkEvent, LinkState};
use uavbeam_sim::vehicle::{
    quaternion, vehicle_seed, MSG_ATTITUDE, MSG_GLOBAL_POSITION_INT, MSG_HEARTBEAT,
};
use uavbeam_sim::{Dest, Faults, OutKind, Outage, Outgoing, SimVehicle, VehicleParams};

fn site() -> Geodetic {
    Geodetic::new(-35.363261, 149.165230, 609.0).expect("site")
}

/// The paper's free flight from the SPEC §3 start box, which these tests'
/// geometry (start 10–100 m from the site) is written for.
fn paper() -> VehicleParams {
    let mut p = VehicleParams::default();
    p.mission.pattern = uavbeam_core::mission::PatternKind::Free;
    p
}

fn vehicle(faults: Faults, seed: u64) -> SimVehicle {
    SimVehicle::new(site(), 1, paper(), faults, seed).expect("vehicle")
}

/// Poll every `step` until `until` (inclusive).
fn run(v: &mut SimVehicle, from: Duration, until: Duration, step: Duration) -> Vec<Outgoing> {
    let mut out = Vec::new();
    let mut t = from;
    while t <= until {
        out.extend(v.poll(t));
        t += step;
    }
    out
}

struct Frame {
    sysid: u8,
    compid: u8,
    seq: u8,
    msg: MavMessage,
}

fn frames(bytes: &[u8]) -> Vec<Frame> {
    codec::scan(bytes)
        .map(|i| match i {
            Scanned::Frame(f) => Frame {
                sysid: f.sysid,
                compid: f.compid,
                seq: f.seq,
                msg: f.parse().expect("payload decodes"),
            },
            other => panic!("not a valid frame: {other:?}"),
        })
        .collect()
}

fn count(out: &[Outgoing], kind: OutKind) -> usize {
    out.iter().filter(|o| o.kind == kind).count()
}

fn ms(x: u64) -> Duration {
    Duration::from_millis(x)
}

fn command(target_system: u8, target_component: u8, cmd: MavCmd, p1: f32, p2: f32) -> Vec<u8> {
    let msg = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: p1,
        param2: p2,
        command: cmd,
        target_system,
        target_component,
        ..COMMAND_LONG_DATA::default()
    });
    codec::encode_v2(
        MavHeader {
            system_id: 250,
            component_id: 190,
            sequence: 0,
        },
        &msg,
        None,
    )
    .expect("encode")
}

fn set_interval(msg_id: u32, us: f32) -> Vec<u8> {
    command(
        1,
        1,
        MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        msg_id as f32,
        us,
    )
}

fn ack_of(replies: &[Outgoing]) -> COMMAND_ACK_DATA {
    assert_eq!(replies.len(), 1, "one reply");
    assert_eq!(
        (replies[0].dest, replies[0].kind),
        (Dest::Gcs, OutKind::CommandAck)
    );
    let f = frames(&replies[0].bytes);
    assert_eq!((f[0].sysid, f[0].compid), (1, 1), "ack from the vehicle");
    match &f[0].msg {
        MavMessage::COMMAND_ACK(a) => a.clone(),
        other => panic!("not an ack: {other:?}"),
    }
}

fn time_boot_ms(o: &Outgoing) -> u32 {
    match &frames(&o.bytes)[0].msg {
        MavMessage::GLOBAL_POSITION_INT(m) => m.time_boot_ms,
        MavMessage::ATTITUDE(m) => m.time_boot_ms,
        other => panic!("no time_boot_ms in {other:?}"),
    }
}

#[test]
fn default_rates_and_poll_independence() {
    let mut v = vehicle(Faults::default(), 1);
    let out = run(&mut v, Duration::ZERO, ms(9_999), ms(7));
    assert_eq!(count(&out, OutKind::Heartbeat), 10, "1 Hz");
    assert_eq!(count(&out, OutKind::Position), 200, "T_GPS = 50 ms");
    assert_eq!(count(&out, OutKind::Attitude), 500, "T_INS = 20 ms");
    assert_eq!(count(&out, OutKind::Truth), 1000, "truth every T_p = 10 ms");
    assert!(out
        .iter()
        .all(|o| (o.dest == Dest::Truth) == (o.kind == OutKind::Truth)));
    // Message timestamps are the scheduled instants, not the poll times.
    let gpi: Vec<u32> = out
        .iter()
        .filter(|o| o.kind == OutKind::Position)
        .map(time_boot_ms)
        .collect();
    assert!(gpi.windows(2).all(|w| w[1] - w[0] == 50), "{:?}", &gpi[..5]);
    let att: Vec<u32> = out
        .iter()
        .filter(|o| o.kind == OutKind::Attitude)
        .map(time_boot_ms)
        .collect();
    assert!(att.windows(2).all(|w| w[1] - w[0] == 20));
    // HEARTBEAT content.
    let hb = out
        .iter()
        .find(|o| o.kind == OutKind::Heartbeat)
        .expect("heartbeat");
    match &frames(&hb.bytes)[0].msg {
        MavMessage::HEARTBEAT(h) => {
            assert_eq!(h.mavtype, MavType::MAV_TYPE_FIXED_WING);
            assert_eq!(h.autopilot, MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA);
            assert_eq!(h.system_status, MavState::MAV_STATE_ACTIVE);
        }
        other => panic!("{other:?}"),
    }
    // The same seed polled once gives byte-identical output.
    let mut w = vehicle(Faults::default(), 1);
    let once = w.poll(ms(9_999));
    assert_eq!(once.len(), out.len());
    assert!(once
        .iter()
        .zip(&out)
        .all(|(a, b)| a.bytes == b.bytes && a.t == b.t));
    // A different seed flies elsewhere.
    let mut x = vehicle(Faults::default(), 2);
    let other = x.poll(ms(100));
    let first_truth = |o: &[Outgoing]| o.iter().find_map(|o| o.truth).expect("truth").pos_enu;
    assert!((first_truth(&other) - first_truth(&out)).norm() > 1.0);
}

#[test]
fn set_message_interval_changes_rates_and_is_acked() {
    let mut v = vehicle(Faults::default(), 3);
    v.poll(ms(1_000));
    // GLOBAL_POSITION_INT to 10 Hz.
    let ack = ack_of(&v.on_datagram(ms(1_000), &set_interval(MSG_GLOBAL_POSITION_INT, 100_000.0)));
    assert_eq!(ack.command, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL);
    assert_eq!(ack.result, MavResult::MAV_RESULT_ACCEPTED);
    assert_eq!(
        (ack.target_system, ack.target_component),
        (250, 190),
        "addressed to the requester"
    );
    assert_eq!(v.interval(MSG_GLOBAL_POSITION_INT), Some(ms(100)));
    // ATTITUDE off, HEARTBEAT to 2 Hz.
    assert_eq!(
        ack_of(&v.on_datagram(ms(1_000), &set_interval(MSG_ATTITUDE, -1.0))).result,
        MavResult::MAV_RESULT_ACCEPTED
    );
    assert_eq!(
        ack_of(&v.on_datagram(ms(1_000), &set_interval(MSG_HEARTBEAT, 500_000.0))).result,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let out = run(&mut v, ms(1_001), ms(11_000), ms(3));
    assert_eq!(count(&out, OutKind::Position), 100);
    assert_eq!(count(&out, OutKind::Attitude), 0);
    assert_eq!(count(&out, OutKind::Heartbeat), 20);
    assert_eq!(
        count(&out, OutKind::Truth),
        1000,
        "the truth channel is not a stream"
    );
    // 0 restores the default.
    assert_eq!(
        ack_of(&v.on_datagram(ms(11_000), &set_interval(MSG_ATTITUDE, 0.0))).result,
        MavResult::MAV_RESULT_ACCEPTED
    );
    let out = run(&mut v, ms(11_000), ms(11_999), ms(5));
    assert_eq!(count(&out, OutKind::Attitude), 50);
    // Refusals.
    for (bytes, want) in [
        (set_interval(999, 1000.0), MavResult::MAV_RESULT_DENIED),
        (
            set_interval(MSG_ATTITUDE, f32::NAN),
            MavResult::MAV_RESULT_DENIED,
        ),
        (
            set_interval(MSG_ATTITUDE, -5.0),
            MavResult::MAV_RESULT_DENIED,
        ),
        (
            command(1, 1, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, 33.5, 1000.0),
            MavResult::MAV_RESULT_DENIED,
        ),
        (
            command(1, 1, MavCmd::MAV_CMD_COMPONENT_ARM_DISARM, 1.0, 0.0),
            MavResult::MAV_RESULT_UNSUPPORTED,
        ),
        (
            command(0, 0, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, 33.0, 50_000.0),
            MavResult::MAV_RESULT_ACCEPTED,
        ),
    ] {
        let ack = ack_of(&v.on_datagram(ms(12_000), &bytes));
        assert_eq!(ack.result, want);
    }
    assert_eq!(
        v.interval(MSG_ATTITUDE),
        Some(ms(20)),
        "refused requests change nothing"
    );
    // Not for us: no reply.
    assert!(v
        .on_datagram(
            ms(12_000),
            &command(2, 1, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, 33.0, 1.0)
        )
        .is_empty());
    assert!(v
        .on_datagram(
            ms(12_000),
            &command(1, 5, MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL, 33.0, 1.0)
        )
        .is_empty());
    assert!(v.on_datagram(ms(12_000), b"\x00\x01garbage").is_empty());
    assert_eq!(v.stats().commands_not_for_us, 2);
    assert_eq!(v.stats().rx_bad, 1);
}

#[test]
fn reboot_restarts_time_boot_ms_sequence_and_rates() {
    let faults = Faults {
        reboot_at: vec![5.0],
        ..Faults::default()
    };
    let mut v = vehicle(faults, 4);
    v.poll(ms(1_000));
    // 300 ms: off the 5 s reboot instant, so the restart is visible.
    ack_of(&v.on_datagram(ms(1_000), &set_interval(MSG_GLOBAL_POSITION_INT, 300_000.0)));
    let out = run(&mut v, ms(1_001), ms(8_001), ms(4));
    let gpi: Vec<(Duration, u32)> = out
        .iter()
        .filter(|o| o.kind == OutKind::Position)
        .map(|o| (o.t, time_boot_ms(o)))
        .collect();
    for &(t, tb) in &gpi {
        let expect = if t < ms(5_000) { t } else { t - ms(5_000) };
        assert_eq!(u128::from(tb), expect.as_millis(), "time_boot_ms at {t:?}");
    }
    let first_after = gpi
        .iter()
        .find(|(t, _)| *t >= ms(5_000))
        .expect("after reboot");
    assert!(first_after.1 < 100, "restarts near 0: {}", first_after.1);
    // Rates back to the defaults after the reboot: 300 ms before, 50 ms after.
    let before = gpi.iter().filter(|(t, _)| *t < ms(5_000)).count();
    let after = gpi.iter().filter(|(t, _)| *t >= ms(5_000)).count();
    assert_eq!(before, 13, "1.3 … 4.9 s");
    assert_eq!(after, 61);
    // The MAVLink sequence restarts with the first frame after the reboot.
    let first = out
        .iter()
        .find(|o| o.dest == Dest::Gcs && o.t >= ms(5_000))
        .expect("frame after reboot");
    assert_eq!(frames(&first.bytes)[0].seq, 0);
    assert_eq!(v.stats().reboots, 1);
}

#[test]
fn gps_outage_suppresses_position_only() {
    let faults = Faults {
        gps_outages: vec![Outage {
            start_s: 2.0,
            duration_s: 1.5,
        }],
        ..Faults::default()
    };
    let mut v = vehicle(faults, 5);
    let out = run(&mut v, Duration::ZERO, ms(9_999), ms(10));
    let gpi: Vec<Duration> = out
        .iter()
        .filter(|o| o.kind == OutKind::Position)
        .map(|o| o.t)
        .collect();
    assert_eq!(gpi.len(), 200 - 30);
    assert!(gpi.iter().all(|&t| t < ms(2_000) || t >= ms(3_500)));
    assert!(gpi.contains(&ms(1_950)) && gpi.contains(&ms(3_500)));
    assert_eq!(count(&out, OutKind::Attitude), 500);
    assert_eq!(count(&out, OutKind::Heartbeat), 10);
    assert_eq!(count(&out, OutKind::Truth), 1000);
    assert_eq!(v.stats().positions_suppressed, 30);
}

#[test]
fn loss_fraction_is_seeded_and_statistically_right() {
    let p = 0.3;
    let faults = Faults {
        loss: p,
        ..Faults::default()
    };
    let mut v = vehicle(faults.clone(), 6);
    let out = run(&mut v, Duration::ZERO, ms(59_999), ms(10));
    let sent = out.iter().filter(|o| o.dest == Dest::Gcs).count() as f64;
    let total = 60.0 + 1200.0 + 3000.0;
    assert_eq!(sent + v.stats().tx_lost as f64, total);
    let frac = v.stats().tx_lost as f64 / total;
    let sigma = (p * (1.0 - p) / total).sqrt();
    assert!(
        (frac - p).abs() < 4.0 * sigma,
        "lost {frac} vs {p} ± {sigma}"
    );
    // Lost datagrams leave gaps in the sequence numbers, as a real radio would.
    let seqs: Vec<u8> = out
        .iter()
        .filter(|o| o.dest == Dest::Gcs)
        .map(|o| frames(&o.bytes)[0].seq)
        .collect();
    let gaps: u64 = seqs
        .windows(2)
        .map(|w| u64::from(w[1].wrapping_sub(w[0])) - 1)
        .sum();
    let accounted = gaps + seqs.len() as u64;
    assert!(
        accounted <= total as u64 && accounted + 12 >= total as u64,
        "{accounted} of {total}"
    );
    // The truth channel is never lossy.
    assert_eq!(count(&out, OutKind::Truth), 6000);
    // Seeded: the same seed drops the same datagrams; another seed others.
    let mut w = vehicle(faults.clone(), 6);
    let again = run(&mut w, Duration::ZERO, ms(59_999), ms(10));
    assert!(again.iter().map(|o| o.t).eq(out.iter().map(|o| o.t)));
    let mut x = vehicle(faults, 7);
    let other = run(&mut x, Duration::ZERO, ms(59_999), ms(10));
    assert!(!other
        .iter()
        .filter(|o| o.dest == Dest::Gcs)
        .map(|o| o.t)
        .eq(out.iter().filter(|o| o.dest == Dest::Gcs).map(|o| o.t)));
    // Incoming commands are lost too: an ack needs both directions.
    let n = 2000;
    let acks: usize = (0..n)
        .map(|i| {
            x.on_datagram(ms(60_000 + i), &set_interval(MSG_ATTITUDE, 20_000.0))
                .len()
        })
        .sum();
    let q = (1.0 - p) * (1.0 - p);
    let sd = (q * (1.0 - q) * n as f64).sqrt();
    assert!(
        (acks as f64 - q * n as f64).abs() < 4.0 * sd,
        "{acks} acks of {n}"
    );
}

#[test]
fn sim_state_carries_the_truth_to_a_centimetre() {
    let frame = LocalFrame::new(site()).expect("frame");
    let mut v = vehicle(Faults::default(), 8);
    let out = run(&mut v, Duration::ZERO, ms(20_000), ms(10));
    let (mut worst_int, mut worst_float, mut n) = (0.0f64, 0.0f64, 0);
    for o in out.iter().filter(|o| o.kind == OutKind::Truth) {
        let truth = o.truth.expect("truth attached");
        let f = frames(&o.bytes);
        assert_eq!(f.len(), 2, "SIM_STATE + UA_HAT in one datagram");
        let MavMessage::SIM_STATE(s) = &f[0].msg else {
            panic!("first is SIM_STATE")
        };
        let MavMessage::NAMED_VALUE_FLOAT(nv) = &f[1].msg else {
            panic!("second is NAMED_VALUE_FLOAT")
        };
        assert_eq!(nv.name.to_str(), Ok("UA_HAT"));
        // Position from the degE7 extension fields and the f32 altitude.
        let g = Geodetic::new(
            f64::from(s.lat_int) * 1e-7,
            f64::from(s.lon_int) * 1e-7,
            f64::from(s.alt),
        )
        .expect("geodetic");
        let err = frame.to_enu(&g) - truth.pos_enu;
        assert!(
            err.xy().norm() < 0.01 && err.z.abs() < 0.01,
            "SIM_STATE position error {err:?}"
        );
        worst_int = worst_int.max(err.norm());
        let gf =
            Geodetic::new(f64::from(s.lat), f64::from(s.lon), f64::from(s.alt)).expect("geodetic");
        worst_float = worst_float.max((frame.to_enu(&gf) - truth.pos_enu).xy().norm());
        // Attitude, quaternion, velocity.
        assert!(
            (f64::from(s.yaw) - truth.yaw).abs() < 1e-6
                && (f64::from(s.roll) - truth.roll).abs() < 1e-6
        );
        let q = quaternion(&truth.attitude());
        assert!((f64::from(s.q1) - q[0]).abs() < 1e-6 && (f64::from(s.q4) - q[3]).abs() < 1e-6);
        // The quaternion rotates body to NED: its matrix is the transposed nav→body DCM.
        let uq = UnitQuaternion::from_quaternion(Quaternion::new(
            f64::from(s.q1),
            f64::from(s.q2),
            f64::from(s.q3),
            f64::from(s.q4),
        ));
        let d = uq.to_rotation_matrix().into_inner() - truth.attitude().dcm().transpose();
        assert!(d.abs().max() < 1e-5, "quaternion vs DCM: {d}");
        let v_ned = Vector3::new(f64::from(s.vn), f64::from(s.ve), f64::from(s.vd));
        // NED at the vehicle (MAVLink convention), not the site's: they differ by ≈ range/R_earth.
        let local = frame.local_to_site_rotation(&truth.pos_enu).transpose() * truth.vel_enu;
        let want = Vector3::new(local.y, local.x, -local.z);
        assert!(
            (v_ned - want).norm() < 1e-4,
            "SIM_STATE velocity {v_ned:?} vs {want:?}"
        );
        // The precoder direction is the EGI's (σ_I = 0.01°, σ_G,ins = 0): close to the truth.
        let u_a = departure_cosine_enu(&Vector3::zeros(), &truth.pos_enu, &truth.attitude())
            .expect("u_a");
        assert!(
            (f64::from(nv.value) - u_a).abs() < 2e-3,
            "UA_HAT {} vs u_a {u_a}",
            nv.value
        );
        n += 1;
    }
    assert_eq!(n, 2001);
    assert!(worst_int < 0.01);
    // Why the extension fields: float degrees lose decimetres.
    assert!(worst_float > 0.05, "float lat/lon error only {worst_float}");
}

#[test]
fn global_position_int_is_the_noisy_gps_of_the_truth() {
    let frame = LocalFrame::new(site()).expect("frame");
    let mut v = vehicle(Faults::default(), 9);
    let out = run(&mut v, Duration::ZERO, ms(10_000), ms(10));
    let truth_at = |t: Duration| {
        out.iter()
            .find(|o| o.kind == OutKind::Truth && o.t == t)
            .and_then(|o| o.truth)
            .expect("truth at t")
    };
    let (mut sum_sq, mut n) = (0.0, 0.0);
    for o in out.iter().filter(|o| o.kind == OutKind::Position) {
        let MavMessage::GLOBAL_POSITION_INT(m) = &frames(&o.bytes)[0].msg else {
            panic!("GPI")
        };
        let truth = truth_at(o.t);
        let g = Geodetic::from_mavlink(m.lat, m.lon, m.alt).expect("geodetic");
        let err = frame.to_enu(&g) - truth.pos_enu;
        assert!(err.xy().norm() < 2.0 * 6.0, "GPS error {err:?} beyond 6σ");
        assert!(err.z.abs() < 0.01, "no vertical noise by default");
        sum_sq += err.x * err.x + err.y * err.y;
        n += 2.0;
        assert!(
            (f64::from(m.relative_alt) - 200_000.0).abs() < 10.0,
            "200 m above home: {}",
            m.relative_alt
        );
        let vel_ned = Vector3::new(f64::from(m.vx), f64::from(m.vy), f64::from(m.vz)) * 0.01;
        let want = Vector3::new(truth.vel_enu.y, truth.vel_enu.x, -truth.vel_enu.z);
        assert!(
            (vel_ned - want).norm() < 0.6,
            "velocity {vel_ned:?} vs {want:?}"
        );
        let hdg = f64::from(m.hdg) / 100.0;
        let yaw = truth.yaw.to_degrees().rem_euclid(360.0);
        let d = (hdg - yaw + 540.0).rem_euclid(360.0) - 180.0;
        assert!(d.abs() < 0.2, "hdg {hdg} vs yaw {yaw}");
    }
    let rms = (sum_sq / n).sqrt();
    assert!(
        (rms - 2.0).abs() < 0.25,
        "σ_G per axis {rms}, configured 2 m"
    );
}

#[test]
fn the_ground_station_link_accepts_everything_and_sees_the_reboot() {
    // Drive the GS's own sans-I/O link state machine with the vehicle: it
    // requests the streams, the vehicle acks, all telemetry validates, and
    // the reboot is detected.
    let faults = Faults {
        reboot_at: vec![8.0],
        ..Faults::default()
    };
    let mut v = vehicle(faults, 10);
    let mut gs = LinkState::new(LinkConfig::default());
    let src: SocketAddr = "127.0.0.1:40001".parse().expect("addr");
    let mut events = Vec::new();
    let mut t = Duration::ZERO;
    while t <= ms(15_000) {
        for o in v.poll(t) {
            if o.dest == Dest::Gcs {
                events.extend(gs.on_datagram(t, src, &o.bytes));
            }
        }
        for o in gs.poll(t) {
            for r in v.on_datagram(t, &o.bytes) {
                events.extend(gs.on_datagram(t, src, &r.bytes));
            }
        }
        events.extend(gs.tick(t));
        t += ms(5);
    }
    let rejected: Vec<_> = events
        .iter()
        .filter(|e| matches!(e, LinkEvent::Rejected { .. }))
        .collect();
    assert!(rejected.is_empty(), "GS rejected {rejected:?}");
    let acked: Vec<u32> = events
        .iter()
        .filter_map(|e| match e {
            LinkEvent::StreamRequestAcked {
                msg_id,
                accepted: true,
                ..
            } => Some(*msg_id),
            _ => None,
        })
        .collect();
    assert_eq!(
        acked,
        vec![33, 30, 33, 30],
        "streams requested at first contact and again after the reboot"
    );
    assert_eq!(
        events
            .iter()
            .filter(|e| matches!(e, LinkEvent::VehicleRebooted { .. }))
            .count(),
        1
    );
    assert_eq!(
        events
            .iter()
            .filter(|e| matches!(e, LinkEvent::VehicleNew { .. }))
            .count(),
        1
    );
    let telemetry = events
        .iter()
        .filter(|e| matches!(e, LinkEvent::Telemetry { .. }))
        .count();
    assert_eq!(telemetry, 301 + 751, "every position and attitude accepted");
}

#[test]
fn vehicles_of_a_fleet_fly_their_own_trajectories() {
    let seeds: Vec<u64> = (1..=4).map(|s| vehicle_seed(42, s)).collect();
    let mut starts = Vec::new();
    for (i, &seed) in seeds.iter().enumerate() {
        let mut v = SimVehicle::new(
            site(),
            1 + i as u8,
            paper(),
            Faults::default(),
            seed,
        )
        .expect("vehicle");
        let out = v.poll(Duration::ZERO);
        let f = frames(&out[0].bytes);
        assert_eq!(f[0].sysid, 1 + i as u8);
        starts.push(v.truth().pos_enu);
        // SPEC §3: start x, y ~ U[10, 100] m, 175 m above the array.
        let p = v.truth().pos_enu;
        assert!(
            (10.0..=100.0).contains(&p.x)
                && (10.0..=100.0).contains(&p.y)
                && (p.z - 175.0).abs() < 1e-9,
            "{p:?}"
        );
    }
    for i in 0..starts.len() {
        for j in 0..i {
            assert!(
                (starts[i] - starts[j]).norm() > 0.5,
                "vehicles {i} and {j} start together"
            );
        }
    }
    assert_eq!(vehicle_seed(42, 1), seeds[0], "deterministic");
}

/// The world's impairments on the wire (SPEC §9): with `gps-offset` and a
/// 150 ms latency, each GLOBAL_POSITION_INT is sent 150 ms after the
/// instant its `time_boot_ms` names, and its mean error against the truth
/// of that instant is the offset.
#[test]
fn impaired_gps_is_late_and_offset_on_the_wire() {
    let frame = LocalFrame::new(site()).expect("frame");
    let mut p = paper();
    p.impairments = uavbeam_core::impairments::Impairments {
        telemetry_latency_ms: 150.0,
        ..uavbeam_core::impairments::profile("gps-offset").expect("profile")
    };
    let mut v = SimVehicle::new(site(), 1, p, Faults::default(), 9).expect("vehicle");
    let out = run(&mut v, Duration::ZERO, ms(20_000), ms(10));
    let truth_at = |t: Duration| {
        out.iter()
            .find(|o| o.kind == OutKind::Truth && o.t == t)
            .and_then(|o| o.truth)
            .expect("truth at t")
    };
    let mut mean = Vector3::zeros();
    let mut n = 0.0;
    for o in out.iter().filter(|o| o.kind == OutKind::Position) {
        let MavMessage::GLOBAL_POSITION_INT(m) = &frames(&o.bytes)[0].msg else { panic!("GPI") };
        let sampled = ms(u64::from(m.time_boot_ms));
        assert_eq!(o.t, sampled, "the datagram describes its sample instant");
        mean += frame.to_enu(&Geodetic::from_mavlink(m.lat, m.lon, m.alt).expect("geodetic")) - truth_at(sampled).pos_enu;
        n += 1.0;
    }
    // Released 150 ms late: the ones polled by 20 s were sampled by 19.85 s.
    let last = out.iter().filter(|o| o.kind == OutKind::Position).map(|o| o.t).max().expect("fixes");
    assert!(last <= ms(19_850) && last >= ms(19_800), "{last:?}");
    let mean = mean / n;
    // 400 fixes of 2 m white noise: ±0.1 m at 1σ per axis.
    assert!((mean - Vector3::new(2.0, -3.0, 1.0)).norm() < 0.5, "mean error {mean:?}");
}
