//! The survey pattern: a lawnmower of north–south lines over a rectangle, then back to the first line's start.
use super::path::PathFollower;
use super::params::MissionParams;

/// Lines at east_min, east_min + spacing, … (the last at east_max), flown
/// alternately north and south; the path closes back to the start.
pub fn path(p: &MissionParams) -> PathFollower {
    let [e0, n0, e1, n1] = p.area_m;
    let lines = ((e1 - e0) / p.spacing_m).ceil().max(1.0) as usize;
    let mut pts = Vec::with_capacity(2 * (lines + 1));
    for i in 0..=lines {
        let e = (e0 + i as f64 * p.spacing_m).min(e1);
        if i % 2 == 0 {
            pts.extend([[e, n0], [e, n1]]);
        } else {
            pts.extend([[e, n1], [e, n0]]);
        }
    }
    PathFollower::new(&pts, true, p.lookahead_m)
}
