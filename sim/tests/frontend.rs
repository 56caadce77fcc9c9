//! FrontendServer without sockets: pilots from the truth channel, steer acknowledgements, explicit phase codes, every error reply, and garbage.

use mavlink::dialects::common::{MavMessage, NAMED_VALUE_FLOAT_DATA};
use mavlink::MavHeader;
use nalgebra::Vector3;
use proptest::prelude::*;
use uavbeam_core::array::Upa;
use uavbeam_station::config::Config;
use uavbeam_core::frames::departure_cosine_enu;
use uavbeam_station::frontend::protocol::{
    self, Direction, Body, ErrorCode, MeasureReply, MeasureRequest, Packet, Phase, SteerAck,
    SteerRequest,
};
use uavbeam_core::geodesy::{Geodetic, LocalFrame};
use uavbeam_station::link::codec;
use uavbeam_core::vehicle::VehicleKey;
use uavbeam_core::motion::TruthState;
use uavbeam_sim::frontend::codes_coupling;
use uavbeam_sim::vehicle::sim_state;
use uavbeam_sim::{FrontendParams, FrontendServer};

const V: VehicleKey = VehicleKey {
    sysid: 3,
    compid: 1,
};

fn params(snr_db: f64) -> FrontendParams {
    FrontendParams {
        snr_db,
        seed: 5,
        ..FrontendParams::from_config(&Config::default())
    }
}

fn frame() -> LocalFrame {
    let s = Config::default().site;
    LocalFrame::new(Geodetic::new(s.lat_deg, s.lon_deg, s.alt_m).expect("site")).expect("frame")
}

/// A level UAV at `pos` flying north-east at 25 m/s.
fn truth(pos: Vector3<f64>) -> TruthState {
    TruthState::level(0.0, pos, 25.0, std::f64::consts::FRAC_PI_4)
}

fn truth_datagram(sysid: u8, s: &TruthState, ua_hat: Option<f64>) -> Vec<u8> {
    let h = MavHeader {
        system_id: u32::from(sysid),
        component_id: 1,
        sequence: 0,
    };
    let mut b = codec::encode_v2(
        h,
        &MavMessage::SIM_STATE(sim_state(&frame(), s, 9.80665)),
        None,
    )
    .expect("encode");
    if let Some(u) = ua_hat {
        let nv = MavMessage::NAMED_VALUE_FLOAT(NAMED_VALUE_FLOAT_DATA {
            time_boot_ms: 0,
            value: u as f32,
            name: "UA_HAT".into(),
        });
        b.extend(codec::encode_v2(h, &nv, None).expect("encode"));
    }
    b
}

/// The true (u, v) of a position, computed here (default mount: boresight up, x east).
fn true_uv(p: &Vector3<f64>) -> (f64, f64) {
    (p.x / p.norm(), p.y / p.norm())
}

fn request(id: u32, body: Body) -> Vec<u8> {
    protocol::encode(&Packet {
        request_id: id,
        body,
    })
    .expect("encode")
}

fn measure_req(id: u32, vehicle: VehicleKey, phase: Phase, beams: Vec<Direction>) -> Vec<u8> {
    request(
        id,
        Body::Measure(MeasureRequest {
            vehicle,
            k: 1,
            phase,
            beams,
        }),
    )
}

fn steer_req(id: u32, phase: Phase, u: f64, v: f64) -> Vec<u8> {
    request(
        id,
        Body::Steer(SteerRequest {
            vehicle: V,
            k: 1,
            phase,
            beam: Direction { u, v },
        }),
    )
}

fn reply(fe: &mut FrontendServer, t: f64, req: &[u8]) -> Packet {
    protocol::decode(
        &fe.on_request(t, 1_700_000_000_000_000, req)
            .expect("a reply"),
    )
    .expect("reply decodes")
}

fn magnitudes(p: Packet) -> Vec<f64> {
    match p.body {
        Body::MeasureReply(MeasureReply {
            magnitudes,
            vehicle,
            t_meas_us,
            ..
        }) => {
            assert_eq!(vehicle, V);
            assert_eq!(t_meas_us, 1_700_000_000_000_000);
            magnitudes
        }
        other => panic!("not a measure reply: {other:?}"),
    }
}

