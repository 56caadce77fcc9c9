//! The config table: every key of every section declared once — its TOML type, its rule (range and the one-line error naming it), where its value lives in [`Config`] and, for a tracker setting, where it goes in the core's parameters and what the core's check calls it.
//!
//! From each section's table [`section!`] makes the strict mirror of the
//! TOML (`deny_unknown_fields`; field order = `config --print` order), its
//! check into a [`Config`], its printing back, the core-parameter names of
//! its keys (so a refusal by the core names the config key) and the mapping
//! of its scalar tracker settings to [`TrackerParams`]. A scheme with one
//! setting adds one line here.
use super::error::{ConfigError, Result};
use super::raw::OneOrMany;
use super::rules::*;
use super::values::{Config, Direction, Predictor, Site};
use crate::link::GsType;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;
use uavbeam_core::schedule::{Combiner, Policy};
use uavbeam_core::schemes::GpTarget;
use uavbeam_core::tracker::TrackerParams;

/// One section's table. A line: `key: TomlType = Rule => place.in.config`,
/// then optionally `, core "core-name"` (what the core's check calls it)
/// and `=> place.in.params` (where [`TrackerParams`] takes it); `after`
/// names the section's cross-key check, run once its keys are in.
macro_rules! section {
    // One line's mapping to the core's parameters, if it has one.
    (@to_core $tp:ident $c:ident [$($place:ident).+] [$($core:ident).+]) => {
        $tp $(.$core)+ = IntoCore::into_core($c $(.$place)+);
    };
    (@to_core $tp:ident $c:ident [$($place:ident).+] $([])?) => {};
    (
        $(#[$sm:meta])*
        $raw:ident $section:literal $(after $after:path)? {
            $(
                $(#[$fm:meta])*
                $field:ident : $rty:ty = $rule:expr => $($place:ident).+ $(, core $cname:literal $(=> $($core:ident).+)?)? ;
            )*
        }
    ) => {
        $(#[$sm])*
        #[derive(Debug, Clone, Deserialize, Serialize)]
        #[serde(deny_unknown_fields)]
        pub(super) struct $raw {
            $( $(#[$fm])* pub(super) $field: $rty, )*
        }

        impl $raw {
            /// Check every key into `c`, in table order, then across keys.
            pub(super) fn check_into(&self, c: &mut Config) -> Result<()> {
                $( c $(.$place)+ = Rule::check(&$rule, concat!($section, ".", stringify!($field)), &self.$field)?; )*
                $( $after(self, c)?; )?
                Ok(())
            }

            /// The section as written back (`config --print`).
            pub(super) fn print(c: &Config) -> Result<Self> {
                Ok(Self { $( $field: Rule::print(&$rule, concat!($section, ".", stringify!($field)), &c $(.$place)+)?, )* })
            }

            /// The config key of a core parameter (as the core's check names it).
            #[allow(unreachable_patterns)]
            pub(super) fn key_of(param: &str) -> Option<&'static str> {
                match param {
                    $( $( $cname => Some(concat!($section, ".", stringify!($field))), )? )*
                    _ => None,
                }
            }

            /// The section's scalar settings into the core's tracker parameters.
            #[allow(unused_variables)]
            pub(super) fn to_core(c: &Config, tp: &mut TrackerParams) {
                $( section!(@to_core tp c [$($place).+] $( [$( $($core).+ )?] )?); )*
            }
        }
    };
}

const PREDICTORS: Named<Predictor> = Named(&[("paper", Predictor::Paper), ("kalman", Predictor::Kalman)]);
const GS_TYPES: Named<GsType> = Named(&[("antenna-tracker", GsType::AntennaTracker), ("gcs", GsType::Gcs)]);
const GP_TARGETS: Named<GpTarget> = Named(&[("power", GpTarget::Power), ("magnitude", GpTarget::Magnitude)]);
const COMBINERS: Named<Combiner> = Named(&[("mmse", Combiner::Mmse), ("per-chain", Combiner::PerChain)]);
const POLICIES: Named<Policy> = Named(&[("round-robin", Policy::RoundRobin), ("proportional-fair", Policy::ProportionalFair)]);

section! {
    RawSite "site" {
        lat: f64 = Float(-90.0, 90.0) => site.lat_deg;
        lon: f64 = Float(-180.0, 180.0) => site.lon_deg;
        alt_m: f64 = Float(-1_000.0, 30_000.0) => site.alt_m;
    }
}

section! {
    RawArray "array" {
        // One element on an axis is a linear array (a 16 × 1 ULA): the
        // schemes spend no pilot along it. At least 2 elements in all
        // (`validate::keys_agree`): a 1×1 array has no beam to steer.
        nx: i64 = Int(1, 64) => array.nx;
        ny: i64 = Int(1, 64) => array.ny;
        phase_bits: i64 = Int(1, 8) => array.phase_bits, core "bits" => scheme.bits;
        yaw_deg: f64 = Float(-360.0, 360.0) => array.yaw_deg;
        tilt_deg: f64 = Float(0.0, 90.0) => array.tilt_deg;
        // Beyond 90° off boresight is behind the plane, where the array's
        // pilots cannot tell a direction from its mirror image.
        fov_deg: f64 = Float(1.0, 90.0) => array.fov_deg;
        element_exponent: f64 = Float(0.0, 10.0) => array.element_exponent;
        // Beams the array forms at once (1: analog; a hybrid array's
        // RF chains), and how streams on the air together are decoded.
        rf_chains: i64 = Int(1, 64) => frame.rf_chains;
        combiner: String = COMBINERS => frame.combiner;
    }
}

section! {
    RawFrame "frame" {
        policy: String = POLICIES => frame.policy;
        // Admission refuses vehicles beyond rf_chains / min_share.
        min_share: f64 = Float(0.001, 1.0) => frame.min_share;
        min_separation: f64 = Float(0.0, 10.0) => frame.min_separation;
    }
}

section! {
    RawUav "uav" {
        nu: i64 = Int(1, 64) => uav.nu;
    }
}

section! {
    RawTracker "tracker" {
        scheme: String = SchemeName => tracker.scheme;
        predictor: String = PREDICTORS => tracker.predictor;
        // 1 ms missed 2,842 blocks in 6 s: a front-end round trip and the
        // GP schemes' fits take milliseconds.
        pilot_period_ms: i64 = Millis(2, 1000) => tracker.pilot_period;
        max_worker_load: f64 = Float(0.05, 1.0) => tracker.max_worker_load;
        eta: f64 = Positive => tracker.eta, core "eta" => scheme.eta;
        epsilon: f64 = Positive => tracker.epsilon, core "epsilon" => scheme.epsilon;
        max_iterations: i64 = Int(1, 10_000) => tracker.max_iterations, core "max_iterations" => scheme.max_iterations;
        points_per_beamwidth: f64 = Positive => tracker.points_per_beamwidth, core "points_per_beamwidth" => scheme.points_per_beamwidth;
        search_half_width: f64 = Positive => tracker.search_half_width, core "half_width_factor" => scheme.half_width_factor;
        // Ranges here only bound the types; what works on the array is the
        // core's check (`validate::schemes_can_work`).
        nr_p1_points_per_beamwidth: f64 = Positive => tracker.nr_p1_points_per_beamwidth, core "nr.p1_points_per_beamwidth" => scheme.nr.p1_points_per_beamwidth;
        nr_p3_half_points: i64 = Int(0, 64) => tracker.nr_p3_half_points, core "nr.p3_half_points" => scheme.nr.p3_half_points;
        nr_failure_threshold_db: f64 = Float(-100.0, 100.0) => tracker.nr_failure_threshold_db, core "nr.failure_threshold_db" => scheme.nr.failure_threshold_db;
        nr_failure_count: i64 = Int(0, 1000) => tracker.nr_failure_count, core "nr.failure_count" => scheme.nr.failure_count;
    }
}

section! {
    RawAirtime "airtime" {
        symbol_us: f64 = Float(0.1, 10_000.0) => airtime.symbol_us;
        turnaround_us: f64 = Float(0.0, 1_000_000.0) => airtime.turnaround_us;
    }
}

section! {
    RawGpr "gpr" {
        sigma_s: [f64; 2] = Bounds => gpr.sigma_s;
        length_u: [f64; 2] = Bounds => gpr.length_u, core "gp_bounds.length_u";
        length_v: [f64; 2] = Bounds => gpr.length_v, core "gp_bounds.length_v";
        sigma_n: [f64; 2] = Bounds => gpr.sigma_n;
        target: String = GP_TARGETS => gpr.target;
    }
}

section! {
    RawMavlink "mavlink" after mavlink_agrees {
        /// One connection string or a list of them.
        listen: OneOrMany = Links => mavlink.links;
        /// GCS links to forward to.
        #[serde(default)]
        forward: Vec<String> = LinkList => mavlink.forward;
        gs_sysid: i64 = Int(1, 255) => mavlink.link.gs_sysid;
        gs_compid: i64 = Int(1, 255) => mavlink.link.gs_compid;
        gs_type: String = GS_TYPES => mavlink.link.gs_type;
        position_interval_ms: i64 = Millis(1, 60_000) => mavlink.link.position_interval;
        attitude_interval_ms: i64 = Millis(1, 60_000) => mavlink.link.attitude_interval;
        heartbeat_period_ms: i64 = Millis(100, 60_000) => mavlink.link.heartbeat_period;
        link_loss_heartbeats: i64 = Int(1, 1000) => mavlink.link.link_loss_heartbeats;
        command_retry_ms: i64 = Millis(10, 60_000) => mavlink.link.command_retry;
        stale_after_ms: i64 = Millis(1, 3_600_000) => mavlink.link.clock.stale_after;
        reboot_backstep_ms: i64 = Millis(1, 3_600_000) => mavlink.link.clock.reboot_backstep;
        max_vehicles: i64 = Int(1, 65_536) => mavlink.link.max_vehicles;
        evict_after_s: i64 = Secs(1, 7 * 86_400) => mavlink.link.evict_after;
        // The key itself is read from the file when the service starts.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        signing_key_file: Option<PathBuf> = Plain => mavlink.signing_key_file;
        require_signed: bool = Plain => mavlink.link.require_signed;
        #[serde(default, skip_serializing_if = "Option::is_none")]
        tlog: Option<PathBuf> = Plain => mavlink.tlog;
        #[serde(default, skip_serializing_if = "Option::is_none")]
        tlog_rotate: Option<String> = Rotation => mavlink.tlog_rotate;
    }
}

/// `[mavlink]` across keys: signing needs a key; a vehicle is lost before
/// it is evicted; `listen` keeps the first `udpin` link's address.
fn mavlink_agrees(_: &RawMavlink, c: &mut Config) -> Result<()> {
    let m = &mut c.mavlink;
    if m.link.require_signed && m.signing_key_file.is_none() {
        return Err(ConfigError::invalid(
            "mavlink.require_signed",
            "mavlink.signing_key_file to be set when signing is required",
            "require_signed = true without a key file",
        ));
    }
    if m.link.evict_after < m.link.heartbeat_period * m.link.link_loss_heartbeats {
        return Err(ConfigError::invalid(
            "mavlink.evict_after_s",
            "at least heartbeat_period_ms × link_loss_heartbeats",
            format!("{} s", m.link.evict_after.as_secs()),
        ));
    }
    m.listen = super::parse::first_udpin(&m.links);
    Ok(())
}

section! {
    RawFrontend "frontend" {
        kind: String = Frontend => frontend.kind;
        timeout_ms: i64 = Millis(1, 10_000) => frontend.timeout;
        truth: String = Udp(Direction::In) => frontend.truth;
        snr_db: f64 = Float(-50.0, 100.0) => frontend.snr_db;
        seed: i64 = Int(0, i64::MAX) => frontend.seed;
        impairments: String = ImpairmentsRule => frontend.impairments;
    }
}

section! {
    RawPublish "publish" after publish_agrees {
        targets: Vec<String> = Targets => publish.targets;
        allow_broadcast: bool = Plain => publish.allow_broadcast;
        stdout: bool = Plain => publish.stdout;
        status_period_ms: i64 = Millis(100, 3_600_000) => publish.status_period;
        /// Block detail lines per second per vehicle (0 = off).
        #[serde(default)]
        block_detail_hz: f64 = Float(0.0, 100.0) => publish.block_detail_hz;
    }
}

/// `[publish]` across keys: a broadcast target needs `allow_broadcast`.
fn publish_agrees(r: &RawPublish, c: &mut Config) -> Result<()> {
    for (i, (t, s)) in c.publish.targets.iter().zip(&r.targets).enumerate() {
        if matches!(t.ip(), Some(std::net::IpAddr::V4(v4)) if v4.is_broadcast()) && !c.publish.allow_broadcast {
            return Err(ConfigError::invalid(
                &format!("publish.targets[{i}]"),
                "a unicast address (broadcast needs publish.allow_broadcast = true)",
                format!("{s:?}"),
            ));
        }
    }
    Ok(())
}

section! {
    RawBus "bus" after bus_agrees {
        url: String = BusUrl => bus.url;
        site_id: String = Plain => bus.site_id;
        bucket: String = Bucket => bus.bucket;
        lease_ms: i64 = MillisAsMicros(100, 60_000) => bus.handover.lease_us;
        renew_ms: i64 = MillisAsMicros(10, 100) => bus.handover.renew_us;
        margin_db: f64 = Plain => bus.handover.margin_db;
        hold_ms: i64 = MillisAsMicros(0, 60_000) => bus.handover.hold_us;
        switch_ms: i64 = MillisAsMicros(1, 10_000) => bus.handover.switch_us;
        grace_ms: i64 = MillisAsMicros(0, 10_000) => bus.handover.grace_us;
    }
}

/// `[bus]` across keys: timings that can work; a site id with a url.
fn bus_agrees(_: &RawBus, c: &mut Config) -> Result<()> {
    let b = &mut c.bus;
    b.handover.validate().map_err(|why| ConfigError::invalid("bus", "timings that can work", why))?;
    if b.url.is_some() || !b.site_id.is_empty() {
        b.site_id = super::bus::site_id("bus.site_id", &b.site_id)?;
    }
    Ok(())
}

section! {
    RawMetrics "metrics" {
        listen: String = MetricsListen => metrics.listen;
        stale_after_s: i64 = Secs(1, 86_400) => metrics.stale_after;
    }
}

/// The whole file as written: one table per section.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawConfig {
    pub(super) site: RawSite,
    pub(super) array: RawArray,
    pub(super) uav: RawUav,
    pub(super) tracker: RawTracker,
    pub(super) airtime: RawAirtime,
    pub(super) frame: RawFrame,
    pub(super) gpr: RawGpr,
    pub(super) mavlink: RawMavlink,
    pub(super) frontend: RawFrontend,
    pub(super) publish: RawPublish,
    pub(super) bus: RawBus,
    pub(super) metrics: RawMetrics,
}

impl RawConfig {
    /// Every section checked into `c`, in file order.
    pub(super) fn check_into(&self, c: &mut Config) -> Result<()> {
        self.site.check_into(c)?;
        self.array.check_into(c)?;
        self.uav.check_into(c)?;
        self.tracker.check_into(c)?;
        self.airtime.check_into(c)?;
        self.frame.check_into(c)?;
        self.gpr.check_into(c)?;
        self.mavlink.check_into(c)?;
        self.frontend.check_into(c)?;
        self.publish.check_into(c)?;
        self.bus.check_into(c)?;
        self.metrics.check_into(c)
    }

    /// A validated config as written.
    pub(super) fn print(c: &Config) -> Result<Self> {
        Ok(RawConfig {
            site: RawSite::print(c)?,
            array: RawArray::print(c)?,
            uav: RawUav::print(c)?,
            tracker: RawTracker::print(c)?,
            airtime: RawAirtime::print(c)?,
            frame: RawFrame::print(c)?,
            gpr: RawGpr::print(c)?,
            mavlink: RawMavlink::print(c)?,
            frontend: RawFrontend::print(c)?,
            publish: RawPublish::print(c)?,
            bus: RawBus::print(c)?,
            metrics: RawMetrics::print(c)?,
        })
    }

    /// The config key of a core scheme parameter (the core's own name
    /// for one the config does not set).
    pub(super) fn key_of(param: &str) -> Option<&'static str> {
        [RawSite::key_of, RawArray::key_of, RawUav::key_of, RawTracker::key_of, RawAirtime::key_of, RawFrame::key_of, RawGpr::key_of, RawMavlink::key_of, RawFrontend::key_of, RawPublish::key_of, RawBus::key_of, RawMetrics::key_of]
            .iter()
            .find_map(|key_of| key_of(param))
    }

    /// The tables' scalar tracker settings into `tp`.
    pub(super) fn to_core(c: &Config, tp: &mut TrackerParams) {
        for to_core in [RawSite::to_core, RawArray::to_core, RawUav::to_core, RawTracker::to_core, RawAirtime::to_core, RawFrame::to_core, RawGpr::to_core, RawMavlink::to_core, RawFrontend::to_core, RawPublish::to_core, RawBus::to_core, RawMetrics::to_core] {
            to_core(c, tp);
        }
    }
}

/// Parse `LAT,LON,ALT_M`.
pub fn parse_site(key: &str, s: &str) -> Result<Site> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let bad = || {
        ConfigError::invalid(
            key,
            "LAT,LON,ALT_M (three numbers: degrees, degrees, metres MSL)",
            format!("{s:?}"),
        )
    };
    let [lat, lon, alt] = parts.as_slice() else {
        return Err(bad());
    };
    let num = |v: &str| v.parse::<f64>().map_err(|_| bad());
    // The file's rules for `[site]`, the error naming the flag (or `key.lat`…).
    let raw = RawSite { lat: num(lat)?, lon: num(lon)?, alt_m: num(alt)? };
    let mut c = Config::blank();
    raw.check_into(&mut c).map_err(|e| {
        e.renamed(|field| match field.strip_prefix("site.") {
            Some(f) if !key.starts_with("--") => format!("{key}.{f}"),
            _ => key.to_string(),
        })
    })?;
    Ok(c.site)
}
