//! `codebook-tracking`: communication-only tracking in the style of Huang et al. 2020 — a GPS-aided acquisition, then a local codebook search around the last estimate extrapolated with its estimated angular rate; flight data only to (re-)acquire, on the first block and when the track is lost.
//!
//! Two things keep the local search on the UAV (docs/RESULTS.md, flight-log
//! replay, has the measurements that found them):
//! - **Beams are periodic in (u, v)**: at λ/2 spacing the weights of u and
//!   u ± 2 are the same, so a window centre extrapolated past ±1 still
//!   measures real beams, and the strongest is the UAV's — but its (u, v) is
//!   not a direction (û² + v̂² ≫ 1) and no position can be made of it. The
//!   centre and the estimate are reduced to the principal branch [−1, 1).
//! - **A stale track is re-acquired**: the next block searches the full D_s
//!   around the prediction again, with the rate forgotten, when the last
//!   estimate is older than [`MAX_COAST_BLOCKS`] block periods (the blocks
//!   between measured nothing: outside the field of view or below the
//!   horizon, a telemetry dropout, blocks a replay skipped — a rate carried
//!   across 26 s put the window 40 off in u), when the strongest beam of the
//!   local search is [`LOST_DB`] or more below the track's reference level
//!   (the window holds a sidelobe, ≤ −13 dB, not the main lobe: the UAV left
//!   it), or when the estimate is not a direction even in the principal
//!   branch. The reference is the acquisition's peak, then an exponential
//!   average of the tracked peaks (the level drifts with range and attitude).
use super::context::BlockContext;
use super::scheme::{argmax, Scheme, SchemeOutput};
use crate::array::Beam;
use crate::frontend::{FrontEnd, FrontEndError};

/// Longest gap, in block periods, across which the rate is extrapolated: a
/// block or two lost to the slot is bridged, a longer gap means acquiring
/// again (the local window spans only a few grid steps).
pub const MAX_COAST_BLOCKS: f64 = 5.0;

/// The track is lost when its strongest beam falls this far below the
/// reference (dB of magnitude): half the amplitude, well above a sidelobe
/// (−13 dB) and well below the main lobe's worst inside a window (the
/// quantisation loss of a grid step, < 1 dB).
pub const LOST_DB: f64 = -6.0;

/// Gain of the reference level's exponential average per tracked block
/// (≈ 8 blocks of memory, as `nr-beam-mgmt`'s).
pub const REFERENCE_GAIN: f64 = 0.125;

#[derive(Debug, Default)]
pub struct CodebookTracking {
    /// Last estimate and its time; `None` until acquired and once lost.
    last: Option<([f64; 2], f64)>,
    /// Angular rate estimate (per second).
    rate: [f64; 2],
    /// The peak magnitude a tracked block is held to.
    reference: f64,
}

