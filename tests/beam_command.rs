//! Beam-command angles (issue #13 part 3): the array-frame azimuth/elevation of (u, v) and the compass bearing/elevation of the position, against closed forms; the documented examples parse.
use nalgebra::Vector3;
use uavbeam_core::frames::ArrayMount;
use uavbeam_station::publish::{Line, SCHEMA_VERSION};
use uavbeam_station::service::beam_angles;

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn the_issues_numbers_against_the_closed_forms() {
    // u = 0.3927, v = 0.3335 (the issue): array azimuth atan2(v, u) = 40.34°,
    // elevation acos(√(u² + v²)) = 58.99°; the position is somewhere else
    // entirely (schema 1 published its compass azimuth, 49.66°, as `az_deg`).
    // The issue's published numbers, not π/8.
    #[allow(clippy::approx_constant)]
    let (u, v) = (0.3927, 0.3335);
    let pos = [118.0, 100.0, 150.0];
    let a = beam_angles([u, v], pos);
    assert!(close(a.az_array_deg, 40.34, 0.005), "{a:?}");
    assert!(close(a.az_array_deg, v.atan2(u).to_degrees(), 1e-12));
    assert!(close(a.el_array_deg, (u * u + v * v).sqrt().acos().to_degrees(), 1e-12) && close(a.el_array_deg, 58.99, 0.01), "{a:?}");
    let horiz = pos[0].hypot(pos[1]);
    assert!(close(a.bearing_deg, pos[0].atan2(pos[1]).to_degrees(), 1e-9) && close(a.bearing_deg, 49.72, 0.01), "{a:?}");
    assert!(close(a.elevation_deg, pos[2].atan2(horiz).to_degrees(), 1e-9), "{a:?}");
    // Quadrants and boresight: azimuth in [0, 360).
    assert!(close(beam_angles([-0.3, -0.3], pos).az_array_deg, 225.0, 1e-9));
    assert!(close(beam_angles([0.0, -0.5], pos).az_array_deg, 270.0, 1e-9));
    let b = beam_angles([0.0, 0.0], pos);
    assert_eq!((b.az_array_deg, b.el_array_deg), (0.0, 90.0));
    // Outside the unit disk is not a direction: clamped to the array plane, never NaN.
    assert_eq!(beam_angles([0.9, 0.9], pos).el_array_deg, 0.0);
    // A position at the site has no bearing (null in JSON).
    assert!(beam_angles([0.1, 0.1], [0.0; 3]).bearing_deg.is_nan());
}

#[test]
fn tilted_ninety_degrees_the_frames_differ_and_each_is_right() {
    // Array boresight horizontal (tilt 90°): a vehicle high up is high in
    // compass elevation but near the array plane. The issue's case: compass
    // elevation 63.9°, array elevation 16.2°.
    let f = ArrayMount { yaw_deg: 0.0, tilt_deg: 90.0 }.frame();
    let bore = f.boresight_enu();
    // Elevation 63.9°, bearing chosen so the angle off boresight is 73.8°.
    let el = 63.9f64.to_radians();
    let off_bore = (90.0f64 - 16.2).to_radians();
    let (bx, by) = (bore.x, bore.y);
    let bore_az = bx.atan2(by);
    let daz = (off_bore.cos() / el.cos()).acos();
    let az = bore_az + daz;
    let dir = Vector3::new(az.sin() * el.cos(), az.cos() * el.cos(), el.sin());
    let pos = dir * 400.0;
    let (u, v) = f.uv(&pos).expect("in front of the array");
    let a = beam_angles([u, v], [pos.x, pos.y, pos.z]);
    assert!(close(a.elevation_deg, 63.9, 1e-9), "{a:?}");
    assert!(close(a.el_array_deg, 16.2, 1e-9), "{a:?}");
    // The array elevation is 90° − the angle between the direction and boresight.
    let angle = dir.dot(&bore).clamp(-1.0, 1.0).acos().to_degrees();
    assert!(close(a.el_array_deg, 90.0 - angle, 1e-9));
    assert!(close(a.bearing_deg, az.to_degrees().rem_euclid(360.0), 1e-9), "{a:?}");
    eprintln!(
        "ROW | beam_command: tilt 90° | vehicle at compass elevation 63.9° | u {u:.4}, v {v:.4} | published el_array_deg {:.1}, elevation_deg {:.1}, az_array_deg {:.2}, bearing_deg {:.2} | closed forms agree to 1e-9 |",
        a.el_array_deg, a.elevation_deg, a.az_array_deg, a.bearing_deg
    );
}

#[test]
fn the_documented_examples_parse_with_the_documented_angles() {
    let doc = include_str!("../docs/beam-command.md");
    let blocks: Vec<&str> = doc.split("```json").skip(1).filter_map(|b| b.split("```").next()).collect();
    assert_eq!(blocks.len(), 3, "a beam, a status and a block example");
    for b in &blocks {
        match Line::parse(b.trim()).unwrap_or_else(|e| panic!("example does not parse: {e}\n{b}")) {
            Line::Beam(c) => {
                assert_eq!(c.schema, SCHEMA_VERSION);
                let a = beam_angles([c.u, c.v], c.enu_m);
                for (name, doc, closed) in [
                    ("az_array_deg", c.az_array_deg, a.az_array_deg),
                    ("el_array_deg", c.el_array_deg, a.el_array_deg),
                    ("bearing_deg", c.bearing_deg, a.bearing_deg),
                    ("elevation_deg", c.elevation_deg, a.elevation_deg),
                ] {
                    assert!(close(doc, closed, 0.01), "{name}: doc {doc} vs {closed}");
                }
            }
            Line::Status(s) => {
                assert_eq!(s.schema, SCHEMA_VERSION);
                assert_eq!(s.vehicles[0].clock, "ok");
            }
            Line::Block(d) => {
                assert_eq!(d.schema, SCHEMA_VERSION);
                assert_eq!(d.beams.len(), d.magnitudes.len());
            }
        }
    }
    // Schema 1's names are gone from the doc (except in its change notes).
    let body = doc.split("## Changes").next().unwrap_or(doc);
    assert!(!body.contains("\"az_deg\"") && !body.contains("`az_deg`"));
}
