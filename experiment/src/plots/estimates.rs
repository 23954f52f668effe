//! The UAV's fault estimates against the plant's truth, and its force command.
//!
//! The efficiency rho is dimensionless and the bias c and disturbance d are forces, so each axis
//! has two panels: rho on the left, c and d (N) on the right.

use std::path::Path;

use anyhow::Result;
use controller::reference::Reference;

use super::style::{padded_range, panel, svg, Line, AXES, AXIS_LETTERS, FONT, PALETTE};
use super::PlotRecorder;

/// 3 rows (axes x, y, z) by 2 columns (rho; c and d).
pub fn estimates(r: &PlotRecorder, path: &Path, title: &str, _: &Reference) -> Result<()> {
    let root = svg(path, (1800, 1000))?;
    let root = root.titled(&format!("UAV fault estimates: {title}"), (FONT, 24))?;
    let panels = root.split_evenly((3, 2));
    for (j, area) in panels.iter().enumerate() {
        let k = j / 2;
        let a = AXIS_LETTERS[k];
        let (series, lines, y_desc, what) = if j % 2 == 0 {
            (
                vec![&r.rho_hat[k], &r.true_rho[k]],
                vec![
                    Line::new(format!("rho_hat_{a}"), PALETTE[0], r.rho_hat[k].points()),
                    Line::new(format!("true rho_{a}"), PALETTE[0], r.true_rho[k].points()).dashed(),
                ],
                format!("rho_{a} (1)"),
                "efficiency",
            )
        } else {
            (
                vec![&r.c_hat[k], &r.d_hat[k], &r.c_plus_d[k], &r.true_c[k]],
                vec![
                    Line::new(format!("c_hat_{a}"), PALETTE[1], r.c_hat[k].points()),
                    Line::new(format!("d_hat_{a}"), PALETTE[2], r.d_hat[k].points()),
                    Line::new(
                        format!("c_hat_{a} + d_hat_{a}"),
                        PALETTE[4],
                        r.c_plus_d[k].points(),
                    ),
                    Line::new(format!("true c_{a}"), PALETTE[1], r.true_c[k].points()).dashed(),
                ],
                format!("c_{a}, d_{a} (N)"),
                "bias and disturbance",
            )
        };
        let y = padded_range(series.into_iter().flat_map(|s| s.points().map(|p| p.1)));
        panel(
            area,
            &format!("axis {}: {what}", AXES[k]),
            r.time_range(),
            y,
            &y_desc,
            None,
            lines,
        )?;
    }
    root.present()?;
    Ok(())
}

pub fn uav_force(r: &PlotRecorder, path: &Path, title: &str, _: &Reference) -> Result<()> {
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
            r.time_range(),
            y,
            &format!("F_{a} (N)"),
            None,
            lines,
        )?;
    }
    root.present()?;
    Ok(())
}