impl Scheme for CodebookTracking {
    fn name(&self) -> &'static str {
        "codebook-tracking"
    }
    fn analog(&self) -> bool {
        true
    }
    fn estimate(&mut self, ctx: &BlockContext, fe: &mut dyn FrontEnd) -> Result<SchemeOutput, FrontEndError> {
        let step = ctx.grid_step();
        let tracked = self.last.filter(|(_, t0)| (0.0..=MAX_COAST_BLOCKS * ctx.period_s).contains(&(ctx.t - t0)));
        let (cs, local) = match tracked {
            // (Re-)acquisition: the full D_s around the GPS prediction.
            None => {
                self.rate = [0.0, 0.0];
                (ctx.candidate_set(), false)
            }
            Some((x, t0)) => {
                let dt = ctx.t - t0;
                let centre = [principal(x[0] + self.rate[0] * dt), principal(x[1] + self.rate[1] * dt)];
                let w = self.window(ctx);
                (ctx.grid_at(centre, [w, w]), true)
            }
        };
        let beams: Vec<Beam> = cs.beams();
        let m = fe.measure(&beams)?;
        let (i, y) = argmax(&m.magnitudes);
        // Where the chosen beam actually points (its realised pattern's
        // peak), on the principal branch.
        let e = cs.effective_point(&ctx.upa, i);
        let uv = [principal(e[0]), principal(e[1])];
        if let Some((x, t0)) = tracked {
            let dt = ctx.t - t0;
            if dt > 0.0 {
                let a = ctx.params.tracking_rate_gain;
                for d in 0..2 {
                    // The step the shorter way round (a window across ±1).
                    self.rate[d] = a * principal(uv[d] - x[d]) / dt + (1.0 - a) * self.rate[d];
                }
            }
        }
        let direction = uv[0] * uv[0] + uv[1] * uv[1] < 1.0;
        // (A NaN level counts as weak: the front end guarantees finite ones.)
        let floor = self.reference * 10f64.powf(LOST_DB / 20.0);
        let weak = local && y.partial_cmp(&floor).is_none_or(|o| o == std::cmp::Ordering::Less);
        let lost = !direction || weak;
        if !lost {
            self.reference = if local { self.reference + REFERENCE_GAIN * (y - self.reference) } else { y };
        }
        self.last = (!lost).then_some((uv, ctx.t));
        let s = [step[0] / 12f64.sqrt(), step[1] / 12f64.sqrt()];
        // The span is the window's, moved to the estimate's branch by the
        // same multiple of 2 (it may reach past ±1: a window across it).
        let shift = [uv[0] - e[0], uv[1] - e[1]];
        let span = SchemeOutput::span_of(&cs).map(|[lo, hi]| [[lo[0] + shift[0], lo[1] + shift[1]], [hi[0] + shift[0], hi[1] + shift[1]]]);
        Ok(SchemeOutput { uv, iterations: 1, span, peak_magnitude: Some(y), angle_std: Some(s), fit_failed: false })
    }
    fn reset(&mut self) {
        *self = Self::default();
    }
}

/// A direction cosine on the principal branch [−1, 1): beam weights at λ/2
/// spacing repeat with period 2 in u and in v.
fn principal(u: f64) -> f64 {
    (u + 1.0).rem_euclid(2.0) - 1.0
}

impl CodebookTracking {
    fn window(&self, ctx: &BlockContext) -> usize {
        // Widen with the tracker's uncertainty like the other schemes do.
        ((ctx.params.tracking_window as f64) * ctx.widen).ceil() as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::array::Upa;
    use crate::frontend::fake::{PatternFrontEnd, Recorder};
    use crate::schemes::SchemeParams;

    /// Noise-free pilots of a UAV at `truth`: |c(beam, truth)|.
    fn fake(truth: [f64; 2]) -> Recorder<PatternFrontEnd> {
        Recorder::new(PatternFrontEnd::new(Upa::new(8, 8), truth))
    }

    fn ctx(t: f64, pred: [f64; 2], p: &SchemeParams) -> BlockContext<'_> {
        BlockContext::new((t / 0.01).round() as u64, t, pred, Upa::new(8, 8), p, 1.0)
    }

    fn err(a: [f64; 2], b: [f64; 2]) -> f64 {
        (a[0] - b[0]).abs().max((a[1] - b[1]).abs())
    }

    #[test]
    fn follows_a_slow_uav_on_25_pilots_and_re_acquires_after_a_gap() {
        let p = SchemeParams::default();
        let mut fe = fake([0.05, -0.1]);
        let mut s = CodebookTracking::default();
        let step = ctx(0.0, [0.0, 0.0], &p).grid_step();
        let mut t = 0.0;
        for k in 0..200 {
            t = 0.01 * k as f64;
            // ≈ 0.2 /s in u, 0.1 /s in v: a fast UAV at 200 m.
            fe.truth = [0.05 + 0.2 * t, -0.1 + 0.1 * t];
            // The prediction 0.03 off: only the first block uses it.
            let out = s.estimate(&ctx(t, [fe.truth[0] + 0.03, fe.truth[1]], &p), &mut fe).expect("block");
            assert_eq!(fe.calls[k], if k == 0 { 289 } else { 25 }, "block {k}");
            assert!(err(out.uv, fe.truth) <= step[0], "block {k}: {:?} vs {:?}", out.uv, fe.truth);
        }
        // 1 s without blocks (outside the field of view, a dropout): the
        // carried rate says nothing any more; D_s around the prediction again.
        t += 1.0;
        fe.truth = [-0.3, 0.2];
        let out = s.estimate(&ctx(t, [-0.29, 0.21], &p), &mut fe).expect("block");
        assert_eq!(fe.calls.last(), Some(&289));
        assert!(err(out.uv, fe.truth) <= step[0] / 2.0 + 1e-3, "{:?}", out.uv);
        assert_eq!(s.rate, [0.0, 0.0]);
    }

