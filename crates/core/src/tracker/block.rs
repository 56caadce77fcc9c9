//! The stages of one pilot block, each a function of its inputs: the scheme's context, the fallback checks, what the beam rests on, and the gain and SE it is expected to give.
//!
//! [`Tracker::run_block`](super::Tracker::run_block) runs them in order; the
//! position update, which owns the predictor, stays with the tracker.
use super::estimate::{self, Estimate};
use super::integrity;
use super::params::TrackerParams;
use super::predictor::PositionFix;
use crate::array::Upa;
use crate::fov::{Coverage, FieldOfView};
use crate::frames::ArrayFrame;
use crate::frontend::evidence::PilotEvidence;
use crate::frontend::{FrontEnd, FrontEndError};
use crate::schemes::{BlockContext, FlightNoise, FlightPrior, Scheme, SchemeOutput};

/// The scheme's estimate (`None`: outside the field of view, no pilots
/// spent), or the flag of why it could not run.
pub type Outcome = Result<Option<SchemeOutput>, Estimate>;

/// Context: what the scheme is told for block `k` at `t`: the prediction,
/// the widening, the flight data from the newest fix (as calibrated, its
/// declared noise scaled by `scale`, what the model check found the pilots
/// to need), the pilots' air time and the nominal aligned SNR.
#[allow(clippy::too_many_arguments)]
pub fn context<'a>(p: &'a TrackerParams, frame: &ArrayFrame, fix: &PositionFix, scale: f64, k: u64, t: f64, pred_uv: [f64; 2], widen: f64) -> BlockContext<'a> {
    let noise = FlightNoise {
        pos_m: p.gps_sigma_h * scale,
        vel_mps: p.gps_vel_sigma,
        wander_mps: p.wander_mps * scale.sqrt(),
        wander_tau_s: p.wander_tau_s,
    };
    let flight = FlightPrior::from_fix(frame, fix, t, noise);
    let pilot_cost = p.airtime.cost(1, 0, p.pilot_period_s).overhead;
    let nominal_rho = 10f64.powf(p.nominal_snr_db / 10.0) * (p.upa.len() * p.nu) as f64;
    BlockContext {
        k,
        t,
        pred: pred_uv,
        upa: p.upa,
        params: &p.scheme,
        widen,
        flight,
        period_s: p.pilot_period_s,
        pilot_cost,
        nominal_rho,
        probe: false,
    }
}

/// Run the scheme. Not even a first round fitting in the slot is a flag
/// (the beam is the prediction; a multi-round scheme that runs out later
/// keeps what it measured and returns Ok); any other front-end error ends
/// the block.
pub fn run_scheme(scheme: &mut dyn Scheme, ctx: &BlockContext, fe: &mut dyn FrontEnd) -> Result<Outcome, FrontEndError> {
    match scheme.estimate(ctx, fe) {
        Ok(out) => Ok(Ok(Some(out))),
        Err(FrontEndError::OutOfTime) => Ok(Err(Estimate::OutOfTime)),
        Err(e) => Err(e),
    }
}

/// Fallback: pilots that carry no signal, or an estimate the flight data
/// rules out, fall back to the prediction (for every scheme, here).
/// `None`: the estimate may be used.
pub fn fallback(out: &Outcome, evidence: &PilotEvidence, flight: Option<&FlightPrior>, age_s: f64, p: &TrackerParams) -> Option<Estimate> {
    match out {
        Ok(None) => Some(Estimate::OutsideFov),
        Err(flag) => Some(*flag),
        Ok(Some(o)) => integrity::check(evidence, o.uv, o.angle_std, flight, age_s, &p.integrity),
    }
}

/// Where the rejected pilots put the UAV, if they saw its main lobe there:
/// their strongest pilot within 6 dB of the nominal aligned power, on a
/// beam nearer the estimate than the prediction. Then the flight data may
/// be what is wrong, and the gain is in doubt.
pub fn contradicted(out: &Outcome, fallback: Option<Estimate>, evidence: &PilotEvidence, nominal_rho: f64, upa: &Upa, pred_uv: [f64; 2]) -> Option<[f64; 2]> {
    let strong = match evidence.noise_var {
        Some(nv) if nv > 0.0 => evidence.max * evidence.max / nv >= 0.25 * nominal_rho,
        _ => true,
    };
    match (out, fallback) {
        (Ok(Some(o)), Some(Estimate::Inconsistent)) if strong => {
            let d = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]);
            let b = evidence.max_beam;
            // Within half the main lobe (1/N per axis) of the estimate.
            let on_lobe = (b[0] - o.uv[0]).abs() < 1.0 / upa.nx as f64 && (b[1] - o.uv[1]).abs() < 1.0 / upa.ny as f64;
            // …and that lobe does not cover the prediction as well.
            let apart = (o.uv[0] - pred_uv[0]).abs() > 1.0 / upa.nx as f64 || (o.uv[1] - pred_uv[1]).abs() > 1.0 / upa.ny as f64;
            (on_lobe && apart && d(b, o.uv) < d(b, pred_uv)).then_some(o.uv)
        }
        _ => None,
    }
}

