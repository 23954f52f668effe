//! The run's SVG plots (plotters), from series kept in memory as f32 and decimated.
//!
//! Time series keep, per bucket of consecutive samples, the bucket's smallest and largest
//! finite value (in time order), so that peaks and chattering survive the decimation; at most
//! [`MAX_POINTS`] points per series. Paths (x-y and 3-D) keep every k-th sample. Non-finite
//! values are dropped from the plots (the metrics flag them).

use std::ops::Range;
use std::path::Path;

use anyhow::{Context, Result};
use controller::experiment::Sample;
use controller::reference::Reference;
use plotters::coord::ranged1d::{AsRangedCoord, Ranged, ValueFormatter};
use plotters::coord::Shift;
use plotters::prelude::*;

/// Largest number of points kept per series.
pub const MAX_POINTS: usize = 3000;

/// Floor of the log plot of the USV errors (m).
pub const LOG_FLOOR: f64 = 1e-6;

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
];
const GREY: RGBColor = RGBColor(127, 127, 127);
const LIGHT_GREY: RGBColor = RGBColor(200, 200, 200);
const FONT: &str = "sans-serif";
/// Points per path in the 3-D plot.
const THIN_3D: usize = 600;

/// A time series decimated by bucket min/max.
#[derive(Debug, Clone)]
pub struct Series {
    t: Vec<f32>,
    y: Vec<f32>,
    bucket: usize,
    n: usize,
    lo: Option<(f32, f32)>,
    hi: Option<(f32, f32)>,
}

impl Series {
    fn new(bucket: usize, capacity: usize) -> Self {
        Self {
            t: Vec::with_capacity(capacity),
            y: Vec::with_capacity(capacity),
            bucket: bucket.max(1),
            n: 0,
            lo: None,
            hi: None,
        }
    }

    fn push(&mut self, t: f64, y: f64) {
        // Finite in f32 too: a diverging run's 1e100 would become an infinity.
        let p = (t as f32, y as f32);
        if p.0.is_finite() && p.1.is_finite() {
            if self.lo.is_none_or(|(_, v)| p.1 < v) {
                self.lo = Some(p);
            }
            if self.hi.is_none_or(|(_, v)| p.1 > v) {
                self.hi = Some(p);
            }
        }
        self.n += 1;
        if self.n >= self.bucket {
            self.flush();
        }
    }

    fn flush(&mut self) {
        let mut pts = [self.lo.take(), self.hi.take()];
        if let [Some(a), Some(b)] = pts {
            if a.0 > b.0 {
                pts = [Some(b), Some(a)];
            } else if a == b {
                pts[1] = None;
            }
        }
        for (t, y) in pts.into_iter().flatten() {
            self.t.push(t);
            self.y.push(y);
        }
        self.n = 0;
    }

    /// The kept points as (t, y).
    pub fn points(&self) -> impl Iterator<Item = (f64, f64)> + Clone + '_ {
        self.t
            .iter()
            .zip(&self.y)
            .map(|(&t, &y)| (f64::from(t), f64::from(y)))
    }

    #[cfg(test)]
    fn len(&self) -> usize {
        self.t.len()
    }
}

/// A path decimated by keeping every k-th sample (and the last).
#[derive(Debug, Clone)]
pub struct Path3 {
    p: Vec<[f32; 3]>,
    stride: usize,
    /// Samples to skip before the next kept one.
    skip: usize,
    last: Option<[f32; 3]>,
}

impl Path3 {
    fn new(stride: usize, capacity: usize) -> Self {
        Self {
            p: Vec::with_capacity(capacity),
            stride: stride.max(1),
            skip: 0,
            last: None,
        }
    }

    fn push(&mut self, x: f64, y: f64, z: f64) {
        let p = [x as f32, y as f32, z as f32];
        if !p.iter().all(|v| v.is_finite()) {
            return;
        }
        if self.skip == 0 {
            self.p.push(p);
            self.last = None;
            self.skip = self.stride - 1;
        } else {
            self.last = Some(p);
            self.skip -= 1;
        }
    }