fn ack(p: Packet) -> SteerAck {
    match p.body {
        Body::SteerAck(a) => a,
        other => panic!("not a steer ack: {other:?}"),
    }
}

fn error_code(p: &Packet) -> ErrorCode {
    match &p.body {
        Body::Error(e) => e.code,
        other => panic!("not an error: {other:?}"),
    }
}

fn grid(u0: f64, v0: f64, step: f64, half: i32) -> Vec<Direction> {
    let mut b = Vec::new();
    for i in -half..=half {
        for j in -half..=half {
            b.push(Direction {
                u: u0 + f64::from(i) * step,
                v: v0 + f64::from(j) * step,
            });
        }
    }
    b
}

#[test]
fn pilots_peak_at_the_true_direction() {
    let mut fe = FrontendServer::new(params(30.0)).expect("server");
    let pos = Vector3::new(60.0, -40.0, 175.0);
    let s = truth(pos);
    let u_a = departure_cosine_enu(&Vector3::zeros(), &pos, &s.attitude()).expect("u_a");
    fe.on_truth(0.0, &truth_datagram(V.sysid, &s, Some(u_a)));
    assert_eq!((fe.stats().sim_states, fe.stats().ua_hats), (1, 1));
    // The emulator's truth at the request time (1 ms later): 2.5 cm further on.
    let (u, v) = true_uv(&(pos + 0.001 * s.vel_enu));
    let beams = grid(u, v, 0.05, 4);
    let y = magnitudes(reply(
        &mut fe,
        0.001,
        &measure_req(1, V, Phase::Ideal, beams.clone()),
    ));
    assert_eq!(y.len(), 81);
    let best = (0..y.len())
        .max_by(|&a, &b| y[a].total_cmp(&y[b]))
        .expect("max");
    assert_eq!(best, 40, "max-magnitude beam is the centre one (the truth)");
    // Aligned beam and precoder: |r| ≈ √(Nx·Ny·Nu) = √512 (SPEC §2), noise σ = 10^(−30/20).
    assert!(
        (y[40] - 512f64.sqrt()).abs() < 0.2,
        "aligned magnitude {}",
        y[40]
    );
    // Quantised (6-bit) beams on the realisable lattice peak at its nearest point.
    let lat = |x: f64| (x * 32.0).round() / 32.0;
    let qbeams = grid(lat(u), lat(v), 1.0 / 32.0, 3);
    let yq = magnitudes(reply(
        &mut fe,
        0.002,
        &measure_req(2, V, Phase::Quantised { bits: 6 }, qbeams.clone()),
    ));
    let bq = (0..yq.len())
        .max_by(|&a, &b| yq[a].total_cmp(&yq[b]))
        .expect("max");
    assert_eq!(bq, 24, "centre of the 7×7 lattice grid");
    assert_eq!(fe.stats().pilots, 81 + 49);
    assert_eq!(fe.stats().measures, 2);
}

#[test]
fn steer_ack_reports_gain_and_se_against_the_truth() {
    let mut fe = FrontendServer::new(params(20.0)).expect("server");
    let pos = Vector3::new(-30.0, 80.0, 175.0);
    let s = truth(pos);
    let u_a = departure_cosine_enu(&Vector3::zeros(), &pos, &s.attitude()).expect("u_a");
    fe.on_truth(0.0, &truth_datagram(V.sysid, &s, Some(u_a)));
    let (u, v) = true_uv(&pos);
    let on = ack(reply(&mut fe, 0.0, &steer_req(1, Phase::Ideal, u, v)));
    let g = on.gain.expect("gain");
    assert!(g > 0.999 && g <= 1.0, "gain on the truth {g}");
    let se_max = (1.0 + 100.0 * 512.0f64).log2();
    assert!(
        (on.se.expect("se") - se_max).abs() < 0.01,
        "SE {:?} vs {se_max}",
        on.se
    );
    let off = ack(reply(&mut fe, 0.0, &steer_req(2, Phase::Ideal, u + 0.1, v)));
    assert!(
        off.gain.expect("gain") < 0.7,
        "off-truth gain {:?}",
        off.gain
    );
    assert!(off.se.expect("se") < on.se.expect("se"));
    // A misaligned UAV precoder costs SE, not GS gain.
    fe.on_truth(0.0, &truth_datagram(V.sysid, &s, Some(u_a + 0.2)));
    let mis = ack(reply(&mut fe, 0.0, &steer_req(3, Phase::Ideal, u, v)));
    assert!((mis.gain.expect("gain") - g).abs() < 1e-9);
    assert!(mis.se.expect("se") < on.se.expect("se") - 0.5);
    assert_eq!(fe.stats().steers, 3);
}

