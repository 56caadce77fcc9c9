//! Legend colours, marker shapes and line styles: derived from a scheme's position in the scheme registry (any number of schemes), so every figure of the experiments and the replay draws a scheme alike, and curves of close colours (or on top of each other) stay apart by shape.
use plotters::element::{Drawable, PointCollection};
use plotters::prelude::DrawingBackend;
use plotters::style::{Color, RGBColor, ShapeStyle};
use plotters_backend::{BackendCoord, DrawingErrorKind};

/// The colours of the first registered schemes, in
/// `uavbeam_core::schemes::REGISTRY` order (the figures' colours since the
/// first plots); later schemes get [`generated`] ones.
const FIRST: [RGBColor; 9] = [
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

/// A marker shape (filled unless named hollow).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Marker {
    Circle,
    Square,
    Triangle,
    InvTriangle,
    Diamond,
    Cross,
    Ring,
    Plus,
    HollowSquare,
}

/// Every marker shape.
pub const ALL_MARKERS: [Marker; 9] = MARKERS;

/// The markers of the registered schemes, in registry order (all distinct).
const MARKERS: [Marker; 9] = [
    Marker::Circle,
    Marker::Square,
    Marker::Triangle,
    Marker::InvTriangle,
    Marker::Diamond,
    Marker::Cross,
    Marker::Ring,
    Marker::Plus,
    Marker::HollowSquare,
];

/// A line style: solid, or dashed with (dash, gap) in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Line {
    Solid,
    Dashed(u32, u32),
}

/// The line styles of the registered schemes, in registry order: neighbours
/// in the registry (and in gain) differ.
const LINES: [Line; 9] = [
    Line::Solid,
    Line::Dashed(8, 4),
    Line::Dashed(2, 3),
    Line::Dashed(12, 4),
    Line::Solid,
    Line::Dashed(8, 4),
    Line::Solid,
    Line::Dashed(2, 3),
    Line::Dashed(12, 4),
];

fn position(name: &str) -> Option<usize> {
    uavbeam_core::schemes::names().position(|n| n == name)
}

/// The colour of registry position `i`: the fixed table, then generated.
fn colour_at(i: usize) -> RGBColor {
    FIRST.get(i).copied().unwrap_or_else(|| generated(i - FIRST.len()))
}

/// The `j`-th colour past the fixed table: hues a golden angle apart (no two
/// alike however many), alternately darker so neighbours differ in lightness too.
fn generated(j: usize) -> RGBColor {
    let hue = (15.0 + j as f64 * 137.507_764) % 360.0;
    let value = if j.is_multiple_of(2) { 0.78 } else { 0.55 };
    let chroma = 0.7 * value;
    let x = chroma * (1.0 - ((hue / 60.0) % 2.0 - 1.0).abs());
    let (r, g, b) = match (hue / 60.0) as u32 {
        0 => (chroma, x, 0.0),
        1 => (x, chroma, 0.0),
        2 => (0.0, chroma, x),
        3 => (0.0, x, chroma),
        4 => (x, 0.0, chroma),
        _ => (chroma, 0.0, x),
    };
    let m = value - chroma;
    let c = |f: f64| ((f + m) * 255.0).round() as u8;
    RGBColor(c(r), c(g), c(b))
}

/// The marker of registry position `i`: every shape once, then again in
/// order (the colour still tells two schemes of one shape apart).
fn marker_at(i: usize) -> Marker {
    MARKERS[i % MARKERS.len()]
}

/// The marker of a registered scheme, `None` for another name.
pub fn marker(name: &str) -> Option<Marker> {
    position(name).map(marker_at)
}

/// The line style of a registered scheme, `None` for another name.
pub fn line(name: &str) -> Option<Line> {
    position(name).map(|i| LINES[i % LINES.len()])
}

/// A marker of `size` pixels (half-width) at `at`, drawn as one element
/// (one type for every shape, so one series can be drawn with any of them).
#[derive(Debug, Clone, Copy)]
pub struct MarkerAt<C> {
    pub at: C,
    pub marker: Marker,
    pub size: i32,
    pub color: RGBColor,
}

