//! The `[impairments]` keys ([`Impairments`]): one field per SPEC §9 impairment, each off by default, with its valid range checked naming the key.
use serde::{Deserialize, Serialize};

/// The world's departures from the tracker's model. Every field's default
/// is "off": `Impairments::default()` is the `ideal` profile, the world the
/// tracker assumes (white GPS noise of the world's own σ, no latency, an
/// ideal calibrated array, pure line of sight, a known noise floor).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Impairments {
    /// True GPS horizontal error σ per axis (m); `None` keeps the world's
    /// own `[gps] sigma_h_m`.
    pub gps_sigma_m: Option<f64>,
    /// Correlation time of the GPS error (s), first-order Gauss–Markov;
    /// 0 = white (the paper's model).
    pub gps_tau_s: f64,
    /// Constant GPS offset, ENU (m): datum, antenna lever arm.
    pub gps_offset_enu_m: [f64; 3],
    /// True GPS vertical error σ (m); `None` keeps the world's own.
    pub gps_vertical_sigma_m: Option<f64>,
    /// Mean one-way delay from a fix's sample time to its arrival (ms).
    pub telemetry_latency_ms: f64,
    /// Uniform jitter ± on that delay (ms); arrival order is kept.
    pub telemetry_jitter_ms: f64,
    /// The surveyed site is off the true one by this vector, ENU (m): the
    /// true array sits at configured site + this.
    pub site_error_enu_m: [f64; 3],
    /// The physical array's yaw, tilt and roll against the configured
    /// mount (deg).
    pub mount_error_deg: [f64; 3],
    /// Per-element phase error rms (deg) and gain error rms (dB).
    pub element_phase_rms_deg: f64,
    pub element_gain_rms_db: f64,
    /// Elements that are dead (gain 0), chosen by the seed.
    pub failed_elements: usize,
    /// The specular ground bounce relative to the LoS (dB); `None` = none.
    pub ground_reflection_db: Option<f64>,
    /// Rician K of the diffuse multipath (dB); `None` = pure LoS.
    pub rician_k_db: Option<f64>,
    /// The receiver's noise estimate is this far off the true noise (dB).
    pub noise_floor_error_db: f64,
    /// Blockage episodes: rate (per minute), duration (ms), depth (dB).
    pub blockage_per_min: f64,
    pub blockage_ms: f64,
    pub blockage_db: f64,
    /// Manoeuvres: turns up to this rate (deg/s); `None` = the world's
    /// own motion model only.
    pub max_turn_rate_dps: Option<f64>,
    /// Seed of every impairment draw (element errors, GPS error, jitter,
    /// blockage, multipath, manoeuvres).
    pub seed: u64,
}

impl Default for Impairments {
    fn default() -> Self {
        Impairments {
            gps_sigma_m: None,
            gps_tau_s: 0.0,
            gps_offset_enu_m: [0.0; 3],
            gps_vertical_sigma_m: None,
            telemetry_latency_ms: 0.0,
            telemetry_jitter_ms: 0.0,
            site_error_enu_m: [0.0; 3],
            mount_error_deg: [0.0; 3],
            element_phase_rms_deg: 0.0,
            element_gain_rms_db: 0.0,
            failed_elements: 0,
            ground_reflection_db: None,
            rician_k_db: None,
            noise_floor_error_db: 0.0,
            blockage_per_min: 0.0,
            blockage_ms: 0.0,
            blockage_db: 0.0,
            max_turn_rate_dps: None,
            seed: 0,
        }
    }
}

/// An impairment key out of its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("impairments.{key} = {value}: {why}")]
pub struct ImpairmentError {
    pub key: &'static str,
    pub value: String,
    pub why: String,
}

fn range(key: &'static str, value: f64, lo: f64, hi: f64) -> Result<(), ImpairmentError> {
    if value.is_finite() && value >= lo && value <= hi {
        Ok(())
    } else {
        Err(ImpairmentError { key, value: value.to_string(), why: format!("must be in [{lo}, {hi}]") })
    }
}

fn vector(key: &'static str, v: &[f64; 3], max: f64) -> Result<(), ImpairmentError> {
    if v.iter().all(|x| x.is_finite() && x.abs() <= max) {
        Ok(())
    } else {
        Err(ImpairmentError { key, value: format!("{v:?}"), why: format!("each component must be finite with |x| ≤ {max}") })
    }
}

