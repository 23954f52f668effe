//! `bridge simulate`: the offline experiment (issue 2, item 4).
//!
//! The formation controller (`controller::Formation`, built from
//! `FormationConfig::paper(profile, case)`) flies the simulated plant of `sitl-plant`
//! (`PaperScenario`, optionally with every USV placed `--initial-error` metres from its desired
//! point) through `controller::experiment::run`. Each run writes into its directory:
//!
//! * `metrics.json`: `controller::metrics::Metrics` (plus `run` and `seed`), pretty-printed;
//! * `timeseries.csv`: one row per step, see [`csv`];
//! * the SVG plots of [`plots`]: `uav_error.svg`, `usv_error.svg`, `usv_error_log.svg`,
//!   `estimates.svg`, `trajectory_2d.svg`, `trajectory_3d.svg`, `uav_force.svg`.
//!
//! `--all` runs the three cases in both profiles (`case{c}-{profile}/`, saturation as given)
//! and the initial-error sweep 1, 5, 20, 100 m of Case 1 in both profiles with saturation off
//! (`sweep-{profile}-e{E}/`), the same sweep sampled at 1 ms for at most 10 s
//! (`sweep-{profile}-e{E}-dt1ms/`), and Case 1 with the limits on in both profiles
//! (`case1-{profile}-saturated/`), then writes `summary.json` (every run's metrics, in that
//! order) and `summary.md` (a table of the key figures).

pub mod csv;
pub mod plots;

use std::fmt::Write as _;
use std::fs;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use controller::experiment::{self, FormationPlant};
use controller::metrics::{Metrics, MetricsAccumulator, RunInfo};
use controller::{Formation, FormationConfig, Profile, UavCase};
use sitl_plant::PaperScenario;

use self::csv::TimeseriesWriter;
use self::plots::PlotRecorder;

/// The initial errors (m) of the `--all` sweep.
pub const SWEEP_ERRORS_M: [f64; 4] = [1.0, 5.0, 20.0, 100.0];

/// Largest number of steps of one run (a typo guard: 1e7 steps is 14 hours at 200 Hz).
pub const MAX_STEPS: usize = 10_000_000;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ScenarioArg {
    /// The paper's experiment (section 5): 4 USVs on a circle, the UAV above their centre.
    Paper,
}

impl ScenarioArg {
    fn name(self) -> &'static str {
        match self {
            ScenarioArg::Paper => "paper",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ProfileArg {
    /// The paper's laws as written plus the repairs needed to make them well defined.
    Paper,
    /// The paper's structure plus the spec's improvements.
    Improved,
}

impl From<ProfileArg> for Profile {
    fn from(p: ProfileArg) -> Self {
        match p {
            ProfileArg::Paper => Profile::Paper,
            ProfileArg::Improved => Profile::Improved,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum OnOff {
    On,
    Off,
}

/// `bridge simulate` arguments.
#[derive(Debug, Clone, Args)]
#[command(after_help = "Examples:\n  \
    bridge simulate --case 1 --profile improved --out runs/c1\n  \
    bridge simulate --case 1 --profile paper --initial-error 20 --out runs/e20\n  \
    bridge simulate --all --out runs")]
pub struct SimulateArgs {
    /// Scenario to fly.
    #[arg(long, value_enum, default_value = "paper")]
    pub scenario: ScenarioArg,
    /// UAV law: 1 = PPC with fault compensation, 2 = without compensation, 3 = sliding mode.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=3),
          required_unless_present = "all", conflicts_with = "all")]
    pub case: Option<u8>,
    /// Controller profile.
    #[arg(
        long,
        value_enum,
        required_unless_present = "all",
        conflicts_with = "all"
    )]
    pub profile: Option<ProfileArg>,
    /// Start every USV this many metres from its desired point (along its paper initial error).
    #[arg(long, value_name = "E", value_parser = non_negative_finite,
          allow_negative_numbers = true, conflicts_with = "all")]
    pub initial_error: Option<f64>,
    /// Actuator and speed limits of the controller.
    #[arg(long, value_enum, default_value = "off")]
    pub saturation: OnOff,
    /// Control and integration step (s).
    #[arg(long, value_name = "S", default_value_t = 0.005, value_parser = positive_finite,
          allow_negative_numbers = true)]
    pub dt: f64,
    /// Run length (s).
    #[arg(long, value_name = "S", default_value_t = 30.0, value_parser = positive_finite,
          allow_negative_numbers = true)]
    pub duration: f64,
    /// Seed of the plant's random disturbances.
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub seed: u64,
    /// Run the three cases in both profiles (with --saturation) into DIR/case{c}-{profile}/ and
    /// the Case 1 initial-error sweep 1, 5, 20, 100 m in both profiles (saturation off) into
    /// DIR/sweep-{profile}-e{E}/, all with --dt, --duration and --seed; then write
    /// DIR/summary.json and DIR/summary.md.
    #[arg(long)]
    pub all: bool,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

