//! What every figure shares: colours, lines and their legend, the time-series panel, axis
//! ranges and tick labels.

use std::ops::Range;
use std::path::Path;

use anyhow::Result;
use plotters::coord::ranged1d::{AsRangedCoord, Ranged, ValueFormatter};
use plotters::coord::Shift;
use plotters::data::float::FloatPrettyPrinter;
use plotters::prelude::*;

pub const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];
pub const GREY: RGBColor = RGBColor(127, 127, 127);
pub const LIGHT_GREY: RGBColor = RGBColor(200, 200, 200);
pub const FONT: &str = "sans-serif";

pub const AXES: [&str; 3] = ["x (north)", "y (east)", "z (altitude)"];
pub const AXIS_LETTERS: [&str; 3] = ["x", "y", "z"];

/// Width (px) reserved right of each chart for its legend.
pub const LEGEND_W: u32 = 230;

/// A dash pattern: (dash, gap) in px.
pub type Dash = (u32, u32);

/// The default dash of a dashed line.
pub const DASH: Dash = (8, 5);

/// A USV's label: numbered from 1, the leader first (as in the paper and the CSV).
pub fn usv_label(index: usize) -> String {
    if index == 0 {
        "USV 1 (leader)".to_string()
    } else {
        format!("USV {}", index + 1)
    }
}

/// A USV's colour.
pub fn usv_color(index: usize) -> RGBColor {
    PALETTE[index % PALETTE.len()]
}

/// One line of a panel.
pub struct Line<'a> {
    /// Empty: no legend entry.
    pub label: String,
    pub color: RGBColor,
    /// Solid when `None`.
    pub dash: Option<Dash>,
    pub points: Box<dyn Iterator<Item = (f64, f64)> + 'a>,
}

impl<'a> Line<'a> {
    pub fn new(
        label: impl Into<String>,
        color: RGBColor,
        points: impl Iterator<Item = (f64, f64)> + 'a,
    ) -> Self {
        Self {
            label: label.into(),
            color,
            dash: None,
            points: Box::new(points),
        }
    }

    pub fn dashed(self) -> Self {
        self.dash(DASH)
    }

    pub fn dash(mut self, dash: Dash) -> Self {
        self.dash = Some(dash);
        self
    }

    pub fn unlabelled(mut self) -> Self {
        self.label.clear();
        self
    }
}

/// One legend entry.
pub struct Entry {
    pub label: String,
    pub color: RGBColor,
    pub dash: Option<Dash>,
}

impl Entry {
    pub fn new(label: impl Into<String>, color: RGBColor, dash: Option<Dash>) -> Self {
        Self {
            label: label.into(),
            color,
            dash,
        }
    }
}

/// Splits `area` into the chart (left) and a legend column of [`LEGEND_W`] px (right).
pub fn with_legend_column<'a>(
    area: &DrawingArea<SVGBackend<'a>, Shift>,
) -> (
    DrawingArea<SVGBackend<'a>, Shift>,
    DrawingArea<SVGBackend<'a>, Shift>,
) {
    let (w, _) = area.dim_in_pixel();
    area.split_horizontally(w.saturating_sub(LEGEND_W))
}

/// Draws a legend (a sample of each line, in its dash pattern, and its label) at the top of
/// `area`.
pub fn draw_legend(area: &DrawingArea<SVGBackend<'_>, Shift>, entries: &[Entry]) -> Result<()> {
    if entries.is_empty() {
        return Ok(());
    }
    let row = 20;
    let top = 50;
    let h = row * entries.len() as i32 + 10;
    let w = LEGEND_W as i32 - 20;
    area.draw(&Rectangle::new(
        [(5, top - 15), (5 + w, top - 15 + h)],
        BLACK,
    ))?;
    let (x0, x1) = (12, 40);
    for (i, e) in entries.iter().enumerate() {
        let y = top + row * i as i32;
        let style = e.color.stroke_width(2);
        match e.dash {
            Some((dash, gap)) => {
                let (dash, gap) = (dash.max(1) as i32, gap as i32);
                let mut x = x0;
                while x < x1 {
                    area.draw(&PathElement::new(
                        vec![(x, y), ((x + dash).min(x1), y)],
                        style,
                    ))?;
                    x += dash + gap;
                }
            }
            None => area.draw(&PathElement::new(vec![(x0, y), (x1, y)], style))?,
        }
        area.draw(&Text::new(
            e.label.clone(),
            (48, y - 7),
            (FONT, 14).into_font().color(&BLACK),
        ))?;
    }
    Ok(())
}

