//! `--impairments NAME|FILE` and the `[impairments]` section of a world file: a named profile, or TOML keys (optionally over `profile = "NAME"`), checked naming the key.
//!
//! The impairments belong to the world (vehicle simulator, front-end
//! emulator, experiments); the ground station's own config has no such
//! section and the tracker never sees one.
use std::path::Path;
use uavbeam_core::impairments::{profile, Impairments, PROFILES};

/// The value of `--impairments`: a profile name, else a TOML file holding
/// an `[impairments]` section (a world file) or bare impairment keys.
pub fn impairments_arg(arg: &str) -> Result<Impairments, String> {
    if let Some(p) = profile(arg) {
        return Ok(p);
    }
    let path = Path::new(arg);
    if !path.exists() {
        return Err(format!("--impairments {arg:?}: neither a profile ({}) nor a file", PROFILES.join(", ")));
    }
    let text = std::fs::read_to_string(path).map_err(|e| format!("--impairments {arg}: {e}"))?;
    let table: toml::Table = toml::from_str(&text).map_err(|e| format!("--impairments {arg}: {}", one_line(&e.to_string())))?;
    let section = match table.get("impairments") {
        Some(toml::Value::Table(t)) => t.clone(),
        Some(_) => return Err(format!("--impairments {arg}: [impairments] must be a table")),
        None => table,
    };
    impairments_from_table(arg, section)
}

/// An `[impairments]` table from `origin` (a file name): `profile = "NAME"`
/// picks the base (default `ideal`), the other keys override it.
pub fn impairments_from_table(origin: &str, mut t: toml::Table) -> Result<Impairments, String> {
    let base = match t.remove("profile") {
        None => Impairments::default(),
        Some(toml::Value::String(name)) => {
            profile(&name).ok_or_else(|| format!("{origin}: impairments.profile = {name:?}: not one of {}", PROFILES.join(", ")))?
        }
        Some(v) => return Err(format!("{origin}: impairments.profile = {v}: expected a profile name")),
    };
    let mut merged = toml::Table::try_from(&base).map_err(|e| format!("{origin}: {e}"))?;
    for (k, v) in t {
        merged.insert(k, v);
    }
    let imp: Impairments = toml::Value::Table(merged)
        .try_into()
        .map_err(|e: toml::de::Error| format!("{origin}: [impairments]: {}", one_line(e.message())))?;
    imp.check().map_err(|e| format!("{origin}: {e}"))?;
    Ok(imp)
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(s: &str) -> toml::Table {
        toml::from_str(s).expect("toml")
    }

    #[test]
    fn profile_names_keys_and_overrides() {
        assert_eq!(impairments_arg("typical-site").expect("profile"), profile("typical-site").expect("p"));
        let i = impairments_from_table("w.toml", table("profile = \"latency\"\ntelemetry_jitter_ms = 10.0\nseed = 4\n")).expect("ok");
        assert_eq!((i.telemetry_latency_ms, i.telemetry_jitter_ms, i.seed), (150.0, 10.0, 4));
        let e = impairments_from_table("w.toml", table("gps_tau_s = -3.0\n")).expect_err("range");
        assert!(e.contains("impairments.gps_tau_s = -3"), "{e}");
        let e = impairments_from_table("w.toml", table("gps_tua_s = 3.0\n")).expect_err("unknown");
        assert!(e.contains("gps_tua_s"), "{e}");
        let e = impairments_arg("no-such-profile").expect_err("missing");
        assert!(e.contains("typical-site"), "{e}");
    }
}