fn parse_f64(s: &str) -> Result<f64, String> {
    s.trim()
        .parse::<f64>()
        .map_err(|_| format!("`{s}` is not a number"))
}

fn positive_finite(s: &str) -> Result<f64, String> {
    let v = parse_f64(s)?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("must be a finite number > 0, got `{s}`"))
    }
}

fn non_negative_finite(s: &str) -> Result<f64, String> {
    let v = parse_f64(s)?;
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(format!("must be a finite number >= 0, got `{s}`"))
    }
}

/// One run of the experiment.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// Directory name under `--out` (`--all`) or empty for a single run into `--out`.
    pub name: String,
    pub scenario: ScenarioArg,
    pub case: UavCase,
    pub profile: Profile,
    pub saturation: bool,
    pub initial_error_m: Option<f64>,
    pub dt: f64,
    pub duration: f64,
    pub seed: u64,
    pub out: PathBuf,
}

impl RunSpec {
    fn title(&self) -> String {
        let profile = match self.profile {
            Profile::Paper => "paper",
            Profile::Improved => "improved",
        };
        let mut s = format!(
            "Case {}, {profile} profile, saturation {}",
            case_number(self.case),
            if self.saturation { "on" } else { "off" }
        );
        if let Some(e) = self.initial_error_m {
            let _ = write!(s, ", initial error {e} m");
        }
        s
    }
}

fn case_number(c: UavCase) -> u8 {
    controller::metrics::case_number(c)
}

fn case_of(n: u8) -> Result<UavCase> {
    Ok(match n {
        1 => UavCase::Case1,
        2 => UavCase::Case2,
        3 => UavCase::Case3,
        _ => bail!("--case must be 1, 2 or 3, got {n}"),
    })
}

fn profile_name(p: Profile) -> &'static str {
    match p {
        Profile::Paper => "paper",
        Profile::Improved => "improved",
    }
}

/// Number of steps of `duration` at `dt` (rounded; at least one).
pub fn step_count(dt: f64, duration: f64) -> Result<usize> {
    if !(dt.is_finite() && dt > 0.0 && duration.is_finite() && duration > 0.0) {
        bail!("--dt and --duration must be finite and > 0 (got dt {dt}, duration {duration})");
    }
    let n = (duration / dt).round();
    if n < 1.0 {
        bail!("--duration {duration} s is shorter than one step of --dt {dt} s");
    }
    if n > MAX_STEPS as f64 {
        bail!("--duration / --dt = {n} steps, more than the limit of {MAX_STEPS}");
    }
    Ok(n as usize)
}

/// dt of the fine-sampled initial-error sweep of `--all` (s).
const FINE_SWEEP_DT_S: f64 = 0.001;
/// Longest duration of the fine-sampled sweep (s).
const FINE_SWEEP_DURATION_S: f64 = 10.0;

/// The runs `args` asks for.
pub fn plan(args: &SimulateArgs) -> Result<Vec<RunSpec>> {
    let base = |name: String, case, profile, saturation, e| RunSpec {
        out: if name.is_empty() {
            args.out.clone()
        } else {
            args.out.join(&name)
        },
        name,
        scenario: args.scenario,
        case,
        profile,
        saturation,
        initial_error_m: e,
        dt: args.dt,
        duration: args.duration,
        seed: args.seed,
    };
    let saturation = args.saturation == OnOff::On;
    if !args.all {
        let (Some(case), Some(profile)) = (args.case, args.profile) else {
            bail!("--case and --profile are required without --all");
        };
        return Ok(vec![base(
            String::new(),
            case_of(case)?,
            profile.into(),
            saturation,
            args.initial_error,
        )]);
    }
    let profiles = [Profile::Paper, Profile::Improved];
    let mut runs = Vec::new();
    for c in 1..=3u8 {
        for p in profiles {
            let name = format!("case{c}-{}", profile_name(p));
            runs.push(base(name, case_of(c)?, p, saturation, None));
        }
    }
    for p in profiles {
        for e in SWEEP_ERRORS_M {
            let name = format!("sweep-{}-e{e}", profile_name(p));
            runs.push(base(name, UavCase::Case1, p, false, Some(e)));
        }
    }
    // The same sweep sampled at 1 ms: at the paper's 5 ms both profiles diverge from 100 m
    // (docs/results.md, claim 2); 10 s cover the settling and a steady state.
    for p in profiles {
        for e in SWEEP_ERRORS_M {
            let name = format!("sweep-{}-e{e}-dt1ms", profile_name(p));
            let mut run = base(name, UavCase::Case1, p, false, Some(e));
            run.dt = FINE_SWEEP_DT_S;
            run.duration = args.duration.min(FINE_SWEEP_DURATION_S);
            runs.push(run);
        }
    }
    // Case 1 with the actuator limits on, both profiles.
    for p in profiles {
        let name = format!("case1-{}-saturated", profile_name(p));
        runs.push(base(name, UavCase::Case1, p, true, None));
    }
    Ok(runs)
}

