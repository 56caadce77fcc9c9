//! Where the replay puts the ground station and where its panel points.
//!
//! A log records no GS position, so the replay chooses one that makes
//! geometric sense for a real installation:
//!
//! * **Site** (default): on the take-off ground (altitude of the first valid
//!   fix minus its relative altitude, i.e. the autopilot's home altitude),
//!   `standoff` metres (10) *behind* the take-off point as seen from the
//!   operating area (along the line from the airborne centroid through the
//!   first fix). Not at the take-off point itself: a GS is not under the
//!   vehicle (that would put it at 0 m range and 90° elevation at take-off
//!   and behind the panel whenever the vehicle crosses overhead), and not
//!   far away either (a short-range mmWave link). A vehicle standing on the
//!   ground is then below the tracker's minimum elevation and those blocks
//!   are skipped and counted: the replay scores the flight, not the parking.
//! * **Boresight** (default): toward the centroid of the airborne fixes
//!   (relative altitude > 2 m above the first fix's), seen from the site —
//!   a real installation points its panel at the operating area. With no
//!   airborne fix, the centroid of all fixes; if that is within 1 m of the
//!   site horizontally, straight up.
use uavbeam_core::frames::{az_el_deg, enu_dir_from_az_el_deg, ArrayMount};
use uavbeam_core::geodesy::{Geodetic, LocalFrame};
use uavbeam_core::telemetry::Position;
use nalgebra::Vector3;
use serde::Serialize;

/// Fixes this far above the first fix's relative altitude are airborne (m).
pub const AIRBORNE_REL_ALT_M: f64 = 2.0;

/// The chosen installation and why.
#[derive(Debug, Clone, Serialize)]
pub struct Installation {
    pub site_lat_deg: f64,
    pub site_lon_deg: f64,
    pub site_alt_m: f64,
    /// How the site was chosen.
    pub site_source: String,
    /// Boresight compass azimuth (deg from north, clockwise) and elevation.
    pub boresight_az_deg: f64,
    pub boresight_el_deg: f64,
    pub boresight_source: String,
    /// The centroid the default boresight points at, ENU from the site (m).
    pub centroid_enu_m: [f64; 3],
    /// Fixes counted as airborne for the centroid.
    pub airborne_fixes: usize,
}

impl Installation {
    pub fn site(&self) -> Geodetic {
        Geodetic { lat_deg: self.site_lat_deg, lon_deg: self.site_lon_deg, alt_m: self.site_alt_m }
    }

    pub fn mount(&self) -> ArrayMount {
        ArrayMount::from_boresight(self.boresight_az_deg, self.boresight_el_deg)
    }

    /// Unit boresight in ENU.
    pub fn boresight_enu(&self) -> Vector3<f64> {
        enu_dir_from_az_el_deg(self.boresight_az_deg, self.boresight_el_deg)
    }
}

fn geo(p: &Position) -> Option<Geodetic> {
    Geodetic::new(p.lat_deg, p.lon_deg, p.alt_msl_m).ok()
}

