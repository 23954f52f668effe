//! `bridge scenarios`: the formation's field envelope as distributions, a Monte-Carlo of
//! generated missions flown by the bridge's own control loop against the plant's autopilot
//! double, without sockets, deterministic and lock-step.
//!
//! ```text
//! bridge scenarios --count N --seed S --out DIR [--jobs J] [--config FILE] [--sea rig|calm] [--detour]
//! bridge scenarios --seed S --only K --out DIR      # scenario K of that suite alone
//! bridge scenarios ... --duration S                # each mission flown for at most S s
//! ```
//!
//! Writes `DIR/scenarios.json` (each scenario's definition, the command that reruns it, and
//! its figures, its refusal or its failure) and `DIR/summary.json` (each figure's
//! distribution, the fraction meeting each target, the refusals by reason). The same seed
//! gives the same bytes, whatever `--jobs`.
//!
//! Layout, one concept per file:
//!
//! * `rng.rs`: the seeded random numbers (SplitMix64), one stream per scenario;
//! * `generate.rs`: the generator of missions ([`generate::ScenarioDef`]): references,
//!   axes, formations, speeds, changes, losses, starts;
//! * `admit.rs`: the bridge's own checks of a mission and its changes, and the refusals by
//!   reason;
//! * `rig.rs`: the plant and the bridge's registry, streams, failsafe and control loop on
//!   one synthetic clock;
//! * `fly.rs`: one scenario flown as the service flies a mission (preparation, run, the
//!   housekeeping with `on_lost = continue`, the events);
//! * `measure.rs`: what a flight measures ([`measure::Figures`]) and how;
//! * `summary.rs`: the distributions and the targets over the suite;
//! * here: the command, the suite on a pool of threads, the files.

pub mod admit;
pub mod fly;
pub mod generate;
pub mod measure;
mod rig;
mod rng;
pub mod summary;

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::Config;
use admit::Refusal;
use generate::{Bounds, ScenarioDef};
use measure::Figures;
use summary::Summary;

/// The rig's configuration (`config/ardupilot-sitl.toml`), built in.
const RIG_TOML: &str = include_str!("../../../config/ardupilot-sitl.toml");
const RIG_PATH: &str = "config/ardupilot-sitl.toml";

/// `bridge scenarios` arguments.
#[derive(Debug, Clone, clap::Args)]
pub struct ScenarioArgs {
    /// Scenarios to generate (0 .. N-1).
    #[arg(long, default_value_t = 200)]
    pub count: u64,
    /// The suite's seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Run scenario K of the suite alone.
    #[arg(long)]
    pub only: Option<u64>,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Threads (default: the machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// The bridge's configuration (default: config/ardupilot-sitl.toml, built in).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Fly each mission for at most this long (s of mission time; default: the scenario's
    /// own duration). Its definition is otherwise the same; events after it do not happen.
    #[arg(long)]
    pub duration: Option<f64>,
    /// The plant's sea: `rig` (the ArduPilot rig's waves, drift and sliding hulls) or
    /// `calm`.
    #[arg(long, value_enum, default_value_t = Sea::Rig)]
    pub sea: Sea,
    /// Fly with `[controller] detour = true` (the slots go round a boat out of the
    /// formation), whatever the configuration says.
    #[arg(long)]
    pub detour: bool,
}

/// The plant's sea.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Sea {
    /// `PlantConfig::with_rig_sea`: waves that roll and pitch the boats, a mean wave drift
    /// force (its direction drawn per scenario), hulls with little sideways drag and no
    /// sideways thruster.
    Rig,
    /// The plant's default: no waves, no drift.
    Calm,
}

impl Sea {
    fn name(self) -> &'static str {
        match self {
            Sea::Rig => "rig",
            Sea::Calm => "calm",
        }
    }
}

/// What went wrong running the suite (a scenario's own failure is in its result).
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("the configuration: {0}")]
    Config(#[from] crate::config::ConfigError),
    #[error("the plant: {0}")]
    Plant(String),
    #[error("the controller: {0}")]
    Controller(#[from] controller::formation::ConfigError),
    #[error("a pool of threads: {0}")]
    Pool(String),
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
}

/// One scenario: its definition, how to rerun it, and what it gave.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScenarioResult {
    pub index: u64,
    pub rerun: String,
    pub definition: ScenarioDef,
    /// Refused by the bridge (not flown).
    pub refused: Option<Refusal>,
    /// Flown, but not to its end: the preparation failed.
    pub failed: Option<String>,
    pub figures: Option<Figures>,
}

/// `scenarios.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scenarios {
    pub seed: u64,
    pub count: u64,
    pub config: String,
    pub sea: Sea,
    pub scenarios: Vec<ScenarioResult>,
}

