//! `flank-track` (beyond the paper): few pilots, spent only where they pay — a direction filter across blocks fed by the flight data, a cross of beams on the main-lobe flanks when the air-time rule says a measurement pays, and a fit of the array's own pattern to them climbed to the peak.
//!
//! Per block:
//! 1. The filter ([`filter`]) carries the direction with the rate the newest
//!    fix's velocity implies; a new fix adds its (weak) direction and its
//!    (strong) velocity. This uses the raw fix ([`FlightPrior`]), never the
//!    tracker's predictor, which feeds the scheme's own estimates back.
//! 2. The budget ([`budget`]) compares the beam loss the filter's
//!    uncertainty costs now with the long-run cost of measuring (pilots'
//!    air time plus the loss until the next measurement): usually zero
//!    pilots; otherwise one cross of four beams at the flank offset
//!    ([`design`]), or more crosses at low SNR. When the direction is too
//!    uncertain for the flanks to straddle it (acquisition, a GPS outage, a
//!    lost beam, a large array) it measures a grid covering ±3σ instead.
//! 3. The measurement: one round. The paper's idea — fit a model to the
//!    pilot magnitudes and climb to its peak — with the model the array's own
//!    pattern instead of a GP surrogate: four flank pilots are too few to
//!    learn a surface from, but enough to fit a known one (the Rician ML fit
//!    of `gpr-ml`, [`fit_pattern`], by Fisher scoring, with the CRB as its
//!    covariance). The fit enters the filter as a measurement, gated against
//!    the prediction; an inconsistent or signal-free fit is not used.
//!
//! Integrity: without a detectable signal (blocked front end, pilots far
//! below the noise) nothing is fused and the beam follows the flight data;
//! after two such blocks the filter restarts from the flight data and
//! re-measures with a growing back-off, so a blockage costs few pilots.
use super::context::BlockContext;
use super::flight::FlightPrior;
use super::limits::peak_curvature;
use super::scheme::{argmax, PilotFit, Scheme, SchemeOutput};
use crate::frontend::{FrontEnd, FrontEndError};
use crate::array::Beam;
use crate::ml_fit::{coupling_mag_grad, fit_pattern, MlFit};

pub mod budget;
pub mod design;
pub mod filter;
pub mod params;

pub use params::FlankParams;

use budget::{BudgetInputs, Decision, FixSchedule};
use design::{flank_offset, Design};
use filter::AxisFilter;

/// What the scheme did in its last block (for tests and diagnostics).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LastBlock {
    pub design: Design,
    pub decision: Option<Decision>,
    /// The fit was used (false: no pilots, no detection, or gated out).
    pub fused: bool,
}

#[derive(Debug, Clone, Copy)]
struct Track {
    axes: [AxisFilter; 2],
    t: f64,
    fix_t: f64,
    rate: [f64; 2],
}

/// The scheme's state across blocks.
#[derive(Debug, Clone, Default)]
pub struct FlankTrack {
    track: Option<Track>,
    /// Path amplitude A of the last fit (aligned magnitude = A·√(NxNy)).
    amplitude: Option<f64>,
    /// Noise variance σ²: the receiver's when it reports one, else the fit
    /// residuals' running estimate (sum of 2·RSS, residual degrees).
    noise_reported: Option<f64>,
    resid: (f64, f64),
    /// Fix period estimate (s) from successive fix times.
    fix_period: Option<f64>,
    /// Consecutive blocks whose measurement found no usable signal.
    misses: u32,
    /// Blocks since the last measurement attempt (for the miss back-off).
    since_attempt: u32,
    /// The flank offsets of the array in use (NX, NY and d per axis):
    /// a golden-section search, done once, not every block.
    offsets: Option<([usize; 2], [f64; 2])>,
    pub last: Option<LastBlock>,
    /// The detected fit of the last block (for the tracker's calibration).
    last_fit: Option<PilotFit>,
}

/// The aligned receive SNR ρ = A²·NxNy/σ² of path amplitude A.
fn aligned_snr(amp: f64, n_tot: f64, noise_var: f64) -> f64 {
    amp * amp * n_tot / noise_var
}

impl FlankTrack {
    fn flank_offsets(&mut self, ns: [usize; 2]) -> [f64; 2] {
        match self.offsets {
            Some((n, d)) if n == ns => d,
            _ => {
                // A one-element axis has no flank (its pattern is flat):
                // offset 0, which the designs read as "no beams along it".
                let d = ns.map(|n| if n >= 2 { flank_offset(n) } else { 0.0 });
                self.offsets = Some((ns, d));
                d
            }
        }
    }

