//! What the columns of the summary tables mean (`uavbeam replay`, `uavbeam-sim demo`): one definition, each table prints the legend of its own columns.
//!
//! A table passes its header names to [`legend`]; names that mean the same
//! thing in both tables (`gain` in replay, `gain_mean` in the demo) share an
//! entry, so the two legends cannot drift apart.

/// Column names (every spelling used) and what they mean.
pub const TERMS: &[(&[&str], &str)] = &[
    (&["gain", "gain_mean"], "mean normalised beamforming gain (1 = the beam on the true direction)"),
    (&["gain_p5"], "5th percentile of the gain over the blocks"),
    (&["SE", "se_mean"], "mean spectral efficiency, bit/s/Hz"),
    (&["SE_eff", "se_eff"], "SE on the air time the pilots leave, (1 − pilot air time)·SE"),
    (&["err_deg"], "angle between the beam and the true direction, degrees"),
    (&["pilots", "pilots/block"], "pilots measured per block"),
    (&["rounds", "rounds/block"], "measurement rounds (batches of pilots) per block"),
    (&["air_%", "overhead"], "pilot air time over the block period"),
    (&["share"], "mean data share of the array's frame (data symbols over the frame's, all RF chains)"),
    (&["throughput"], "mean share × SE, bit/s/Hz: what the vehicle gets of the shared array"),
    (&["fallback"], "blocks whose estimate was rejected, the beam on the prediction"),
    (&["compute_us"], "median compute time per block, µs"),
    (&["misses"], "blocks that missed their deadline"),
    (&["msgs_in"], "telemetry messages received (position, attitude)"),
    (&["rejected"], "of them rejected"),
];

/// What `column` means, if it is a defined term.
pub fn meaning(column: &str) -> Option<&'static str> {
    TERMS.iter().find(|(names, _)| names.contains(&column)).map(|(_, m)| *m)
}

/// The legend of a table with these columns, in their order: `(name:
/// meaning; …)`; columns without a term (ids, names) are left out.
pub fn legend(columns: &[&str]) -> String {
    let parts: Vec<String> = columns.iter().filter_map(|c| meaning(c).map(|m| format!("{c}: {m}"))).collect();
    format!("({})", parts.join("; "))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_spelling_has_one_meaning_and_the_legend_keeps_column_order() {
        let mut names: Vec<&str> = TERMS.iter().flat_map(|(n, _)| n.iter().copied()).collect();
        let n = names.len();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), n, "a column name defined twice");
        assert_eq!(meaning("gain"), meaning("gain_mean"));
        let l = legend(&["scheme", "gain_p5", "gain"]);
        assert!(l.starts_with("(gain_p5: 5th percentile") && l.contains("; gain: mean normalised") && !l.contains("scheme"), "{l}");
    }
}