/// The element for `marker_element(m, at, size, colour)`.
pub fn marker_element<C>(marker: Marker, at: C, size: i32, color: RGBColor) -> MarkerAt<C> {
    MarkerAt { at, marker, size, color }
}

impl<'a, C> PointCollection<'a, C> for &'a MarkerAt<C> {
    type Point = &'a C;
    type IntoIter = std::iter::Once<&'a C>;
    fn point_iter(self) -> Self::IntoIter {
        std::iter::once(&self.at)
    }
}

impl<C, DB: DrawingBackend> Drawable<DB> for MarkerAt<C> {
    fn draw<I: Iterator<Item = BackendCoord>>(&self, mut pos: I, backend: &mut DB, _: (u32, u32)) -> Result<(), DrawingErrorKind<DB::ErrorType>> {
        let Some((x, y)) = pos.next() else { return Ok(()) };
        let s = self.size.max(1);
        let fill = self.color.filled();
        let stroke = ShapeStyle { color: self.color.to_rgba(), filled: false, stroke_width: 2 };
        let t = s + 1;
        match self.marker {
            Marker::Circle => backend.draw_circle((x, y), s as u32, &fill, true),
            Marker::Ring => backend.draw_circle((x, y), s as u32, &stroke, false),
            Marker::Square => backend.draw_rect((x - s, y - s), (x + s, y + s), &fill, true),
            Marker::HollowSquare => backend.draw_rect((x - s, y - s), (x + s, y + s), &stroke, false),
            Marker::Triangle => backend.fill_polygon([(x, y - t), (x + t, y + s), (x - t, y + s)], &fill),
            Marker::InvTriangle => backend.fill_polygon([(x, y + t), (x + t, y - s), (x - t, y - s)], &fill),
            Marker::Diamond => backend.fill_polygon([(x, y - t), (x + t, y), (x, y + t), (x - t, y)], &fill),
            Marker::Cross => {
                backend.draw_line((x - s, y - s), (x + s, y + s), &stroke)?;
                backend.draw_line((x - s, y + s), (x + s, y - s), &stroke)
            }
            Marker::Plus => {
                backend.draw_line((x - t, y), (x + t, y), &stroke)?;
                backend.draw_line((x, y - t), (x, y + t), &stroke)
            }
        }
    }
}

/// The colour of a registered scheme (by its registry position), `None` for another name.
pub fn scheme(name: &str) -> Option<RGBColor> {
    position(name).map(colour_at)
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
    /// Every registered scheme has its own colour, and so would many more
    /// (the generated ones differ from each other and from the fixed table).
    #[test]
    fn scheme_colours_are_distinct_for_any_count() {
        let c: Vec<_> = uavbeam_core::schemes::names().map(|n| super::scheme(n).expect("registered")).collect();
        let many: Vec<_> = (0..c.len().max(100)).map(super::colour_at).collect();
        assert_eq!(c[..], many[..c.len()]);
        for i in 0..many.len() {
            for j in 0..i {
                assert_ne!(many[i], many[j], "{i} and {j}");
            }
        }
        assert_eq!(super::scheme("not-a-scheme"), None);
    }

    /// …and its own marker shape while shapes last, so that two schemes on
    /// top of each other (or of close colours) still show as two.
    #[test]
    fn scheme_markers_are_distinct_while_shapes_last() {
        let m: Vec<_> = (0..super::ALL_MARKERS.len()).map(super::marker_at).collect();
        for i in 0..m.len() {
            for j in 0..i {
                assert_ne!(m[i], m[j], "{} and {}", i, j);
            }
        }
        let registered = uavbeam_core::schemes::names().map(|n| super::marker(n).expect("registered"));
        assert!(registered.enumerate().all(|(i, m)| m == super::marker_at(i)));
        assert_eq!(super::marker("not-a-scheme"), None);
    }
}
