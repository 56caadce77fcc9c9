//! tlog recorder/reader: round trip, corruption, truncation, non-tlog input, and the counts of a real ArduCopter log.
mod support;

use mavlink::dialects::common::{
    MavMessage, ATTITUDE_DATA, GLOBAL_POSITION_INT_DATA, HEARTBEAT_DATA,
};
use mavlink::{MavHeader, MavlinkVersion};
use proptest::prelude::*;
use std::io::Cursor;
use std::time::Duration;
use uavbeam_station::link::codec;
use uavbeam_station::link::tlog::{TlogError, TlogReader, TlogStats, TlogWriter};

const T0: u64 = 1_700_000_000_000_000;

fn frame(i: u32) -> Vec<u8> {
    let header = MavHeader {
        system_id: 1 + (i % 3),
        component_id: 1,
        sequence: i as u8,
    };
    let msg = match i % 3 {
        0 => MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()),
        1 => MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: i * 20,
            roll: 0.01 * i as f32,
            ..Default::default()
        }),
        _ => MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA {
            time_boot_ms: i * 50,
            lat: -353_632_610 + i as i32,
            lon: 1_491_652_300,
            alt: 584_000,
            hdg: u16::MAX,
            ..Default::default()
        }),
    };
    let version = if i.is_multiple_of(2) {
        MavlinkVersion::V2
    } else {
        MavlinkVersion::V1
    };
    codec::encode(version, header, &msg).expect("encode")
}

fn write_log(n: u32) -> (Vec<u8>, Vec<Vec<u8>>) {
    let frames: Vec<_> = (0..n).map(frame).collect();
    let mut w = TlogWriter::new(Vec::new());
    for (i, f) in frames.iter().enumerate() {
        w.write_frame(T0 + 10_000 * i as u64, f).expect("write");
    }
    (w.finish().expect("finish"), frames)
}

fn read_all(bytes: &[u8]) -> (Vec<(u64, Vec<u8>)>, TlogStats) {
    let mut r = TlogReader::new(Cursor::new(bytes)).expect("tlog");
    let mut out = Vec::new();
    for rec in r.by_ref() {
        let rec = rec.expect("record");
        out.push((rec.t_us, rec.raw));
    }
    (out, r.stats().clone())
}

#[test]
fn round_trip_mixed_versions() {
    let (bytes, frames) = write_log(300);
    assert_eq!(
        bytes.len(),
        frames.iter().map(|f| 8 + f.len()).sum::<usize>()
    );
    // Big-endian timestamp first.
    assert_eq!(&bytes[..8], &T0.to_be_bytes());
    let (recs, stats) = read_all(&bytes);
    assert_eq!(recs.len(), 300);
    for (i, (t, raw)) in recs.iter().enumerate() {
        assert_eq!(*t, T0 + 10_000 * i as u64);
        assert_eq!(raw, &frames[i]);
    }
    assert_eq!(stats.messages, 300);
    assert_eq!(
        stats.corrupt_frames + stats.skipped_bytes + stats.resyncs + stats.truncated_tail_bytes,
        0
    );
    assert_eq!(stats.per_msg_id.get(&30), Some(&100));
}

#[test]
fn decoded_messages_survive() {
    let (bytes, _) = write_log(3);
    let r = TlogReader::new(Cursor::new(&bytes)).expect("tlog");
    let recs: Vec<_> = r.map(|r| r.expect("record")).collect();
    assert!(matches!(recs[0].msg, MavMessage::HEARTBEAT(_)));
    assert_eq!(recs[1].version, MavlinkVersion::V1);
    assert_eq!(recs[1].header.system_id, 2);
    match &recs[2].msg {
        MavMessage::GLOBAL_POSITION_INT(g) => assert_eq!(g.lat, -353_632_608),
        other => panic!("{other:?}"),
    }
}

