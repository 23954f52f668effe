//! One run: the scenario's plant, the formation controller, the closed loop, and the run's
//! outputs (`metrics.json`, `timeseries.csv`, the plots); and the runs of `--all` in parallel.

use std::fs;
use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use controller::experiment::{self, FormationPlant};
use controller::metrics::{Metrics, MetricsAccumulator, RunInfo};
use controller::reference::Reference;
use controller::{Formation, FormationConfig};
use rayon::prelude::*;
use sitl_plant::{LoopWorld, PaperScenario, World};

use crate::args::ScenarioArg;
use crate::csv::TimeseriesWriter;
use crate::draw::ScenarioDraw;
use crate::plan::{step_count, RunSpec};
use crate::plots::PlotRecorder;

/// Runs every spec on rayon's pool (one task per run); the results in spec order.
///
/// Each run builds its own plant and controller from its spec and writes only into its own
/// directory, so the order in which the pool runs them changes nothing but the log's order.
pub fn run_parallel(runs: &[RunSpec]) -> Result<Vec<Metrics>> {
    let results: Vec<Result<Metrics>> = runs
        .par_iter()
        .map(|spec| {
            let t0 = Instant::now();
            let r = run_one(spec);
            match &r {
                Ok(_) => eprintln!(
                    "{:<22} {:.2} s  ({})",
                    spec.name,
                    t0.elapsed().as_secs_f64(),
                    spec.title()
                ),
                Err(e) => eprintln!("{:<22} failed: {e:#}", spec.name),
            }
            r
        })
        .collect();
    runs.iter()
        .zip(results)
        .map(|(spec, r)| r.with_context(|| format!("run {}", spec.name)))
        .collect()
}

pub(crate) fn write_file(path: &Path, data: &[u8]) -> Result<()> {
    fs::write(path, data).with_context(|| format!("writing {}", path.display()))
}

/// The metrics as written to `metrics.json`: the run's name and seed added after them.
#[derive(serde::Serialize)]
pub(crate) struct MetricsOut<'a> {
    #[serde(flatten)]
    metrics: &'a Metrics,
    #[serde(skip_serializing_if = "str::is_empty")]
    run: &'a str,
    seed: u64,
}

pub(crate) fn metrics_out<'a>(spec: &'a RunSpec, m: &'a Metrics) -> MetricsOut<'a> {
    MetricsOut {
        metrics: m,
        run: &spec.name,
        seed: spec.seed,
    }
}

/// A run ready to fly: the plant and the controller at t = 0, what the metrics need.
pub struct Flight {
    pub plant: World,
    pub formation: Formation,
    pub info: RunInfo,
    pub reference: Reference,
    pub steps: usize,
    /// The random scenario's draw (`None` for the paper scenario).
    pub draw: Option<ScenarioDraw>,
}

/// Builds the plant and the controller of `spec` (the random scenario drawn from its seed).
pub fn prepare(spec: &RunSpec) -> Result<Flight> {
    let steps = step_count(spec.dt, spec.duration)?;
    let mut config = FormationConfig::paper(spec.profile, spec.case);
    config.saturation = spec.saturation;
    let reference = config.reference.clone();

    let mut scenario = match (spec.scenario, spec.initial_error_m) {
        (ScenarioArg::Paper | ScenarioArg::Random, None) => PaperScenario::paper(spec.seed),
        (ScenarioArg::Paper, Some(e)) => PaperScenario::with_initial_error(spec.seed, e),
        (ScenarioArg::Random, Some(_)) => {
            bail!("--initial-error is drawn in the random scenario; leave it out")
        }
    };
    // Place the initial error against the controller's own offsets and reference.
    scenario.offsets.clone_from(&config.offsets);
    scenario.reference0 = reference.sample(0.0).p;
    let draw = (spec.scenario == ScenarioArg::Random)
        .then(|| ScenarioDraw::new(spec.seed, scenario.usv_starts.len()));
    if let Some(d) = &draw {
        d.apply(&mut scenario);
    }
    let plant = scenario.build();

    let info = RunInfo::new(
        spec.scenario.name(),
        &config,
        spec.dt,
        spec.duration,
        spec.initial_error_m,
    );
    let formation = Formation::new(config).context("building the formation controller")?;
    let n = plant.usv_count();
    if n != formation.usv_count() {
        bail!(
            "the plant has {n} USVs but the controller {} offsets",
            formation.usv_count()
        );
    }
    Ok(Flight {
        plant,
        formation,
        info,
        reference,
        steps,
        draw,
    })
}

/// Flies `spec` keeping only its metrics (no time series, no file): a Monte-Carlo run. Also
/// returns the random scenario's draw.
pub fn run_metrics(spec: &RunSpec) -> Result<(Metrics, Option<ScenarioDraw>)> {
    let Flight {
        plant,
        mut formation,
        info,
        steps,
        draw,
        ..
    } = prepare(spec)?;
    let mut acc = MetricsAccumulator::new(info);
    let mut plant = LoopWorld::new(plant);
    experiment::run(&mut plant, &mut formation, spec.dt, steps, |s| acc.push(s));
    Ok((acc.finish(), draw))
}

/// Runs one experiment and writes its outputs into `spec.out`.
pub fn run_one(spec: &RunSpec) -> Result<Metrics> {
    let Flight {
        plant,
        mut formation,
        info,
        reference,
        steps,
        ..
    } = prepare(spec)?;
    fs::create_dir_all(&spec.out).with_context(|| format!("creating {}", spec.out.display()))?;
    let n = plant.usv_count();

    let csv_path = spec.out.join("timeseries.csv");
    let mut csv = TimeseriesWriter::create(&csv_path, n)
        .with_context(|| format!("creating {}", csv_path.display()))?;
    let mut acc = MetricsAccumulator::new(info);
    let mut recorder = PlotRecorder::new(n, steps);
    let mut plant = LoopWorld::new(plant);
    // The observer cannot return an error: keep the first and stop writing.
    let mut io_error = None;
    experiment::run(&mut plant, &mut formation, spec.dt, steps, |s| {
        acc.push(s);
        recorder.push(s);
        if io_error.is_none() {
            if let Err(e) = csv.write(s) {
                io_error = Some(e);
            }
        }
    });
    if let Some(e) = io_error {
        return Err(e).with_context(|| format!("writing {}", csv_path.display()));
    }
    let rows = csv
        .finish()
        .with_context(|| format!("writing {}", csv_path.display()))?;
    debug_assert_eq!(rows, steps as u64);

    let metrics = acc.finish();
    let json = serde_json::to_string_pretty(&metrics_out(spec, &metrics))?;
    write_file(&spec.out.join("metrics.json"), json.as_bytes())?;
    recorder.render(&spec.out, &spec.title(), &reference)?;
    Ok(metrics)
}