    fn finish(&mut self) {
        if let Some(p) = self.last.take() {
            self.p.push(p);
        }
    }

    fn xyz(&self) -> impl Iterator<Item = (f64, f64, f64)> + Clone + '_ {
        self.p
            .iter()
            .map(|p| (f64::from(p[0]), f64::from(p[1]), f64::from(p[2])))
    }
}

fn axis_series(bucket: usize, cap: usize) -> [Series; 3] {
    std::array::from_fn(|_| Series::new(bucket, cap))
}

/// Everything the plots need, recorded online.
#[derive(Debug, Clone)]
pub struct PlotRecorder {
    usv_err: Vec<Series>,
    usv_path: Vec<Path3>,
    uav_path: Path3,
    e: [Series; 3],
    funnel: [Series; 3],
    path: [Series; 3],
    rho_hat: [Series; 3],
    c_hat: [Series; 3],
    d_hat: [Series; 3],
    c_plus_d: [Series; 3],
    true_rho: [Series; 3],
    true_c: [Series; 3],
    force: [Series; 3],
    t_end: f64,
}

impl PlotRecorder {
    /// For a run of `steps` samples of `n_usv` USVs.
    pub fn new(n_usv: usize, steps: usize) -> Self {
        let bucket = steps.div_ceil(MAX_POINTS / 2).max(1);
        let cap = 2 * steps.div_ceil(bucket) + 2;
        let stride = steps.div_ceil(MAX_POINTS).max(1);
        let pcap = steps.div_ceil(stride) + 2;
        Self {
            usv_err: (0..n_usv).map(|_| Series::new(bucket, cap)).collect(),
            usv_path: (0..n_usv).map(|_| Path3::new(stride, pcap)).collect(),
            uav_path: Path3::new(stride, pcap),
            e: axis_series(bucket, cap),
            funnel: axis_series(bucket, cap),
            path: axis_series(bucket, cap),
            rho_hat: axis_series(bucket, cap),
            c_hat: axis_series(bucket, cap),
            d_hat: axis_series(bucket, cap),
            c_plus_d: axis_series(bucket, cap),
            true_rho: axis_series(bucket, cap),
            true_c: axis_series(bucket, cap),
            force: axis_series(bucket, cap),
            t_end: 0.0,
        }
    }

    /// Records one sample (no allocation: every buffer was sized up front).
    pub fn push(&mut self, s: &Sample<'_>) {
        let t = s.measurement.t;
        if t.is_finite() {
            self.t_end = self.t_end.max(t);
        }
        for (i, (um, us)) in s.measurement.usvs.iter().zip(&s.status.usvs).enumerate() {
            if let Some(series) = self.usv_err.get_mut(i) {
                series.push(t, us.e_p.norm());
            }
            if let Some(path) = self.usv_path.get_mut(i) {
                path.push(um.eta.x, um.eta.y, 0.0);
            }
        }
        let p = s.measurement.uav.p;
        self.uav_path.push(p.x, p.y, p.z);
        let u = &s.status.uav;
        for k in 0..3 {
            self.e[k].push(t, u.e[k]);
            self.funnel[k].push(t, u.funnel[k]);
            self.path[k].push(t, u.path[k]);
            self.rho_hat[k].push(t, u.rho_hat[k]);
            self.c_hat[k].push(t, u.c_hat[k]);
            self.d_hat[k].push(t, u.d_hat[k]);
            self.c_plus_d[k].push(t, u.c_hat[k] + u.d_hat[k]);
            self.true_rho[k].push(t, s.truth.uav_rho[k]);
            self.true_c[k].push(t, s.truth.uav_bias[k]);
            self.force[k].push(t, s.command.uav.force[k]);
        }
    }