    #[test]
    fn a_window_carried_past_one_measures_on_the_principal_branch() {
        // The beams at u and u − 2 are the same: a window extrapolated to
        // u ≈ 1.02 is the one at −0.98, and the UAV there is found as a
        // direction, not as û = 1.02 (û² + v̂² > 1).
        let p = SchemeParams::default();
        let truth = [-0.97, 0.0];
        let mut fe = fake(truth);
        let mut s = CodebookTracking { last: Some(([0.99, 0.0], 0.0)), rate: [3.0, 0.0], reference: 1.0 };
        let out = s.estimate(&ctx(0.01, truth, &p), &mut fe).expect("block");
        assert_eq!(fe.calls, vec![25]);
        assert!(out.uv[0] >= -1.0 && out.uv[0] < 1.0, "{:?}", out.uv);
        assert!(err(out.uv, truth) <= ctx(0.0, truth, &p).grid_step()[0], "{:?}", out.uv);
        assert!(s.last.is_some(), "still tracked");
        // The rate took the short way round (−0.97 − 0.99 ≡ +0.04), not −196 /s.
        assert!(s.rate[0] > 0.0 && s.rate[0] < 5.0, "{:?}", s.rate);
        // The span check can hold it: the span is on the same branch.
        let [lo, hi] = out.span.expect("span");
        assert!(lo[0] <= out.uv[0] && out.uv[0] <= hi[0], "{:?} in {lo:?}..{hi:?}", out.uv);
    }

    #[test]
    fn a_uav_that_left_the_window_is_re_acquired_on_the_next_block() {
        let p = SchemeParams::default();
        let mut fe = fake([0.0, 0.0]);
        let mut s = CodebookTracking::default();
        for k in 0..5 {
            s.estimate(&ctx(0.01 * k as f64, [0.0, 0.0], &p), &mut fe).expect("block");
        }
        // 0.3 away, past the first null (2/N = 0.25): the 5 × 5 window
        // holds only a sidelobe (≤ −13 dB).
        fe.truth = [0.3, 0.0];
        let weak = s.estimate(&ctx(0.05, [0.3, 0.0], &p), &mut fe).expect("block");
        assert_eq!(fe.calls.last(), Some(&25));
        assert!(err(weak.uv, fe.truth) > 0.1, "{:?}", weak.uv);
        assert!(s.last.is_none(), "the weak peak ends the track");
        let out = s.estimate(&ctx(0.06, [0.3, 0.0], &p), &mut fe).expect("block");
        assert_eq!(fe.calls.last(), Some(&289));
        assert!(err(out.uv, fe.truth) < 0.02, "{:?}", out.uv);
        // And tracks from there on 25.
        s.estimate(&ctx(0.07, [0.3, 0.0], &p), &mut fe).expect("block");
        assert_eq!(fe.calls.last(), Some(&25));
    }

    #[test]
    fn principal_branch() {
        for (u, w) in [(0.3, 0.3), (1.0, -1.0), (1.02, -0.98), (-1.0, -1.0), (40.375, 0.375), (-3.1, 0.9)] {
            assert!((principal(u) - w).abs() < 1e-12, "{u} → {} (want {w})", principal(u));
        }
    }
}
