//! Vehicles over TCP (issue 14 item 1): pymavlink vehicles at once, one over UDP, one connecting with `tcp:` to our `tcpin:` link, one a pymavlink `tcpin:` server our `tcp:` client connects to; each tracked with the UDP one's gain, its streams requested and acknowledged over its own connection, and the per-link counters in the status line.
mod support;
use support::links::{free_tcp_port, lo, mean, report, start};
use uavbeam_station::link::Endpoint;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pymavlink_vehicles_over_tcp_tracked_like_over_udp() {
    let Some(py) = support::prerequisites::venv_python() else { return };
    let (p_in, p_out) = (free_tcp_port(), free_tcp_port());
    let gs = start(vec![Endpoint::TcpServer(lo(p_in)), Endpoint::TcpClient(lo(p_out))], vec![]).await;
    let secs = 6.0;
    let udp = gs.vehicle(&py, 42, &format!("udpout:{}", gs.udp), secs, 3);
    let tcp_to_us = gs.vehicle(&py, 43, &format!("tcp:127.0.0.1:{p_in}"), secs, 4);
    // Our client connects once the Python server is up (≈ 1 s of imports),
    // through its reconnect backoff: this vehicle flies 2 s longer.
    let we_connect = gs.vehicle(&py, 44, &format!("tcpin:127.0.0.1:{p_out}"), secs + 2.0, 5);
    let (udp, tcp_to_us, we_connect) = (udp.await.unwrap(), tcp_to_us.await.unwrap(), we_connect.await.unwrap());
    let reports = [report(&udp, "UDP vehicle"), report(&tcp_to_us, "tcp: vehicle"), report(&we_connect, "tcpin: vehicle")];
    tokio::time::sleep(std::time::Duration::from_millis(600)).await;
    // The last status line with both TCP vehicles connected and listed.
    let up = |s: &&uavbeam_station::publish::StatusLine| {
        let peers = |k: &str| s.links.iter().find(|l| l.kind == k).map_or(0, |l| l.peers);
        peers("tcpin") == 1 && peers("tcp") == 1 && [43, 44].iter().all(|id| s.vehicles.iter().any(|v| v.sysid == *id))
    };
    let status = gs.status.lock().unwrap().iter().rev().find(up).cloned().expect("a status line with both TCP vehicles");
    let (g42, g43, g44) = (gs.gains(42), gs.gains(43), gs.gains(44));
    let summary = gs.stop().await;

    for (sysid, r) in [42, 43, 44].iter().zip(&reports) {
        eprintln!("vehicle {sysid}: {r}");
        assert!(r["set_interval"].as_u64().unwrap_or(0) >= 2, "vehicle {sysid}: stream requests reached it: {r}");
        assert!(r["gs_heartbeats"].as_u64().unwrap_or(0) >= 3, "vehicle {sysid}: our heartbeats reached it: {r}");
    }
    let (m42, m43, m44) = (mean(&g42), mean(&g43), mean(&g44));
    eprintln!("gain: udp {m42:.5} ({} beams), tcp→tcpin {m43:.5} ({}), tcp client {m44:.5} ({})", g42.len(), g43.len(), g44.len());
    for (name, g, m) in [("udp", &g42, m42), ("tcpin", &g43, m43), ("tcp", &g44, m44)] {
        assert!(g.len() > 350, "{name}: only {} beams with an achieved gain", g.len());
        assert!(m > 0.99, "{name}: mean achieved gain {m}");
    }
    assert!((m43 - m42).abs() < 0.005 && (m44 - m42).abs() < 0.005, "same gain as over UDP: {m42} {m43} {m44}");

    // Per-link counters, and each vehicle's link.
    let links: Vec<_> = status.links.iter().map(|l| (l.kind.as_str(), l.state.as_str(), l.peers, l.name.clone())).collect();
    eprintln!("links {links:?}");
    let tcpin = status.links.iter().find(|l| l.kind == "tcpin").expect("tcpin link");
    assert_eq!((tcpin.name.as_str(), tcpin.state.as_str(), tcpin.peers), (format!("tcpin:127.0.0.1:{p_in}").as_str(), "listening", 1));
    let tcp = status.links.iter().find(|l| l.kind == "tcp").expect("tcp link");
    assert_eq!((tcp.state.as_str(), tcp.peers), ("up", 1));
    for l in [tcpin, tcp] {
        assert!(l.frames_in > 300 && l.frames_out >= 5, "{l:?}");
        assert_eq!(l.seq_lost, 0, "TCP loses nothing: {l:?}");
    }
    assert_eq!(tcpin.errors, 0, "{tcpin:?}");
    // The client's errors are its connects refused before the vehicle listened.
    assert!(tcp.errors <= 8, "{tcp:?}");
    for (sysid, via) in [(43, tcpin.name.clone()), (44, tcp.name.clone())] {
        let v = status.vehicles.iter().find(|v| v.sysid == sysid).expect("vehicle line");
        assert_eq!(v.via, via);
        assert_eq!((v.seq_lost, v.loss), (0, 0.0), "{v:?}");
        assert!((10.0..=30.0).contains(&v.position_per_s) && (25.0..=75.0).contains(&v.attitude_per_s), "rates {v:?}");
    }
    let blocks: u64 = summary.vehicles.iter().map(|v| v.block.blocks).sum();
    assert!(summary.deadline_misses * 100 <= blocks, "{} misses in {blocks} blocks", summary.deadline_misses);
}
