//! Following a polyline (survey, patrol, corridor): cross-track guidance along the current leg, the next leg once past its end.
use nalgebra::Vector2;

#[derive(Debug, Clone, PartialEq)]
pub struct PathFollower {
    pts: Vec<Vector2<f64>>,
    /// Closed: the last point joins the first, round and round. Open: the
    /// last leg is followed on past its end.
    closed: bool,
    leg: usize,
    lookahead: f64,
}

impl PathFollower {
    /// At least two distinct consecutive points (repeats are dropped).
    pub fn new(points: &[[f64; 2]], closed: bool, lookahead: f64) -> Self {
        let mut pts: Vec<Vector2<f64>> = Vec::with_capacity(points.len());
        for p in points {
            let v = Vector2::new(p[0], p[1]);
            if pts.last().is_none_or(|l| (l - v).norm() > 1e-6) {
                pts.push(v);
            }
        }
        if closed && pts.len() > 2 && (pts[0] - pts[pts.len() - 1]).norm() <= 1e-6 {
            pts.pop();
        }
        PathFollower { pts, closed, leg: 0, lookahead }
    }

    fn legs(&self) -> usize {
        if self.closed { self.pts.len() } else { self.pts.len() - 1 }
    }

    fn ends(&self, leg: usize) -> (Vector2<f64>, Vector2<f64>) {
        (self.pts[leg], self.pts[(leg + 1) % self.pts.len()])
    }

    /// Along-track distance and signed cross-track error (left positive) on `leg`.
    fn project(&self, leg: usize, pos: Vector2<f64>) -> (f64, f64, f64, Vector2<f64>) {
        let (a, b) = self.ends(leg);
        let len = (b - a).norm();
        let t = (b - a) / len;
        let d = pos - a;
        (d.dot(&t), t.x * d.y - t.y * d.x, len, t)
    }

    /// The course (ENU, from East CCW) for the vehicle at `pos`: along the
    /// leg, turned back towards it by atan(cross-track error / lookahead).
    /// Moves to the next leg once past the current one's end.
    pub fn course(&mut self, pos: Vector2<f64>) -> f64 {
        if self.pts.len() < 2 {
            return 0.0;
        }
        loop {
            let (along, _, len, _) = self.project(self.leg, pos);
            let last = !self.closed && self.leg + 1 == self.legs();
            if along >= len && !last {
                self.leg = (self.leg + 1) % self.legs();
            } else {
                break;
            }
        }
        let (_, cross, _, t) = self.project(self.leg, pos);
        t.y.atan2(t.x) - (cross / self.lookahead).atan()
    }

    /// The point a fraction `u` ∈ [0, 1) along the path's length, with the
    /// course of its leg; the follower is put on that leg.
    pub fn start(&mut self, u: f64) -> (Vector2<f64>, f64) {
        let total: f64 = (0..self.legs()).map(|l| self.project(l, self.pts[l]).2).sum();
        let mut s = u.clamp(0.0, 1.0) * total;
        for l in 0..self.legs() {
            let (a, _) = self.ends(l);
            let (_, _, len, t) = self.project(l, a);
            if s < len || l + 1 == self.legs() {
                self.leg = l;
                return (a + s.min(len) * t, t.y.atan2(t.x));
            }
            s -= len;
        }
        (self.pts[0], 0.0)
    }

    /// Distance to the nearest leg \[m\] (the open path's last leg extended).
    pub fn offset(&self, pos: Vector2<f64>) -> f64 {
        (0..self.legs())
            .map(|l| {
                let (along, cross, len, _) = self.project(l, pos);
                let last = !self.closed && l + 1 == self.legs();
                if along < 0.0 {
                    (pos - self.pts[l]).norm()
                } else if along > len && !last {
                    (pos - self.ends(l).1).norm()
                } else {
                    cross.abs()
                }
            })
            .fold(f64::INFINITY, f64::min)
    }
}
