//! Multi-panel SVG line plots (plotters, SVG backend, no font dependencies: the viewer renders the text).
use crate::palette::{self, Marker};
use plotters::prelude::*;
use std::path::Path;

/// One curve.
#[derive(Debug, Clone)]
pub struct Series {
    pub label: String,
    pub color: RGBColor,
    pub points: Vec<(f64, f64)>,
    pub dashed: bool,
    pub markers: bool,
    /// The marker's shape (a registered scheme's own; [`draw_shared`]
    /// gives variants a shape no other curve of the figure has).
    pub marker: Marker,
    pub width: u32,
}

impl Series {
    pub fn new(label: impl Into<String>, points: Vec<(f64, f64)>) -> Self {
        let label = label.into();
        let marker = palette::marker(&label).unwrap_or(Marker::Circle);
        Series { color: color_for(&label), label, points, dashed: false, markers: true, marker, width: 2 }
    }
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
    pub fn no_markers(mut self) -> Self {
        self.markers = false;
        self
    }
    pub fn color(mut self, c: RGBColor) -> Self {
        self.color = c;
        self
    }
    pub fn width(mut self, w: u32) -> Self {
        self.width = w;
        self
    }
}

/// Where a panel's legend goes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Legend {
    UpperRight,
    UpperLeft,
    LowerRight,
    LowerLeft,
    MiddleRight,
    /// None in the panel ([`draw_shared`] draws one for the figure).
    None,
}

/// One chart.
#[derive(Debug, Clone)]
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// Plot log10(y) with decade labels (non-positive points are dropped).
    pub log_y: bool,
    pub series: Vec<Series>,
    pub legend: Legend,
    /// Fixed y range (in data units; for log_y, positive).
    pub y_range: Option<(f64, f64)>,
    /// Extra room below / above the data, as fractions of its span (axis
    /// units: decades for log_y), e.g. to keep the legend off the curves.
    pub pad: (f64, f64),
    /// Number of x tick labels (None: plotters' choice).
    pub x_ticks: Option<usize>,
}

impl Panel {
    pub fn new(title: impl Into<String>, x_label: impl Into<String>, y_label: impl Into<String>) -> Self {
        Panel {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            log_y: false,
            series: Vec::new(),
            legend: Legend::UpperRight,
            y_range: None,
            pad: (0.08, 0.08),
            x_ticks: None,
        }
    }
    pub fn pad(mut self, low: f64, high: f64) -> Self {
        self.pad = (low, high);
        self
    }
    pub fn x_ticks(mut self, n: usize) -> Self {
        self.x_ticks = Some(n);
        self
    }
    pub fn log(mut self) -> Self {
        self.log_y = true;
        self
    }
    pub fn legend(mut self, l: Legend) -> Self {
        self.legend = l;
        self
    }
    pub fn y_range(mut self, lo: f64, hi: f64) -> Self {
        self.y_range = Some((lo, hi));
        self
    }
    pub fn push(&mut self, s: Series) {
        self.series.push(s);
    }
}

/// A legend colour: the scheme's (`crate::palette`), with distinct colours
/// for the parameter variants the experiments plot beside it.
pub fn color_for(label: &str) -> RGBColor {
    let base = label.split(" (").next().unwrap_or(label);
    if label.contains("ε=1e-6") {
        return RGBColor(227, 119, 194);
    }
    if label.contains("δ=0.02") {
        return RGBColor(140, 86, 75);
    }
    if label.contains("ε=1e-5") {
        return RGBColor(188, 189, 34);
    }
    if label.contains("magnitude target") {
        return RGBColor(0, 150, 136);
    }
    // The beyond-the-paper variants: the second predictor and the ablation
    // a darker shade of their scheme's colour.
    if label.ends_with("(kalman)") || label.ends_with("(no pilots)") {
        let RGBColor(r, g, b) = color_for(base);
        return RGBColor(r / 2, g / 2, b / 2);
    }
    if label.contains("η=0.005") {
        let RGBColor(r, g, b) = color_for(base);
        return RGBColor(r / 2, g / 2, b / 2 + 60);
    }
    match crate::palette::scheme(base) {
        Some(c) => c,
        None => crate::palette::label(label),
    }
}

