//! Named impairment profiles: `ideal`, `typical-site` (SPEC §9) and one per impairment, each with that impairment at its typical-site value.
use super::params::Impairments;

/// Every profile name, `ideal` first, `typical-site` second, then one per
/// impairment (the `experiment realism` rows).
pub const PROFILES: [&str; 16] = [
    "ideal",
    "typical-site",
    "gps-correlated",
    "gps-offset",
    "gps-vertical",
    "latency",
    "site-error",
    "mount-error",
    "element-phase",
    "element-gain",
    "failed-element",
    "ground-reflection",
    "rician",
    "noise-floor",
    "blockage",
    "manoeuvres",
];

/// The profile called `name`, or `None`.
pub fn profile(name: &str) -> Option<Impairments> {
    let t = typical_site();
    let off = Impairments::default();
    let p = match name {
        "ideal" => off,
        "typical-site" => t,
        "gps-correlated" => Impairments { gps_sigma_m: t.gps_sigma_m, gps_tau_s: t.gps_tau_s, ..off },
        "gps-offset" => Impairments { gps_offset_enu_m: t.gps_offset_enu_m, ..off },
        "gps-vertical" => Impairments { gps_vertical_sigma_m: t.gps_vertical_sigma_m, ..off },
        "latency" => Impairments { telemetry_latency_ms: t.telemetry_latency_ms, telemetry_jitter_ms: t.telemetry_jitter_ms, ..off },
        "site-error" => Impairments { site_error_enu_m: t.site_error_enu_m, ..off },
        "mount-error" => Impairments { mount_error_deg: t.mount_error_deg, ..off },
        "element-phase" => Impairments { element_phase_rms_deg: t.element_phase_rms_deg, ..off },
        "element-gain" => Impairments { element_gain_rms_db: t.element_gain_rms_db, ..off },
        "failed-element" => Impairments { failed_elements: t.failed_elements, ..off },
        "ground-reflection" => Impairments { ground_reflection_db: t.ground_reflection_db, ..off },
        "rician" => Impairments { rician_k_db: t.rician_k_db, ..off },
        "noise-floor" => Impairments { noise_floor_error_db: t.noise_floor_error_db, ..off },
        "blockage" => Impairments { blockage_per_min: t.blockage_per_min, blockage_ms: t.blockage_ms, blockage_db: t.blockage_db, ..off },
        "manoeuvres" => Impairments { max_turn_rate_dps: t.max_turn_rate_dps, ..off },
        _ => return None,
    };
    Some(p)
}

/// SPEC §9's `typical-site`: GPS σ 3 m, τ 60 s, offset (2, −3, 1) m, σ_z
/// 1.5σ; latency 150 ± 30 ms; site error (1.5, 1.5, 0.5) m; mount (2°, 1°,
/// 0.5°); element phase 10° rms, gain 0.5 dB rms, 1 failed element; ground
/// reflection −10 dB; K 15 dB; noise floor +1 dB; blockage 1 per minute,
/// 300 ms, 20 dB; turns up to 30°/s.
fn typical_site() -> Impairments {
    Impairments {
        gps_sigma_m: Some(3.0),
        gps_tau_s: 60.0,
        gps_offset_enu_m: [2.0, -3.0, 1.0],
        gps_vertical_sigma_m: Some(4.5),
        telemetry_latency_ms: 150.0,
        telemetry_jitter_ms: 30.0,
        site_error_enu_m: [1.5, 1.5, 0.5],
        mount_error_deg: [2.0, 1.0, 0.5],
        element_phase_rms_deg: 10.0,
        element_gain_rms_db: 0.5,
        failed_elements: 1,
        ground_reflection_db: Some(-10.0),
        rician_k_db: Some(15.0),
        noise_floor_error_db: 1.0,
        blockage_per_min: 1.0,
        blockage_ms: 300.0,
        blockage_db: 20.0,
        max_turn_rate_dps: Some(30.0),
        seed: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every profile exists and is valid; each single-impairment profile
    /// departs from `ideal`, and together they cover every key of
    /// `typical-site` (so no impairment lacks its own row).
    #[test]
    fn profiles_are_valid_and_cover_typical_site() {
        let t = profile("typical-site").expect("typical-site");
        assert!(profile("ideal").expect("ideal").is_ideal());
        let mut merged = serde_json::Map::new();
        for name in &PROFILES[2..] {
            let p = profile(name).unwrap_or_else(|| panic!("{name}"));
            p.check().unwrap_or_else(|e| panic!("{name}: {e}"));
            assert!(!p.is_ideal(), "{name}");
            let ideal = serde_json::to_value(Impairments::default()).expect("json");
            for (k, v) in serde_json::to_value(&p).expect("json").as_object().expect("object") {
                if ideal[k] != *v {
                    merged.insert(k.clone(), v.clone());
                }
            }
        }
        let tv = serde_json::to_value(&t).expect("json");
        let ideal = serde_json::to_value(Impairments::default()).expect("json");
        for (k, v) in tv.as_object().expect("object") {
            if ideal[k] != *v {
                assert_eq!(merged.get(k), Some(v), "key {k} has no single-impairment profile");
            }
        }
        assert!(profile("nonsense").is_none());
    }
}
