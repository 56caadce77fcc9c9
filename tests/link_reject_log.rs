//! Every rejected frame's reason, field and value at DEBUG (issue 14 item 5), rate-limited per reason: at most 5 lines a second, the rest counted and reported with the next line of that reason.
use mavlink::dialects::common::*;
use mavlink::{MavHeader, MavlinkVersion};
use std::io::Write;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use uavbeam_station::link::{LinkConfig, LinkState, RejectReason};

#[derive(Clone, Default)]
struct Buf(Arc<Mutex<Vec<u8>>>);

impl Write for Buf {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

fn frame(seq: u8, msg: &MavMessage) -> Vec<u8> {
    let h = MavHeader { system_id: 42, component_id: 1, sequence: seq };
    let mut out = Vec::new();
    mavlink::write_versioned_msg(&mut out, MavlinkVersion::V2, h, msg).expect("encode");
    out
}

#[test]
fn rejected_frames_logged_with_field_and_value_rate_limited() {
    let buf = Buf::default();
    let w = buf.clone();
    let sub = tracing_subscriber::fmt().with_ansi(false).with_max_level(tracing::Level::DEBUG).with_writer(move || w.clone()).finish();
    let src: SocketAddr = "10.0.0.1:14550".parse().unwrap();
    let mut s = LinkState::new(LinkConfig::default());
    let gpi = |t: u32, hdg: u16| {
        MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: t,
            lat: -353_632_610,
            lon: 1_491_652_300,
            alt: 600_000,
            relative_alt: 16_000,
            hdg,
            ..Default::default()
        })
    };
    tracing::subscriber::with_default(sub, || {
        // 100 fixes with hdg = 36000 (valid is 0…35999) within 0.5 s …
        for i in 0..100u32 {
            s.on_datagram(Duration::from_millis(u64::from(i) * 5), src, &frame(i as u8, &gpi(1000 + i * 5, 36_000)));
        }
        // … and one more 1.5 s later: its line reports the 95 suppressed.
        s.on_datagram(Duration::from_millis(2000), src, &frame(100, &gpi(3000, 36_000)));
    });
    assert_eq!(s.counters().rejected_for(RejectReason::OutOfRange), 101, "every frame still counted");
    let text = String::from_utf8(buf.0.lock().unwrap().clone()).unwrap();
    let lines: Vec<&str> = text.lines().filter(|l| l.contains("frame rejected")).collect();
    eprintln!("{}", lines.join("\n"));
    assert_eq!(lines.len(), 6, "5 in the first second, then one: {text}");
    for l in &lines {
        assert!(l.contains("DEBUG"), "{l}");
        assert!(l.contains("reason=out_of_range"), "{l}");
        assert!(l.contains("field=hdg=36000"), "{l}");
        assert!(l.contains("vehicle=42/1") || l.contains("vehicle=-"), "{l}");
    }
    assert!(lines[..5].iter().all(|l| l.contains("suppressed=0")), "{text}");
    assert!(lines[5].contains("suppressed=95"), "{}", lines[5]);
}
