//! Legend colours: one per scheme in the scheme registry's order, so every figure of the experiments and the replay colours a scheme alike.
use plotters::style::RGBColor;

/// The colours of the registered schemes, in `uavbeam_core::schemes::REGISTRY` order.
const SCHEMES: [RGBColor; 9] = [
    RGBColor(100, 100, 100),
    RGBColor(31, 119, 180),
    RGBColor(23, 190, 207),
    // nr-beam-mgmt, inserted after codebook-tracking so that the schemes
    // after it keep the colours of earlier figures.
    RGBColor(140, 86, 75),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    // flank-track.
    RGBColor(0, 0, 139),
];

/// For labels that are not a registered scheme (picked by a hash of the label).
const OTHER: [RGBColor; 6] = [
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(127, 127, 127),
    RGBColor(255, 187, 120),
];

/// The colour of a registered scheme (its registry position), `None` for another name.
pub fn scheme(name: &str) -> Option<RGBColor> {
    let i = uavbeam_core::schemes::names().position(|n| n == name)?;
    // More schemes than colours: cycle (a new scheme still gets one).
    Some(SCHEMES[i % SCHEMES.len()])
}

/// The colour of any label: a scheme's, or one derived from the label.
pub fn label(label: &str) -> RGBColor {
    if label == "truth" {
        return RGBColor(0, 0, 0);
    }
    scheme(label).unwrap_or_else(|| {
        let h = label.bytes().fold(7usize, |h, b| h.wrapping_mul(31).wrapping_add(b as usize));
        OTHER[h % OTHER.len()]
    })
}

#[cfg(test)]
mod tests {
    /// Every registered scheme has its own colour.
    #[test]
    fn registered_schemes_have_distinct_colours() {
        let c: Vec<_> = uavbeam_core::schemes::names().map(|n| super::scheme(n).expect("registered")).collect();
        for i in 0..c.len() {
            for j in 0..i {
                assert_ne!(c[i], c[j]);
            }
        }
        assert_eq!(super::scheme("not-a-scheme"), None);
    }
}
