//! One chart: a description (title, what was measured, axes with units, series) and its SVG
//! drawing with plotters' SVG backend.
//!
//! Text is written as SVG `<text>` elements that the viewer renders with its own sans-serif
//! font, so no font file is needed on the machine that draws the chart. Log axes are drawn by
//! plotting `log10` of the values on a linear axis whose range is widened to whole decades and
//! whose tick labels are written back as powers of ten.

use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// One axis: its label (with the unit) and whether it is logarithmic.
#[derive(Clone, Debug)]
pub struct Axis {
    /// Axis label, unit in brackets: `wall time [ms]`.
    pub label: String,
    /// Logarithmic (base 10) when true.
    pub log: bool,
}

impl Axis {
    /// A linear axis.
    pub fn lin(label: impl Into<String>) -> Self {
        Self {
            label: label.into(),
            log: false,
        }
    }
    /// A logarithmic axis.
    pub fn log(label: impl Into<String>) -> Self {
        Self {
            label: label.into(),
            log: true,
        }
    }
}

/// How a series is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Style {
    /// Solid line through the points, with markers.
    LineMarkers,
    /// Markers only.
    Markers,
    /// Dashed line, no markers (predictions, limits, fits).
    Dashed,
    /// Solid line, no markers (dense curves).
    Line,
}

/// One series: a name for the legend, points, optional per-point labels.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// The points (non-finite points, and non-positive ones on a log axis, are left out).
    pub points: Vec<(f64, f64)>,
    /// A label per point (empty: none).
    pub labels: Vec<String>,
    /// Drawing style.
    pub style: Style,
    /// Colour index (series with the same index share a colour: a method and its prediction).
    pub color: usize,
}

impl Series {
    /// A series of `style` with colour `color`.
    pub fn new(name: impl Into<String>, style: Style, color: usize) -> Self {
        Self {
            name: name.into(),
            points: Vec::new(),
            labels: Vec::new(),
            style,
            color,
        }
    }
}

/// A chart: title, the measured/scene/settings caption, axes and series.
#[derive(Clone, Debug)]
pub struct Chart {
    /// File stem of the SVG (`cloth_work_precision`).
    pub file: String,
    /// Title drawn on the chart.
    pub title: String,
    /// What was measured, on what scene, with which settings (drawn under the title and
    /// repeated in the report).
    pub caption: String,
    /// Horizontal axis.
    pub x: Axis,
    /// Vertical axis.
    pub y: Axis,
    /// The series, in legend order.
    pub series: Vec<Series>,
    /// Where the legend goes (upper right unless the data is there).
    pub legend: Legend,
}

/// Legend corner.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Legend {
    /// Upper right (default).
    UpperRight,
    /// Lower left.
    LowerLeft,
    /// Lower right.
    LowerRight,
    /// Upper left.
    UpperLeft,
}

const COLORS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];

/// Colour of index `i`.
fn color(i: usize) -> RGBColor {
    COLORS[i % COLORS.len()]
}

fn tr(v: f64, log: bool) -> Option<f64> {
    if !v.is_finite() || (log && v <= 0.0) {
        None
    } else if log {
        Some(v.log10())
    } else {
        Some(v)
    }
}