/// The rig's configuration, built in.
pub fn rig_config() -> Result<Config, ScenarioError> {
    Ok(Config::from_toml(RIG_TOML, RIG_PATH)?)
}

/// What the generator draws within, from the configuration: the boats' speed limit, the
/// copter's altitude.
pub fn bounds(cfg: &Config) -> Bounds {
    Bounds {
        speed_max: cfg
            .controller
            .usv_limits
            .and_then(|l| l.speed_max)
            .unwrap_or(1.5),
        altitude: cfg.formation.altitude,
    }
}

/// The command that reruns scenario `k` of the suite seeded `seed` on `sea`, with the
/// suite's other `options` ([`options`]).
fn rerun(seed: u64, k: u64, sea: Sea, options: &str) -> String {
    let sea = sea.name();
    format!(
        "cargo run --release -p bridge -- scenarios --seed {seed} --only {k} --sea {sea} --out out/scenario-{k}{options}"
    )
}

/// The options of a suite that a rerun must repeat: its duration, configuration, detour.
fn options(rig: &Config, config: Option<&Path>, duration: Option<f64>) -> String {
    let mut out = duration.map_or(String::new(), |d| format!(" --duration {d}"));
    if let Some(p) = config {
        out.push_str(&format!(" --config {}", p.display()));
    }
    if rig.controller.detour {
        out.push_str(" --detour");
    }
    out
}

/// Scenario `k` of the suite seeded `seed`: generated, judged, flown if admitted.
pub fn run_one(
    rig: &Config,
    seed: u64,
    k: u64,
    config: Option<&Path>,
    sea: Sea,
    duration: Option<f64>,
) -> ScenarioResult {
    let mut definition = generate::generate(seed, k, &bounds(rig));
    if let Some(d) = duration {
        definition.duration_s = definition.duration_s.min(d);
    }
    let cfg = admit::config_of(rig, &definition);
    let mut result = ScenarioResult {
        index: k,
        rerun: rerun(seed, k, sea, &options(rig, config, duration)),
        refused: admit::admit(&cfg, &definition),
        failed: None,
        figures: None,
        definition,
    };
    if result.refused.is_some() {
        return result;
    }
    match fly::fly(cfg, &result.definition, sea) {
        Ok(Ok(f)) => result.figures = Some(f),
        Ok(Err(why)) => result.failed = Some(why),
        Err(e) => result.failed = Some(e.to_string()),
    }
    result
}

/// The scenarios `indices` of the suite seeded `seed` on `jobs` threads, in order.
pub fn run_suite(
    rig: &Config,
    seed: u64,
    indices: &[u64],
    jobs: Option<usize>,
    config: Option<&Path>,
    sea: Sea,
    duration: Option<f64>,
) -> Result<Vec<ScenarioResult>, ScenarioError> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(j) = jobs {
        pool = pool.num_threads(j.max(1));
    }
    let pool = pool
        .build()
        .map_err(|e| ScenarioError::Pool(e.to_string()))?;
    Ok(pool.install(|| {
        indices
            .par_iter()
            .map(|k| run_one(rig, seed, *k, config, sea, duration))
            .collect()
    }))
}

fn write_json<T: Serialize>(path: &Path, value: &T) -> Result<(), ScenarioError> {
    let mut bytes = serde_json::to_vec_pretty(value)?;
    bytes.push(b'\n');
    std::fs::write(path, bytes).map_err(|source| ScenarioError::Io {
        path: path.display().to_string(),
        source,
    })
}

/// Entry point of `bridge scenarios`: runs the suite (or one scenario) and writes
/// `scenarios.json` and `summary.json` into `--out`.
pub fn main(args: &ScenarioArgs) -> Result<Summary, ScenarioError> {
    let mut rig = match &args.config {
        Some(p) => Config::from_file(p)?,
        None => rig_config()?,
    };
    rig.controller.detour |= args.detour;
    std::fs::create_dir_all(&args.out).map_err(|source| ScenarioError::Io {
        path: args.out.display().to_string(),
        source,
    })?;
    let indices: Vec<u64> = match args.only {
        Some(k) => vec![k],
        None => (0..args.count).collect(),
    };
    let config = args.config.as_deref();
    let results = run_suite(
        &rig,
        args.seed,
        &indices,
        args.jobs,
        config,
        args.sea,
        args.duration,
    )?;
    let summary = summary::summarise(args.seed, &results);
    let scenarios = Scenarios {
        seed: args.seed,
        count: indices.len() as u64,
        config: config.map_or(RIG_PATH.into(), |p| p.display().to_string()),
        sea: args.sea,
        scenarios: results,
    };
    write_json(&args.out.join("scenarios.json"), &scenarios)?;
    write_json(&args.out.join("summary.json"), &summary)?;
    Ok(summary)
}