    fn noise_var(&self, aligned_guess: f64) -> f64 {
        if let Some(nv) = self.noise_reported {
            return nv;
        }
        // Until the residuals have spoken, assume a 30 dB aligned SNR
        // (two degrees' worth): overconfident only at low SNR, where the
        // residuals quickly say so.
        let prior = aligned_guess * aligned_guess / 1000.0;
        (self.resid.0 + 2.0 * prior) / (self.resid.1 + 2.0)
    }

    /// The residuals' noise variance over the reported one, and the
    /// residual degrees of freedom behind it; `None` without a report.
    fn resid_ratio(&self) -> Option<(f64, f64)> {
        let nr = self.noise_reported?;
        (self.resid.1 > 0.0).then(|| (self.resid.0 / self.resid.1 / nr, self.resid.1))
    }

    /// Residuals well beyond the reported noise (element errors, multipath,
    /// a wrong noise floor): the fits are down-weighted by that ratio, and a
    /// measurement takes two crosses (more residual degrees of freedom).
    /// Within its noise of 1 nothing changes.
    fn pattern_inflation(&self) -> f64 {
        match self.resid_ratio() {
            Some((r, dof)) if dof >= 20.0 && r > 2.0 => r,
            _ => 1.0,
        }
    }
}

/// The flight prior when the tracker has none to give (tests, replays of
/// beam-only data): the prediction, with a σ of a tenth of the main lobe.
fn prior_at_prediction(ctx: &BlockContext) -> FlightPrior {
    let s = [0.2 / ctx.upa.nx as f64, 0.2 / ctx.upa.ny as f64];
    FlightPrior {
        fix_t: f64::NEG_INFINITY,
        uv: ctx.pred,
        std: s,
        rate: [0.0, 0.0],
        rate_std: [0.0, 0.0],
        wander_std: s,
        wander_tau_s: 1.0,
        range_m: f64::NAN,
    }
}

/// A filter started from the flight data at block time `t`.
fn new_track(fl: &FlightPrior, t: f64) -> Track {
    Track {
        axes: [0, 1].map(|a| AxisFilter::new(fl.uv[a], fl.std[a].powi(2), fl.rate_std[a].powi(2) + fl.wander_std[a].powi(2))),
        t,
        fix_t: fl.fix_t,
        rate: fl.rate,
    }
}

/// The aligned SNR a fit must show to count as a detection (linear).
fn detection(p: &FlankParams) -> f64 {
    10f64.powf(p.detect_snr_db / 10.0)
}

/// What the scheme believes of the signal before measuring: path
/// amplitude A, noise variance σ² and the aligned SNR ρ they give.
#[derive(Debug, Clone, Copy)]
struct Signal {
    amp: f64,
    nv: f64,
    rho: f64,
}

/// What a block's measurement gave (stage 3).
#[derive(Debug, Clone, Copy, Default)]
struct Measured {
    /// Aligned magnitude A·√(NxNy) of a fused fit.
    peak: Option<f64>,
    iterations: usize,
    fused: bool,
    /// A strong signal neither the filter nor the flight data expected:
    /// the beam goes there meanwhile.
    toward: Option<[f64; 2]>,
}

impl FlankTrack {
    /// Stage 1, carry: the filter to block time `t`; fuse a new fix. After
    /// repeated misses the filter's own history is suspect: start again
    /// from the flight data.
    fn carry(&mut self, t: f64, fl: &FlightPrior) -> Track {
        let mut track = match self.track {
            None => new_track(fl, t),
            Some(mut tr) => {
                let dt = t - tr.t;
                for a in 0..2 {
                    tr.axes[a].propagate(dt, tr.rate[a], fl.wander_std[a], fl.wander_tau_s);
                    tr.axes[a].rebase_rate(tr.rate[a], fl.rate[a]);
                }
                tr.t = t;
                tr.rate = fl.rate;
                if fl.fix_t > tr.fix_t {
                    if tr.fix_t.is_finite() {
                        let dtf = fl.fix_t - tr.fix_t;
                        self.fix_period = Some(self.fix_period.map_or(dtf, |q| 0.8 * q + 0.2 * dtf));
                    }
                    for a in 0..2 {
                        tr.axes[a].update_b_zero(fl.rate_std[a].powi(2).max(1e-18));
                        tr.axes[a].update_x(fl.uv[a], fl.std[a].powi(2).max(1e-18));
                    }
                    tr.fix_t = fl.fix_t;
                }
                tr
            }
        };
        if self.misses >= 2 && self.misses.is_power_of_two() {
            track = new_track(fl, t);
        }
        track
    }

