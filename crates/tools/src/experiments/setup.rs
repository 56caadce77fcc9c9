//! The experiments' setup: the base tracker (the built-in config through the one mapping), the paper's sensing cases and the scheme variants.
use super::options::{base_tracker, Options};
use super::rows::Row;
use uavbeam_core::scenario::WorldParams;
use uavbeam_core::schemes::SchemeParams;
use uavbeam_core::tracker::TrackerParams;

/// The perturbation baseline's δ and η in every experiment: the library
/// defaults, tuned by the sweep `experiment hybrid --sweep-perturbation`.
pub use uavbeam_core::schemes::perturbation::{TUNED_DELTA as PERTURBATION_DELTA, TUNED_ETA as PERTURBATION_ETA};

/// Sensor accuracy and pilot SNR of one experiment case (SPEC §7).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensing {
    /// GPS σ_G per horizontal axis (m).
    pub sigma_g: f64,
    /// On-board EGI position σ_G,ins (m).
    pub sigma_g_ins: f64,
    /// EGI attitude σ_I (deg).
    pub sigma_i_deg: f64,
    /// Pilot SNR per element (dB).
    pub snr_db: f64,
}

impl Sensing {
    /// The world of SPEC §7 (GS at 25 m, UAV at 200 m, x, y ~ U[10, 100] m,
    /// T_GPS = 50 ms, T_INS = 20 ms, T_p = 10 ms) with these sensor errors.
    pub fn world(&self) -> WorldParams {
        let mut w = WorldParams::default();
        w.gps.sigma_h_m = self.sigma_g;
        w.egi.sigma_pos_h_m = self.sigma_g_ins;
        w.egi.sigma_att_deg = self.sigma_i_deg;
        w.snr_db = self.snr_db;
        w
    }

    /// Tracker parameters for a scheme variant: the tracker is told the GPS σ
    /// and SNR of the case (for its predicted gain/SE only).
    pub fn tracker(&self, opts: &Options, params: &SchemeParams) -> TrackerParams {
        TrackerParams {
            upa: opts.upa(),
            scheme: params.clone(),
            predictor: opts.predictor,
            gps_sigma_h: self.sigma_g,
            nominal_snr_db: self.snr_db,
            ..base_tracker()
        }
    }

    /// Fill the sensing fields of a row.
    pub fn tag(&self, row: &mut Row) {
        row.sigma_g_m = Some(self.sigma_g);
        row.sigma_g_ins_m = Some(self.sigma_g_ins);
        row.sigma_i_deg = Some(self.sigma_i_deg);
        row.snr_db = Some(self.snr_db);
    }
}

/// A scheme with its parameters and legend label.
#[derive(Debug, Clone, PartialEq)]
pub struct Variant {
    pub label: String,
    pub scheme: &'static str,
    pub params: SchemeParams,
}

impl Variant {
    /// The scheme with the default parameters (the paper's, and the tuned
    /// perturbation δ/η).
    pub fn plain(scheme: &'static str) -> Self {
        Variant { label: scheme.to_string(), scheme, params: base_tracker().scheme }
    }

    /// A labelled variant with modified parameters.
    pub fn with(scheme: &'static str, label: &str, f: impl FnOnce(&mut SchemeParams)) -> Self {
        let mut params = base_tracker().scheme;
        f(&mut params);
        Variant { label: label.to_string(), scheme, params }
    }

    /// A row for this variant (variant label only if it differs).
    pub fn row(&self) -> Row {
        let mut r = Row::new(self.scheme);
        if self.label != self.scheme {
            r.variant = Some(self.label.clone());
        }
        r
    }
}

/// Every registered scheme as a plain variant, filtered by the options.
pub fn all_schemes(opts: &Options) -> Vec<Variant> {
    uavbeam_core::schemes::names().filter(|n| opts.wants(n)).map(Variant::plain).collect()
}
