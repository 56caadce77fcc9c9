//! `nr-beam-mgmt`: a 5G NR-style beam-management baseline — a GPS-aided P1 sweep of a coarse codebook, P3 refinement of the serving beam on the fine grid every block, and beam-failure detection and recovery — with its settings ([`NrParams`]).
//!
//! - **P1 (acquisition)**, on the first block, after [`Scheme::reset`] and on
//!   recovery: an SSB-like sweep of a coarse grid, spacing
//!   (2/N)/`p1_points_per_beamwidth` per axis (1/N by default: half the
//!   main-lobe half-width), over the same ±B_s = half_width_factor·widen·2/N
//!   as D_s, centred on the fine-grid point nearest the prediction: 5 × 5 = 25
//!   beams by default on every array. A sweep never exceeds 7 × 7 = 49 beams
//!   (NR's FR2 SSB burst holds at most 64): when the widened region asks for
//!   more, the spacing stretches so the sweep still spans ±B_s. The strongest
//!   beam becomes the serving beam.
//! - **Acquisition is two rounds**: the P1 sweep, then, in the same block, a
//!   P3 round around its winner. The P1 winner can be half a coarse step
//!   (0.5/N, two fine steps) off the UAV per axis, up to 1.8 dB of gain on
//!   both axes; with a single round the acquisition block's data beam would
//!   carry that loss. The P3 round leaves it within one fine step (≤ 0.2 dB
//!   per axis), and the next blocks' P3 close the rest. The second round
//!   costs one turnaround, and only on P1 blocks.
//! - **P3 (refinement)**, every block: the serving beam and its neighbours on
//!   the fine grid ([`BlockContext::grid_step`], `p3_half_points` either side:
//!   3 × 3 = 9 beams), one round; the strongest becomes the serving beam
//!   (only a strictly stronger beam replaces it, so a flat or blank reply
//!   never moves the beam). The data beam points where the chosen beam's
//!   realised pattern peaks ([`CandidateSet::effective_point`]), analog.
//! - **Beam failure**: a block is a failure instance when the serving beam's
//!   magnitude after P3 is `failure_threshold_db` (−6 dB) or more below the
//!   reference, or zero. The reference is the strongest magnitude of the
//!   last P1 sweep, then an exponential average (gain [`REFERENCE_GAIN`]) of
//!   the serving magnitude over blocks that are not failing: the received
//!   level drifts with range and the UAV's attitude, so a frozen P1 level
//!   would raise false failures on a receding UAV (or miss real ones on an
//!   approaching one), and leaving failing blocks out keeps a lost beam from
//!   dragging the reference down to itself. After `failure_count`
//!   consecutive instances the next block runs P1 around the current
//!   prediction; so does a block whose serving beam has drifted outside ±B_s
//!   of the prediction (the UAV is clearly elsewhere, or the beam is on a
//!   sidelobe).
use super::context::BlockContext;
use super::scheme::{Scheme, SchemeOutput};
use crate::array::CandidateSet;
use crate::frontend::{FrontEnd, FrontEndError};

pub mod params;

pub use params::{NrParams, MAX_HALF_POINTS, MAX_SWEEP_BEAMS};

/// Gain of the reference magnitude's exponential average per non-failing
/// block: a memory of ≈ 8 blocks (80 ms at T_p = 10 ms), long against a
/// block's noise, short against the level's drift with range.
pub const REFERENCE_GAIN: f64 = 0.125;

/// What the scheme keeps between blocks.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Serving {
    /// The serving beam's grid point (its steering direction, not its
    /// effective pointing: the next P3 set is centred on it).
    beam: [f64; 2],
    /// Reference magnitude for beam-failure detection.
    reference: f64,
    /// Consecutive failure instances so far.
    failures: u32,
}

#[derive(Debug, Default)]
pub struct NrBeamMgmt {
    /// `None` until the first acquisition (and after a reset).
    serving: Option<Serving>,
}