#[test]
fn explicit_phase_codes_match_quantised_beams() {
    let mut fe = FrontendServer::new(params(40.0)).expect("server");
    let pos = Vector3::new(45.0, 20.0, 175.0);
    fe.on_truth(0.0, &truth_datagram(V.sysid, &truth(pos), None));
    let (u, v) = true_uv(&pos);
    let upa = Upa::new(8, 8);
    let (bu, bv) = (u + 0.013, v - 0.021); // off-lattice: quantisation matters
    let codes: Vec<u8> = upa
        .phase_codes(bu, bv, 6)
        .into_iter()
        .map(|c| c as u8)
        .collect();
    let q = uavbeam_core::array::Beam::quantised(bu, bv, 6);
    assert!((codes_coupling(&upa, 6, &codes, u, v) - upa.coupling(&q, u, v)).norm() < 1e-9);
    let a_codes = ack(reply(
        &mut fe,
        0.0,
        &request(
            1,
            Body::Steer(SteerRequest {
                vehicle: V,
                k: 1,
                phase: Phase::Codes {
                    bits: 6,
                    n_elements: 64,
                    codes: codes.clone(),
                },
                beam: Direction { u: bu, v: bv },
            }),
        ),
    ));
    let a_q = ack(reply(
        &mut fe,
        0.0,
        &steer_req(2, Phase::Quantised { bits: 6 }, bu, bv),
    ));
    assert!((a_codes.gain.expect("g") - a_q.gain.expect("g")).abs() < 1e-9);
    // Measured: the same magnitude up to noise (σ = 0.01 at 40 dB).
    let mut two = codes.clone();
    two.extend(upa.phase_codes(u + 0.3, v, 6).into_iter().map(|c| c as u8));
    let y = magnitudes(reply(
        &mut fe,
        0.0,
        &measure_req(
            3,
            V,
            Phase::Codes {
                bits: 6,
                n_elements: 64,
                codes: two,
            },
            vec![Direction { u: bu, v: bv }, Direction { u: u + 0.3, v }],
        ),
    ));
    let expect = upa.coupling(&q, u, v).norm() * 8f64.sqrt(); // aligned precoder (no UA_HAT sent)
    assert!((y[0] - expect).abs() < 0.06, "{} vs {expect}", y[0]);
    assert!(y[1] < y[0] / 2.0);
    // Codes for a different array size are refused.
    let bad = measure_req(
        4,
        V,
        Phase::Codes {
            bits: 6,
            n_elements: 16,
            codes: vec![0; 16],
        },
        vec![Direction { u, v }],
    );
    assert_eq!(error_code(&reply(&mut fe, 0.0, &bad)), ErrorCode::Malformed);
}

