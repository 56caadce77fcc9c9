//! How many pilots `flank-track` spends in a block: measure when the beam loss the direction's uncertainty costs now exceeds the best long-run cost rate of measuring (pilots' air time plus the loss until the next measurement), or the loss would pass the operator's bound.
//!
//! This is the replacement rule of a deteriorating system: the uncertainty,
//! and with it the expected beam loss ℓ, grows between measurements; a
//! measurement costs its pilots' air time C and resets the uncertainty. With
//! g* = min over the number of crosses m and the cycle length M of
//! (C_m + Σ_{t<M} ℓ_m(t)) / M (the cost per block of measuring every M blocks
//! from the state a measurement leaves), it is optimal to measure exactly
//! when the loss of not measuring this block, ℓ(now), reaches g*. Losses and
//! costs are in bits/s/Hz of this block's SE: ℓ = log2(1+ρ) − log2(1+ρ·E[G]),
//! C_m = pilots · (T_sym/T_p) · log2(1+ρ).
use super::filter::AxisFilter;

/// What the budget knows about a block.
#[derive(Debug, Clone, Copy)]
pub struct BudgetInputs {
    /// The filters after propagation to this block (before measuring).
    pub axes: [AxisFilter; 2],
    /// Block period (s), and the wander of the rate (σ per axis, τ).
    pub dt: f64,
    pub wander: [f64; 2],
    pub tau: f64,
    /// Fixes: period (s) and when the next one is due (s from now), with
    /// the velocity's variance per axis; `None` = no fixes expected.
    pub fixes: Option<FixSchedule>,
    /// Gain curvature per axis: E[G] ≈ Π (1 − κ_a·P_xx,a).
    pub kappa: [f64; 2],
    /// Aligned receive SNR ρ (linear).
    pub rho: f64,
    /// Fisher information per axis one cross of flank pilots carries, and
    /// its pilots (four; two on an array resolving one axis).
    pub info_per_cross: [f64; 2],
    pub pilots_per_cross: usize,
    /// Air time of one pilot as a fraction of the block.
    pub pilot_cost: f64,
    /// The expected gain loss (1 − E[G]) never allowed to pass this.
    pub max_loss: f64,
    /// Most crosses in one block, and the longest cycle looked at (blocks).
    pub max_crosses: usize,
    pub horizon: usize,
}

#[derive(Debug, Clone, Copy)]
pub struct FixSchedule {
    pub period: f64,
    pub next_in: f64,
    pub vel_var: [f64; 2],
}

/// The budget's decision and why.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// Crosses to measure now (0 = none).
    pub crosses: usize,
    /// ℓ(now) and g*, in bits/s/Hz (g* is a lower bound on it when the
    /// look-ahead was skipped).
    pub loss_now: f64,
    pub rate_star: f64,
    /// The expected gain loss now, without measuring.
    pub gain_loss_now: f64,
}

/// Expected gain loss 1 − E[G] for per-axis variances.
pub fn gain_loss(kappa: [f64; 2], pxx: [f64; 2]) -> f64 {
    let g = (1.0 - kappa[0] * pxx[0]).max(0.0) * (1.0 - kappa[1] * pxx[1]).max(0.0);
    1.0 - g
}

/// The SE lost (bits/s/Hz) to an expected gain loss at aligned SNR ρ.
pub fn se_loss(rho: f64, gain_loss: f64) -> f64 {
    (1.0 + rho).log2() - (1.0 + rho * (1.0 - gain_loss)).log2()
}

/// The filters a measurement of `m` crosses leaves (the estimate's value
/// does not matter for the covariance).
fn after_crosses(b: &BudgetInputs, m: usize) -> [AxisFilter; 2] {
    let mut f = b.axes;
    for (a, fa) in f.iter_mut().enumerate() {
        let info = m as f64 * b.info_per_cross[a];
        if info > 0.0 {
            fa.update_x(fa.x, 1.0 / info);
        }
    }
    f
}

