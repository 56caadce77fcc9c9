//! The corridor pass: a straight leg from start to end (e.g. along a line of sites), then back (`turn_back`) or on along the same line.
use super::path::PathFollower;
use super::params::MissionParams;

pub fn path(p: &MissionParams) -> PathFollower {
    PathFollower::new(&[p.start_m, p.end_m], p.turn_back, p.lookahead_m)
}