    fn finish(&mut self) {
        let all = self
            .usv_err
            .iter_mut()
            .chain(self.e.iter_mut())
            .chain(self.funnel.iter_mut())
            .chain(self.path.iter_mut())
            .chain(self.rho_hat.iter_mut())
            .chain(self.c_hat.iter_mut())
            .chain(self.d_hat.iter_mut())
            .chain(self.c_plus_d.iter_mut())
            .chain(self.true_rho.iter_mut())
            .chain(self.true_c.iter_mut())
            .chain(self.force.iter_mut());
        for s in all {
            s.flush();
        }
        for p in self.usv_path.iter_mut() {
            p.finish();
        }
        self.uav_path.finish();
    }

    /// Writes every plot into `dir`; `title` names the run in each plot's caption.
    pub fn render(mut self, dir: &Path, title: &str, reference: &Reference) -> Result<()> {
        self.finish();
        let files: [(&str, PlotFn); 7] = [
            ("uav_error.svg", uav_error),
            ("usv_error.svg", usv_error_linear),
            ("usv_error_log.svg", usv_error_log),
            ("estimates.svg", estimates),
            ("trajectory_2d.svg", trajectory_2d),
            ("trajectory_3d.svg", trajectory_3d),
            ("uav_force.svg", uav_force),
        ];
        for (name, f) in files {
            let path = dir.join(name);
            f(&self, &path, title, reference)
                .with_context(|| format!("drawing {}", path.display()))?;
        }
        Ok(())
    }
}

type PlotFn = fn(&PlotRecorder, &Path, &str, &Reference) -> Result<()>;

const AXES: [&str; 3] = ["x (north)", "y (east)", "z (altitude)"];
const AXIS_LETTERS: [&str; 3] = ["x", "y", "z"];

/// One line of a panel.
struct Line<'a> {
    /// Empty: no legend entry.
    label: String,
    color: RGBColor,
    dashed: bool,
    points: Box<dyn Iterator<Item = (f64, f64)> + 'a>,
}

impl<'a> Line<'a> {
    fn new(
        label: impl Into<String>,
        color: RGBColor,
        points: impl Iterator<Item = (f64, f64)> + 'a,
    ) -> Self {
        Self {
            label: label.into(),
            color,
            dashed: false,
            points: Box::new(points),
        }
    }

    fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }

    fn unlabelled(mut self) -> Self {
        self.label.clear();
        self
    }
}

/// Width (px) reserved right of each chart for its legend.
const LEGEND_W: u32 = 230;

/// One legend entry: label, colour, dashed.
type Entry = (String, RGBColor, bool);

/// Splits `area` into the chart (left) and a legend column of [`LEGEND_W`] px (right).
fn with_legend_column<'a>(
    area: &DrawingArea<SVGBackend<'a>, Shift>,
) -> (
    DrawingArea<SVGBackend<'a>, Shift>,
    DrawingArea<SVGBackend<'a>, Shift>,
) {
    let (w, _) = area.dim_in_pixel();
    area.split_horizontally(w.saturating_sub(LEGEND_W))
}

/// Draws a legend (a sample of each line and its label) at the top of `area`.
fn draw_legend(area: &DrawingArea<SVGBackend<'_>, Shift>, entries: &[Entry]) -> Result<()> {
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
    for (i, (label, color, dashed)) in entries.iter().enumerate() {
        let y = top + row * i as i32;
        let style = color.stroke_width(2);
        if *dashed {
            for k in 0..3 {
                let x = 12 + 10 * k;
                area.draw(&PathElement::new(vec![(x, y), (x + 6, y)], style))?;
            }
        } else {
            area.draw(&PathElement::new(vec![(12, y), (40, y)], style))?;
        }
        area.draw(&Text::new(
            label.clone(),
            (48, y - 7),
            (FONT, 14).into_font().color(&BLACK),
        ))?;
    }
    Ok(())
}

