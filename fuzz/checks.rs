//! The properties the fuzz targets check, shared with `tests/rel_fuzz_corpus.rs` (which replays the committed corpora and regression inputs on the stable toolchain in every `cargo test`).
#![allow(dead_code)]
use std::time::Duration;
use uavbeam_station::frontend::protocol;
use uavbeam_station::link::{LinkConfig, LinkEvent, LinkState, SigningKey, TelemetryData};
use uavbeam_station::link::tlog::TlogReader;

/// Datagram → validated event (`LinkState::on_datagram`): never panics, and
/// whatever is accepted as telemetry is finite and in range. The input is
/// split into datagrams at 0xAA bytes; each chunk's first byte picks one of
/// three source addresses, so sequences exercise the per-vehicle state
/// (message clock, outlier gate, address rules, table bound). A first byte
/// with the top bit set enables signing.
pub fn link_datagram(data: &[u8]) {
    let signed = data.first().is_some_and(|b| b & 0x80 != 0);
    let cfg = LinkConfig {
        signing_key: signed.then(|| SigningKey::from_bytes([7; 32])),
        max_vehicles: 4,
        ..LinkConfig::default()
    };
    let mut s = LinkState::new(cfg);
    let mut now = Duration::ZERO;
    for (i, chunk) in data.split(|&b| b == 0xAA).enumerate() {
        let port = 14550 + u16::from(chunk.first().copied().unwrap_or(0) % 3);
        let src = std::net::SocketAddr::from(([127, 0, 0, 1], port));
        now += Duration::from_millis(u64::from(chunk.len() as u8 % 64) + i as u64 % 7);
        for ev in s.on_datagram(now, src, chunk) {
            if let LinkEvent::Telemetry { data, .. } = ev {
                match data {
                    TelemetryData::Position(p) => {
                        assert!(p.lat_deg.abs() <= 90.0 && p.lon_deg.abs() <= 180.0);
                        assert!(p.alt_msl_m.is_finite() && p.vel_ned_mps.iter().all(|v| v.abs() <= 150.0));
                    }
                    TelemetryData::Attitude(a) => {
                        assert!(a.roll_rad.is_finite() && a.pitch_rad.is_finite() && a.yaw_rad.is_finite());
                        assert!(a.rates_rps.iter().all(|r| r.is_finite()));
                    }
                }
            }
        }
        s.tick(now);
        let _ = s.poll(now);
    }
    assert!(s.vehicle_count() <= 4);
}

/// Front-end protocol parser: never panics; whatever decodes re-encodes, and
/// the re-encoding is a fixed point (decode ∘ encode is the identity on bytes).
pub fn frontend_protocol(data: &[u8]) {
    if let Ok(p) = protocol::decode(data) {
        let bytes = protocol::encode(&p).expect("a decoded packet encodes");
        let again = protocol::decode(&bytes).expect("a re-encoded packet decodes");
        assert_eq!(bytes, protocol::encode(&again).expect("encodes"), "{p:?}");
    }
}

/// Config parser over TOML: never panics; an accepted config turns into
/// service options or an error.
pub fn config_toml(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(cfg) = uavbeam_station::config::Config::from_sources(Some(("fuzz.toml", text))) {
        // Key files and host names need the file system / DNS: left to tests.
        let plain = cfg.mavlink.signing_key_file.is_none() && !text.contains("localhost") && !text.contains("udp");
        if plain {
            let _ = uavbeam_station::service::ServiceOptions::from_config(&cfg);
        }
    }
}

/// tlog reader: never panics, terminates, and yields at most one record per
/// 9 input bytes (timestamp + the smallest frame).
pub fn tlog_reader(data: &[u8]) {
    if let Ok(r) = TlogReader::new(data) {
        let mut n = 0usize;
        for rec in r {
            n += 1;
            assert!(n <= data.len() / 9 + 1, "more records than the input can hold");
            if let Ok(rec) = rec {
                assert!(rec.raw.len() <= 280);
            }
        }
    }
}
