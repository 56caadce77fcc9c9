//! The stream framer (TCP and serial links) against the datagram codec: frames of every size, MAVLink 1 and 2, with radio noise and corrupt frames between them, cut into random chunks (seeded), come out whole, in order, byte for byte — the frames `codec::scan` finds in the whole stream at once — and the buffer stays bounded.
use mavlink::dialects::common::*;
use mavlink::{MavHeader, MavlinkVersion};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uavbeam_station::link::codec::{self, Scanned, MAX_FRAME_LEN};
use uavbeam_station::link::framer::{Framer, Piece};

fn frame(rng: &mut ChaCha8Rng, seq: u8) -> Vec<u8> {
    let version = if rng.random_bool(0.3) { MavlinkVersion::V1 } else { MavlinkVersion::V2 };
    let h = MavHeader { system_id: rng.random_range(1..=254), component_id: 1, sequence: seq };
    let msg = match rng.random_range(0..5) {
        0 => MavMessage::HEARTBEAT(HEARTBEAT_DATA::default()),
        1 => MavMessage::ATTITUDE(ATTITUDE_DATA { time_boot_ms: rng.random(), roll: rng.random(), ..Default::default() }),
        2 => MavMessage::GLOBAL_POSITION_INT(GLOBAL_POSITION_INT_DATA { lat: rng.random(), lon: rng.random(), hdg: 100, ..Default::default() }),
        3 => MavMessage::COMMAND_LONG(COMMAND_LONG_DATA { param1: rng.random(), target_system: 1, ..Default::default() }),
        // The largest payloads (255 bytes in MAVLink 2).
        _ => MavMessage::FILE_TRANSFER_PROTOCOL(FILE_TRANSFER_PROTOCOL_DATA { payload: [0x55; 251], ..Default::default() }),
    };
    codec::encode(version, h, &msg).expect("encode")
}

/// Random noise that may hold start markers (as a radio's does).
fn noise(rng: &mut ChaCha8Rng) -> Vec<u8> {
    (0..rng.random_range(1..40)).map(|_| if rng.random_bool(0.1) { 0xFD } else { rng.random() }).collect()
}

#[test]
fn random_chunks_give_the_codecs_frames() {
    chunks_against_the_scanner(false);
}

/// With corrupt frames between the good ones. (A framer that took a frame
/// of an unknown id without a start marker after it lost frames here that
/// the scanner finds: seed 0, 194 of 200.)
#[test]
fn random_chunks_with_corrupt_frames_give_the_codecs_frames() {
    chunks_against_the_scanner(true);
}

fn chunks_against_the_scanner(corrupt: bool) {
    for seed in 0..40u64 {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut stream = Vec::new();
        let mut sent = Vec::new();
        for i in 0..200u32 {
            let f = frame(&mut rng, i as u8);
            match rng.random_range(0..10) {
                0 => stream.extend(noise(&mut rng)),
                1 if corrupt => {
                    // A corrupt frame (one payload byte flipped) before the good one.
                    let mut bad = frame(&mut rng, 0);
                    let at = bad.len() - 3;
                    bad[at] ^= 0x5A;
                    stream.extend(bad);
                }
                _ => {}
            }
            stream.extend(&f);
            sent.push(f);
        }
        // The reference: the datagram scanner over the whole stream.
        let reference: Vec<Vec<u8>> = codec::scan(&stream)
            .filter_map(|s| match s {
                Scanned::Frame(f) | Scanned::Unknown(f) => Some(f.bytes.to_vec()),
                Scanned::Bad { .. } => None,
            })
            .collect();
        let mut framer = Framer::new();
        let (mut got, mut junk_bytes) = (Vec::new(), 0usize);
        let mut pos = 0;
        while pos < stream.len() {
            let n = rng.random_range(1..=300).min(stream.len() - pos);
            for p in framer.push(&stream[pos..pos + n]) {
                match p {
                    Piece::Frame(f) => got.push(f),
                    Piece::Junk(j) => junk_bytes += j.len(),
                }
            }
            assert!(framer.pending() <= MAX_FRAME_LEN, "seed {seed}: {} bytes held", framer.pending());
            pos += n;
        }
        for p in framer.finish() {
            match p {
                Piece::Junk(j) => junk_bytes += j.len(),
                Piece::Frame(f) => got.push(f),
            }
        }
        if let Some(i) = (0..got.len().min(reference.len())).find(|&i| got[i] != reference[i]) {
            panic!("seed {seed}: frame {i} differs: framer {:?} scanner {:?}", &got[i][..got[i].len().min(12)], &reference[i][..reference[i].len().min(12)]);
        }
        assert_eq!(got.len(), reference.len(), "seed {seed}: the framer frames vs the scanner (sent {}, junk {junk_bytes}, stream {})", sent.len(), stream.len());
        // Noise full of start markers may hide a frame behind a fake frame of
        // an id the dialect lacks (no CRC to check): rare, and the scanner's
        // behaviour too.
        let found = sent.iter().filter(|f| got.contains(f)).count();
        assert!(found * 100 >= sent.len() * 97, "seed {seed}: {found} of {} frames sent came out", sent.len());
        let framed: usize = got.iter().map(Vec::len).sum();
        assert_eq!(framed + junk_bytes, stream.len(), "seed {seed}: every byte accounted for");
    }
}

#[test]
fn byte_at_a_time_and_pure_noise() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let frames: Vec<Vec<u8>> = (0..50).map(|i| frame(&mut rng, i)).collect();
    let mut framer = Framer::new();
    let mut got = Vec::new();
    for b in frames.concat() {
        for p in framer.push(&[b]) {
            if let Piece::Frame(f) = p {
                got.push(f);
            }
        }
    }
    assert_eq!(got, frames);
    // A megabyte of noise full of start markers (≈ 200,000 of them): a few
    // fake frames at most — a 16-bit CRC passes by chance once in 65,536, and
    // an id the dialect lacks has no CRC — and the buffer stays bounded.
    let mut framer = Framer::new();
    let mut fake = 0;
    for _ in 0..1000 {
        let chunk: Vec<u8> = (0..1024).map(|_| if rng.random_bool(0.2) { 0xFE } else { rng.random() }).collect();
        fake += framer.push(&chunk).iter().filter(|p| matches!(p, Piece::Frame(_))).count();
        assert!(framer.pending() <= MAX_FRAME_LEN);
    }
    eprintln!("{fake} fake frames (ids the dialect lacks, or a CRC passed by chance) out of 1 MB of noise");
    assert!(fake <= 10_000, "{fake} fake frames out of 1 MB of noise");
}