/// A range covering `values` with a margin; sane when empty or flat.
fn padded_range(values: impl Iterator<Item = f64>) -> Range<f64> {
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

fn time_range(r: &PlotRecorder) -> Range<f64> {
    0.0..r.t_end.max(1e-3)
}

/// Draws one time-series panel with linear x and the y coordinate `y_spec`; `y_fmt` formats
/// the y tick labels (plotters' default when `None`).
fn panel<Y>(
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
        .light_line_style(RGBColor(240, 240, 240));
    if let Some(f) = y_fmt {
        mesh.y_label_formatter(f);
    }
    mesh.draw()?;
    let mut entries = Vec::new();
    for line in lines {
        let color = line.color;
        let pts: Vec<(f64, f64)> = line.points.collect();
        if line.dashed {
            chart.draw_series(DashedLineSeries::new(pts, 8, 5, color.stroke_width(2)))?;
        } else {
            chart.draw_series(LineSeries::new(pts, color.stroke_width(2)))?;
        }
        if !line.label.is_empty() {
            entries.push((line.label, color, line.dashed));
        }
    }
    draw_legend(&right, &entries)
}

fn svg<'a>(path: &'a Path, size: (u32, u32)) -> Result<DrawingArea<SVGBackend<'a>, Shift>> {
    let root = SVGBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE)?;
    Ok(root)
}

fn neg(it: impl Iterator<Item = (f64, f64)>) -> impl Iterator<Item = (f64, f64)> {
    it.map(|(t, y)| (t, -y))
}

fn uav_error(r: &PlotRecorder, path: &Path, title: &str, _: &Reference) -> Result<()> {
    let root = svg(path, (1100, 1000))?;
    let root = root.titled(
        &format!("UAV tracking error and funnel: {title}"),
        (FONT, 24),
    )?;
    let panels = root.split_evenly((3, 1));
    for (k, area) in panels.iter().enumerate() {
        let y = padded_range(
            r.e[k]
                .points()
                .chain(r.funnel[k].points())
                .chain(neg(r.funnel[k].points()))
                .chain(r.path[k].points())
                .map(|p| p.1),
        );
        let a = AXIS_LETTERS[k];
        let lines = vec![
            Line::new(format!("e_{a}"), PALETTE[0], r.e[k].points()),
            Line::new(format!("funnel +-p_{a}"), PALETTE[3], r.funnel[k].points()),
            Line::new("", PALETTE[3], neg(r.funnel[k].points())).unlabelled(),
            Line::new(
                format!("evolution path Y_{a}"),
                PALETTE[2],
                r.path[k].points(),
            )
            .dashed(),
        ];
        panel(
            area,
            &format!("axis {}", AXES[k]),
            time_range(r),
            y,
            &format!("e_{a} (m)"),
            None,
            lines,
        )?;
    }
    root.present()?;
    Ok(())
}

fn usv_lines(r: &PlotRecorder, floor: Option<f64>) -> Vec<Line<'_>> {
    r.usv_err
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let label = if i == 0 {
                "USV 1 (leader)".to_string()
            } else {
                format!("USV {}", i + 1)
            };
            let pts = s
                .points()
                .map(move |(t, y)| (t, floor.map_or(y, |f| y.max(f))));
            Line::new(label, PALETTE[i % PALETTE.len()], pts)
        })
        .collect()
}

fn threshold(r: &PlotRecorder, value: f64) -> Line<'static> {
    let t1 = r.t_end.max(1e-3);
    Line::new(
        format!("{value} m"),
        GREY,
        [(0.0, value), (t1, value)].into_iter(),
    )
    .dashed()
}

fn usv_error_linear(r: &PlotRecorder, path: &Path, title: &str, _: &Reference) -> Result<()> {
    let root = svg(path, (1100, 600))?;
    let y = padded_range(
        r.usv_err
            .iter()
            .flat_map(|s| s.points().map(|p| p.1))
            .chain([0.0, 0.05]),
    );
    let mut lines = usv_lines(r, None);
    lines.push(threshold(r, 0.05));
    panel(
        &root,
        &format!("USV formation error |e_p|: {title}"),
        time_range(r),
        y,
        "|e_p| (m)",
        None,
        lines,
    )?;
    root.present()?;
    Ok(())
}