fn bounds(vals: impl Iterator<Item = f64>) -> Option<(f64, f64)> {
    let (lo, hi) = vals.filter(|x| x.is_finite()).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
    (lo <= hi).then_some((lo, hi))
}

fn padded((lo, hi): (f64, f64), (low, high): (f64, f64)) -> (f64, f64) {
    let span = if hi > lo { hi - lo } else { lo.abs().max(1.0) * 0.5 };
    (lo - span * low, hi + span * high)
}

fn err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow::anyhow!("plot: {e}")
}

/// Draw panels on a `cols`-wide grid, each `size` pixels, under a title.
pub fn draw(path: &Path, title: &str, panels: &[Panel], cols: usize, size: (u32, u32)) -> anyhow::Result<()> {
    draw_grid(path, title, panels, cols, size, None)
}

/// As [`draw`], with one legend for the whole figure in a strip below the
/// panels (`legend_cols` entries per row) instead of one inside each panel,
/// where it would cover curves: every distinct label once, with its colour,
/// line style and marker. Labels that are not a registered scheme get a
/// marker no other curve of the figure has.
pub fn draw_shared(path: &Path, title: &str, panels: &[Panel], cols: usize, size: (u32, u32), legend_cols: usize) -> anyhow::Result<()> {
    let mut panels = panels.to_vec();
    let mut seen: Vec<(String, Marker)> = Vec::new();
    let registered: Vec<Marker> = panels.iter().flat_map(|p| &p.series).filter_map(|s| palette::marker(&s.label)).collect();
    for p in &mut panels {
        p.legend = Legend::None;
        for s in &mut p.series {
            if let Some((_, m)) = seen.iter().find(|(l, _)| *l == s.label) {
                s.marker = *m;
                continue;
            }
            if palette::marker(&s.label).is_none() && s.markers {
                let used: Vec<Marker> = seen.iter().map(|(_, m)| *m).chain(registered.iter().copied()).collect();
                if let Some(m) = palette::ALL_MARKERS.iter().find(|m| !used.contains(m)) {
                    s.marker = *m;
                }
            }
            seen.push((s.label.clone(), s.marker));
        }
    }
    let mut entries: Vec<&Series> = Vec::new();
    for s in panels.iter().flat_map(|p| &p.series) {
        if !entries.iter().any(|e| e.label == s.label) {
            entries.push(s);
        }
    }
    let legend_cols = legend_cols.max(1);
    let legend_h = 20 * entries.len().div_ceil(legend_cols) as u32 + 16;
    draw_grid(path, title, &panels, cols, size, Some((&entries, legend_cols, legend_h)))
}

