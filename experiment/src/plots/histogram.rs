//! A histogram of values over runs (the Monte-Carlo's figures): one or more groups on the
//! same bins, drawn as translucent bars over each other, with the shared legend.

use std::path::Path;

use anyhow::Result;
use plotters::prelude::*;

use super::style::{
    draw_legend, padded_range, svg, tick, with_legend_column, Entry, FONT, PALETTE,
};

/// One group of values (a colour of the palette, a legend label).
pub struct HistogramGroup {
    pub label: String,
    pub color: usize,
    pub values: Vec<f64>,
}

impl HistogramGroup {
    pub fn new(label: impl Into<String>, color: usize, values: Vec<f64>) -> Self {
        Self {
            label: label.into(),
            color,
            values,
        }
    }
}

/// Counts of `values` in `bins` equal bins over `range` (the last bin closed).
pub fn bin_counts(values: &[f64], range: &std::ops::Range<f64>, bins: usize) -> Vec<u64> {
    let mut counts = vec![0u64; bins.max(1)];
    let width = (range.end - range.start) / counts.len() as f64;
    for v in values.iter().filter(|v| v.is_finite()) {
        let k = ((v - range.start) / width).floor();
        if k >= 0.0 {
            let k = (k as usize).min(counts.len() - 1);
            counts[k] += 1;
        }
    }
    counts
}

/// Writes the histogram of `groups` to `path`: `bins` bins over the range of all values
/// (finite ones; the legend gives each group's count).
pub fn histogram(
    path: &Path,
    title: &str,
    x_desc: &str,
    groups: &[HistogramGroup],
    bins: usize,
) -> Result<()> {
    let range = padded_range(groups.iter().flat_map(|g| g.values.iter().copied()));
    let counts: Vec<Vec<u64>> = groups
        .iter()
        .map(|g| bin_counts(&g.values, &range, bins))
        .collect();
    let top = counts.iter().flatten().copied().max().unwrap_or(0).max(1);
    let root = svg(path, (1000, 500))?;
    let (left, right) = with_legend_column(&root);
    let mut chart = ChartBuilder::on(&left)
        .caption(title, (FONT, 20))
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(75)
        .build_cartesian_2d(range.clone(), 0.0..(top as f64 * 1.05))?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc("runs")
        .axis_desc_style((FONT, 16))
        .label_style((FONT, 13))
        .light_line_style(RGBColor(240, 240, 240))
        .x_label_formatter(&tick)
        .y_label_formatter(&tick)
        .draw()?;
    let width = (range.end - range.start) / bins.max(1) as f64;
    let mut entries = Vec::new();
    for (g, c) in groups.iter().zip(&counts) {
        let color = PALETTE[g.color % PALETTE.len()];
        chart.draw_series(c.iter().enumerate().filter(|(_, n)| **n > 0).map(|(k, n)| {
            let x0 = range.start + k as f64 * width;
            Rectangle::new(
                [(x0, 0.0), (x0 + width, *n as f64)],
                color.mix(0.45).filled(),
            )
        }))?;
        let finite = g.values.iter().filter(|v| v.is_finite()).count();
        entries.push(Entry::new(format!("{} ({finite})", g.label), color, None));
    }
    draw_legend(&right, &entries)?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bins_count_every_finite_value_once() {
        let v = [0.0, 0.5, 0.99, 1.0, 2.0, f64::NAN, -1.0];
        let c = bin_counts(&v, &(0.0..2.0), 2);
        // -1 is below the range, NaN skipped, 2.0 falls in the closed last bin.
        assert_eq!(c, vec![3, 2]);
    }
}
