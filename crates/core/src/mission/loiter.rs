//! The loiter pattern: a circle flown by a vector field that turns the course towards the circle's tangent.
use super::params::MissionParams;
use nalgebra::Vector2;
use std::f64::consts::{PI, TAU};

#[derive(Debug, Clone, PartialEq)]
pub struct Circle {
    center: Vector2<f64>,
    radius: f64,
    /// +1 counter-clockwise, −1 clockwise.
    dir: f64,
    lookahead: f64,
}

impl Circle {
    pub fn new(p: &MissionParams) -> Self {
        Circle {
            center: Vector2::new(p.center_m[0], p.center_m[1]),
            radius: p.radius_m,
            dir: if p.clockwise { -1.0 } else { 1.0 },
            lookahead: p.lookahead_m,
        }
    }

    /// The course (ENU, from East CCW): the tangent, turned towards the circle
    /// by atan(radial error / lookahead) — straight at it from far away.
    pub fn course(&self, pos: Vector2<f64>) -> f64 {
        let d = pos - self.center;
        let theta = d.y.atan2(d.x);
        let err = d.norm() - self.radius;
        theta + self.dir * (PI / 2.0 + (err / self.lookahead).atan())
    }

    pub fn start(&self, u: f64) -> (Vector2<f64>, f64) {
        let theta = TAU * u;
        (self.center + self.radius * Vector2::new(theta.cos(), theta.sin()), theta + self.dir * PI / 2.0)
    }

    pub fn offset(&self, pos: Vector2<f64>) -> f64 {
        ((pos - self.center).norm() - self.radius).abs()
    }
}
