//! Over real UDP sockets: vehicle → truth socket → front-end emulator, driven by a protocol client; and a fleet of vehicles with their own sysids and source ports answering SET_MESSAGE_INTERVAL.

use mavlink::dialects::common::*;
use mavlink::MavHeader;
use nalgebra::Vector3;
use std::collections::{BTreeMap, BTreeSet};
use std::net::SocketAddr;
use std::time::Duration;
use tokio::net::UdpSocket;
use tokio::time::{timeout, Instant};
use uavbeam_station::config::{Config, HostPort};
use uavbeam_station::frontend::protocol::{
    self, Direction, Body, ErrorCode, MeasureRequest, Packet, Phase, SteerRequest,
};
use uavbeam_core::geodesy::{Geodetic, LocalFrame};
use uavbeam_station::link::codec::{self, Scanned};
use uavbeam_core::vehicle::VehicleKey;
use uavbeam_sim::{
    run_vehicles, spawn_frontend, spawn_vehicles, FrontendOptions, FrontendParams, VehicleOptions,
};

fn hp(addr: SocketAddr) -> HostPort {
    HostPort {
        host: addr.ip().to_string(),
        port: addr.port(),
    }
}

fn local() -> HostPort {
    HostPort {
        host: "127.0.0.1".into(),
        port: 0,
    }
}

async fn bind() -> UdpSocket {
    UdpSocket::bind("127.0.0.1:0").await.expect("bind")
}

fn frames(bytes: &[u8]) -> Vec<(u8, MavMessage)> {
    codec::scan(bytes)
        .filter_map(|i| match i {
            Scanned::Frame(f) => Some((f.sysid, f.parse().expect("decodes"))),
            _ => None,
        })
        .collect()
}

/// The truth the test decodes itself from a SIM_STATE: ENU position and velocity.
fn decode_truth(frame: &LocalFrame, s: &SIM_STATE_DATA) -> (Vector3<f64>, Vector3<f64>) {
    let g = Geodetic::new(
        f64::from(s.lat_int) * 1e-7,
        f64::from(s.lon_int) * 1e-7,
        f64::from(s.alt),
    )
    .expect("geodetic");
    (
        frame.to_enu(&g),
        Vector3::new(f64::from(s.ve), f64::from(s.vn), -f64::from(s.vd)),
    )
}

