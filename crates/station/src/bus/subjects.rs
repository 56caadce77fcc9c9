//! Names on the bus: the subjects sites publish on and the track bucket's keys, one place for every site and tool.
use uavbeam_core::vehicle::VehicleKey;

/// Root of every subject.
pub const ROOT: &str = "uavbeam";

/// A site's beam commands for one vehicle.
pub fn beam(site: &str, key: VehicleKey) -> String {
    format!("{ROOT}.{site}.beam.{}.{}", key.sysid, key.compid)
}

/// A site's status lines.
pub fn status(site: &str) -> String {
    format!("{ROOT}.{site}.status")
}

/// Other lines a site publishes (block detail, …), by type.
pub fn line(site: &str, kind: &str) -> String {
    format!("{ROOT}.{site}.{kind}")
}

/// The MAVLink frames a site heard from one vehicle, relayed raw.
pub fn mavlink(site: &str, sysid: u8, compid: u8) -> String {
    format!("{ROOT}.{site}.mavlink.{sysid}.{compid}")
}

/// Every site's relayed MAVLink (a subscription).
pub const ALL_MAVLINK: &str = "uavbeam.*.mavlink.>";
/// Every site's beam commands and status lines (the fleet view's subscription).
pub const ALL_BEAMS: &str = "uavbeam.*.beam.>";
pub const ALL_STATUS: &str = "uavbeam.*.status";

/// The site a subject names (its second token).
pub fn site_of(subject: &str) -> Option<&str> {
    let mut t = subject.split('.');
    (t.next()? == ROOT).then_some(())?;
    t.next()
}

/// A vehicle's key in the track bucket.
pub fn track_key(key: VehicleKey) -> String {
    format!("v{}_{}", key.sysid, key.compid)
}

/// The vehicle a track key names.
pub fn parse_track_key(s: &str) -> Option<VehicleKey> {
    let (a, b) = s.strip_prefix('v')?.split_once('_')?;
    Some(VehicleKey { sysid: a.parse().ok()?, compid: b.parse().ok()? })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        let k = VehicleKey { sysid: 42, compid: 191 };
        assert_eq!(beam("gs-a", k), "uavbeam.gs-a.beam.42.191");
        assert_eq!(site_of(&beam("gs-a", k)), Some("gs-a"));
        assert_eq!(site_of("other.gs-a.status"), None);
        assert_eq!(parse_track_key(&track_key(k)), Some(k));
        assert_eq!(parse_track_key("v1"), None);
    }
}
