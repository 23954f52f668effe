//! # experiment: the offline experiment of the UAV-USV formation
//!
//! The formation controller (`controller::Formation`, built from
//! `FormationConfig::paper(profile, case)`) flies the simulated plant of `sitl-plant`
//! (`PaperScenario`, optionally with every USV placed `--initial-error` metres from its desired
//! point) through `controller::experiment::run`. The bridge binary embeds it as
//! `bridge simulate` ([`SimulateArgs`], [`simulate`]). Each run writes into its directory:
//!
//! * `metrics.json`: `controller::metrics::Metrics` (plus `run` and `seed`), pretty-printed;
//! * `timeseries.csv`: one row per step, the columns of `controller::record` (see [`csv`]);
//! * the SVG plots of [`plots`]: `uav_error.svg`, `usv_error.svg`, `usv_error_log.svg`,
//!   `estimates.svg`, `trajectory_2d.svg`, `trajectory_3d.svg`, `uav_force.svg`.
//!
//! `--all` runs the three cases in both profiles (`case{c}-{profile}/`, saturation as given)
//! and the initial-error sweep 1, 5, 20, 100 m of Case 1 in both profiles with saturation off
//! (`sweep-{profile}-e{E}/`), the same sweep sampled at 1 ms for at most 10 s
//! (`sweep-{profile}-e{E}-dt1ms/`), and Case 1 with the limits on in both profiles
//! (`case1-{profile}-saturated/`), then writes `summary.json` (every run's metrics, in that
//! order) and `summary.md` (a table of the key figures).
//!
//! `--scenario random --seed K` flies the paper's experiment with its uncertain quantities
//! drawn from K ([`draw`]); `--monte-carlo N` flies N of them on all cores and writes
//! `montecarlo.json` and histograms ([`montecarlo`]).
//!
//! Layout, one concept per module:
//!
//! * [`args`]: the command line ([`SimulateArgs`]) and its value checks.
//! * [`plan`]: the runs an invocation asks for ([`RunSpec`], [`plan::plan`]).
//! * [`run`]: one run (plant, controller, outputs) and the runs of `--all` in parallel.
//! * [`csv`]: the run's `timeseries.csv`.
//! * [`plots`]: the SVG plots (decimated series, shared styling, one file per figure kind).
//! * [`summary`]: `summary.md`, the table of the key figures.
//! * [`draw`]: the random scenario drawn from a seed, and the Monte-Carlo's run seeds.
//! * [`montecarlo`]: `--monte-carlo`: the runs, the claims as distributions, the histograms.
//!
//! Every run is deterministic given its spec (seed included) and independent of the others,
//! so running them in parallel does not change any output.

pub mod args;
pub mod csv;
pub mod draw;
pub mod montecarlo;
pub mod plan;
pub mod plots;
pub mod run;
pub mod summary;

use std::fs;
use std::time::Instant;

use anyhow::{Context, Result};

pub use args::SimulateArgs;
pub use plan::RunSpec;

/// Entry point of `bridge simulate`: one run into `--out`, or with `--all` every run of
/// [`plan::plan`] into its directory under `--out`, then the summaries; or the Monte-Carlo
/// of `--monte-carlo`.
pub fn simulate(args: &SimulateArgs) -> Result<()> {
    plan::step_count(args.dt, args.duration)?;
    if let Some(n) = args.monte_carlo {
        let r = montecarlo::simulate(args, n)?;
        eprintln!(
            "{} runs in {:.2} s ({:.0} runs/s on {} threads) -> {}",
            r.runs,
            r.wall_s,
            r.runs_per_s,
            r.threads,
            args.out.join("montecarlo.json").display()
        );
        return Ok(());
    }
    let runs = plan::plan(args)?;
    let started = Instant::now();
    if !args.all {
        for spec in &runs {
            let m = run::run_one(spec)?;
            eprintln!(
                "{}: {} steps in {:.2} s -> {}",
                spec.title(),
                m.samples,
                started.elapsed().as_secs_f64(),
                spec.out.display()
            );
        }
        return Ok(());
    }
    fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let results = run::run_parallel(&runs)?;
    summary::write(&args.out, &runs, &results)?;
    eprintln!(
        "{} runs in {:.1} s -> {}",
        runs.len(),
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(())
}
