//! MAVLink 2 signing end to end, with pymavlink as the signed vehicle (`tests/python/rel_signed_peer.py`): the GS is configured through the config file path (`[mavlink] signing_key_file`, `require_signed = true`).
//! Checks: the peer's signed telemetry is used; every frame the GS sends verifies in
//! pymavlink with the key; unsigned, wrongly signed, replayed and MAVLink 1 frames from
//! a second socket are rejected and counted; the GS never sends anything to that second
//! socket (the reply address is never learned from a rejected frame); the key is in no
//! status line or summary. Skipped, with a note, without `.venv/bin/python`.
mod support;

use support::station::*;
use support::faults::*;
use serde_json::Value;
use std::path::PathBuf;
use std::time::Duration;
use uavbeam_station::config::Config;
use uavbeam_station::service::ServiceOptions;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pymavlink_signed_peer_and_rejected_forgeries() {
    let Some(py) = support::prerequisites::venv_python() else { return };
    let dir = std::env::temp_dir().join(format!("uavbeam-rel-signing-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let key: [u8; 32] = std::array::from_fn(|i| (i as u8).wrapping_mul(37).wrapping_add(11));
    let key_hex: String = key.iter().map(|b| format!("{b:02x}")).collect();
    let key_path = dir.join("mavlink.key");
    std::fs::write(&key_path, format!("{key_hex}\n")).unwrap();
    let toml = format!("[mavlink]\nsigning_key_file = {:?}\nrequire_signed = true\n", key_path.display().to_string());
    let cfg = Config::from_sources(Some(("rel_signing.toml", &toml))).expect("config");
    let mut o = ServiceOptions::from_config(&cfg).expect("options");
    assert!(o.link.require_signed && o.link.signing_key.is_some());
    // The key never shows in the options' Debug (what a log line would print).
    let shown = format!("{o:?}");
    assert!(!shown.contains(&key_hex), "key in Debug output");
    let base = options();
    o.frontend = base.frontend.clone();
    o.publish_targets.clear();
    o.stdout = false;
    o.status_period = Duration::from_millis(100);
    let (lat, lon, alt) = (o.site.lat_deg + 0.001, o.site.lon_deg + 0.001, o.site.alt_m + 100.0);
    let gs = start(o).await;

    let n_bad = 100;
    let port = gs.mavlink.port().to_string();
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/python/rel_signed_peer.py");
    let args = [port, key_hex.clone(), lat.to_string(), lon.to_string(), alt.to_string(), "4".into(), n_bad.to_string()];
    let out = tokio::process::Command::new(&py).arg(&script).args(&args).output().await.expect("run python");
    assert!(out.status.success(), "peer failed: {}", String::from_utf8_lossy(&out.stderr));
    let peer: Value = serde_json::from_slice(&out.stdout).expect("peer JSON");
    sleep_s(0.3).await;
    let rej = rejections(&gs.status);
    let status = gs.status.lock().unwrap().clone();
    let summary = gs.stop().await;
    eprintln!("peer {peer}\nrejections {rej:?}\nsummary {summary:?}");

    let v = summary.vehicles.iter().find(|v| v.sysid == 1).expect("signed vehicle used");
    let signed_sent = peer["sent"]["signed"].as_u64().unwrap();
    let types = &peer["received"]["types"];
    let goodsig = peer["goodsig"].as_u64().unwrap();
    let main_dgrams = peer["received"]["main_datagrams"].as_u64().unwrap();
    // Every GS frame verified in pymavlink: good signatures = frames parsed.
    let parsed: u64 = types.as_object().unwrap().values().map(|x| x.as_u64().unwrap()).sum();
    assert!(main_dgrams >= 4, "GS replies {main_dgrams}");
    assert_eq!(goodsig, parsed, "every frame from the GS is signed with the key");
    assert_eq!(peer["badsig"].as_u64().unwrap(), 0);
    assert_eq!(peer["unsigned_rejected"].as_u64().unwrap(), 0);
    assert!(types["HEARTBEAT"].as_u64().unwrap_or(0) >= 3, "{types}");
    assert!(types["COMMAND_LONG"].as_u64().unwrap_or(0) >= 2, "{types}");
    // The forged frames: 100 unsigned + 100 v1 → unsigned; 100 wrong key + 100 replays → bad_signature.
    assert_eq!(rej["unsigned"], 2 * n_bad, "{rej:?}");
    assert_eq!(rej["bad_signature"], 2 * n_bad, "{rej:?}");
    // Nothing learned from them: no datagram to the second socket, address kept.
    assert_eq!(peer["received"]["other_datagrams"].as_u64().unwrap(), 0, "GS replied to the forger");
    let main_addr = format!("127.0.0.1:{}", peer["main_port"]);
    for s in &status {
        for veh in &s.vehicles {
            assert_eq!(veh.addr, main_addr, "reply address moved");
        }
    }
    // The signed telemetry was used (positions + attitudes).
    assert!(v.msgs_in >= 100, "signed telemetry used: {}", v.msgs_in);
    let all = serde_json::to_string(&status).unwrap() + &format!("{summary:?}");
    assert!(!all.contains(&key_hex));
    row(
        "rel_signing: pymavlink signed peer",
        "require_signed; peer signs with pymavlink; from a 2nd socket: unsigned, wrong key, replayed, MAVLink 1",
        &format!("{signed_sent} signed sent; {n_bad} of each forgery"),
        &format!("unsigned {} , bad_signature {}; 0 datagrams to the 2nd socket; address kept", rej["unsigned"], rej["bad_signature"]),
        &format!("{goodsig}/{parsed} GS frames verified by pymavlink; {} telemetry msgs used", v.msgs_in),
    );
}
