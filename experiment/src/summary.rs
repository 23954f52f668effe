//! `summary.json` (every run's `metrics.json`, in plan order) and `summary.md` (a table of the
//! key figures) of `--all`.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Result;
use controller::metrics::Metrics;

use crate::plan::{profile_name, RunSpec};
use crate::run::{metrics_out, write_file, MetricsOut};

/// Writes `dir/summary.json` and `dir/summary.md` of `runs` and their `results` (same order).
pub fn write(dir: &Path, runs: &[RunSpec], results: &[Metrics]) -> Result<()> {
    let summary: Vec<MetricsOut<'_>> = runs
        .iter()
        .zip(results)
        .map(|(spec, m)| metrics_out(spec, m))
        .collect();
    let json = serde_json::to_string_pretty(&summary)?;
    write_file(&dir.join("summary.json"), json.as_bytes())?;
    write_file(&dir.join("summary.md"), markdown(runs, results).as_bytes())
}

fn fmt_opt(v: Option<f64>) -> String {
    v.map_or_else(|| "—".to_string(), fmt_num)
}

fn fmt_num(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e4).contains(&a) {
        format!("{v:.2e}")
    } else {
        format!("{v:.4}")
            .trim_end_matches('0')
            .trim_end_matches('.')
            .to_string()
    }
}

fn fmt3(v: [f64; 3]) -> String {
    format!("{} / {} / {}", fmt_num(v[0]), fmt_num(v[1]), fmt_num(v[2]))
}

fn fmt3_opt(v: [Option<f64>; 3]) -> String {
    format!("{} / {} / {}", fmt_opt(v[0]), fmt_opt(v[1]), fmt_opt(v[2]))
}

/// The markdown table of the key figures of every run.
pub fn markdown(runs: &[RunSpec], results: &[Metrics]) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Experiment summary\n");
    if let Some(r) = runs.first() {
        let _ = writeln!(
            s,
            "Scenario `{}`, dt = {} s, duration = {} s, seed {}. USV figures are over the worst \
             vehicle; UAV figures per axis x / y / z. A settle time is the time after which the \
             error stays below the threshold (— if it does not). Definitions: \
             `controller::metrics`.\n",
            r.scenario.name(),
            r.dt,
            r.duration,
            r.seed
        );
    }
    let _ = writeln!(s, "## USV formation\n");
    let _ = writeln!(
        s,
        "| run | case | profile | sat | E0 (m) | non-finite | settle 0.05 m (s) | settle 0.01 m (s) \
         | settle 0.001 m (s) | steady mean (m) | steady max (m) | rebound (m) | peak force (N) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for (r, m) in runs.iter().zip(results) {
        let u = &m.usv;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.name,
            m.case,
            profile_name(r.profile),
            if m.saturation { "on" } else { "off" },
            fmt_opt(m.initial_error_m),
            m.nonfinite,
            fmt_opt(u.settle_time_s.m0_05),
            fmt_opt(u.settle_time_s.m0_01),
            fmt_opt(u.settle_time_s.m0_001),
            fmt_opt(u.steady_state_mean_m),
            fmt_opt(u.steady_state_max_m),
            fmt_num(u.rebound_m),
            fmt_num(u.peak_force_n),
        );
    }
    let _ = writeln!(s, "\n## UAV\n");
    let _ = writeln!(
        s,
        "| run | max abs(e)/p | max abs(eps)/p | violations (clips) | samples e outside | settle (s) \
         | steady max (m) | min altitude (m) | final rho_hat | final c_hat + d_hat (N) \
         | force TV (N) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
    for (r, m) in runs.iter().zip(results) {
        let u = &m.uav;
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            r.name,
            fmt3(u.max_ratio_e),
            fmt3(u.max_ratio_eps),
            u.funnel_violations,
            u.samples_e_outside,
            fmt3_opt(u.settle_time_s),
            fmt3_opt(u.steady_state_max_m),
            fmt_opt(u.min_altitude_m),
            fmt3(u.final_.rho_hat),
            fmt3(u.final_.c_plus_d_hat),
            fmt3(u.force_total_variation_n),
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn number_format() {
        assert_eq!(fmt_num(0.0), "0");
        assert_eq!(fmt_num(1.5), "1.5");
        assert_eq!(fmt_num(2.0e-5), "2.00e-5");
        assert_eq!(fmt_opt(None), "—");
    }
}