/// Choose the site and boresight (see the module docs). `fixes` are the
/// valid fixes in time order; `site`/`boresight` override the defaults.
pub fn choose(fixes: &[Position], site: Option<Geodetic>, boresight: Option<(f64, f64)>, standoff_m: f64) -> Result<Installation, String> {
    let first = fixes.first().ok_or("no valid fix to place the ground station by")?;
    let home = geo(first).ok_or("first fix is not a valid position")?;
    let home_frame = LocalFrame::new(home).map_err(|e| e.to_string())?;
    let enu: Vec<(Vector3<f64>, f64)> = fixes.iter().filter_map(|p| Some((home_frame.try_to_enu(&geo(p)?).ok()?, p.rel_alt_m))).collect();
    let airborne: Vec<Vector3<f64>> = enu.iter().filter(|(_, rel)| *rel > first.rel_alt_m + AIRBORNE_REL_ALT_M).map(|(p, _)| *p).collect();
    let pool: Vec<Vector3<f64>> = if airborne.is_empty() { enu.iter().map(|(p, _)| *p).collect() } else { airborne.clone() };
    let centroid_home = pool.iter().sum::<Vector3<f64>>() / pool.len().max(1) as f64;

    let (site, site_source) = match site {
        Some(s) => (s, "given (--site)".to_string()),
        None => {
            let c = Vector3::new(centroid_home.x, centroid_home.y, 0.0);
            let back = if c.norm() > 1.0 { -c / c.norm() } else { Vector3::new(0.0, -1.0, 0.0) };
            let ground = first.alt_msl_m - first.rel_alt_m;
            let p = back * standoff_m + Vector3::new(0.0, 0.0, ground - first.alt_msl_m);
            let mut s = home_frame.to_geodetic(&p);
            s.alt_m = ground;
            let (az, _) = az_el_deg(&back).unwrap_or((0.0, 0.0));
            (
                s,
                format!(
                    "{standoff_m:.0} m from the take-off point (first valid fix {:.7}, {:.7}) at compass {az:.0}°, away from the flight centroid, on the take-off ground (alt − relative_alt = {ground:.2} m)",
                    first.lat_deg, first.lon_deg
                ),
            )
        }
    };
    let site_frame = LocalFrame::new(site).map_err(|e| format!("site: {e}"))?;
    let centroid = site_frame.to_enu(&home_frame.to_geodetic(&centroid_home));
    let (az, el, boresight_source) = match boresight {
        Some((az, el)) => (az, el, "given (--boresight)".to_string()),
        None if centroid.xy().norm() < 1.0 => (0.0, 90.0, "straight up (the flight is above the site)".to_string()),
        None => {
            let (az, el) = az_el_deg(&centroid).unwrap_or((0.0, 90.0));
            let what = if airborne.is_empty() { "all fixes (no airborne fix)" } else { "the airborne fixes" };
            (az, el, format!("toward the centroid of {what}, {:.1} m away", centroid.norm()))
        }
    };
    if !(az.is_finite() && (-90.0..=90.0).contains(&el)) {
        return Err(format!("boresight {az},{el}: elevation must be within -90..90 degrees"));
    }
    Ok(Installation {
        site_lat_deg: site.lat_deg,
        site_lon_deg: site.lon_deg,
        site_alt_m: site.alt_m,
        site_source,
        boresight_az_deg: az,
        boresight_el_deg: el,
        boresight_source,
        centroid_enu_m: [centroid.x, centroid.y, centroid.z],
        airborne_fixes: airborne.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pos(lat: f64, lon: f64, alt: f64, rel: f64) -> Position {
        Position { time_boot_ms: 0, lat_deg: lat, lon_deg: lon, alt_msl_m: alt, rel_alt_m: rel, vel_ned_mps: [0.0; 3], heading_rad: None }
    }

    #[test]
    fn default_site_is_behind_take_off_and_panel_faces_the_flight() {
        // Take off at (0,0) on 100 m ground; fly ~30 m north at 10 m.
        let f = LocalFrame::new(Geodetic::new(-35.0, 149.0, 100.0).unwrap()).unwrap();
        let at = |e: f64, n: f64, up: f64| {
            let g = f.to_geodetic(&Vector3::new(e, n, up));
            pos(g.lat_deg, g.lon_deg, g.alt_m, up)
        };
        let fixes = vec![at(0.0, 0.0, 0.0), at(0.0, 28.0, 10.0), at(0.0, 32.0, 10.0), at(1.0, 0.0, 0.5)];
        let inst = choose(&fixes, None, None, 10.0).unwrap();
        let site = f.to_enu(&inst.site());
        assert!((site - Vector3::new(0.0, -10.0, 0.0)).norm() < 0.01, "{site:?}");
        assert!((inst.site_alt_m - 100.0).abs() < 1e-9);
        assert!(inst.boresight_az_deg.abs() < 0.1 || (inst.boresight_az_deg - 360.0).abs() < 0.1);
        let el = (10.0f64).atan2(40.0).to_degrees();
        assert!((inst.boresight_el_deg - el).abs() < 0.1, "{}", inst.boresight_el_deg);
        assert_eq!(inst.airborne_fixes, 2);
        // Overrides.
        let given = choose(&fixes, Some(f.site()), Some((90.0, 30.0)), 10.0).unwrap();
        assert_eq!((given.boresight_az_deg, given.boresight_el_deg), (90.0, 30.0));
        assert!(given.site_source.contains("given"));
        // Hovering straight above the given site: boresight up.
        let up = choose(&[at(0.0, 0.0, 0.0), at(0.1, 0.0, 20.0), at(0.0, 0.1, 20.0)], Some(f.site()), None, 10.0).unwrap();
        assert_eq!(up.boresight_el_deg, 90.0);
        assert!(choose(&[], None, None, 10.0).is_err());
        assert!(choose(&fixes, None, Some((0.0, 120.0)), 10.0).is_err());
    }
}