    /// The signal as last measured; before any fit, the tracker's nominal
    /// SNR stands in for it (σ² = 1: A² = ρ/(NxNy)).
    fn signal(&self, ctx: &BlockContext) -> Signal {
        let n_tot = ctx.upa.len() as f64;
        let (amp, nv) = match self.amplitude {
            Some(a) => (a, self.noise_var(a * n_tot.sqrt())),
            None => ((ctx.nominal_rho / n_tot).sqrt(), 1.0),
        };
        Signal { amp, nv, rho: aligned_snr(amp, n_tot, nv) }
    }

    /// Stage 2, decide the design: an acquisition grid while the direction
    /// is too uncertain for the flanks to straddle it; nothing but a rare probe
    /// while the signal is too weak to detect; otherwise what the budget
    /// buys. Held back after misses ([`FlankTrack::backs_off`]).
    fn decide(&self, ctx: &BlockContext, fl: &FlightPrior, track: &Track, offset: [f64; 2], kappa: [f64; 2]) -> (Design, Option<Decision>) {
        let p = &ctx.params.flank;
        let sigma = [track.axes[0].pxx.sqrt(), track.axes[1].pxx.sqrt()];
        // Only the axes the array resolves (offset > 0): a flat axis's
        // uncertainty costs no gain and no pilot can reduce it.
        let needs_grid = (0..2).any(|a| offset[a] > 0.0 && 3.0 * sigma[a] > p.capture * offset[a]);
        let sig = self.signal(ctx);
        let mut decision = None;
        let candidate = if needs_grid {
            let half = [0, 1].map(|a| if offset[a] > 0.0 { ((3.0 * sigma[a] / offset[a]).ceil() as usize).clamp(1, p.max_grid_half) } else { 0 });
            Design::Grid { half }
        } else if sig.rho < detection(p) {
            // Pilots too weak to be detected buy nothing: probe with one
            // cross every 32 blocks to see whether the link came back.
            if self.since_attempt + 1 >= 32 {
                Design::Cross { repeats: 1 }
            } else {
                Design::None
            }
        } else {
            let d = self.budget(ctx, fl, track, offset, kappa, sig);
            decision = Some(d);
            if d.crosses == 0 && ctx.probe {
                Design::Cross { repeats: 1 }
            } else if d.crosses == 0 {
                Design::None
            } else if self.pattern_inflation() > 1.0 {
                Design::Cross { repeats: d.crosses.max(2).min(p.max_crosses.max(2)) }
            } else {
                Design::Cross { repeats: d.crosses }
            }
        };
        let design = if !p.pilots || self.backs_off(ctx, candidate, sig.rho, kappa, track, offset) { Design::None } else { candidate };
        (design, decision)
    }

    /// The air-time rule ([`budget::decide`]) for a cross at the filter's
    /// direction: the information one cross carries, the fix schedule and
    /// the loss bound.
    fn budget(&self, ctx: &BlockContext, fl: &FlightPrior, track: &Track, offset: [f64; 2], kappa: [f64; 2], sig: Signal) -> Decision {
        let p = &ctx.params.flank;
        let centre = [track.axes[0].x, track.axes[1].x];
        let probe = Design::Cross { repeats: 1 }.beams(centre, offset);
        let mut info = [0.0; 2];
        for b in &probe {
            let (_, g) = coupling_mag_grad(&ctx.upa, b, centre[0], centre[1]);
            for a in 0..2 {
                info[a] += (sig.amp * g[a]).powi(2) / (sig.nv / 2.0);
            }
        }
        let fixes = self.fix_period.filter(|_| fl.fix_t.is_finite()).map(|period| FixSchedule {
            period,
            next_in: (fl.fix_t + period - ctx.t).max(0.0),
            vel_var: [fl.rate_std[0].powi(2), fl.rate_std[1].powi(2)],
        });
        budget::decide(&BudgetInputs {
            axes: track.axes,
            dt: ctx.period_s,
            wander: fl.wander_std,
            tau: fl.wander_tau_s,
            fixes,
            kappa,
            rho: sig.rho.max(1e-6),
            info_per_cross: info,
            pilots_per_cross: probe.len(),
            pilot_cost: ctx.pilot_cost,
            max_loss: p.max_loss,
            max_crosses: p.max_crosses,
            horizon: p.horizon_blocks,
        })
    }