fn usv_error_log(r: &PlotRecorder, path: &Path, title: &str, _: &Reference) -> Result<()> {
    let root = svg(path, (1100, 600))?;
    let hi = r
        .usv_err
        .iter()
        .flat_map(|s| s.points().map(|p| p.1))
        .filter(|v| v.is_finite())
        .fold(0.1f64, f64::max);
    let mut lines = usv_lines(r, Some(LOG_FLOOR));
    for v in [0.05, 0.01, 0.001] {
        lines.push(threshold(r, v));
    }
    panel(
        &root,
        &format!("USV formation error |e_p| (log, floor {LOG_FLOOR:e} m): {title}"),
        time_range(r),
        (LOG_FLOOR * 0.5..hi * 2.0).log_scale(),
        "|e_p| (m)",
        Some(&|v: &f64| format!("{v:.0e}")),
        lines,
    )?;
    root.present()?;
    Ok(())
}

fn estimates(r: &PlotRecorder, path: &Path, title: &str, _: &Reference) -> Result<()> {
    let root = svg(path, (1100, 1000))?;
    let root = root.titled(&format!("UAV fault estimates: {title}"), (FONT, 24))?;
    let panels = root.split_evenly((3, 1));
    for (k, area) in panels.iter().enumerate() {
        let a = AXIS_LETTERS[k];
        let y = padded_range(
            [
                &r.rho_hat[k],
                &r.c_hat[k],
                &r.d_hat[k],
                &r.c_plus_d[k],
                &r.true_rho[k],
                &r.true_c[k],
            ]
            .into_iter()
            .flat_map(|s| s.points().map(|p| p.1)),
        );
        let lines = vec![
            Line::new(format!("rho_hat_{a}"), PALETTE[0], r.rho_hat[k].points()),
            Line::new(format!("c_hat_{a} (N)"), PALETTE[1], r.c_hat[k].points()),
            Line::new(format!("d_hat_{a} (N)"), PALETTE[2], r.d_hat[k].points()),
            Line::new(
                format!("c_hat_{a} + d_hat_{a} (N)"),
                PALETTE[4],
                r.c_plus_d[k].points(),
            ),
            Line::new(format!("true rho_{a}"), PALETTE[0], r.true_rho[k].points()).dashed(),
            Line::new(format!("true c_{a} (N)"), PALETTE[1], r.true_c[k].points()).dashed(),
        ];
        panel(
            area,
            &format!("axis {}", AXES[k]),
            time_range(r),
            y,
            "rho (1), c and d (N)",
            None,
            lines,
        )?;
    }
    root.present()?;
    Ok(())
}

fn uav_force(r: &PlotRecorder, path: &Path, title: &str, _: &Reference) -> Result<()> {
    let root = svg(path, (1100, 1000))?;
    let root = root.titled(&format!("UAV force command F: {title}"), (FONT, 24))?;
    let panels = root.split_evenly((3, 1));
    for (k, area) in panels.iter().enumerate() {
        let a = AXIS_LETTERS[k];
        let y = padded_range(r.force[k].points().map(|p| p.1));
        let lines = vec![Line::new(format!("F_{a}"), PALETTE[0], r.force[k].points())];
        panel(
            area,
            &format!("axis {}", AXES[k]),
            time_range(r),
            y,
            &format!("F_{a} (N)"),
            None,
            lines,
        )?;
    }
    root.present()?;
    Ok(())
}

type Polyline = Vec<(f64, f64)>;

/// The leader's reference over the run, and the whole circle when it is one.
fn reference_paths(r: &PlotRecorder, reference: &Reference) -> (Polyline, Polyline) {
    const N: usize = 400;
    let t_end = r.t_end;
    let run: Vec<(f64, f64)> = (0..=N)
        .map(|i| {
            let p = reference.sample(t_end * i as f64 / N as f64).p;
            (p.x, p.y)
        })
        .collect();
    let circle = match *reference {
        Reference::Circle { centre, radius, .. } => (0..=N)
            .map(|i| {
                let a = std::f64::consts::TAU * i as f64 / N as f64;
                (centre.x + radius * a.cos(), centre.y + radius * a.sin())
            })
            .collect(),
        _ => Vec::new(),
    };
    (run, circle)
}

