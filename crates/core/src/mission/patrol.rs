//! The patrol pattern: a closed polygon of waypoints, flown round and round.
use super::path::PathFollower;
use super::params::MissionParams;

pub fn path(p: &MissionParams) -> PathFollower {
    PathFollower::new(&p.waypoints_m, true, p.lookahead_m)
}