impl Scheme for NrBeamMgmt {
    fn name(&self) -> &'static str {
        "nr-beam-mgmt"
    }
    fn analog(&self) -> bool {
        true
    }
    fn estimate(&mut self, ctx: &BlockContext, fe: &mut dyn FrontEnd) -> Result<SchemeOutput, FrontEndError> {
        let nr = &ctx.params.nr;
        let recover = match self.serving {
            None => true,
            Some(s) => s.failures >= nr.failure_count || drifted(ctx, s.beam),
        };
        let mut rounds = 0;
        let mut span = None;
        // Where P1's strongest beam actually points (the estimate if P3 runs out of time).
        let mut p1_effective = None;
        // P1: the strongest beam of the coarse sweep and its magnitude (the
        // new reference); failures start over.
        let (centre, mut reference, failures) = match self.serving {
            Some(s) if !recover => (s.beam, s.reference, s.failures),
            _ => {
                let p1 = p1_set(ctx);
                let m = fe.measure(&p1.beams())?;
                rounds += 1;
                span = union(span, set_span(ctx, &p1));
                let (i, y) = strongest(&m.magnitudes, p1.len() / 2);
                p1_effective = Some(p1.effective_point(&ctx.upa, i));
                (p1.point(i), y, 0)
            }
        };
        // P3: the serving beam and its neighbours on the fine grid.
        let h = nr.p3_half_points;
        let p3 = ctx.grid_at(centre, [h, h]);
        let m = match fe.measure(&p3.beams()) {
            Ok(m) => m,
            // Out of time after a P1 sweep: its strongest beam is the
            // estimate (a P3 alone is the first round and propagates).
            Err(FrontEndError::OutOfTime) if p1_effective.is_some() => {
                self.serving = Some(Serving { beam: centre, reference, failures });
                let step = ctx.grid_step();
                return Ok(SchemeOutput {
                    uv: p1_effective.unwrap_or(centre),
                    iterations: rounds,
                    span,
                    peak_magnitude: Some(reference),
                    angle_std: Some([step[0] / 12f64.sqrt(), step[1] / 12f64.sqrt()]),
                    fit_failed: false,
                });
            }
            Err(e) => return Err(e),
        };
        rounds += 1;
        span = union(span, set_span(ctx, &p3));
        let (i, y) = strongest(&m.magnitudes, p3.len() / 2);
        // A blank reply is a failure even against a zero reference (a P1
        // sweep that saw nothing): nothing says the beam is on the UAV.
        let failing = y <= 0.0 || y < nr.failure_ratio() * reference;
        if !failing {
            reference += REFERENCE_GAIN * (y - reference);
        }
        self.serving = Some(Serving { beam: p3.point(i), reference, failures: if failing { failures + 1 } else { 0 } });
        let step = ctx.grid_step();
        // A uniform error over one fine-grid cell has std step/√12 per axis.
        let s = [step[0] / 12f64.sqrt(), step[1] / 12f64.sqrt()];
        Ok(SchemeOutput {
            uv: p3.effective_point(&ctx.upa, i),
            iterations: rounds,
            span,
            peak_magnitude: Some(y),
            angle_std: Some(s),
            fit_failed: false,
        })
    }
    fn reset(&mut self) {
        *self = Self::default();
    }
}

/// B_s per axis: half_width_factor · widen · 2/N.
fn half_width(ctx: &BlockContext) -> [f64; 2] {
    let b = |n: usize| ctx.params.half_width_factor * ctx.widen * 2.0 / n as f64;
    [b(ctx.upa.nx), b(ctx.upa.ny)]
}

/// Whether the serving beam lies outside ±B_s (widened) of the prediction.
fn drifted(ctx: &BlockContext, beam: [f64; 2]) -> bool {
    let b = half_width(ctx);
    let r = ctx.upa.resolves();
    (0..2).any(|a| r[a] && (beam[a] - ctx.pred[a]).abs() > b[a] * (1.0 + 1e-9))
}

/// The P1 sweep: (2m+1)² beams spanning ±B_s around the fine-grid point
/// nearest the prediction. Centred there rather than on a multiple of the
/// coarse spacing (as [`CandidateSet::grid`] would): the centre beam is then
/// the prediction's own (where a blank sweep leaves the beam), and with the
/// default spacing (4 fine steps) every P1 beam is a P3 grid point.
fn p1_set(ctx: &BlockContext) -> CandidateSet {
    let nr = &ctx.params.nr;
    let wanted = nr.p1_half_points(ctx.params.half_width_factor * ctx.widen);
    let m = wanted.clamp(1, MAX_HALF_POINTS);
    let b = half_width(ctx);
    let step = if wanted > MAX_HALF_POINTS {
        // More beams than a burst holds: stretch the spacing to keep ±B_s.
        [b[0] / m as f64, b[1] / m as f64]
    } else {
        let s = |n: usize| 2.0 / n as f64 / nr.p1_points_per_beamwidth;
        [s(ctx.upa.nx), s(ctx.upa.ny)]
    };
    let c = ctx.grid_at(ctx.pred, [0, 0]).point(0);
    let m = m as i64;
    // An axis the array does not resolve is swept at one point (its
    // pattern is flat): `c` is the prediction there.
    let r = ctx.upa.resolves();
    let axis = |a: usize| if r[a] { (-m..=m).map(|i| c[a] + i as f64 * step[a]).collect::<Vec<_>>() } else { vec![c[a]] };
    CandidateSet { us: axis(0), vs: axis(1), step, bits: ctx.params.bits }
}

