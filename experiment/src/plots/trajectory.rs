//! The trajectories: top view (`trajectory_2d.svg`, equal scales) and 3-D
//! (`trajectory_3d.svg`), with the leader's reference.

use std::path::Path;

use anyhow::Result;
use controller::reference::Reference;
use plotters::prelude::*;

use super::series::Path3;
use super::style::{
    draw_legend, padded_range, svg, tick, usv_color, usv_label, with_legend_column, Dash, Entry,
    DASH, FONT, LEGEND_W, LIGHT_GREY, PALETTE,
};
use super::PlotRecorder;

/// Points per path in the 3-D plot.
const THIN_3D: usize = 600;
/// Dash of the reference circle.
const CIRCLE_DASH: Dash = (6, 6);
/// Dash of the UAV's projected path.
const UAV_DASH: Dash = (4, 3);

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

pub fn trajectory_2d(
    r: &PlotRecorder,
    path: &Path,
    title: &str,
    reference: &Reference,
) -> Result<()> {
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
    let mut entries = Vec::new();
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
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .draw()?;
    let flip = |(x, y): (f64, f64)| (y, x);
    if !circle.is_empty() {
        chart.draw_series(DashedLineSeries::new(
            circle.iter().copied().map(flip),
            CIRCLE_DASH.0,
            CIRCLE_DASH.1,
            LIGHT_GREY.stroke_width(1),
        ))?;
        entries.push(Entry::new(
            "reference circle",
            LIGHT_GREY,
            Some(CIRCLE_DASH),
        ));
    }
    for (i, p) in r.usv_path.iter().enumerate() {
        let color = usv_color(i);
        let label = usv_label(i);
        chart.draw_series(LineSeries::new(
            p.xyz().map(|(x, y, _)| (y, x)),
            color.stroke_width(2),
        ))?;
        entries.push(Entry::new(label, color, None));
        if let Some((x, y, _)) = p.xyz().next() {
            chart.draw_series(std::iter::once(Circle::new((y, x), 4, color.filled())))?;
        }
    }
    chart.draw_series(DashedLineSeries::new(
        run.iter().copied().map(flip),
        DASH.0,
        DASH.1,
        BLACK.stroke_width(1),
    ))?;
    entries.push(Entry::new("leader reference (run)", BLACK, Some(DASH)));
    let uav = PALETTE[4];
    chart.draw_series(DashedLineSeries::new(
        r.uav_path.xyz().map(|(x, y, _)| (y, x)),
        UAV_DASH.0,
        UAV_DASH.1,
        uav.stroke_width(2),
    ))?;
    entries.push(Entry::new("UAV (projected)", uav, Some(UAV_DASH)));
    draw_legend(&right, &entries)?;
    root.present()?;
    Ok(())
}

pub fn trajectory_3d(
    r: &PlotRecorder,
    path: &Path,
    title: &str,
    reference: &Reference,
) -> Result<()> {
    // Plotters' 3-D chart: X = north, Y (vertical) = altitude, Z = east.
    let root = svg(path, (1000, 900))?;
    let (run, _) = reference_paths(r, reference);
    // Fewer points than the 2-D plots: the projection rounds to whole pixels, and thousands of
    // points a pixel apart draw a ragged line.
    let thin = |p: &Path3| {
        let step = p.len().div_ceil(THIN_3D).max(1);
        let last = p.len().saturating_sub(1);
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
        .x_formatter(&tick)
        .y_formatter(&tick)
        .z_formatter(&tick)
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
        let color = usv_color(i);
        let label = usv_label(i);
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