/// The estimate the block goes on with: the scheme's, unless it fell back;
/// then the prediction (clamped to the field of view outside it).
pub fn resolve(out: Outcome, fallback: Option<Estimate>, coverage: Coverage, pred_uv: [f64; 2], fov: &FieldOfView) -> SchemeOutput {
    out.ok().flatten().filter(|_| fallback.is_none()).unwrap_or(SchemeOutput {
        uv: if coverage == Coverage::Inside { pred_uv } else { fov.clamp_uv(pred_uv) },
        iterations: 0,
        span: None,
        peak_magnitude: None,
        angle_std: None,
        fit_failed: false,
    })
}

/// An axis the array does not resolve (one element: its pattern is flat)
/// is not measured, whatever the scheme reports: its angular σ is +∞, so the
/// innovation test, the expected gain and the predictor take no
/// information from it (a finite σ there would be a fake measurement of the
/// prediction fed back into the predictor).
pub fn unmeasured_axes(mut out: SchemeOutput, upa: &Upa) -> SchemeOutput {
    let r = upa.resolves();
    if let Some(s) = out.angle_std.as_mut() {
        for a in (0..2).filter(|&a| !r[a]) {
            s[a] = f64::INFINITY;
        }
    }
    out
}

/// What the beam direction rests on. `rejected`: the position update
/// refused the estimate for a reason that says something about the beam.
pub fn classify(fallback: Option<Estimate>, rejected: bool, pilots: usize, out: &SchemeOutput) -> Estimate {
    if let Some(f) = fallback {
        f
    } else if rejected {
        Estimate::Prediction
    } else if pilots == 0 {
        // A filtering scheme carries its last measurement forward and
        // says how far it trusts it; otherwise the beam is the prediction.
        if out.angle_std.is_some() {
            Estimate::Carried
        } else {
            Estimate::Prediction
        }
    } else if out.fit_failed {
        Estimate::FitFailed
    } else if out.span.is_some_and(|span| estimate::on_edge(out.uv, span)) {
        Estimate::AtEdge
    } else {
        Estimate::Measured
    }
}

/// Gain: the expected array gain of the beam at `uv` from the expected
/// angular error: the scheme's own (`angle_std`) when its estimate is
/// trusted; otherwise the flight data's about the prediction (GPS σ at
/// `range`), and the beam's offset from it counts against it.
pub fn array_gain(p: &TrackerParams, estimate: Estimate, angle_std: Option<[f64; 2]>, range: f64, uv: [f64; 2], pred_uv: [f64; 2], contradicted: Option<[f64; 2]>) -> f64 {
    let gps_std = {
        let s = p.gps_sigma_h / range.max(1.0);
        [s, s]
    };
    let offset = [uv[0] - pred_uv[0], uv[1] - pred_uv[1]];
    match (estimate, angle_std) {
        (Estimate::Measured | Estimate::Carried, Some(s)) => estimate::expected_gain(&p.upa, [0.0, 0.0], s),
        (Estimate::Measured | Estimate::Carried | Estimate::Prediction, _) => estimate::expected_gain(&p.upa, [0.0, 0.0], gps_std),
        (Estimate::Blockage | Estimate::LowSnr | Estimate::Inconsistent | Estimate::OutOfTime | Estimate::OutsideFov, _) => {
            let g = estimate::expected_gain(&p.upa, offset, gps_std);
            // Strong pilots elsewhere: the beam may be that far off.
            contradicted.map_or(g, |e| g.min(estimate::expected_gain(&p.upa, [uv[0] - e[0], uv[1] - e[1]], gps_std)))
        }
        (Estimate::FitFailed | Estimate::AtEdge, s) => {
            // A scheme that knows it lost the UAV may say it is less
            // sure than the flight data alone.
            let s = s.map_or(gps_std, |s| [s[0].max(gps_std[0]), s[1].max(gps_std[1])]);
            estimate::expected_gain(&p.upa, offset, s)
        }
    }
}