/// Tick label for a (possibly log-transformed) coordinate.
fn tick(v: f64, log: bool) -> String {
    if log {
        let x = 10f64.powf(v);
        let r = v.round();
        if (v - r).abs() < 1e-9 {
            let e = r as i32;
            return match e {
                0 => "1".into(),
                1 => "10".into(),
                2 => "100".into(),
                -1 => "0.1".into(),
                -2 => "0.01".into(),
                _ => format!("1e{e}"),
            };
        }
        return format!("{x:.2e}");
    }
    let a = v.abs();
    if a == 0.0 {
        "0".into()
    } else if (1e-2..1e5).contains(&a) {
        let s = format!("{v:.3}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        s.to_string()
    } else {
        format!("{v:.1e}")
    }
}

/// Range of the transformed coordinates of all series on one axis, padded; whole decades on a
/// log axis.
fn range(vals: impl Iterator<Item = f64>, log: bool) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in vals {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if log {
        let (mut l, mut h) = (lo.floor(), hi.ceil());
        if h - l < 1.0 {
            l -= 0.5;
            h += 0.5;
        }
        (l, h)
    } else {
        let span = if hi > lo { hi - lo } else { lo.abs().max(1.0) };
        (lo - 0.05 * span, hi + 0.05 * span)
    }
}

impl Chart {
    /// A chart with no series yet.
    pub fn new(file: &str, title: &str, caption: &str, x: Axis, y: Axis) -> Self {
        Self {
            file: file.into(),
            title: title.into(),
            caption: caption.into(),
            x,
            y,
            series: Vec::new(),
            legend: Legend::UpperRight,
        }
    }

    /// Number of points that will be drawn.
    pub fn drawable_points(&self) -> usize {
        self.series
            .iter()
            .flat_map(|s| &s.points)
            .filter(|p| tr(p.0, self.x.log).is_some() && tr(p.1, self.y.log).is_some())
            .count()
    }

    /// Draws the chart as an SVG document.
    ///
    /// # Errors
    /// A plotters drawing error, as text.
    pub fn svg(&self) -> Result<String, String> {
        let mut buf = String::new();
        self.draw(&mut buf).map_err(|e| e.to_string())?;
        Ok(buf)
    }

    fn draw(&self, buf: &mut String) -> Result<(), Box<dyn std::error::Error + '_>> {
        let (xl, yl) = (self.x.log, self.y.log);
        let pts: Vec<Vec<(f64, f64, usize)>> = self
            .series
            .iter()
            .map(|s| {
                s.points
                    .iter()
                    .enumerate()
                    .filter_map(|(i, p)| Some((tr(p.0, xl)?, tr(p.1, yl)?, i)))
                    .collect()
            })
            .collect();
        let xr = range(pts.iter().flatten().map(|p| p.0), xl);
        let yr = range(pts.iter().flatten().map(|p| p.1), yl);
        let caption_lines = wrap(&self.caption, 120);
        let head = 34 + 15 * caption_lines.len() as u32;
        let (w, h) = (900u32, 540 + head);
        let root = SVGBackend::with_string(buf, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let (top, body) = root.split_vertically(head);
        top.draw(&Text::new(
            self.title.clone(),
            (12, 8),
            ("sans-serif", 19).into_font().color(&BLACK),
        ))?;
        for (i, line) in caption_lines.iter().enumerate() {
            top.draw(&Text::new(
                line.clone(),
                (12, 32 + 15 * i as i32),
                ("sans-serif", 12).into_font().color(&RGBColor(70, 70, 70)),
            ))?;
        }
        let mut chart = ChartBuilder::on(&body)
            .margin(14)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
        let xn = if xl { (xr.1 - xr.0) as usize + 1 } else { 8 };
        let yn = if yl { (yr.1 - yr.0) as usize + 1 } else { 8 };
        chart
            .configure_mesh()
            .x_desc(self.x.label.clone())
            .y_desc(self.y.label.clone())
            .x_labels(xn.clamp(2, 14))
            .y_labels(yn.clamp(2, 14))
            .x_label_formatter(&|v| tick(*v, xl))
            .y_label_formatter(&|v| tick(*v, yl))
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 14))
            .light_line_style(RGBColor(235, 235, 235))
            .bold_line_style(RGBColor(210, 210, 210))
            .draw()?;
        for (s, p) in self.series.iter().zip(&pts) {
            if p.is_empty() {
                continue;
            }
            let c = color(s.color);
            let xy: Vec<(f64, f64)> = p.iter().map(|q| (q.0, q.1)).collect();
            let legend = match s.style {
                Style::LineMarkers | Style::Line => {
                    chart.draw_series(LineSeries::new(xy.clone(), c.stroke_width(2)))?
                }
                Style::Dashed => {
                    chart.draw_series(DashedLineSeries::new(xy.clone(), 7, 5, c.stroke_width(2)))?
                }
                Style::Markers => {
                    chart.draw_series(xy.iter().map(|&q| Circle::new(q, 4, c.filled())))?
                }
            };
            legend.label(s.name.clone()).legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(3))
            });
            if s.style == Style::LineMarkers {
                chart.draw_series(xy.iter().map(|&q| Circle::new(q, 3, c.filled())))?;
            }
            for q in p {
                if let Some(l) = s.labels.get(q.2).filter(|l| !l.is_empty()) {
                    chart.draw_series(std::iter::once(Text::new(
                        l.clone(),
                        (q.0, q.1),
                        ("sans-serif", 11)
                            .into_font()
                            .color(&c)
                            .pos(Pos::new(HPos::Left, VPos::Bottom)),
                    )))?;
                }
            }
        }
        chart
            .configure_series_labels()
            .position(match self.legend {
                Legend::UpperRight => SeriesLabelPosition::UpperRight,
                Legend::LowerLeft => SeriesLabelPosition::LowerLeft,
                Legend::LowerRight => SeriesLabelPosition::LowerRight,
                Legend::UpperLeft => SeriesLabelPosition::UpperLeft,
            })
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .label_font(("sans-serif", 13))
            .draw()?;
        root.present()?;
        Ok(())
    }
}

/// Splits `text` into lines of at most about `width` characters at spaces.
fn wrap(text: &str, width: usize) -> Vec<String> {
    let mut lines = Vec::new();
    let mut cur = String::new();
    for word in text.split_whitespace() {
        if !cur.is_empty() && cur.len() + 1 + word.len() > width {
            lines.push(std::mem::take(&mut cur));
        }
        if !cur.is_empty() {
            cur.push(' ');
        }
        cur.push_str(word);
    }
    if !cur.is_empty() {
        lines.push(cur);
    }
    lines
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_ticks_are_powers_of_ten() {
        assert_eq!(tick(-3.0, true), "1e-3");
        assert_eq!(tick(0.0, true), "1");
        assert_eq!(tick(2.0, true), "100");
        assert_eq!(tick(0.5, true), "3.16e0");
    }

    #[test]
    fn log_range_is_whole_decades() {
        let (lo, hi) = range([(-3.2f64), (-1.1)].into_iter(), true);
        assert_eq!((lo, hi), (-4.0, -1.0));
    }

    #[test]
    fn svg_has_title_axes_and_skips_bad_points() {
        let mut c = Chart::new(
            "t",
            "Title",
            "what was measured",
            Axis::log("x [s]"),
            Axis::lin("y [m]"),
        );
        let mut s = Series::new("series-a", Style::LineMarkers, 0);
        s.points = vec![(1.0, 1.0), (10.0, 2.0), (0.0, 3.0), (f64::NAN, 1.0)];
        s.labels = vec!["h=1".into(), String::new(), String::new(), String::new()];
        c.series.push(s);
        assert_eq!(c.drawable_points(), 2);
        let svg = c.svg().expect("draws");
        for needle in [
            "<svg",
            "Title",
            "what was measured",
            "x [s]",
            "y [m]",
            "h=1",
            "series-a",
        ] {
            assert!(svg.contains(needle), "missing {needle}");
        }
    }
}