/// The bounding box of a measured set's grid points and of where its beams
/// effectively point: an edge beam realised off the l-bit lattice can peak
/// just outside the grid, and the tracker must not reject it as outside.
fn set_span(ctx: &BlockContext, cs: &CandidateSet) -> Option<[[f64; 2]; 2]> {
    let (eu, ev) = cs.effective_axes(&ctx.upa);
    let range = |a: &[f64], b: &[f64]| {
        a.iter().chain(b).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &x| (lo.min(x), hi.max(x)))
    };
    let (u, v) = (range(&cs.us, &eu), range(&cs.vs, &ev));
    Some([[u.0, v.0], [u.1, v.1]])
}

/// The bounding box of two spans.
fn union(a: Option<[[f64; 2]; 2]>, b: Option<[[f64; 2]; 2]>) -> Option<[[f64; 2]; 2]> {
    match (a, b) {
        (Some([alo, ahi]), Some([blo, bhi])) => Some([
            [alo[0].min(blo[0]), alo[1].min(blo[1])],
            [ahi[0].max(bhi[0]), ahi[1].max(bhi[1])],
        ]),
        (x, None) | (None, x) => x,
    }
}

/// Index and value of the strongest magnitude; ties (a flat or blank reply)
/// keep `centre`, the serving beam or the prediction's, rather than the
/// first beam of the grid (its corner). The front end guarantees finite
/// magnitudes.
fn strongest(y: &[f64], centre: usize) -> (usize, f64) {
    let start = (centre, y.get(centre).copied().unwrap_or(0.0));
    y.iter().copied().enumerate().fold(start, |best, (i, v)| if v > best.1 { (i, v) } else { best })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::array::Upa;
    use crate::frontend::fake::{PatternFrontEnd, Recorder};
    use crate::schemes::SchemeParams;

    /// A front end whose pilots see a UAV at `truth`: |c(beam, truth)| ·
    /// `amp` plus, if `noise` > 0, complex Gaussian noise of that std.
    fn fake(upa: Upa, truth: [f64; 2], noise: f64, seed: u64) -> Recorder<PatternFrontEnd> {
        Recorder::new(PatternFrontEnd::noisy(upa, truth, noise, seed))
    }

    fn ctx<'a>(k: u64, pred: [f64; 2], upa: Upa, params: &'a SchemeParams) -> BlockContext<'a> {
        BlockContext::new(k, k as f64 * 0.01, pred, upa, params, 1.0)
    }

    /// The fine-grid point nearest `x`.
    fn nearest(c: &BlockContext, x: [f64; 2]) -> [f64; 2] {
        c.grid_at(x, [0, 0]).point(0)
    }

    fn err(a: [f64; 2], b: [f64; 2]) -> f64 {
        (a[0] - b[0]).abs().max((a[1] - b[1]).abs())
    }

    #[test]
    fn the_sweep_limits_hold() {
        assert!((2 * MAX_HALF_POINTS + 1).pow(2) <= MAX_SWEEP_BEAMS);
        assert!((2 * MAX_HALF_POINTS + 3).pow(2) > MAX_SWEEP_BEAMS);
        // 25 P1 beams on every array, spanning D_s's ±B_s.
        let p = SchemeParams::default();
        for n in [4usize, 8, 16, 32, 64] {
            let c = ctx(1, [0.1, -0.2], Upa::new(n, n), &p);
            let p1 = p1_set(&c);
            assert_eq!(p1.len(), 25, "{n}x{n}");
            let d = c.candidate_set();
            let w = |xs: &[f64]| xs[xs.len() - 1] - xs[0];
            assert!((w(&p1.us) - w(&d.us)).abs() < 1e-12 && (w(&p1.vs) - w(&d.vs)).abs() < 1e-12, "{n}x{n}");
        }
        // Widened to 2: 9 × 9 would be asked for, 7 × 7 spanning ±2·2/N is swept.
        let c = BlockContext { widen: 2.0, ..ctx(1, [0.0, 0.0], Upa::new(8, 8), &p) };
        let p1 = p1_set(&c);
        assert_eq!(p1.len(), 49);
        assert!((p1.us[6] - p1.us[0] - 1.0).abs() < 1e-12, "{:?}", p1.us);
    }

    #[test]
    fn the_first_block_sweeps_25_then_9_and_picks_the_beam_nearest_the_truth() {
        let p = SchemeParams::default();
        let upa = Upa::new(8, 8);
        // P1 picks (0.219, −0.031), the coarse beam nearest; P3 then (0.1875, 0),
        // the fine-grid point nearest.
        let truth = [0.2, 0.005];
        let mut fe = fake(upa, truth, 0.0, 1);
        let mut s = NrBeamMgmt::default();
        let c = ctx(1, [0.1, 0.1], upa, &p);
        let out = s.estimate(&c, &mut fe).expect("block");
        assert_eq!(fe.calls, vec![25, 9]);
        assert_eq!(out.iterations, 2);
        let want = nearest(&c, truth);
        assert!(err(out.uv, want) < 1e-9, "{:?} vs {want:?}", out.uv);
        assert!(out.peak_magnitude.is_some_and(|y| y > 0.9 * 8.0), "{:?}", out.peak_magnitude);
        // The span covers both sets: the P1 sweep's ±B_s around the prediction.
        let span = out.span.expect("span");
        assert!(span[0][0] <= 0.1 - 0.25 + 0.04 && span[1][0] >= 0.1 + 0.25 - 0.04, "{span:?}");
    }

    #[test]
    fn steady_state_spends_9_pilots_a_block_and_follows_a_slow_uav() {
        let p = SchemeParams::default();
        let upa = Upa::new(8, 8);
        let mut truth = [0.05, -0.1];
        // 20 dB per element before the array gain: σ = 0.1 per pilot.
        let mut fe = fake(upa, truth, 0.1, 7);
        let mut s = NrBeamMgmt::default();
        let step = ctx(0, truth, upa, &p).grid_step();
        for k in 1..=200u64 {
            // ≈ 0.2 /s on both axes, 0.002 a block (a fast UAV at 200 m),
            // with the prediction 0.02 off.
            truth = [truth[0] + 0.002, truth[1] + 0.0015];
            fe.truth = truth;
            let c = ctx(k, [truth[0] - 0.02, truth[1] + 0.02], upa, &p);
            let before = fe.calls.len();
            let out = s.estimate(&c, &mut fe).expect("block");
            let calls = fe.pilots_since(before);
            if k == 1 {
                assert_eq!(calls, vec![25, 9]);
            } else {
                assert_eq!(calls, vec![9], "block {k}");
                assert_eq!(out.iterations, 1);
            }
            assert!(err(out.uv, truth) <= step[0] + 1e-12, "block {k}: {:?} vs {truth:?}", out.uv);
            assert_eq!(out.angle_std, Some([step[0] / 12f64.sqrt(), step[1] / 12f64.sqrt()]));
        }
    }

    #[test]
    fn a_beam_failure_recovers_with_a_p1_sweep_after_failure_count_blocks() {
        let p = SchemeParams::default();
        let upa = Upa::new(8, 8);
        let start = [0.0, 0.0];
        let mut fe = fake(upa, start, 0.0, 3);
        let mut s = NrBeamMgmt::default();
        for k in 1..=5u64 {
            s.estimate(&ctx(k, start, upa, &p), &mut fe).expect("block");
        }
        // The UAV jumps 0.3 in u (past the first null, 2/N = 0.25): the 3 × 3
        // around the serving beam sees only a sidelobe (≤ −13 dB). The
        // prediction, halfway, keeps the serving beam inside ±B_s, so only
        // the failure detection can bring the beam back.
        let jumped = [0.3, 0.0];
        fe.truth = jumped;
        let pred = [0.15, 0.0];
        let c = ctx(6, pred, upa, &p);
        let mut sweeps = Vec::new();
        let mut last = None;
        for k in 6..=12u64 {
            let before = fe.calls.len();
            let out = s.estimate(&ctx(k, pred, upa, &p), &mut fe).expect("block");
            sweeps.push(fe.pilots_since(before));
            last = Some((k, out));
            if sweeps.last().is_some_and(|c| c.len() == 2) {
                break;
            }
        }
        // Failure instances on blocks 6, 7, 8, 9; the P1 sweep on block 10.
        let f = p.nr.failure_count as usize;
        assert_eq!(sweeps.len(), f + 1, "{sweeps:?}");
        assert!(sweeps[..f].iter().all(|c| c == &vec![9]), "{sweeps:?}");
        assert_eq!(sweeps[f], vec![25, 9]);
        let (k, out) = last.expect("blocks");
        assert_eq!(k, 6 + f as u64);
        assert!(err(out.uv, nearest(&c, jumped)) < 1e-9, "re-acquired {:?}, UAV at {jumped:?}", out.uv);
        // Then back to P3 alone.
        let before = fe.calls.len();
        s.estimate(&ctx(k + 1, pred, upa, &p), &mut fe).expect("block");
        assert_eq!(fe.pilots_since(before), vec![9]);
    }

    #[test]
    fn a_serving_beam_outside_the_search_region_re_runs_p1_at_once() {
        let p = SchemeParams::default();
        let upa = Upa::new(8, 8);
        let mut fe = fake(upa, [0.0, 0.0], 0.0, 3);
        let mut s = NrBeamMgmt::default();
        s.estimate(&ctx(1, [0.0, 0.0], upa, &p), &mut fe).expect("block");
        // The flight data says the UAV is 0.4 away (B_s = 0.25 on 8×8).
        fe.truth = [0.4, 0.0];
        let before = fe.calls.len();
        let c = ctx(2, [0.4, 0.0], upa, &p);
        let out = s.estimate(&c, &mut fe).expect("block");
        assert_eq!(fe.pilots_since(before), vec![25, 9]);
        assert!(err(out.uv, nearest(&c, [0.4, 0.0])) < 1e-9, "{:?}", out.uv);
    }

    #[test]
    fn blank_pilots_never_panic_and_keep_the_beam_at_the_prediction() {
        let p = SchemeParams::default();
        for n in [8usize, 16] {
            let upa = Upa::new(n, n);
            let mut fe = fake(upa, [0.3, 0.3], 0.0, 1);
            fe.blank = true;
            let mut s = NrBeamMgmt::default();
            let pred = [0.1, 0.1];
            let mut p1_blocks = 0;
            for k in 1..=12u64 {
                let c = ctx(k, pred, upa, &p);
                let before = fe.calls.len();
                let out = s.estimate(&c, &mut fe).expect("block");
                if fe.pilots_since(before).len() == 2 {
                    p1_blocks += 1;
                }
                assert!(out.uv.iter().all(|x| x.is_finite()) && out.peak_magnitude.is_some_and(f64::is_finite));
                // The fine-grid point nearest the prediction (within half a step).
                let step = c.grid_step();
                assert!(err(out.uv, pred) <= 0.5 * step[0] + 1e-3, "{n}x{n} block {k}: {:?}", out.uv);
                let [lo, hi] = out.span.expect("span");
                assert!(lo[0] <= out.uv[0] && out.uv[0] <= hi[0] && lo[1] <= out.uv[1] && out.uv[1] <= hi[1]);
            }
            // Every block fails: P1 on block 1, then every failure_count blocks.
            assert_eq!(p1_blocks, 3, "{n}x{n}");
        }
    }

    #[test]
    fn reset_forgets_the_serving_beam() {
        let p = SchemeParams::default();
        let upa = Upa::new(8, 8);
        let mut fe = fake(upa, [0.0, 0.0], 0.0, 1);
        let mut s = NrBeamMgmt::default();
        s.estimate(&ctx(1, [0.0, 0.0], upa, &p), &mut fe).expect("block");
        s.estimate(&ctx(2, [0.0, 0.0], upa, &p), &mut fe).expect("block");
        s.reset();
        let before = fe.calls.len();
        s.estimate(&ctx(3, [0.0, 0.0], upa, &p), &mut fe).expect("block");
        assert_eq!(fe.pilots_since(before), vec![25, 9]);
    }
}