impl Impairments {
    /// Check every key's range; the error names the key.
    pub fn check(&self) -> Result<(), ImpairmentError> {
        if let Some(s) = self.gps_sigma_m {
            range("gps_sigma_m", s, 0.0, 100.0)?;
        }
        range("gps_tau_s", self.gps_tau_s, 0.0, 86_400.0)?;
        vector("gps_offset_enu_m", &self.gps_offset_enu_m, 1000.0)?;
        if let Some(s) = self.gps_vertical_sigma_m {
            range("gps_vertical_sigma_m", s, 0.0, 100.0)?;
        }
        range("telemetry_latency_ms", self.telemetry_latency_ms, 0.0, 5000.0)?;
        range("telemetry_jitter_ms", self.telemetry_jitter_ms, 0.0, self.telemetry_latency_ms.clamp(0.0, 5000.0))
            .map_err(|e| ImpairmentError { why: format!("{} (at most telemetry_latency_ms)", e.why), ..e })?;
        vector("site_error_enu_m", &self.site_error_enu_m, 100.0)?;
        vector("mount_error_deg", &self.mount_error_deg, 30.0)?;
        range("element_phase_rms_deg", self.element_phase_rms_deg, 0.0, 180.0)?;
        range("element_gain_rms_db", self.element_gain_rms_db, 0.0, 10.0)?;
        if let Some(g) = self.ground_reflection_db {
            range("ground_reflection_db", g, -80.0, 0.0)?;
        }
        if let Some(k) = self.rician_k_db {
            range("rician_k_db", k, -20.0, 80.0)?;
        }
        range("noise_floor_error_db", self.noise_floor_error_db, -20.0, 20.0)?;
        range("blockage_per_min", self.blockage_per_min, 0.0, 600.0)?;
        range("blockage_ms", self.blockage_ms, 0.0, 60_000.0)?;
        range("blockage_db", self.blockage_db, 0.0, 80.0)?;
        if let Some(r) = self.max_turn_rate_dps {
            range("max_turn_rate_dps", r, 0.0, 360.0)?;
        }
        Ok(())
    }

    /// `failed_elements` against an array of `elements` (at most half may fail).
    pub fn check_array(&self, elements: usize) -> Result<(), ImpairmentError> {
        if self.failed_elements <= elements / 2 {
            Ok(())
        } else {
            Err(ImpairmentError {
                key: "failed_elements",
                value: self.failed_elements.to_string(),
                why: format!("at most half of the array's {elements} elements"),
            })
        }
    }

    /// The generator of one impairment's draws: the seed's sub-stream
    /// `stream` (a per-impairment constant), for vehicle `vehicle`.
    pub fn rng(&self, stream: u64, vehicle: u64) -> rand_chacha::ChaCha8Rng {
        use rand::SeedableRng;
        rand_chacha::ChaCha8Rng::seed_from_u64(self.seed ^ stream ^ vehicle.wrapping_mul(0x9e37_79b9_7f4a_7c15))
    }

    /// True when nothing departs from the tracker's model.
    pub fn is_ideal(&self) -> bool {
        Impairments { seed: 0, ..self.clone() } == Impairments::default()
    }

    /// Any impairment of the GPS fixes or their delivery.
    pub fn touches_gps(&self) -> bool {
        self.gps_sigma_m.is_some()
            || self.gps_tau_s > 0.0
            || self.gps_offset_enu_m != [0.0; 3]
            || self.gps_vertical_sigma_m.is_some()
            || self.telemetry_latency_ms > 0.0
    }

    /// Any impairment of the RF path (array, channel, receiver).
    pub fn touches_rf(&self) -> bool {
        self.site_error_enu_m != [0.0; 3]
            || self.mount_error_deg != [0.0; 3]
            || self.element_phase_rms_deg > 0.0
            || self.element_gain_rms_db > 0.0
            || self.failed_elements > 0
            || self.ground_reflection_db.is_some()
            || self.rician_k_db.is_some()
            || self.noise_floor_error_db != 0.0
            || (self.blockage_per_min > 0.0 && self.blockage_ms > 0.0 && self.blockage_db > 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_ideal_and_valid() {
        let i = Impairments::default();
        assert!(i.is_ideal() && i.check().is_ok() && !i.touches_gps() && !i.touches_rf());
        assert!(Impairments { seed: 7, ..i }.is_ideal());
    }

    #[test]
    fn out_of_range_names_the_key() {
        let bad = Impairments { gps_tau_s: -1.0, ..Default::default() };
        let e = bad.check().expect_err("refused");
        assert_eq!(e.key, "gps_tau_s");
        assert!(e.to_string().starts_with("impairments.gps_tau_s = -1:"), "{e}");
        let bad = Impairments { telemetry_latency_ms: 100.0, telemetry_jitter_ms: 150.0, ..Default::default() };
        assert_eq!(bad.check().expect_err("refused").key, "telemetry_jitter_ms");
        let bad = Impairments { mount_error_deg: [0.0, f64::NAN, 0.0], ..Default::default() };
        assert_eq!(bad.check().expect_err("refused").key, "mount_error_deg");
        let bad = Impairments { failed_elements: 33, ..Default::default() };
        assert_eq!(bad.check_array(64).expect_err("refused").key, "failed_elements");
        assert!(Impairments { failed_elements: 32, ..Default::default() }.check_array(64).is_ok());
    }
}