type SharedLegend<'a> = Option<(&'a [&'a Series], usize, u32)>;

fn draw_grid(path: &Path, title: &str, panels: &[Panel], cols: usize, size: (u32, u32), legend: SharedLegend) -> anyhow::Result<()> {
    let cols = cols.max(1);
    let rows = panels.len().div_ceil(cols).max(1);
    let legend_h = legend.map_or(0, |l| l.2);
    let (w, h) = (size.0 * cols as u32, size.1 * rows as u32 + 40 + legend_h);
    let root = SVGBackend::new(path, (w, h)).into_drawing_area();
    root.fill(&WHITE).map_err(err)?;
    let (top, body) = root.split_vertically(40);
    top.draw_text(title, &("sans-serif", 20).into_font().color(&BLACK), (10, 10)).map_err(err)?;
    let (grid, strip) = body.split_vertically(size.1 * rows as u32);
    let areas = grid.split_evenly((rows, cols));
    for (area, panel) in areas.iter().zip(panels) {
        draw_panel(area, panel)?;
    }
    if let Some((entries, lcols, _)) = legend {
        let col_w = (w as i32 - 40) / lcols as i32;
        for (i, s) in entries.iter().enumerate() {
            let (x, y) = (20 + (i % lcols) as i32 * col_w, 10 + (i / lcols) as i32 * 20 + 8);
            let style = ShapeStyle { color: s.color.to_rgba(), filled: true, stroke_width: s.width };
            if s.dashed {
                for k in 0..3 {
                    strip.draw(&PathElement::new(vec![(x + k * 11, y), (x + k * 11 + 7, y)], style)).map_err(err)?;
                }
            } else {
                strip.draw(&PathElement::new(vec![(x, y), (x + 30, y)], style)).map_err(err)?;
            }
            if s.markers {
                strip.draw(&palette::marker_element(s.marker, (x + 15, y), 4, s.color)).map_err(err)?;
            }
            strip.draw_text(&s.label, &("sans-serif", 13).into_font().color(&BLACK), (x + 40, y - 7)).map_err(err)?;
        }
    }
    root.present().map_err(err)?;
    Ok(())
}

fn draw_panel<DB: DrawingBackend>(area: &DrawingArea<DB, plotters::coord::Shift>, panel: &Panel) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let ty = |y: f64| if panel.log_y { if y > 0.0 { y.log10() } else { f64::NAN } } else { y };
    let series: Vec<(Series, Vec<(f64, f64)>)> = panel
        .series
        .iter()
        .map(|s| (s.clone(), s.points.iter().map(|&(x, y)| (x, ty(y))).filter(|p| p.0.is_finite() && p.1.is_finite()).collect()))
        .collect();
    let xb = bounds(series.iter().flat_map(|(_, p)| p.iter().map(|q| q.0))).unwrap_or((0.0, 1.0));
    let yb = match panel.y_range {
        Some((lo, hi)) => (ty(lo), ty(hi)),
        None => padded(bounds(series.iter().flat_map(|(_, p)| p.iter().map(|q| q.1))).unwrap_or((0.0, 1.0)), panel.pad),
    };
    let xb = padded(xb, (0.03, 0.03));
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 15))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(72)
        .build_cartesian_2d(xb.0..xb.1, yb.0..yb.1)
        .map_err(err)?;
    let log = panel.log_y;
    let yfmt = move |y: &f64| if log { format!("{:.0e}", 10f64.powf(*y)) } else { format!("{y:.4}").trim_end_matches('0').trim_end_matches('.').to_string() };
    let xfmt = |x: &f64| format!("{x:.2}").trim_end_matches('0').trim_end_matches('.').to_string();
    let mut mesh = chart.configure_mesh();
    if let Some(n) = panel.x_ticks {
        mesh.x_labels(n);
    }
    mesh.x_desc(&panel.x_label)
        .y_desc(&panel.y_label)
        .x_label_formatter(&xfmt)
        .y_label_formatter(&yfmt)
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(err)?;
    for (s, pts) in &series {
        let style = ShapeStyle { color: s.color.to_rgba(), filled: true, stroke_width: s.width };
        let legend_style = style;
        let dashed = s.dashed;
        let anno = if s.dashed {
            chart.draw_series(DashedLineSeries::new(pts.clone(), 7, 4, style)).map_err(err)?
        } else {
            chart.draw_series(LineSeries::new(pts.clone(), style)).map_err(err)?
        };
        anno.label(s.label.clone()).legend(move |(x, y)| {
            if dashed {
                PathElement::new(vec![(x, y), (x + 8, y)], legend_style)
            } else {
                PathElement::new(vec![(x, y), (x + 20, y)], legend_style)
            }
        });
        if s.markers {
            let (m, c) = (s.marker, s.color);
            chart.draw_series(pts.iter().map(|&p| palette::marker_element(m, p, 3, c))).map_err(err)?;
        }
    }
    let pos = match panel.legend {
        Legend::UpperRight => SeriesLabelPosition::UpperRight,
        Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
        Legend::LowerRight => SeriesLabelPosition::LowerRight,
        Legend::LowerLeft => SeriesLabelPosition::LowerLeft,
        Legend::MiddleRight => SeriesLabelPosition::MiddleRight,
        Legend::None => return Ok(()),
    };
    chart
        .configure_series_labels()
        .position(pos)
        .label_font(("sans-serif", 12))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .draw()
        .map_err(err)?;
    Ok(())
}