/// A range covering `values` with a margin; sane when empty or flat.
pub fn padded_range(values: impl Iterator<Item = f64>) -> Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if lo > hi {
        return -1.0..1.0;
    }
    let span = hi - lo;
    let pad = if span > 0.0 {
        0.05 * span
    } else {
        0.1 * lo.abs().max(1e-3)
    };
    (lo - pad)..(hi + pad)
}

/// The points of `it` whose time lies in `window` (a zoomed panel's data).
pub fn within<'a>(
    window: &Range<f64>,
    it: impl Iterator<Item = (f64, f64)> + Clone + 'a,
) -> impl Iterator<Item = (f64, f64)> + Clone + 'a {
    let (t0, t1) = (window.start, window.end);
    it.filter(move |&(t, _)| t >= t0 && t <= t1)
}

/// The points of `it` with y negated (the lower funnel bound).
pub fn neg(
    it: impl Iterator<Item = (f64, f64)> + Clone,
) -> impl Iterator<Item = (f64, f64)> + Clone {
    it.map(|(t, y)| (t, -y))
}

/// A tick label of a linear axis: plotters' own format, without the sign of a zero (a key
/// point computed as -1e-17 or -0.0 would print "-0.0") and without a trailing ".0".
pub fn tick(v: &f64) -> String {
    let s = FloatPrettyPrinter {
        allow_scientific: false,
        min_decimal: 1,
        max_decimal: 5,
    }
    .print(*v);
    let s = match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => s,
    };
    match s.strip_suffix(".0") {
        Some(int) => int.to_string(),
        None => s,
    }
}

/// Draws one time-series panel with linear x and the y coordinate `y_spec`; `y_fmt` formats
/// the y tick labels ([`tick`] when `None`).
pub fn panel<Y>(
    area: &DrawingArea<SVGBackend<'_>, Shift>,
    caption: &str,
    x: Range<f64>,
    y_spec: Y,
    y_desc: &str,
    y_fmt: Option<&dyn Fn(&f64) -> String>,
    lines: Vec<Line<'_>>,
) -> Result<()>
where
    Y: AsRangedCoord<Value = f64>,
    Y::CoordDescType: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let (left, right) = with_legend_column(area);
    let mut chart = ChartBuilder::on(&left)
        .caption(caption, (FONT, 20))
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(75)
        .build_cartesian_2d(x, y_spec)?;
    let mut mesh = chart.configure_mesh();
    mesh.x_desc("t (s)")
        .y_desc(y_desc)
        .axis_desc_style((FONT, 16))
        .label_style((FONT, 13))
        .light_line_style(RGBColor(240, 240, 240))
        .x_label_formatter(&tick)
        .y_label_formatter(y_fmt.unwrap_or(&tick));
    mesh.draw()?;
    let mut entries = Vec::new();
    for line in lines {
        let color = line.color;
        let pts: Vec<(f64, f64)> = line.points.collect();
        match line.dash {
            Some((dash, gap)) => {
                chart.draw_series(DashedLineSeries::new(pts, dash, gap, color.stroke_width(2)))?;
            }
            None => {
                chart.draw_series(LineSeries::new(pts, color.stroke_width(2)))?;
            }
        }
        if !line.label.is_empty() {
            entries.push(Entry::new(line.label, color, line.dash));
        }
    }
    draw_legend(&right, &entries)
}

/// A white SVG canvas of `size` px.
pub fn svg<'a>(path: &'a Path, size: (u32, u32)) -> Result<DrawingArea<SVGBackend<'a>, Shift>> {
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE)?;
    Ok(root)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn padded_range_handles_degenerate_input() {
        assert_eq!(padded_range(std::iter::empty()), -1.0..1.0);
        let r = padded_range([2.0, 2.0, f64::NAN].into_iter());
        assert!(r.start < 2.0 && r.end > 2.0);
    }

    #[test]
    fn ticks_have_no_negative_zero() {
        assert_eq!(tick(&-0.0), "0");
        assert_eq!(tick(&-1e-17), "0");
        assert_eq!(tick(&0.0), "0");
        assert_eq!(tick(&-10.0), "-10");
        assert_eq!(tick(&0.25), "0.25");
        assert_eq!(tick(&-0.5), "-0.5");
    }

    #[test]
    fn usvs_are_numbered_from_one() {
        assert_eq!(usv_label(0), "USV 1 (leader)");
        assert_eq!(usv_label(3), "USV 4");
    }
}