/// Entry point of `bridge simulate`.
pub fn main(args: &SimulateArgs) -> Result<()> {
    step_count(args.dt, args.duration)?;
    let runs = plan(args)?;
    let started = Instant::now();
    if !args.all {
        let spec = &runs[0];
        let m = run_one(spec)?;
        eprintln!(
            "{}: {} steps in {:.2} s -> {}",
            spec.title(),
            m.samples,
            started.elapsed().as_secs_f64(),
            spec.out.display()
        );
        return Ok(());
    }
    fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let results = run_parallel(&runs)?;
    let summary: Vec<MetricsOut<'_>> = runs
        .iter()
        .zip(&results)
        .map(|(spec, m)| metrics_out(spec, m))
        .collect();
    let json = serde_json::to_string_pretty(&summary)?;
    write_file(&args.out.join("summary.json"), json.as_bytes())?;
    write_file(
        &args.out.join("summary.md"),
        summary_markdown(&runs, &results).as_bytes(),
    )?;
    eprintln!(
        "{} runs in {:.1} s -> {}",
        runs.len(),
        started.elapsed().as_secs_f64(),
        args.out.display()
    );
    Ok(())
}

/// Runs every spec on up to as many threads as there are cores; results in spec order.
fn run_parallel(runs: &[RunSpec]) -> Result<Vec<Metrics>> {
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(runs.len())
        .max(1);
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<Metrics>>>> =
        Mutex::new(runs.iter().map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(spec) = runs.get(i) else { break };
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
                if let Ok(mut slots) = results.lock() {
                    slots[i] = Some(r);
                }
            });
        }
    });
    let slots = results
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a simulation thread panicked"))?;
    let mut out = Vec::with_capacity(slots.len());
    for (spec, slot) in runs.iter().zip(slots) {
        match slot {
            Some(Ok(m)) => out.push(m),
            Some(Err(e)) => return Err(e.context(format!("run {}", spec.name))),
            None => bail!("run {} did not finish", spec.name),
        }
    }
    Ok(out)
}

fn write_file(path: &Path, data: &[u8]) -> Result<()> {
    fs::write(path, data).with_context(|| format!("writing {}", path.display()))
}

/// The metrics as written to `metrics.json`: the run's name and seed added after them.
#[derive(serde::Serialize)]
struct MetricsOut<'a> {
    #[serde(flatten)]
    metrics: &'a Metrics,
    #[serde(skip_serializing_if = "str::is_empty")]
    run: &'a str,
    seed: u64,
}

fn metrics_out<'a>(spec: &'a RunSpec, m: &'a Metrics) -> MetricsOut<'a> {
    MetricsOut {
        metrics: m,
        run: &spec.name,
        seed: spec.seed,
    }
}

/// Runs one experiment and writes its outputs into `spec.out`.
pub fn run_one(spec: &RunSpec) -> Result<Metrics> {
    let steps = step_count(spec.dt, spec.duration)?;
    fs::create_dir_all(&spec.out).with_context(|| format!("creating {}", spec.out.display()))?;

    let mut config = FormationConfig::paper(spec.profile, spec.case);
    config.saturation = spec.saturation;
    let reference = config.reference;

    let mut scenario = match spec.scenario {
        ScenarioArg::Paper => match spec.initial_error_m {
            Some(e) => PaperScenario::with_initial_error(spec.seed, e),
            None => PaperScenario::paper(spec.seed),
        },
    };
    // Place the initial error against the controller's own offsets and reference.
    scenario.offsets.clone_from(&config.offsets);
    scenario.reference0 = reference.sample(0.0).p;
    let mut plant = scenario.build();

    let info = RunInfo::new(
        spec.scenario.name(),
        &config,
        spec.dt,
        spec.duration,
        spec.initial_error_m,
    );
    let mut formation = Formation::new(config).context("building the formation controller")?;
    let n = plant.usv_count();
    if n != formation.usv_count() {
        bail!(
            "the plant has {n} USVs but the controller {} offsets",
            formation.usv_count()
        );
    }

    let csv_path = spec.out.join("timeseries.csv");
    let mut csv = TimeseriesWriter::create(&csv_path, n)
        .with_context(|| format!("creating {}", csv_path.display()))?;
    let mut acc = MetricsAccumulator::new(info);
    let mut recorder = PlotRecorder::new(n, steps);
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
fn summary_markdown(runs: &[RunSpec], results: &[Metrics]) -> String {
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
    fn step_count_rounds_and_rejects() {
        assert_eq!(step_count(0.005, 30.0).unwrap(), 6000);
        assert_eq!(step_count(0.005, 2.0).unwrap(), 400);
        assert!(step_count(1.0, 0.1).is_err());
        assert!(step_count(f64::NAN, 1.0).is_err());
        assert!(step_count(1e-9, 1e6).is_err());
    }

    #[test]
    fn number_format() {
        assert_eq!(fmt_num(0.0), "0");
        assert_eq!(fmt_num(1.5), "1.5");
        assert_eq!(fmt_num(2.0e-5), "2.00e-5");
        assert_eq!(fmt_opt(None), "—");
    }
}
