//! The error plots: the UAV's error in its funnel, the USVs' formation error (linear and log).
//! Each shows the whole run and the first [`ZOOM_S`](super::ZOOM_S) seconds: on a 30-s axis the
//! ~3-s transient is a few pixels wide.

use std::ops::Range;
use std::path::Path;

use anyhow::Result;
use controller::reference::Reference;
use plotters::prelude::*;

use super::style::{
    neg, padded_range, panel, svg, usv_color, usv_label, within, Dash, Line, AXES, AXIS_LETTERS,
    FONT, GREY, PALETTE,
};
use super::{PlotRecorder, LOG_FLOOR};

/// The settle thresholds of the metrics (m), each with its own colour and dash so that the
/// three lines of the log plot are told apart.
const THRESHOLDS: [(f64, RGBColor, Dash); 3] = [
    (0.05, BLACK, (10, 4)),
    (0.01, GREY, (5, 4)),
    (0.001, RGBColor(188, 189, 34), (2, 3)),
];

fn window_caption(r: &PlotRecorder, window: &Range<f64>) -> String {
    if window.end < r.time_range().end {
        format!("first {} s", window.end)
    } else {
        "whole run".to_string()
    }
}

/// 3 rows (axes x, y, z) by 2 columns (whole run, zoom).
pub fn uav_error(r: &PlotRecorder, path: &Path, title: &str, _: &Reference) -> Result<()> {
    let root = svg(path, (1800, 1000))?;
    let root = root.titled(
        &format!("UAV tracking error and funnel: {title}"),
        (FONT, 24),
    )?;
    let panels = root.split_evenly((3, 2));
    for (j, area) in panels.iter().enumerate() {
        let k = j / 2;
        let window = if j % 2 == 0 {
            r.time_range()
        } else {
            r.zoom_range()
        };
        let e = || within(&window, r.e[k].points());
        let funnel = || within(&window, r.funnel[k].points());
        let evolution = || within(&window, r.path[k].points());
        let y = padded_range(
            e().chain(funnel())
                .chain(neg(funnel()))
                .chain(evolution())
                .map(|p| p.1),
        );
        let a = AXIS_LETTERS[k];
        let lines = vec![
            Line::new(format!("e_{a}"), PALETTE[0], e()),
            Line::new(format!("funnel +-p_{a}"), PALETTE[3], funnel()),
            Line::new("", PALETTE[3], neg(funnel())).unlabelled(),
            Line::new(format!("evolution path Y_{a}"), PALETTE[2], evolution()).dashed(),
        ];
        panel(
            area,
            &format!("axis {}, {}", AXES[k], window_caption(r, &window)),
            window.clone(),
            y,
            &format!("e_{a} (m)"),
            None,
            lines,
        )?;
    }
    root.present()?;
    Ok(())
}

fn usv_lines<'a>(r: &'a PlotRecorder, window: &Range<f64>, floor: Option<f64>) -> Vec<Line<'a>> {
    r.usv_err
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let pts =
                within(window, s.points()).map(move |(t, y)| (t, floor.map_or(y, |f| y.max(f))));
            Line::new(usv_label(i), usv_color(i), pts)
        })
        .collect()
}

fn threshold(window: &Range<f64>, (value, color, dash): (f64, RGBColor, Dash)) -> Line<'static> {
    Line::new(
        format!("{value} m"),
        color,
        [(window.start, value), (window.end, value)].into_iter(),
    )
    .dash(dash)
}

/// The two windows of a USV plot, whole run above, zoom below.
fn windows(r: &PlotRecorder) -> [Range<f64>; 2] {
    [r.time_range(), r.zoom_range()]
}

pub fn usv_error_linear(r: &PlotRecorder, path: &Path, title: &str, _: &Reference) -> Result<()> {
    let root = svg(path, (1100, 1000))?;
    let root = root.titled(&format!("USV formation error |e_p|: {title}"), (FONT, 24))?;
    let panels = root.split_evenly((2, 1));
    for (area, window) in panels.iter().zip(windows(r)) {
        let y = padded_range(
            r.usv_err
                .iter()
                .flat_map(|s| within(&window, s.points()).map(|p| p.1))
                .chain([0.0, THRESHOLDS[0].0]),
        );
        let mut lines = usv_lines(r, &window, None);
        lines.push(threshold(&window, THRESHOLDS[0]));
        panel(
            area,
            &window_caption(r, &window),
            window.clone(),
            y,
            "|e_p| (m)",
            None,
            lines,
        )?;
    }
    root.present()?;
    Ok(())
}

pub fn usv_error_log(r: &PlotRecorder, path: &Path, title: &str, _: &Reference) -> Result<()> {
    let root = svg(path, (1100, 1000))?;
    let root = root.titled(
        &format!("USV formation error |e_p| (log, floor {LOG_FLOOR:e} m): {title}"),
        (FONT, 24),
    )?;
    let hi = r
        .usv_err
        .iter()
        .flat_map(|s| s.points().map(|p| p.1))
        .filter(|v| v.is_finite())
        .fold(0.1f64, f64::max);
    let panels = root.split_evenly((2, 1));
    for (area, window) in panels.iter().zip(windows(r)) {
        let mut lines = usv_lines(r, &window, Some(LOG_FLOOR));
        for th in THRESHOLDS {
            lines.push(threshold(&window, th));
        }
        panel(
            area,
            &window_caption(r, &window),
            window.clone(),
            (LOG_FLOOR * 0.5..hi * 2.0).log_scale(),
            "|e_p| (m)",
            Some(&|v: &f64| format!("{v:.0e}")),
            lines,
        )?;
    }
    root.present()?;
    Ok(())
}