#[test]
fn resynchronises_after_noise_and_counts_corrupt_frames() {
    let (clean, frames) = write_log(40);
    let rec_len = |i: usize| 8 + frames[i].len();
    let off = |i: usize| (0..i).map(rec_len).sum::<usize>();
    let mut bytes = clean.clone();
    // Corrupt the payload of record 5 (CRC fails, record stays aligned).
    bytes[off(5) + 8 + 7] ^= 0xFF;
    // Corrupt the length byte of record 12 (alignment lost).
    bytes[off(12) + 8 + 1] ^= 0x40;
    // Insert 37 noise bytes before record 20.
    let noise: Vec<u8> = (0..37u8).map(|b| b.wrapping_mul(91)).collect();
    let at = off(20);
    bytes.splice(at..at, noise);
    let (recs, stats) = read_all(&bytes);
    assert_eq!(recs.len(), 38, "records 5 and 12 lost: {stats:?}");
    assert_eq!(stats.corrupt_frames, 2, "{stats:?}");
    assert_eq!(stats.resyncs, 2, "{stats:?}");
    assert_eq!(stats.skipped_bytes as usize, rec_len(12) + 37, "{stats:?}");
    // Every surviving record is one we wrote.
    for (_, raw) in &recs {
        assert!(frames.contains(raw));
    }
}

#[test]
fn truncation_at_every_byte_never_panics() {
    let (bytes, frames) = write_log(6);
    for cut in 0..bytes.len() {
        let Ok(r) = TlogReader::new(Cursor::new(&bytes[..cut])) else {
            // Only a cut inside the first record may make it "not a tlog".
            assert!(cut < 8 + frames[0].len(), "cut {cut}");
            continue;
        };
        let mut r = r;
        let n = r.by_ref().filter(|x| x.is_ok()).count();
        let whole = (0..frames.len())
            .take_while(|&i| (0..=i).map(|j| 8 + frames[j].len()).sum::<usize>() <= cut)
            .count();
        assert_eq!(n, whole, "cut {cut}");
        let st = r.stats();
        let consumed: usize = (0..whole).map(|j| 8 + frames[j].len()).sum();
        assert_eq!(
            (st.truncated_tail_bytes + st.skipped_bytes) as usize,
            cut - consumed,
            "cut {cut}: {st:?}"
        );
    }
}

#[test]
fn refuses_non_tlog_input_with_a_hint() {
    // A raw MAVLink stream (no timestamps).
    let raw: Vec<u8> = (0..50).flat_map(frame).collect();
    let e = TlogReader::new(Cursor::new(&raw)).err().expect("must fail");
    assert!(matches!(e, TlogError::NotTlog { .. }));
    assert!(e.to_string().contains("raw MAVLink stream"), "{e}");
    let text = "lat,lon\n1,2\n".repeat(100);
    let e = TlogReader::new(Cursor::new(text.as_bytes()))
        .err()
        .expect("must fail");
    assert!(e.to_string().contains("text file"), "{e}");
    let bin = [0xA3u8, 0x95, 0x80, 0x80, 0x59].repeat(100);
    let e = TlogReader::new(Cursor::new(&bin)).err().expect("must fail");
    assert!(e.to_string().contains("DataFlash"), "{e}");
    // Empty is an empty log, not an error.
    let (recs, _) = read_all(&[]);
    assert!(recs.is_empty());
    // A missing file says which.
    let e = TlogReader::open(std::path::Path::new("/nonexistent/x.tlog"))
        .err()
        .expect("must fail");
    assert!(e.to_string().contains("/nonexistent/x.tlog"), "{e}");
}

#[test]
fn writer_flushes_at_most_once_per_period() {
    let mut w = TlogWriter::new(Vec::new()).with_flush_every(Duration::from_secs(1));
    w.write_frame(T0, &frame(0)).expect("write");
    assert!(w.flush_if_due(Duration::from_millis(0)).expect("flush"));
    w.write_frame(T0, &frame(1)).expect("write");
    assert!(!w.flush_if_due(Duration::from_millis(500)).expect("flush"));
    assert!(w.flush_if_due(Duration::from_millis(1000)).expect("flush"));
    assert!(!w
        .flush_if_due(Duration::from_millis(2500))
        .expect("nothing new"));
    assert_eq!(w.frames(), 2);
}

