//! A vehicle on a serial line (issue 14 item 1): a `socat` pty pair stands in for a SiK radio at 57600 baud; a pymavlink vehicle on one end, the GS's serial link on the other, tracked with the gain of a pymavlink vehicle over UDP flown at the same time.
mod support;
use std::process::{Command, Stdio};
use std::time::Duration;
use support::links::{mean, report, start};
use uavbeam_station::link::Endpoint;

/// Kills socat when the test ends, however it ends.
struct Socat(std::process::Child);

impl Drop for Socat {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn pymavlink_vehicle_over_a_serial_line_tracked_like_over_udp() {
    let Some(py) = support::prerequisites::venv_python() else { return };
    let Some(socat) = support::prerequisites::socat() else { return };
    let dir = std::env::temp_dir().join(format!("uavbeam-serial-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let (gs_end, vehicle_end) = (dir.join("gs"), dir.join("vehicle"));
    let child = Command::new(socat)
        .args(["-d", "-d"])
        .arg(format!("pty,raw,echo=0,link={}", gs_end.display()))
        .arg(format!("pty,raw,echo=0,link={}", vehicle_end.display()))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("start socat");
    let _socat = Socat(child);
    for _ in 0..100 {
        if gs_end.exists() && vehicle_end.exists() {
            break;
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    assert!(gs_end.exists() && vehicle_end.exists(), "socat made no pty pair");

    let serial = Endpoint::Serial { path: gs_end.display().to_string(), baud: 57_600 };
    let gs = start(vec![serial.clone()], vec![]).await;
    let secs = 6.0;
    let udp = gs.vehicle(&py, 42, &format!("udpout:{}", gs.udp), secs, 3);
    let radio = gs.vehicle(&py, 45, &vehicle_end.display().to_string(), secs, 6);
    let (udp, radio) = (report(&udp.await.unwrap(), "UDP vehicle"), report(&radio.await.unwrap(), "serial vehicle"));
    tokio::time::sleep(Duration::from_millis(600)).await;
    let status = gs.status.lock().unwrap().iter().rev().find(|s| s.vehicles.iter().any(|v| v.sysid == 45 && v.position_per_s > 0.0)).cloned().expect("a status line with the serial vehicle flying");
    let (g42, g45) = (gs.gains(42), gs.gains(45));
    gs.stop().await;

    eprintln!("udp vehicle {udp}\nserial vehicle {radio}");
    assert!(radio["set_interval"].as_u64().unwrap_or(0) >= 2, "stream requests over the serial line: {radio}");
    assert!(radio["gs_heartbeats"].as_u64().unwrap_or(0) >= 3, "our heartbeats over the serial line: {radio}");
    let (m42, m45) = (mean(&g42), mean(&g45));
    eprintln!("gain: udp {m42:.5} ({} beams), serial {m45:.5} ({} beams)", g42.len(), g45.len());
    assert!(g45.len() > 350 && g42.len() > 350, "beams: udp {}, serial {}", g42.len(), g45.len());
    assert!(m45 > 0.99 && (m45 - m42).abs() < 0.005, "same gain as over UDP: {m42} vs {m45}");

    let l = status.links.iter().find(|l| l.kind == "serial").expect("serial link");
    eprintln!("serial link {l:?}");
    assert_eq!((l.name.as_str(), l.state.as_str(), l.peers), (serial.to_string().as_str(), "up", 1));
    assert!(l.frames_in > 300 && l.frames_out >= 5, "{l:?}");
    assert_eq!(l.seq_lost, 0, "{l:?}");
    let v = status.vehicles.iter().find(|v| v.sysid == 45).expect("vehicle line");
    assert_eq!((v.via.as_str(), v.seq_lost), (l.name.as_str(), 0));
    let _ = std::fs::remove_dir_all(&dir);
}
