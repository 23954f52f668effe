//! Two traces per panel, one over the other: what was recorded against what a replay
//! computed (`bridge replay`'s `commands.svg`).

use std::path::Path;

use anyhow::Result;

use super::style::{padded_range, panel, svg, Line, FONT, PALETTE};

/// One panel: the recorded and the replayed trace of one quantity, (t, value) each.
pub struct Compared {
    pub caption: String,
    pub y_desc: String,
    pub recorded: Vec<(f64, f64)>,
    pub replayed: Vec<(f64, f64)>,
}

/// The panels in one column, recorded solid, replayed dashed; `replayed_label` names the
/// replayed trace (e.g. "paper law, replayed").
pub fn compare(path: &Path, title: &str, replayed_label: &str, panels: &[Compared]) -> Result<()> {
    let rows = panels.len().max(1);
    let root = svg(path, (1100, 300 * rows as u32 + 60))?;
    let root = root.titled(title, (FONT, 24))?;
    let areas = root.split_evenly((rows, 1));
    for (area, p) in areas.iter().zip(panels) {
        let t = p.recorded.iter().chain(&p.replayed).map(|q| q.0);
        let (t0, t1) = t.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
        let x = if t0 < t1 { t0..t1 } else { 0.0..1.0 };
        let y = padded_range(p.recorded.iter().chain(&p.replayed).map(|q| q.1));
        let lines = vec![
            Line::new("recorded", PALETTE[0], p.recorded.iter().copied()),
            Line::new(replayed_label, PALETTE[1], p.replayed.iter().copied()).dashed(),
        ];
        panel(area, &p.caption, x, y, &p.y_desc, None, lines)?;
    }
    root.present()?;
    Ok(())
}
