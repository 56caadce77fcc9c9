//! Sans-I/O checks of the link's outlier gate (`position_jump`) and of the second-source rule (`address_conflict`).
use mavlink::dialects::common::*;
use mavlink::MavHeader;
use std::net::SocketAddr;
use std::time::Duration;
use uavbeam_station::link::codec::encode_v2;
use uavbeam_station::link::{LinkConfig, LinkEvent, LinkState, RejectReason};

fn ms(v: u64) -> Duration {
    Duration::from_millis(v)
}
fn addr(s: &str) -> SocketAddr {
    s.parse().unwrap()
}
fn gpi(t: u32, north_m: f64) -> Vec<u8> {
    let m = MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
        time_boot_ms: t,
        lat: -353_632_610 + (north_m / 0.011_119_5) as i32,
        lon: 1_491_652_300,
        alt: 700_000,
        relative_alt: 100_000,
        hdg: u16::MAX,
        ..Default::default()
    });
    encode_v2(MavHeader { system_id: 1, component_id: 1, sequence: 0 }, &m, None).unwrap()
}
fn heartbeat() -> Vec<u8> {
    let m = MavMessage::HEARTBEAT(HEARTBEAT_DATA { autopilot: MavAutopilot::MAV_AUTOPILOT_PX4, ..Default::default() });
    encode_v2(MavHeader { system_id: 1, component_id: 1, sequence: 0 }, &m, None).unwrap()
}
fn accepted(ev: &[LinkEvent]) -> bool {
    ev.iter().any(|e| matches!(e, LinkEvent::Telemetry { .. }))
}
fn rejected(ev: &[LinkEvent]) -> Vec<RejectReason> {
    ev.iter()
        .filter_map(|e| match e {
            LinkEvent::Rejected { reason, .. } => Some(*reason),
            _ => None,
        })
        .collect()
}

const A: &str = "10.0.0.1:14550";
const B: &str = "10.0.0.2:14550";

#[test]
fn a_jump_is_gated_and_a_persistent_one_reanchors() {
    let mut s = LinkState::new(LinkConfig::default());
    assert!(accepted(&s.on_datagram(ms(1000), addr(A), &gpi(1000, 0.0))));
    // 20 m in 50 ms is fine (GPS slack); 1 km is not.
    assert!(accepted(&s.on_datagram(ms(1050), addr(A), &gpi(1050, 20.0))));
    assert_eq!(rejected(&s.on_datagram(ms(1100), addr(A), &gpi(1100, 1000.0))), vec![RejectReason::PositionJump]);
    // The real track goes on.
    assert!(accepted(&s.on_datagram(ms(1150), addr(A), &gpi(1150, 21.0))));
    // After a 10 s silence the vehicle may have moved 1 km: accepted.
    assert!(accepted(&s.on_datagram(ms(11_150), addr(A), &gpi(11_150, 1021.0))));
    // A persistent jump (EKF reset): 4 gated, the 5th consistent one re-anchors.
    let mut t = 11_200;
    for _ in 0..4 {
        assert_eq!(rejected(&s.on_datagram(ms(t), addr(A), &gpi(t as u32, 5000.0))), vec![RejectReason::PositionJump]);
        t += 50;
    }
    assert!(accepted(&s.on_datagram(ms(t), addr(A), &gpi(t as u32, 5001.0))));
    assert_eq!(s.counters().gate_reanchors, 1);
    assert_eq!(s.counters().rejected_for(RejectReason::PositionJump), 5);
}

#[test]
fn a_forged_clock_does_not_open_the_gate() {
    let mut s = LinkState::new(LinkConfig::default());
    assert!(accepted(&s.on_datagram(ms(1000), addr(A), &gpi(1000, 0.0))));
    // Stamped an hour later but received 20 ms later: the gate uses our clock.
    assert_eq!(rejected(&s.on_datagram(ms(1020), addr(A), &gpi(3_601_000, 2000.0))), vec![RejectReason::PositionJump]);
    // … and the gated frame taught the clock nothing: the next real fix is fine.
    assert!(accepted(&s.on_datagram(ms(1050), addr(A), &gpi(1050, 1.0))));
    assert_eq!(s.counters().reboots, 0);
}

#[test]
fn a_second_live_source_is_blocked_but_roaming_still_works() {
    let mut s = LinkState::new(LinkConfig::default());
    s.on_datagram(ms(0), addr(A), &heartbeat());
    assert!(accepted(&s.on_datagram(ms(10), addr(A), &gpi(10, 0.0))));
    // Spoofer at B: its first frame moves the address (indistinguishable from
    // roaming) …
    s.on_datagram(ms(20), addr(B), &heartbeat());
    // … the honest vehicle at A is heard again at once: conflict, A kept.
    assert!(accepted(&s.on_datagram(ms(30), addr(A), &gpi(30, 1.0))));
    assert_eq!(s.counters().address_conflicts, 1);
    for i in 0..10 {
        let ev = s.on_datagram(ms(40 + i), addr(B), &gpi(40 + i as u32, 2.0));
        assert_eq!(rejected(&ev), vec![RejectReason::AddressConflict]);
    }
    assert_eq!(s.vehicle_status(ms(60))[0].addr, A);
    let hb: Vec<_> = s.poll(ms(60)).into_iter().map(|o| o.addr).collect();
    assert!(hb.iter().all(|a| *a == addr(A)), "replies go to the established address: {hb:?}");
    // A real move: A falls silent for more than a heartbeat period, then B.
    assert!(accepted(&s.on_datagram(ms(1100), addr(B), &gpi(1100, 3.0))));
    assert_eq!(s.vehicle_status(ms(1100))[0].addr, B);
    assert_eq!(s.counters().rejected_for(RejectReason::AddressConflict), 10);
}