#[test]
fn file_recorder_appends_and_is_readable() {
    let dir = std::env::temp_dir().join(format!("uavbeam-tlog-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp dir");
    let path = dir.join("rec.tlog");
    let _ = std::fs::remove_file(&path);
    for round in 0..2 {
        let mut w = TlogWriter::create(&path).expect("create");
        for i in 0..10 {
            w.write_frame(T0 + round * 1_000_000 + i, &frame(i as u32))
                .expect("write");
        }
        w.finish().expect("finish");
    }
    let r = TlogReader::open(&path).expect("open");
    assert_eq!(r.count(), 20);
    let _ = std::fs::remove_dir_all(&dir);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, rng_seed: proptest::test_runner::RngSeed::Fixed(0x5eed), ..ProptestConfig::default() })]

    /// Random truncation plus random byte damage: never panics, never yields
    /// more messages than were written, yields only frames that were written
    /// (a CRC collision aside, which these sizes make vanishingly unlikely).
    #[test]
    fn damaged_logs_never_panic(cut_frac in 0.0f64..1.0, flips in proptest::collection::vec((0usize..100_000, any::<u8>()), 0..40)) {
        let (mut bytes, frames) = write_log(60);
        for (at, x) in flips {
            let n = bytes.len();
            bytes[at % n] ^= x;
        }
        let cut = (bytes.len() as f64 * cut_frac) as usize;
        bytes.truncate(cut);
        if let Ok(r) = TlogReader::new(Cursor::new(&bytes)) {
            let mut n = 0;
            for rec in r {
                let rec = rec.expect("in-memory reads do not fail");
                prop_assert!(frames.contains(&rec.raw));
                n += 1;
            }
            prop_assert!(n <= 60);
        }
    }

    /// Arbitrary bytes: no panic.
    #[test]
    fn garbage_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..3000)) {
        if let Ok(r) = TlogReader::new(Cursor::new(&bytes)) {
            for rec in r {
                prop_assert!(rec.is_ok());
            }
        }
    }
}

/// The real ArduCopter log (see shared/data/flightlogs/README.md). Measured
/// with pymavlink (ardupilotmega dialect): 2833 GLOBAL_POSITION_INT (2684
/// with a fix), 2829 ATTITUDE, 1314 corrupt frames, one reboot.
///
/// The records never lose alignment (every record starts with a plausible
/// timestamp and 0xFE), so our counts are exact: the 1314 bad-CRC frames all
/// carry common-dialect ids; the 18,595 ArduPilot-specific frames (ids 150,
/// 152, 158, 163, 165, 166, 178, 193) are unknown to the common dialect and
/// counted as `unknown_frames` (their CRC cannot be checked without the
/// ardupilotmega CRC_EXTRA table); the final record is cut 6 bytes short.
#[test]
fn real_arducopter_log_counts() {
    let Some(path) = support::prerequisites::shared_file(
        "data/flightlogs/dronekit-python_ArduCopter_2015-07-05_real.tlog",
    ) else {
        return;
    };
    let mut r = TlogReader::open(&path).expect("open real log");
    let (mut gpi, mut fix, mut att, mut reboots) = (0u64, 0u64, 0u64, 0u64);
    let mut last_att_ms: Option<u32> = None;
    let mut last_t = 0u64;
    for rec in r.by_ref() {
        let rec = rec.expect("record");
        assert!(rec.t_us >= last_t, "tlog timestamps are ordered");
        last_t = rec.t_us;
        match &rec.msg {
            MavMessage::GLOBAL_POSITION_INT(g) => {
                gpi += 1;
                if g.lat != 0 || g.lon != 0 {
                    fix += 1;
                }
            }
            MavMessage::ATTITUDE(a) => {
                att += 1;
                if last_att_ms.is_some_and(|l| a.time_boot_ms < l) {
                    reboots += 1;
                }
                last_att_ms = Some(a.time_boot_ms);
            }
            _ => {}
        }
    }
    let st = r.stats().clone();
    eprintln!("{st:?}");
    assert_eq!(gpi, 2833);
    assert_eq!(fix, 2684);
    assert_eq!(att, 2829);
    assert_eq!(reboots, 1);
    assert_eq!(st.corrupt_frames, 1314);
    assert_eq!(st.unknown_frames, 18_595);
    assert_eq!(
        st.messages + st.parse_errors,
        56_882,
        "CRC-valid common-dialect frames"
    );
    assert_eq!(st.resyncs, 0);
    assert_eq!(st.skipped_bytes, 0);
    assert!(st.truncated_tail_bytes > 0 && st.truncated_tail_bytes < 8 + 263);
    let total = st.messages + st.parse_errors + st.corrupt_frames + st.unknown_frames;
    assert_eq!(total, 76_791, "every complete record accounted for");
}