fn trajectory_2d(r: &PlotRecorder, path: &Path, title: &str, reference: &Reference) -> Result<()> {
    // Top view: east to the right, north up, equal scales.
    let root = svg(path, (940 + LEGEND_W, 940))?;
    let (run, circle) = reference_paths(r, reference);
    let pts = || {
        r.usv_path
            .iter()
            .flat_map(|p| p.xyz())
            .chain(r.uav_path.xyz())
            .map(|(x, y, _)| (x, y))
            .chain(run.iter().copied())
            .chain(circle.iter().copied())
    };
    let xr = padded_range(pts().map(|p| p.0));
    let yr = padded_range(pts().map(|p| p.1));
    let half = 0.5 * (xr.end - xr.start).max(yr.end - yr.start);
    let (cx, cy) = (0.5 * (xr.start + xr.end), 0.5 * (yr.start + yr.end));
    let (left, right) = with_legend_column(&root);
    let mut entries: Vec<Entry> = Vec::new();
    let mut chart = ChartBuilder::on(&left)
        .caption(format!("Trajectories, top view: {title}"), (FONT, 22))
        .margin(15)
        .x_label_area_size(45)
        .y_label_area_size(60)
        .build_cartesian_2d((cy - half)..(cy + half), (cx - half)..(cx + half))?;
    chart
        .configure_mesh()
        .x_desc("east y (m)")
        .y_desc("north x (m)")
        .axis_desc_style((FONT, 16))
        .label_style((FONT, 13))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let flip = |(x, y): (f64, f64)| (y, x);
    if !circle.is_empty() {
        chart.draw_series(DashedLineSeries::new(
            circle.iter().copied().map(flip),
            6,
            6,
            LIGHT_GREY.stroke_width(1),
        ))?;
        entries.push(("reference circle".into(), LIGHT_GREY, true));
    }
    for (i, p) in r.usv_path.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let label = if i == 0 {
            "USV 1 (leader)".to_string()
        } else {
            format!("USV {}", i + 1)
        };
        chart.draw_series(LineSeries::new(
            p.xyz().map(|(x, y, _)| (y, x)),
            color.stroke_width(2),
        ))?;
        entries.push((label, color, false));
        if let Some((x, y, _)) = p.xyz().next() {
            chart.draw_series(std::iter::once(Circle::new((y, x), 4, color.filled())))?;
        }
    }
    chart.draw_series(DashedLineSeries::new(
        run.iter().copied().map(flip),
        8,
        5,
        BLACK.stroke_width(1),
    ))?;
    entries.push(("leader reference (run)".into(), BLACK, true));
    let uav = PALETTE[4];
    chart.draw_series(DashedLineSeries::new(
        r.uav_path.xyz().map(|(x, y, _)| (y, x)),
        4,
        3,
        uav.stroke_width(2),
    ))?;
    entries.push(("UAV (projected)".into(), uav, true));
    draw_legend(&right, &entries)?;
    root.present()?;
    Ok(())
}