/// Decide this block's crosses.
pub fn decide(b: &BudgetInputs) -> Decision {
    let pxx_now = [b.axes[0].pxx, b.axes[1].pxx];
    let gl_now = gain_loss(b.kappa, pxx_now);
    let loss_now = se_loss(b.rho, gl_now);
    let se = (1.0 + b.rho).log2();
    let mut best = (0usize, f64::INFINITY);
    // No cycle within the horizon costs less per block than its pilots
    // spread over the whole horizon, C_1/horizon: below that, and inside the
    // bound, nothing pays — the common case, decided without the look-ahead.
    let pilots = b.pilots_per_cross as f64;
    let floor = pilots * b.pilot_cost * se / b.horizon.max(1) as f64;
    if loss_now < floor && gl_now <= b.max_loss {
        return Decision { crosses: 0, loss_now, rate_star: floor, gain_loss_now: gl_now };
    }
    for m in 1..=b.max_crosses.max(1) {
        let mut f = after_crosses(b, m);
        let cost = pilots * m as f64 * b.pilot_cost * se;
        let mut total = cost;
        let mut rate_m = f64::INFINITY;
        let mut due = b.fixes.map(|s| s.next_in);
        for t in 0..b.horizon.max(1) {
            if t > 0 {
                for (a, fa) in f.iter_mut().enumerate() {
                    fa.propagate(b.dt, 0.0, b.wander[a], b.tau);
                }
                // A fix's velocity pins the rate again (its weak position
                // is left out: it barely moves a measured direction).
                if let (Some(d), Some(s)) = (due.as_mut(), b.fixes) {
                    *d -= b.dt;
                    if *d <= 1e-9 {
                        for (a, fa) in f.iter_mut().enumerate() {
                            fa.update_b_zero(s.vel_var[a]);
                        }
                        *d += s.period;
                    }
                }
            }
            total += se_loss(b.rho, gain_loss(b.kappa, [f[0].pxx, f[1].pxx]));
            let r = total / (t + 1) as f64;
            if r < rate_m {
                rate_m = r;
            } else if r > rate_m * 1.5 {
                // The cycle cost is past its minimum and rising.
                break;
            }
        }
        if rate_m < best.1 {
            best = (m, rate_m);
        } else {
            // More crosses stopped paying; more still would pay less.
            break;
        }
    }
    // The bound binds only where the most crosses of one block can meet it
    // (at very low SNR no block's pilots can: spending them all every block
    // would buy little gain for a lot of air time; the rate rule decides).
    let reachable = {
        let f = after_crosses(b, b.max_crosses.max(1));
        gain_loss(b.kappa, [f[0].pxx, f[1].pxx]) < b.max_loss
    };
    let forced = gl_now > b.max_loss && reachable;
    let crosses = if loss_now >= best.1 || forced { best.0 } else { 0 };
    Decision { crosses, loss_now, rate_star: best.1, gain_loss_now: gl_now }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inputs(pxx: f64) -> BudgetInputs {
        BudgetInputs {
            axes: [AxisFilter::new(0.0, pxx, 1e-8); 2],
            dt: 0.01,
            wander: [0.014; 2],
            tau: 0.2,
            fixes: Some(FixSchedule { period: 0.05, next_in: 0.02, vel_var: [2.5e-7; 2] }),
            kappa: [51.8; 2],
            rho: 5120.0,
            info_per_cross: [6e5; 2],
            pilots_per_cross: 4,
            pilot_cost: 8.93e-4,
            max_loss: 1e-4,
            max_crosses: 4,
            horizon: 400,
        }
    }

    /// An exact prior is worth no pilot.
    #[test]
    fn exact_prior_spends_nothing() {
        let d = decide(&inputs(0.0));
        assert_eq!(d.crosses, 0, "{d:?}");
    }

    /// A GPS-only prior (σ 0.025: a 5 m error at 200 m) costs several % of
    /// gain: measuring pays at once.
    #[test]
    fn gps_prior_measures() {
        let d = decide(&inputs(0.025f64.powi(2)));
        assert!(d.crosses >= 1 && d.loss_now > d.rate_star, "{d:?}");
    }

    /// The operator's loss bound forces a measurement even where the
    /// air-time rule alone would wait.
    #[test]
    fn loss_bound_forces_a_measurement() {
        let mut b = inputs(1.5e-6);
        b.pilot_cost = 0.05;
        let free = decide(&BudgetInputs { max_loss: 1.0, ..b });
        assert_eq!(free.crosses, 0, "{free:?}");
        let bound = decide(&b);
        assert!(bound.gain_loss_now > 1e-4 && bound.crosses >= 1, "{bound:?}");
    }

    /// Weaker pilots (low SNR) buy less per cross: the budget spends more
    /// crosses per measurement.
    #[test]
    fn low_snr_buys_more_crosses() {
        let hi = decide(&inputs(4e-4));
        let mut lo = inputs(4e-4);
        lo.rho = 5.0;
        lo.info_per_cross = [6e5 * 5.0 / 5120.0; 2];
        let lo = decide(&lo);
        assert!(lo.crosses > hi.crosses, "{lo:?} vs {hi:?}");
    }
}