#[test]
fn errors_are_replies_and_counted() {
    let mut fe = FrontendServer::new(params(10.0)).expect("server");
    let b = vec![Direction { u: 0.1, v: 0.1 }];
    // No truth at all.
    let r = reply(&mut fe, 0.0, &measure_req(7, V, Phase::Ideal, b.clone()));
    assert_eq!(
        (r.request_id, error_code(&r)),
        (7, ErrorCode::UnknownVehicle)
    );
    fe.on_truth(
        0.0,
        &truth_datagram(V.sysid, &truth(Vector3::new(30.0, 30.0, 175.0)), None),
    );
    // Another vehicle.
    let other = VehicleKey {
        sysid: 9,
        compid: 1,
    };
    assert_eq!(
        error_code(&reply(
            &mut fe,
            0.1,
            &measure_req(8, other, Phase::Ideal, b.clone())
        )),
        ErrorCode::UnknownVehicle
    );
    // Truth too old to extrapolate (0.5 s).
    assert_eq!(
        error_code(&reply(
            &mut fe,
            2.0,
            &measure_req(9, V, Phase::Ideal, b.clone())
        )),
        ErrorCode::Busy
    );
    assert_eq!(
        error_code(&reply(&mut fe, 2.0, &steer_req(10, Phase::Ideal, 0.1, 0.1))),
        ErrorCode::Busy
    );
    // Fresh truth: answered again.
    fe.on_truth(
        2.0,
        &truth_datagram(V.sysid, &truth(Vector3::new(30.0, 30.0, 175.0)), None),
    );
    assert!(matches!(
        reply(&mut fe, 2.01, &measure_req(11, V, Phase::Ideal, b.clone())).body,
        Body::MeasureReply(_)
    ));
    // Malformed: garbage, truncated, wrong version (request id kept when readable).
    let r = reply(&mut fe, 2.0, b"hello");
    assert_eq!((r.request_id, error_code(&r)), (0, ErrorCode::Malformed));
    let good = measure_req(12, V, Phase::Ideal, b.clone());
    let r = reply(&mut fe, 2.0, &good[..good.len() - 3]);
    assert_eq!((r.request_id, error_code(&r)), (12, ErrorCode::Malformed));
    let mut v2 = good.clone();
    v2[4] = 2;
    let r = reply(&mut fe, 2.0, &v2);
    assert_eq!(
        (r.request_id, error_code(&r)),
        (12, ErrorCode::UnsupportedVersion)
    );
    // Replies and errors are not requests: no answer (no ping-pong).
    let not_req = request(
        13,
        Body::SteerAck(SteerAck {
            vehicle: V,
            t_us: 1,
            gain: None,
            se: None,
        }),
    );
    assert!(fe.on_request(2.0, 0, &not_req).is_none());
    let s = *fe.stats();
    assert_eq!(
        (
            s.err_unknown_vehicle,
            s.err_no_truth,
            s.err_malformed,
            s.err_unsupported_version
        ),
        (2, 2, 2, 1)
    );
    assert_eq!((s.not_requests, s.requests, s.measures), (1, 9, 1));
    assert_eq!(s.errors(), 7);
    // Truth-channel junk is counted, never fatal.
    fe.on_truth(2.0, b"\xfd\x09junk");
    fe.on_truth(
        2.0,
        &codec::encode_v2(
            MavHeader::default(),
            &MavMessage::HEARTBEAT(Default::default()),
            None,
        )
        .expect("hb"),
    );
    assert_eq!((fe.stats().truth_bad, fe.stats().truth_ignored), (1, 1));
    // SIM_STATE without a position (lat_int = lon_int = 0) is refused.
    let mut ss = sim_state(&frame(), &truth(Vector3::new(30.0, 30.0, 175.0)), 9.8);
    ss.lat_int = 0;
    ss.lon_int = 0;
    fe.on_truth(
        2.0,
        &codec::encode_v2(MavHeader::default(), &MavMessage::SIM_STATE(ss), None).expect("ss"),
    );
    assert_eq!(fe.stats().sim_states_rejected, 1);
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, rng_seed: proptest::test_runner::RngSeed::Fixed(3), ..ProptestConfig::default() })]

    #[test]
    fn any_datagram_gets_a_decodable_answer_or_none(d in proptest::collection::vec(any::<u8>(), 0..400), flip in any::<(usize, u8)>()) {
        let mut fe = FrontendServer::new(params(10.0)).expect("server");
        fe.on_truth(0.0, &truth_datagram(V.sysid, &truth(Vector3::new(30.0, 30.0, 175.0)), None));
        fe.on_truth(0.0, &d);
        if let Some(r) = fe.on_request(0.0, 0, &d) {
            prop_assert!(protocol::decode(&r).is_ok());
        }
        // Damaged valid requests too.
        let mut m = measure_req(1, V, Phase::Quantised { bits: 6 }, grid(0.1, 0.1, 0.03, 2));
        let n = m.len();
        m[flip.0 % n] ^= flip.1;
        if let Some(r) = fe.on_request(0.0, 0, &m) {
            prop_assert!(protocol::decode(&r).is_ok());
        }
    }
}
