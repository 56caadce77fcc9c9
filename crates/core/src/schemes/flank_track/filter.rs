//! The direction filter of `flank-track`: per axis, a two-state Kalman filter of the true direction cosine and its rate's departure from the flight data's, with explicit state (adskalman style).
//!
//! State per axis: x (the direction cosine) and b (the true rate minus the
//! rate the newest fix's velocity implies). Between blocks x moves with the
//! flight rate plus b; b is a first-order Gauss–Markov process (the UAV's
//! manoeuvres between fixes). Measurements: a fix's direction (weak: metres
//! of GPS noise at hundreds of metres), a fix's velocity (b = 0, strong), and
//! the pilots' direction estimate (strong).

/// One axis: mean (x, b) and covariance [[pxx, pxb], [pxb, pbb]].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisFilter {
    pub x: f64,
    pub b: f64,
    pub pxx: f64,
    pub pxb: f64,
    pub pbb: f64,
}

impl AxisFilter {
    /// Start from a direction with variance `pxx` and the rate departure's
    /// variance `pbb`.
    pub fn new(x: f64, pxx: f64, pbb: f64) -> Self {
        AxisFilter { x, b: 0.0, pxx, pxb: 0.0, pbb }
    }

    /// Carry the state `dt` seconds with the flight rate `rate`; b decays
    /// with correlation time `tau` to a stationary σ `wander`.
    pub fn propagate(&mut self, dt: f64, rate: f64, wander: f64, tau: f64) {
        if dt <= 0.0 {
            return;
        }
        let phi = if tau > 0.0 { (-dt / tau).exp() } else { 0.0 };
        // x += dt·(rate + b); b ← φ·b (F = [[1, dt], [0, φ]]).
        self.x += dt * (rate + self.b);
        self.b *= phi;
        let (pxx, pxb, pbb) = (self.pxx, self.pxb, self.pbb);
        self.pxx = pxx + 2.0 * dt * pxb + dt * dt * pbb;
        self.pxb = phi * (pxb + dt * pbb);
        self.pbb = phi * phi * pbb + wander * wander * (1.0 - phi * phi);
    }

    /// The flight rate changed from `old` to `new` (a new fix, or the
    /// geometry): b takes the difference so the estimated true rate stays.
    pub fn rebase_rate(&mut self, old: f64, new: f64) {
        self.b += old - new;
    }

    /// Measure x with variance `r`: returns the normalised innovation ν²/S.
    pub fn update_x(&mut self, z: f64, r: f64) -> f64 {
        self.update(0, z, r)
    }

    /// Measure b = 0 with variance `r` (a fix's velocity is the true rate).
    pub fn update_b_zero(&mut self, r: f64) {
        self.update(1, 0.0, r);
    }

    /// The scalar Kalman update of state component `i` (0: x, 1: b)
    /// measured as `z` with variance `r`; returns ν²/S (0 if S is
    /// degenerate, and then nothing changes).
    fn update(&mut self, i: usize, z: f64, r: f64) -> f64 {
        let p = [[self.pxx, self.pxb], [self.pxb, self.pbb]];
        let s = p[i][i] + r;
        if !(s > 0.0 && s.is_finite()) {
            return 0.0;
        }
        let nu = z - [self.x, self.b][i];
        let k = [p[0][i] / s, p[1][i] / s];
        self.x += k[0] * nu;
        self.b += k[1] * nu;
        // P ← P − k·(row i of P).
        self.pxx = p[0][0] - k[0] * p[i][0];
        self.pxb = p[0][1] - k[0] * p[i][1];
        self.pbb = p[1][1] - k[1] * p[i][1];
        nu * nu / s
    }

    /// The pxx this filter would have `blocks` periods of `dt` from now
    /// without measurements (the budget's look-ahead), via a cheap copy.
    pub fn pxx_after(&self, steps: usize, dt: f64, wander: f64, tau: f64) -> f64 {
        let mut f = *self;
        for _ in 0..steps {
            f.propagate(dt, 0.0, wander, tau);
        }
        f.pxx
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A scalar measurement of x fuses by the textbook formula.
    #[test]
    fn update_is_the_scalar_kalman_formula() {
        let mut f = AxisFilter::new(0.1, 4e-4, 1e-4);
        let nis = f.update_x(0.12, 1e-4);
        assert!((f.x - (0.1 + 0.8 * 0.02)).abs() < 1e-12, "{}", f.x);
        assert!((f.pxx - 0.8e-4).abs() < 1e-15, "{}", f.pxx);
        assert!((nis - 0.02f64.powi(2) / 5e-4).abs() < 1e-12);
    }

    /// Without measurements, a rate departure b integrates into x: after a
    /// measured b the direction moves by it, and the variance of x grows
    /// like the wander's integral (≈ σ_w² t² for t ≪ τ).
    #[test]
    fn propagation_integrates_the_rate() {
        let mut f = AxisFilter::new(0.0, 1e-8, 0.0);
        f.b = 0.01;
        f.propagate(0.01, 0.02, 0.0, 1e9);
        assert!((f.x - 0.01 * 0.03).abs() < 1e-12, "{}", f.x);
        // b at its stationary spread: x spreads like σ_w·t while t ≪ τ.
        let g = AxisFilter::new(0.0, 0.0, 0.014 * 0.014);
        let p = g.pxx_after(10, 0.01, 0.014, 100.0);
        let t: f64 = 0.1;
        assert!(p > 0.98 * (0.014 * t).powi(2) && p < 1.01 * (0.014 * t).powi(2), "{p}");
    }

    /// A velocity measurement pulls b to zero and, through their
    /// correlation, corrects x.
    #[test]
    fn velocity_measurement_corrects_through_correlation() {
        let mut f = AxisFilter::new(0.0, 1e-6, 1e-4);
        f.b = 0.01;
        f.propagate(0.05, 0.0, 0.01, 0.2);
        let (x0, pxx0) = (f.x, f.pxx);
        f.update_b_zero(1e-8);
        assert!(f.b.abs() < 1e-3, "{}", f.b);
        assert!(f.x < x0 && f.pxx < pxx0, "{} {} {} {}", f.x, x0, f.pxx, pxx0);
    }
}
