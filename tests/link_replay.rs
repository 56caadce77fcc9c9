//! Replay the real ArduCopter tlog through the link state machine, one frame per datagram, with the tlog timestamps as receive time.
mod support;

use std::collections::BTreeMap;
use std::time::Duration;
use uavbeam_station::link::{LinkConfig, LinkEvent, LinkState, RejectReason, TelemetryData, VehicleKey};
use uavbeam_station::link::tlog::TlogReader;

#[test]
fn real_log_through_the_link() {
    let Some(path) = support::prerequisites::shared_file(
        "data/flightlogs/dronekit-python_ArduCopter_2015-07-05_real.tlog",
    ) else {
        return;
    };
    let reader = TlogReader::open(&path).expect("open");
    let mut s = LinkState::new(LinkConfig::default());
    let src: std::net::SocketAddr = "192.168.1.10:14550".parse().expect("addr");
    let mut t0 = None;
    let (mut pos, mut att) = (0u64, 0u64);
    let mut events: BTreeMap<&'static str, u64> = BTreeMap::new();
    let mut rejected: BTreeMap<(RejectReason, Option<&'static str>), u64> = BTreeMap::new();
    for rec in reader {
        let rec = rec.expect("record");
        let t0 = *t0.get_or_insert(rec.t_us);
        let now = Duration::from_micros(rec.t_us - t0);
        for e in s
            .on_datagram(now, src, &rec.raw)
            .into_iter()
            .chain(s.tick(now))
        {
            let name = match &e {
                LinkEvent::Telemetry { vehicle, data, .. } => {
                    assert_eq!(
                        *vehicle,
                        VehicleKey {
                            sysid: 1,
                            compid: 1
                        }
                    );
                    match data {
                        TelemetryData::Position(_) => pos += 1,
                        TelemetryData::Attitude(_) => att += 1,
                    }
                    "telemetry"
                }
                LinkEvent::VehicleNew { .. } => "new",
                LinkEvent::LinkLost { silent_for, .. } => {
                    eprintln!("lost at {now:?} after {silent_for:?}");
                    "lost"
                }
                LinkEvent::LinkRestored { silent_for, .. } => {
                    eprintln!("restored at {now:?} after {silent_for:?}");
                    "restored"
                }
                LinkEvent::VehicleRebooted { .. } => {
                    eprintln!("rebooted at {now:?}");
                    "rebooted"
                }
                LinkEvent::VehicleEvicted { .. } => "evicted",
                LinkEvent::StreamRequestAcked { .. } => "acked",
                LinkEvent::Rejected { reason, field, .. } => {
                    *rejected.entry((*reason, *field)).or_insert(0) += 1;
                    "rejected"
                }
            };
            *events.entry(name).or_insert(0) += 1;
        }
        s.poll(now);
    }
    eprintln!("events {events:?}\nrejected {rejected:?}\npos {pos} att {att}");
    let c = s.counters();
    eprintln!("{c:?}");
    // Only the autopilot is a vehicle (the 3DR radio and the GCS are not).
    assert_eq!(events.get("new"), Some(&1));
    // The autopilot reboots once (README: "Initialising APM" twice).
    assert_eq!(events.get("rebooted"), Some(&1));
    assert_eq!(c.reboots, 1);
    // A 6.2 s radio gap at 236..242 s (lost, then restored), and the vehicle
    // goes quiet at 1052 s while the GCS keeps logging (lost for good).
    assert_eq!(
        (events.get("lost"), events.get("restored")),
        (Some(&2), Some(&1))
    );
    assert_eq!(c.msg_count(33), 2833);
    assert_eq!(c.msg_count(30), 2829);
    // Every GLOBAL_POSITION_INT / ATTITUDE is either used or rejected with a
    // reason: the 149 positions without a fix as `no_fix`; frames delayed by
    // the radio more than `stale_after` (1 s) beyond the best transit time as
    // `stale` (the slow 3DR link buffers bursts: ~2 % here). There are no
    // duplicate or reordered timestamps in this log.
    let nofix = rejected
        .get(&(RejectReason::NoFix, Some("lat/lon")))
        .copied()
        .unwrap_or(0);
    assert_eq!(nofix, 2833 - 2684);
    let stale = c.rejected_for(RejectReason::Stale);
    assert_eq!(
        c.rejected_for(RejectReason::Duplicate) + c.rejected_for(RejectReason::OutOfOrder),
        0
    );
    // Twice (at first fix and after the reboot) the autopilot switches `alt`
    // from ~1 m to MSL (+588 m) between two fixes: the outlier gate holds
    // 4 fixes each time, then re-anchors on the 5th (`position_jump`).
    let jumps = c.rejected_for(RejectReason::PositionJump);
    assert_eq!((jumps, c.gate_reanchors), (8, 2));
    assert_eq!(pos + att + nofix + stale + jumps, 2833 + 2829);
    assert!(stale > 0 && stale < (2833 + 2829) / 30, "stale {stale}");
    assert_eq!(c.rejected_total(), nofix + stale + jumps);
    assert_eq!((c.position_accepted, c.attitude_accepted), (pos, att));
}