/// The SE the predicted gain implies: on the SNR the pilots' peak shows
/// when the scheme measured one and the noise is known, else the nominal.
pub fn predicted_se(p: &TrackerParams, peak_magnitude: Option<f64>, noise_var: Option<f64>, gain_pred: f64) -> f64 {
    match (peak_magnitude, noise_var) {
        (Some(peak), Some(nv)) if nv > 0.0 => {
            // Peak magnitude² ≈ aligned received power + noise.
            let snr_rx = ((peak * peak - nv) / nv).max(0.0);
            (1.0 + snr_rx * gain_pred).log2()
        }
        _ => {
            let snr = 10f64.powf(p.nominal_snr_db / 10.0);
            (1.0 + snr * (p.upa.len() * p.nu) as f64 * gain_pred).log2()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn output(uv: [f64; 2], angle_std: Option<[f64; 2]>) -> SchemeOutput {
        SchemeOutput { uv, iterations: 0, span: None, peak_magnitude: None, angle_std, fit_failed: false }
    }

    fn evidence(max: f64, max_beam: [f64; 2]) -> PilotEvidence {
        PilotEvidence { pilots: 9, energy: 9.0 * max * max, max, min: 0.0, max_beam, noise_var: Some(1.0) }
    }

    #[test]
    fn a_block_without_pilots_is_carried_only_when_the_scheme_says_how_sure() {
        assert_eq!(classify(None, false, 0, &output([0.1, 0.0], Some([1e-3, 1e-3]))), Estimate::Carried);
        assert_eq!(classify(None, false, 0, &output([0.1, 0.0], None)), Estimate::Prediction);
        // A fallback flag and a rejection outrank what the pilots did.
        let failed = SchemeOutput { fit_failed: true, ..output([0.1, 0.0], None) };
        assert_eq!(classify(Some(Estimate::LowSnr), true, 9, &failed), Estimate::LowSnr);
        assert_eq!(classify(None, true, 9, &failed), Estimate::Prediction);
        assert_eq!(classify(None, false, 9, &failed), Estimate::FitFailed);
        let edge = SchemeOutput { span: Some([[0.0, -0.1], [0.1, 0.1]]), ..output([0.1, 0.0], None) };
        assert_eq!(classify(None, false, 9, &edge), Estimate::AtEdge);
    }

    #[test]
    fn only_strong_pilots_on_a_lobe_apart_from_the_prediction_contradict_it() {
        let upa = Upa::new(8, 8);
        let out: Outcome = Ok(Some(output([0.3, 0.0], None)));
        let rho: f64 = 640.0;
        // The strongest pilot at the estimate, 0.3 from the prediction.
        let seen = evidence(rho.sqrt(), [0.31, 0.0]);
        assert_eq!(contradicted(&out, Some(Estimate::Inconsistent), &seen, rho, &upa, [0.0, 0.0]), Some([0.3, 0.0]));
        // 10 dB too weak, or another fallback: nothing in doubt.
        let weak = evidence((0.1 * rho).sqrt(), [0.31, 0.0]);
        assert_eq!(contradicted(&out, Some(Estimate::Inconsistent), &weak, rho, &upa, [0.0, 0.0]), None);
        assert_eq!(contradicted(&out, Some(Estimate::LowSnr), &seen, rho, &upa, [0.0, 0.0]), None);
        // An estimate within the prediction's own lobe.
        assert_eq!(contradicted(&out, Some(Estimate::Inconsistent), &seen, rho, &upa, [0.25, 0.0]), None);
    }

    #[test]
    fn a_fallback_beam_off_the_prediction_expects_less_gain_and_the_contradiction_less_still() {
        let p = TrackerParams::default();
        let (range, pred) = (200.0, [0.1, 0.1]);
        let on = array_gain(&p, Estimate::LowSnr, None, range, pred, pred, None);
        let off = array_gain(&p, Estimate::LowSnr, None, range, [0.13, 0.1], pred, None);
        let doubted = array_gain(&p, Estimate::Inconsistent, None, range, pred, pred, Some([0.3, 0.1]));
        assert!(on > off && off > 0.0, "{on} {off}");
        assert!(doubted < 0.1 * on, "{doubted}");
        // The scheme's own σ counts only when its estimate is trusted.
        let sure = array_gain(&p, Estimate::Measured, Some([1e-4, 1e-4]), range, pred, pred, None);
        assert!(sure > on, "{sure} {on}");
    }
}
