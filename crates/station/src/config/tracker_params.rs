//! The one mapping from a validated [`Config`] to the core's tracker parameters (service, replay and experiments all use it).
use super::table::RawConfig;
use super::values::{Config, Interval};
use uavbeam_core::array::Upa;
use uavbeam_core::fov::FieldOfView;
use uavbeam_core::frames::ArrayMount;
use uavbeam_core::gpr::Bounds as HyperBounds;
use uavbeam_core::schemes::SchemeParams;
use uavbeam_core::tracker::TrackerParams;

impl Config {
    /// The tracker parameters this configuration asks for: the array, the
    /// UAV array, the mount, the scheme settings (phase bits, ascent step and
    /// stop, GP hyperparameter bounds and target, NR beam management's
    /// sweeps and beam-failure detection), the predictor and the
    /// nominal pilot SNR (`frontend.snr_db`), the block period and the
    /// air-time costs (`[airtime]`). Everything else is the core's
    /// default.
    pub fn tracker_params(&self) -> TrackerParams {
        let g = &self.gpr;
        // The config writes σ bounds; the GP takes variances.
        let sq = |b: Interval| (b.lo * b.lo, b.hi * b.hi);
        // The scalar scheme settings come from the table (`RawConfig::to_core`).
        let scheme = SchemeParams {
            gp_bounds: HyperBounds {
                signal_var: sq(g.sigma_s),
                length: [(g.length_u.lo, g.length_u.hi), (g.length_v.lo, g.length_v.hi)],
                noise_var: sq(g.sigma_n),
            },
            gp_target: g.target,
            ..SchemeParams::default()
        };
        let mut tp = TrackerParams {
            upa: Upa::new(self.array.nx, self.array.ny),
            nu: self.uav.nu,
            mount: ArrayMount { yaw_deg: self.array.yaw_deg, tilt_deg: self.array.tilt_deg },
            fov: FieldOfView { max_off_boresight_deg: self.array.fov_deg, element_exponent: self.array.element_exponent },
            scheme,
            predictor: self.tracker.predictor,
            nominal_snr_db: self.frontend.snr_db,
            pilot_period_s: self.tracker.pilot_period.as_secs_f64(),
            airtime: self.airtime,
            ..TrackerParams::default()
        };
        RawConfig::to_core(self, &mut tp);
        tp
    }
}
