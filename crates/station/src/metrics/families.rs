//! Every metric family the ground station exports — name, type and help, once — and the sample names Prometheus sees (a counter's with `_total`).

/// A family's OpenMetrics type.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Counter,
    Gauge,
}

/// One metric family. A counter's samples are named `{name}_total`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Family {
    pub name: &'static str,
    pub kind: Kind,
    /// Its labels, in order (what the docs list).
    pub labels: &'static [&'static str],
    pub help: &'static str,
}

impl Family {
    /// The name its samples carry.
    pub fn sample_name(&self) -> String {
        match self.kind {
            Kind::Counter => format!("{}_total", self.name),
            Kind::Gauge => self.name.to_string(),
        }
    }
}

const fn c(name: &'static str, labels: &'static [&'static str], help: &'static str) -> Family {
    Family { name, kind: Kind::Counter, labels, help }
}

const fn g(name: &'static str, labels: &'static [&'static str], help: &'static str) -> Family {
    Family { name, kind: Kind::Gauge, labels, help }
}

const V: &[&str] = &["vehicle"];
const VK: &[&str] = &["vehicle", "kind"];

/// Every family, in scrape order. Each is described on every scrape, with
/// no sample while the GS has none (the bus's without a bus).
pub const FAMILIES: &[Family] = &[
    // The ground station.
    g("uavbeam_healthy", &[], "1 while /healthz answers 200, 0 while it answers 503"),
    g("uavbeam_uptime_seconds", &[], "Seconds since the service started"),
    g("uavbeam_vehicles", &[], "Vehicles in the link's table"),
    g("uavbeam_last_heard_seconds", &[], "Seconds since any vehicle was last heard (absent before the first)"),
    c("uavbeam_blocks", &[], "Pilot blocks run, all vehicles"),
    c("uavbeam_pilots", &[], "Pilot measurements, all vehicles"),
    c("uavbeam_deadline_misses", &[], "Pilot blocks that missed their deadline"),
    c("uavbeam_vehicles_refused", &[], "Vehicles refused (distinct), by admission control or at the full vehicle table"),
    g("uavbeam_vehicles_waiting", &[], "Vehicles refused by admission control now, waiting for capacity"),
    // The array's frame schedule (docs/shared-array.md).
    g("uavbeam_air_fraction", &["use"], "The array's last frame: fraction of its chain-symbols on pilots, data and idle"),
    g("uavbeam_air_rf_chains", &[], "RF chains of the array"),
    g("uavbeam_air_vehicles_refused", &[], "Vehicles refused (distinct) because the array had no room for their minimum data share"),
    c("uavbeam_mavlink_rejected", &["reason"], "MAVLink frames rejected, by reason"),
    c("uavbeam_publish_errors", &[], "Lines that could not be published"),
    g("uavbeam_rate_per_second", &["quantity"], "Rates over the last status period: datagrams, frames, position, attitude, rejected, blocks, pilots"),
    g("uavbeam_pilot_airtime_ratio", &[], "Share of the array's air time spent on pilots over the last status period"),
    // The front end.
    c("uavbeam_frontend_requests", &["outcome"], "Front-end requests by outcome: ok, timeout, malformed, refused, io; out_of_time counts rounds not sent for want of time in the slot"),
    g("uavbeam_frontend_state", &["state"], "Front-end health over the last status period, 1 for the current state (ok, degraded, failing)"),
    // The MAVLink links.
    g("uavbeam_link_info", &["link", "kind", "role"], "One per MAVLink link (value 1): its connection string, kind and role"),
    g("uavbeam_link_state", &["link", "state"], "A link's state, 1 for the current one (up, connecting, down, listening)"),
    g("uavbeam_link_peers", &["link"], "Peers on a link now"),
    c("uavbeam_link_frames_received", &["link"], "Frames received on a link"),
    c("uavbeam_link_frames_sent", &["link"], "Frames sent on a link"),
    c("uavbeam_link_received_bytes", &["link"], "Bytes received on a link"),
    c("uavbeam_link_errors", &["link"], "Errors on a link"),
    c("uavbeam_link_frames_lost", &["link"], "Frames missing from the senders' MAVLink sequence numbers on a link"),
    g("uavbeam_link_loss_ratio", &["link"], "Fraction of a link's frames lost over the last status period"),
    // Each vehicle.
    g("uavbeam_vehicle_gain", VK, "Normalised beamforming gain (0..1), mean over the last status period: kind achieved (as the front end acknowledged it) or predicted"),
    g("uavbeam_vehicle_se", VK, "Spectral efficiency (bit/s/Hz), mean over the last status period, achieved or predicted"),
    g("uavbeam_vehicle_se_effective", VK, "Effective SE (bit/s/Hz): (1 - pilot overhead) x SE, mean over the last status period, achieved or predicted"),
    g("uavbeam_vehicle_pilots_per_block", V, "Pilots per block, mean over the last status period"),
    g("uavbeam_vehicle_gps_age_seconds", V, "Age of the newest GPS fix at the latest block"),
    g("uavbeam_vehicle_beam_state", &["vehicle", "state"], "What the latest block's beam rested on, 1 for the current state (measured, prediction, carried, fit-failed, at-edge, blockage, low-snr, inconsistent, outside-fov, out-of-time)"),
    c("uavbeam_vehicle_blocks", &["vehicle", "estimate"], "Blocks by what the beam rested on"),
    c("uavbeam_vehicle_pilots", V, "Pilot measurements"),
    c("uavbeam_vehicle_deadline_misses", V, "Blocks that missed their deadline"),
    c("uavbeam_vehicle_blocks_skipped", V, "Blocks skipped (no front end answer to steer)"),
    c("uavbeam_vehicle_frontend_errors", V, "Front-end requests that failed"),
    g("uavbeam_vehicle_link_up", V, "1 while the vehicle's telemetry link is up, 0 once lost"),
    g("uavbeam_vehicle_silent_seconds", V, "Seconds since the vehicle's last frame"),
    c("uavbeam_vehicle_frames_lost", V, "Frames missing from the vehicle's MAVLink sequence numbers"),
    g("uavbeam_vehicle_loss_ratio", V, "Fraction of the vehicle's frames lost over the last status period"),
    g("uavbeam_vehicle_share", V, "Data share of the array's last frame (data symbols over the frame's)"),
    g("uavbeam_vehicle_throughput", V, "Share x the expected SE in the array's last frame (bit/s/Hz)"),
    g("uavbeam_vehicle_telemetry_per_second", &["vehicle", "message"], "Telemetry accepted per second over the last status period (position, attitude)"),
    g("uavbeam_vehicle_serving", V, "With a bus: 1 while this site serves the vehicle"),
    g("uavbeam_vehicle_lease_age_seconds", &["vehicle", "owner"], "With a bus: seconds since the owner last renewed the vehicle's lease"),
    // The bus.
    g("uavbeam_bus_connected", &["site"], "With a bus: 1 while the track bucket is in view (leases can be renewed)"),
    g("uavbeam_bus_vehicles", &["role"], "With a bus: vehicles this site serves, and tracks on standby"),
    c("uavbeam_bus_events", &["event"], "With a bus: track-record events (created, renewals, handovers_in, handovers_out, takeovers, cas_conflicts, write_errors)"),
];

/// Every sample name the ground station can export.
pub fn sample_names() -> Vec<String> {
    FAMILIES.iter().map(Family::sample_name).collect()
}

/// The family named `name`, if exported.
pub fn family(name: &str) -> Option<&'static Family> {
    FAMILIES.iter().find(|f| f.name == name)
}