/// Every frame of a rotated recording, in order, file after file; each file
/// must be a valid tlog by itself (no corrupt record, no torn tail).
fn read_recording(path: &std::path::Path) -> (Vec<Vec<u8>>, usize) {
    let files = uavbeam_station::link::tlog::recording_files(path);
    let mut frames = Vec::new();
    for f in &files {
        let mut r = TlogReader::open(f).expect("each rotated file is a tlog");
        frames.extend(r.by_ref().map(|rec| rec.expect("record").raw));
        let s = r.stats();
        assert_eq!((s.corrupt_frames, s.truncated_tail_bytes, s.skipped_bytes), (0, 0, 0), "{}", f.display());
    }
    (frames, files.len())
}

#[test]
fn rotation_by_size_loses_no_frame_and_every_file_is_a_tlog() {
    use uavbeam_station::link::tlog::{Rotate, TlogRecorder};
    let dir = std::env::temp_dir().join(format!("uavbeam-rotate-size-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("gs.tlog");
    let limit = 10_000u64;
    let mut rec = TlogRecorder::create(&path, Some(Rotate::parse("10kB").unwrap())).unwrap();
    let sent: Vec<Vec<u8>> = (0..2000).map(frame).collect();
    for (i, f) in sent.iter().enumerate() {
        rec.write_frame(T0 + i as u64 * 1000, f).unwrap();
    }
    let rotations = rec.rotations();
    rec.finish().unwrap();
    let (got, files) = read_recording(&path);
    assert_eq!(got, sent, "every frame, in order, across {files} files");
    let bytes: u64 = sent.iter().map(|f| 8 + f.len() as u64).sum();
    assert!(files as u64 >= bytes / limit && files as u64 == rotations + 1, "{files} files, {rotations} rotations for {bytes} bytes");
    for f in uavbeam_station::link::tlog::recording_files(&path) {
        assert!(std::fs::metadata(&f).unwrap().len() <= limit, "{} over the limit", f.display());
    }
    // A restarted recorder appends to gs.tlog and numbers on after the last.
    let mut rec = TlogRecorder::create(&path, Some(Rotate::Size(limit))).unwrap();
    for (i, f) in sent.iter().enumerate() {
        rec.write_frame(T0 + i as u64 * 1000, f).unwrap();
    }
    rec.finish().unwrap();
    let (got2, files2) = read_recording(&path);
    assert_eq!(got2.len(), 2 * sent.len());
    assert!(files2 > files);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn rotation_by_time_follows_the_record_clock() {
    use uavbeam_station::link::tlog::{Rotate, TlogRecorder};
    let dir = std::env::temp_dir().join(format!("uavbeam-rotate-time-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("gs.tlog");
    let mut rec = TlogRecorder::create(&path, Some(Rotate::parse("1min").unwrap())).unwrap();
    // One frame a second for 10 minutes: a new file every 60 s of records.
    let sent: Vec<Vec<u8>> = (0..600).map(frame).collect();
    for (i, f) in sent.iter().enumerate() {
        rec.write_frame(T0 + i as u64 * 1_000_000, f).unwrap();
    }
    rec.finish().unwrap();
    let (got, files) = read_recording(&path);
    assert_eq!(got, sent);
    assert_eq!(files, 10);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn rotate_spellings() {
    use uavbeam_station::link::tlog::Rotate;
    assert_eq!(Rotate::parse("100MB"), Ok(Rotate::Size(100_000_000)));
    assert_eq!(Rotate::parse("512KiB"), Ok(Rotate::Size(524_288)));
    assert_eq!(Rotate::parse("1h"), Ok(Rotate::Time(Duration::from_secs(3600))));
    assert_eq!(Rotate::parse("30min"), Ok(Rotate::Time(Duration::from_secs(1800))));
    assert_eq!(Rotate::parse("2d"), Ok(Rotate::Time(Duration::from_secs(172_800))));
    for bad in ["", "100", "1x", "10B", "0.5s", "MB", "-1h"] {
        assert!(Rotate::parse(bad).is_err(), "{bad:?} accepted");
    }
}
