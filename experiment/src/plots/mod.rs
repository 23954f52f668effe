//! The run's SVG plots (plotters), from series recorded online and decimated.
//!
//! Layout, one figure kind per file:
//!
//! * [`series`]: the decimated data (bucket min/max time series, strided paths).
//! * [`style`]: what every figure shares: palette, lines and legends, the time-series panel,
//!   axis ranges and tick labels, the USVs' labels (`USV 1 (leader)`, `USV 2`, ...: numbered
//!   from 1 as in the paper and the CSV).
//! * [`errors`]: `uav_error.svg`, `usv_error.svg`, `usv_error_log.svg`: each over the whole run
//!   and, beside or below it, over the first [`ZOOM_S`] seconds, where the transient is.
//! * [`estimates`]: `estimates.svg` (the efficiency rho and the forces c, d in separate
//!   panels: they have different units), `uav_force.svg`.
//! * [`trajectory`]: `trajectory_2d.svg` (top view), `trajectory_3d.svg`.
//! * [`compare`]: recorded against replayed traces (`bridge replay`'s `commands.svg`).
//! * [`histogram`]: values over runs (the Monte-Carlo's `hist_*.svg`).
//!
//! At most [`MAX_POINTS`] points per series: the SVGs stay small whatever the run's length.

mod compare;
mod errors;
mod estimates;
mod histogram;
mod series;
mod style;
mod trajectory;

pub use compare::{compare, Compared};
pub use histogram::{histogram, HistogramGroup};

use std::path::Path;

use anyhow::{Context, Result};
use controller::experiment::Sample;
use controller::reference::Reference;

pub use series::{Path3, Series};

/// Largest number of points kept per series.
pub const MAX_POINTS: usize = 3000;

/// Floor of the log plot of the USV errors (m).
pub const LOG_FLOOR: f64 = 1e-6;

/// Length of the zoomed panels of the error plots (s): the transient of the paper's scenario
/// lasts about 3 s of the 30 s run.
pub const ZOOM_S: f64 = 5.0;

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
            ("uav_error.svg", errors::uav_error),
            ("usv_error.svg", errors::usv_error_linear),
            ("usv_error_log.svg", errors::usv_error_log),
            ("estimates.svg", estimates::estimates),
            ("trajectory_2d.svg", trajectory::trajectory_2d),
            ("trajectory_3d.svg", trajectory::trajectory_3d),
            ("uav_force.svg", estimates::uav_force),
        ];
        for (name, f) in files {
            let path = dir.join(name);
            f(&self, &path, title, reference)
                .with_context(|| format!("drawing {}", path.display()))?;
        }
        Ok(())
    }

    /// The whole run's time axis.
    fn time_range(&self) -> std::ops::Range<f64> {
        0.0..self.t_end.max(1e-3)
    }

    /// The zoomed panels' time axis: the first [`ZOOM_S`] seconds (the whole run if shorter).
    fn zoom_range(&self) -> std::ops::Range<f64> {
        0.0..self.t_end.clamp(1e-3, ZOOM_S)
    }
}

type PlotFn = fn(&PlotRecorder, &Path, &str, &Reference) -> Result<()>;