async fn ask(client: &UdpSocket, fe: SocketAddr, p: &Packet) -> Packet {
    client
        .send_to(&protocol::encode(p).expect("encode"), fe)
        .await
        .expect("send");
    let mut buf = vec![0u8; 65_536];
    loop {
        let (n, _) = timeout(Duration::from_secs(2), client.recv_from(&mut buf))
            .await
            .expect("reply in time")
            .expect("recv");
        let r = protocol::decode(&buf[..n]).expect("reply decodes");
        if r.request_id == p.request_id {
            return r;
        }
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn vehicle_truth_drives_the_frontend_emulator() {
    let cfg = Config::default();
    let site = cfg.site;
    let frame =
        LocalFrame::new(Geodetic::new(site.lat_deg, site.lon_deg, site.alt_m).expect("site"))
            .expect("frame");
    let fe = spawn_frontend(FrontendOptions::new(
        local(),
        local(),
        FrontendParams {
            snr_db: 30.0,
            seed: 1,
            ..FrontendParams::from_config(&cfg)
        },
    ))
    .await
    .expect("frontend");
    // The vehicle's truth goes through a tee so this test reads the truth independently.
    let tee = bind().await;
    let gcs = bind().await;
    let mut opts = VehicleOptions::new(hp(gcs.local_addr().expect("addr")), site);
    opts.truth = Some(hp(tee.local_addr().expect("addr")));
    opts.sysid = 7;
    opts.seed = 11;
    let fleet = spawn_vehicles(opts).await.expect("vehicles");
    let client = bind().await;
    let key = VehicleKey {
        sysid: 7,
        compid: 1,
    };
    let mut buf = vec![0u8; 65_536];
    let mut checked = 0;
    let mut forwarded = 0;
    while checked < 5 {
        let (n, _) = timeout(Duration::from_secs(2), tee.recv_from(&mut buf))
            .await
            .expect("truth in time")
            .expect("recv");
        tee.send_to(&buf[..n], fe.truth_addr)
            .await
            .expect("forward");
        let t_rx = Instant::now();
        forwarded += 1;
        if forwarded % 20 != 0 {
            continue;
        }
        let Some(s) = frames(&buf[..n])
            .into_iter()
            .find_map(|(sysid, m)| match m {
                MavMessage::SIM_STATE(s) if sysid == 7 => Some(s),
                _ => None,
            })
        else {
            panic!("no SIM_STATE in a truth datagram");
        };
        let (pos, vel) = decode_truth(&frame, &s);
        // Direction at the time the request will be measured (≈ now).
        let p = pos + vel * t_rx.elapsed().as_secs_f64();
        let (u, v) = (p.x / p.norm(), p.y / p.norm());
        let step = 0.04;
        let beams: Vec<Direction> = (-3..=3)
            .flat_map(|i| {
                (-3..=3).map(move |j| Direction {
                    u: u + f64::from(i) * step,
                    v: v + f64::from(j) * step,
                })
            })
            .collect();
        let r = ask(
            &client,
            fe.listen_addr,
            &Packet {
                request_id: 100 + checked,
                body: Body::Measure(MeasureRequest {
                    vehicle: key,
                    k: u64::from(checked),
                    phase: Phase::Ideal,
                    beams: beams.clone(),
                }),
            },
        )
        .await;
        let Body::MeasureReply(m) = r.body else {
            panic!("measure failed: {r:?}")
        };
        let best = (0..m.magnitudes.len())
            .max_by(|&a, &b| m.magnitudes[a].total_cmp(&m.magnitudes[b]))
            .expect("max");
        let nearest = (0..beams.len())
            .min_by(|&a, &b| {
                ((beams[a].u - u).hypot(beams[a].v - v))
                    .total_cmp(&(beams[b].u - u).hypot(beams[b].v - v))
            })
            .expect("min");
        assert_eq!(
            best, nearest,
            "max-magnitude beam {best} vs nearest to the truth {nearest}: {:?}",
            m.magnitudes
        );
        // Steer on and off the truth.
        let on = ask(
            &client,
            fe.listen_addr,
            &Packet {
                request_id: 200 + checked,
                body: Body::Steer(SteerRequest {
                    vehicle: key,
                    k: 0,
                    phase: Phase::Ideal,
                    beam: Direction { u, v },
                }),
            },
        )
        .await;
        let Body::SteerAck(on) = on.body else {
            panic!("steer failed: {on:?}")
        };
        assert!(
            on.gain.expect("gain") > 0.99,
            "gain at the truth {:?}",
            on.gain
        );
        let off = ask(
            &client,
            fe.listen_addr,
            &Packet {
                request_id: 300 + checked,
                body: Body::Steer(SteerRequest {
                    vehicle: key,
                    k: 0,
                    phase: Phase::Ideal,
                    beam: Direction {
                        u: u + 0.08,
                        v: v - 0.08,
                    },
                }),
            },
        )
        .await;
        let Body::SteerAck(off) = off.body else {
            panic!("steer failed: {off:?}")
        };
        assert!(
            off.gain.expect("gain") < 0.7 * on.gain.expect("gain"),
            "off-truth gain {:?}",
            off.gain
        );
        checked += 1;
    }
    // An unknown vehicle is an error reply, not silence.
    let r = ask(
        &client,
        fe.listen_addr,
        &Packet {
            request_id: 999,
            body: Body::Measure(MeasureRequest {
                vehicle: VehicleKey {
                    sysid: 99,
                    compid: 1,
                },
                k: 0,
                phase: Phase::Ideal,
                beams: vec![Direction { u: 0.0, v: 0.0 }],
            }),
        },
    )
    .await;
    assert!(
        matches!(r.body, Body::Error(ref e) if e.code == ErrorCode::UnknownVehicle),
        "{r:?}"
    );
    let reports = fleet.stop().await.expect("stop");
    assert!(reports[0].stats.truth >= forwarded);
    let stats = fe.stop().await.expect("frontend stop");
    assert_eq!(
        (stats.measures, stats.steers, stats.pilots),
        (5, 10, 5 * 49)
    );
    assert!(
        stats.sim_states >= forwarded - 1 && stats.ua_hats >= forwarded - 1,
        "{stats:?}"
    );
    assert_eq!(stats.err_unknown_vehicle, 1);
    // The telemetry went to the GS socket meanwhile.
    let (n, _) = gcs.recv_from(&mut buf).await.expect("telemetry");
    assert!(!frames(&buf[..n]).is_empty());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_fleet_has_distinct_sysids_ports_and_answers_commands() {
    let gs = bind().await;
    let gs_addr = gs.local_addr().expect("addr");
    let mut opts = VehicleOptions::new(hp(gs_addr), Config::default().site);
    opts.sysid = 5;
    opts.vehicles = 3;
    opts.seed = 2;
    let fleet = spawn_vehicles(opts).await.expect("vehicles");
    let ports: BTreeSet<u16> = fleet
        .vehicles()
        .iter()
        .map(|v| v.gcs_local.port())
        .collect();
    assert_eq!(ports.len(), 3, "one socket per vehicle");
    let mut by_addr: BTreeMap<SocketAddr, BTreeSet<u8>> = BTreeMap::new();
    let mut first_pos: BTreeMap<u8, (i32, i32)> = BTreeMap::new();
    let mut buf = vec![0u8; 65_536];
    let end = Instant::now() + Duration::from_millis(1500);
    let mut asked = false;
    let mut acked: Option<(SocketAddr, COMMAND_ACK_DATA)> = None;
    while Instant::now() < end || (acked.is_none() && Instant::now() < end + Duration::from_secs(3))
    {
        let (n, src) = timeout(Duration::from_secs(2), gs.recv_from(&mut buf))
            .await
            .expect("telemetry in time")
            .expect("recv");
        for (sysid, m) in frames(&buf[..n]) {
            by_addr.entry(src).or_default().insert(sysid);
            match m {
                MavMessage::GLOBAL_POSITION_INT(p) => {
                    first_pos.entry(sysid).or_insert((p.lat, p.lon));
                }
                MavMessage::COMMAND_ACK(a) => acked = Some((src, a)),
                _ => {}
            }
            // Ask vehicle 6, at the address it sends from, to stop ATTITUDE.
            if sysid == 6 && !asked {
                asked = true;
                let cmd = MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
                    param1: 30.0,
                    param2: -1.0,
                    command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
                    target_system: 6,
                    target_component: 1,
                    ..COMMAND_LONG_DATA::default()
                });
                let b = codec::encode_v2(
                    MavHeader {
                        system_id: 250,
                        component_id: 190,
                        sequence: 0,
                    },
                    &cmd,
                    None,
                )
                .expect("encode");
                gs.send_to(&b, src).await.expect("send");
            }
        }
    }
    let sysids: BTreeSet<u8> = by_addr.values().flatten().copied().collect();
    assert_eq!(sysids, BTreeSet::from([5, 6, 7]));
    assert_eq!(by_addr.len(), 3, "three source addresses: {by_addr:?}");
    assert!(
        by_addr.values().all(|s| s.len() == 1),
        "one sysid per source address: {by_addr:?}"
    );
    let (ack_src, ack) = acked.expect("ack");
    assert_eq!(
        by_addr[&ack_src],
        BTreeSet::from([6]),
        "the ack comes from vehicle 6's socket"
    );
    assert_eq!(
        (ack.command, ack.result, ack.target_system),
        (
            MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            MavResult::MAV_RESULT_ACCEPTED,
            250
        )
    );
    let starts: BTreeSet<(i32, i32)> = first_pos.values().copied().collect();
    assert_eq!(
        starts.len(),
        3,
        "each vehicle its own trajectory: {first_pos:?}"
    );
    let reports = fleet.stop().await.expect("stop");
    let r6 = reports
        .iter()
        .find(|r| r.info.sysid == 6)
        .expect("vehicle 6");
    let r5 = reports
        .iter()
        .find(|r| r.info.sysid == 5)
        .expect("vehicle 5");
    assert!(
        r6.stats.attitudes < r5.stats.attitudes,
        "vehicle 6 stopped ATTITUDE: {} vs {}",
        r6.stats.attitudes,
        r5.stats.attitudes
    );
    assert_eq!(r6.stats.command_acks, 1);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn run_vehicles_stops_after_its_duration() {
    let gs = bind().await;
    let mut opts = VehicleOptions::new(hp(gs.local_addr().expect("addr")), Config::default().site);
    opts.duration = Some(Duration::from_millis(500));
    let t0 = Instant::now();
    let reports = timeout(
        Duration::from_secs(5),
        run_vehicles(opts, std::future::pending()),
    )
    .await
    .expect("stops by itself")
    .expect("run");
    assert!(t0.elapsed() >= Duration::from_millis(490));
    assert_eq!(reports.len(), 1);
    let s = reports[0].stats;
    // 0 … 500 ms inclusive: positions every 50 ms, attitudes every 20 ms.
    assert_eq!(
        (s.heartbeats, s.positions, s.attitudes),
        (1, 11, 26),
        "{s:?}"
    );
    assert_eq!(reports[0].send_errors, 0);
}