    /// After failed measurements, retry with a back-off that doubles per
    /// miss (up to 32 blocks), but never waits longer than the beam loss
    /// being suffered takes to outweigh one attempt's air time: a narrow
    /// beam on the flight data alone loses far more than a grid costs.
    fn backs_off(&self, ctx: &BlockContext, candidate: Design, rho: f64, kappa: [f64; 2], track: &Track, offset: [f64; 2]) -> bool {
        self.misses >= 2 && candidate != Design::None && {
            let loss = budget::se_loss(rho, budget::gain_loss(kappa, [track.axes[0].pxx, track.axes[1].pxx]));
            let attempt = candidate.pilots_with(offset) as f64 * ctx.pilot_cost * (1.0 + rho).log2();
            let by_loss = if loss > 0.0 { (attempt / loss).ceil().min(32.0) as u32 } else { 32 };
            let interval = (1u32 << (self.misses - 1).min(5)).min(by_loss.max(1));
            self.since_attempt + 1 < interval
        }
    }

    /// Stage 3, measure and fuse: measure one round with `design` and fuse
    /// the pattern fit into the filter (a fit without a detectable signal
    /// is not used).
    fn measure_and_fuse(
        &mut self,
        ctx: &BlockContext,
        fe: &mut dyn FrontEnd,
        fl: &FlightPrior,
        track: &mut Track,
        design: Design,
        offset: [f64; 2],
    ) -> Result<Measured, FrontEndError> {
        self.since_attempt = 0;
        let centre = [track.axes[0].x, track.axes[1].x];
        let beams = design.beams(centre, offset);
        let m = fe.measure(&beams)?;
        if let Some(nv) = m.noise_var.filter(|v| *v > 0.0 && v.is_finite()) {
            self.noise_reported = Some(nv);
        }
        let y = &m.magnitudes;
        let (imax, ymax) = argmax(y);
        // The grid's strongest beam is inside the main lobe of the
        // truth: the fit starts there; a cross starts at its centre.
        let start = match design {
            Design::Grid { .. } => [beams[imax].u, beams[imax].v],
            _ => centre,
        };
        // ymax is ≥ 42 % of the aligned magnitude for a cross, more for a grid.
        let nv = self.noise_var(ymax / 0.42);
        let span = design.span(centre, offset);
        let fit = if ymax > 0.0 { fit_pattern(&ctx.upa, &beams, y, nv, start, span, 20) } else { None };
        let n_tot = ctx.upa.len() as f64;
        let mut out = Measured::default();
        if let Some(mut fit) = fit.filter(|fit| aligned_snr(fit.amplitude, n_tot, nv) >= detection(&ctx.params.flank)) {
            out.iterations = fit.iterations;
            self.learn_noise(ctx, &fit, &beams, y);
            let inflate = self.pattern_inflation();
            if inflate > 1.0 {
                fit.cov_uv = fit.cov_uv.map(|row| row.map(|c| c * inflate));
            }
            // Over the axes the fit measured (an unresolved axis has +∞
            // variance: no information, and no innovation either).
            let nis = (0..2)
                .filter(|&a| fit.cov_uv[a][a].is_finite())
                .map(|a| (fit.uv[a] - track.axes[a].x).powi(2) / (track.axes[a].pxx + fit.cov_uv[a][a]).max(f64::MIN_POSITIVE))
                .sum();
            self.last_fit = Some(PilotFit { uv: fit.uv, cov_uv: fit.cov_uv, resid_ratio: self.resid_ratio(), nis: Some(nis) });
            self.fuse(ctx, fl, track, &fit, nv, &mut out);
        }
        if out.fused {
            self.misses = 0;
        } else {
            self.misses += 1;
        }
        Ok(out)
    }

    /// The fit's residuals (their degrees of freedom beyond u, v and A)
    /// feed the running noise estimate.
    fn learn_noise(&mut self, ctx: &BlockContext, fit: &MlFit, beams: &[Beam], y: &[f64]) {
        let dof = beams.len().saturating_sub(3) as f64;
        if dof > 0.0 {
            let rss: f64 = beams
                .iter()
                .zip(y)
                .map(|(b, yi)| (yi - fit.amplitude * coupling_mag_grad(&ctx.upa, b, fit.uv[0], fit.uv[1]).0).powi(2))
                .sum();
            self.resid = (0.98 * self.resid.0 + 2.0 * rss, 0.98 * self.resid.1 + dof);
        }
    }