fn trajectory_3d(r: &PlotRecorder, path: &Path, title: &str, reference: &Reference) -> Result<()> {
    // Plotters' 3-D chart: X = north, Y (vertical) = altitude, Z = east.
    let root = svg(path, (1000, 900))?;
    let (run, _) = reference_paths(r, reference);
    // Fewer points than the 2-D plots: the projection rounds to whole pixels, and thousands of
    // points a pixel apart draw a ragged line.
    let thin = |p: &Path3| {
        let step = p.p.len().div_ceil(THIN_3D).max(1);
        let last = p.p.len().saturating_sub(1);
        p.xyz()
            .enumerate()
            .filter(move |(i, _)| i % step == 0 || *i == last)
            .map(|(_, q)| q)
            .collect::<Vec<_>>()
    };
    let all = || {
        r.usv_path
            .iter()
            .flat_map(|p| p.xyz())
            .chain(r.uav_path.xyz())
    };
    let xr = padded_range(all().map(|p| p.0).chain(run.iter().map(|p| p.0)));
    let zr = padded_range(all().map(|p| p.1).chain(run.iter().map(|p| p.1)));
    let yr = padded_range(all().map(|p| p.2).chain([0.0]));
    let (x0, y0, z0) = (xr.start, yr.start, zr.start);
    let (x1, z1) = (xr.end, zr.end);
    let y1 = yr.end;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("Trajectories in 3-D (north, east, altitude): {title}"),
            (FONT, 22),
        )
        .margin(20)
        .build_cartesian_3d(xr, yr, zr)?;
    chart.with_projection(|mut p| {
        p.pitch = 0.35;
        p.yaw = 0.6;
        p.scale = 0.85;
        p.into_matrix()
    });
    chart
        .configure_axes()
        .light_grid_style(RGBColor(235, 235, 235))
        .max_light_lines(3)
        .draw()?;
    let style = (FONT, 16).into_font().color(&BLACK);
    chart.draw_series(
        [
            ("north x (m)", (x1, y0, z0)),
            ("altitude (m)", (x0, y1, z0)),
            ("east y (m)", (x0, y0, z1)),
        ]
        .into_iter()
        .map(|(s, p)| Text::new(s, p, style.clone())),
    )?;
    chart
        .draw_series(LineSeries::new(
            run.iter().map(|&(x, y)| (x, 0.0, y)),
            BLACK.stroke_width(1),
        ))?
        .label("leader reference")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    for (i, p) in r.usv_path.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let label = if i == 0 {
            "USV 1 (leader)".to_string()
        } else {
            format!("USV {}", i + 1)
        };
        chart
            .draw_series(LineSeries::new(
                thin(p).into_iter().map(|(x, y, _)| (x, 0.0, y)),
                color.stroke_width(2),
            ))?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    let uav = PALETTE[4];
    chart
        .draw_series(LineSeries::new(
            thin(&r.uav_path).into_iter().map(|(x, y, z)| (x, z, y)),
            uav.stroke_width(2),
        ))?
        .label("UAV")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], uav.stroke_width(2)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font((FONT, 14))
        .draw()?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_keeps_extremes_within_budget() {
        let steps: usize = 100_000;
        let bucket = steps.div_ceil(MAX_POINTS / 2);
        let mut s = Series::new(bucket, 2 * steps / bucket + 2);
        for i in 0..steps {
            let y = if i == 54_321 {
                10.0
            } else {
                (i as f64 * 0.01).sin()
            };
            s.push(i as f64, y);
        }
        s.flush();
        assert!(s.len() <= MAX_POINTS + 2, "{}", s.len());
        assert!(s.points().any(|(_, y)| y == 10.0));
        let ts: Vec<f64> = s.points().map(|p| p.0).collect();
        assert!(ts.windows(2).all(|w| w[0] <= w[1]));
    }

    #[test]
    fn path_keeps_first_and_last() {
        let mut p = Path3::new(7, 100);
        for i in 0..50 {
            p.push(i as f64, 0.0, 0.0);
        }
        p.push(f64::NAN, 0.0, 0.0);
        p.finish();
        let xs: Vec<f64> = p.xyz().map(|q| q.0).collect();
        assert_eq!(xs.first(), Some(&0.0));
        assert_eq!(xs.last(), Some(&49.0));
    }

    #[test]
    fn padded_range_handles_degenerate_input() {
        assert_eq!(padded_range(std::iter::empty()), -1.0..1.0);
        let r = padded_range([2.0, 2.0, f64::NAN].into_iter());
        assert!(r.start < 2.0 && r.end > 2.0);
    }
}