    /// Fuse a detected fit into the filter, gated against its prediction;
    /// when they disagree, the flight data decides which was wrong.
    fn fuse(&mut self, ctx: &BlockContext, fl: &FlightPrior, track: &mut Track, fit: &MlFit, nv: f64, out: &mut Measured) {
        let p = &ctx.params.flank;
        let n_tot = ctx.upa.len() as f64;
        let r = [fit.cov_uv[0][0], fit.cov_uv[1][1]];
        let gate = p.gate_sigma * p.gate_sigma;
        let nis = |a: usize, tr: &Track| (fit.uv[a] - tr.axes[a].x).powi(2) / (tr.axes[a].pxx + r[a]);
        let consistent = |tr: &Track| (0..2).all(|a| nis(a, tr) <= gate);
        // A fit off the visible region (u² + v² ≥ 1) is no direction: a fit
        // of a wide grid at the horizon can land there.
        let physical = fit.uv[0] * fit.uv[0] + fit.uv[1] * fit.uv[1] < 1.0;
        // An axis the array does not resolve has r = +∞ (not measured): the
        // filter's update skips it, and it does not make the fit unusable.
        let resolves = ctx.upa.resolves();
        let mut usable = physical && (0..2).all(|a| !resolves[a] || (r[a].is_finite() && r[a] > 0.0));
        if !consistent(track) {
            // The filter and the pilots disagree: if the flight
            // data sides with the pilots the filter was wrong.
            let fresh = new_track(fl, ctx.t);
            if consistent(&fresh) {
                *track = fresh;
            } else if usable && aligned_snr(fit.amplitude, n_tot, nv) >= 10.0 * detection(p) {
                // A strong signal where neither expects the UAV
                // (a GPS glitch, a wrong fix). A fit of flank
                // beams is not to be trusted far outside them:
                // widen the uncertainty about the flight data to
                // reach it, so that the next block sweeps a grid
                // over both and the fit starts at its strongest.
                let mut t = new_track(fl, ctx.t);
                for a in 0..2 {
                    let reach = 0.5 * (fit.uv[a] - fl.uv[a]).abs();
                    t.axes[a].pxx = t.axes[a].pxx.max(reach * reach);
                }
                *track = t;
                usable = false;
                // Meanwhile the beam goes where the signal was.
                out.toward = Some(fit.uv);
            }
        }
        if consistent(track) && usable {
            for a in 0..2 {
                track.axes[a].update_x(fit.uv[a], r[a]);
            }
            out.fused = true;
            self.amplitude = Some(fit.amplitude);
            out.peak = Some(fit.amplitude * n_tot.sqrt());
        }
    }
}

impl Scheme for FlankTrack {
    fn name(&self) -> &'static str {
        "flank-track"
    }
    fn analog(&self) -> bool {
        false
    }

    fn estimate(&mut self, ctx: &BlockContext, fe: &mut dyn FrontEnd) -> Result<SchemeOutput, FrontEndError> {
        self.last_fit = None;
        let fl = ctx.flight.unwrap_or_else(|| prior_at_prediction(ctx));
        let ns = [ctx.upa.nx, ctx.upa.ny];
        let offset = self.flank_offsets(ns);
        let kappa = ns.map(|n| peak_curvature(n, true) / 2.0);
        let mut track = self.carry(ctx.t, &fl);
        // An axis the array does not resolve stays on the prediction: no
        // pilot can move it, and the beams and the estimate keep the flight
        // data's direction there.
        for a in (0..2).filter(|&a| !ctx.upa.resolves()[a]) {
            track.axes[a].x = ctx.pred[a];
        }
        let (design, decision) = self.decide(ctx, &fl, &track, offset, kappa);
        let measured = if design != Design::None {
            self.measure_and_fuse(ctx, fe, &fl, &mut track, design, offset)?
        } else {
            self.since_attempt += 1;
            Measured::default()
        };
        self.track = Some(track);
        self.last = Some(LastBlock { design, decision, fused: measured.fused });
        let sd = [track.axes[0].pxx.max(0.0).sqrt(), track.axes[1].pxx.max(0.0).sqrt()];
        let mut uv = measured.toward.unwrap_or([track.axes[0].x, track.axes[1].x]);
        let s = uv[0] * uv[0] + uv[1] * uv[1];
        if s.is_nan() || s >= 1.0 {
            // The filter carried off the visible region (a horizon pass with
            // an inflated flight-data σ): restart it on the flight data.
            uv = fl.uv;
            self.track = Some(new_track(&fl, ctx.t));
        }
        Ok(SchemeOutput {
            uv,
            iterations: measured.iterations,
            span: None,
            peak_magnitude: measured.peak,
            angle_std: Some(sd),
            // A measurement that found no usable signal.
            fit_failed: design != Design::None && !measured.fused,
        })
    }

    fn reset(&mut self) {
        *self = FlankTrack::default();
    }

    fn pilot_fit(&self) -> Option<PilotFit> {
        self.last_fit
    }
}
