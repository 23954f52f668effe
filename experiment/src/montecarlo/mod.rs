//! `--monte-carlo N`: N random scenarios on all cores, the claims of docs/results.md as
//! distributions.
//!
//! Run i flies `--scenario random` with the seed [`run_seed`]`(--seed, i)`, `--profile`
//! (improved unless given) and `--case` (1 + i mod 3 unless given), saturation drawn unless
//! `--saturation` is given. Each run keeps only its online metrics
//! (`controller::metrics::MetricsAccumulator`, fixed size) and is reduced at once to an
//! [`Outcome`] of a few scalars: memory grows with N by that, never with the run's length.
//! Rayon's pool runs them; the outcomes are collected in run order, so the output does not
//! depend on the scheduling.
//!
//! Writes `DIR/montecarlo.json` ([`Report`]: runs, wall time, the claims' fractions and
//! percentiles, the worst runs with the command that reruns each alone, the same per
//! saturation) and the histograms `DIR/hist_usv_settle.svg`, `DIR/hist_uav_settle.svg`,
//! `DIR/hist_rho_error.svg`, `DIR/hist_usv_steady.svg`.
//!
//! Layout: [`claims`] judges each claim on an outcome and summarises it over the runs; this
//! file plans, runs and writes.

pub mod claims;

use std::fs;
use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use controller::metrics::Metrics;
use controller::{Profile, UavCase};
use rayon::prelude::*;
use serde::Serialize;

use crate::args::{OnOff, ScenarioArg, SimulateArgs};
use crate::draw::{drawn_saturation, run_seed, ScenarioDraw};
use crate::plan::{case_of, profile_name, RunSpec};
use crate::plots::{histogram, HistogramGroup};
use crate::run::{run_metrics, write_file};
use claims::{ClaimStats, CLAIMS};

/// Worst runs listed per claim.
pub const WORST_RUNS: usize = 5;

/// Bins of each histogram.
const HISTOGRAM_BINS: usize = 40;

/// What the claims need of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    pub index: u64,
    pub seed: u64,
    /// 1, 2 or 3.
    pub case: u8,
    pub saturation: bool,
    /// Largest initial distance of a USV from its desired point (m).
    pub max_initial_error_m: f64,
    /// The true rho_z of the draw.
    pub rho_z: f64,
    /// The funnel's T_f (s).
    pub t_f: f64,
    pub nonfinite: bool,
    /// Worst USV's 0.05 m settle time (s).
    pub usv_settle_s: Option<f64>,
    pub usv_steady_max_m: Option<f64>,
    pub usv_rebound_m: f64,
    pub uav_settle_s: [Option<f64>; 3],
    pub samples_e_outside: u64,
    pub samples_eps_outside: u64,
    pub clips: u64,
    pub reanchors: u64,
    /// max over the axes of max |e_k| / p_k.
    pub max_ratio_e: f64,
    pub rho_hat_z: f64,
    pub c_hat_z: f64,
    pub d_hat_z: f64,
    pub min_altitude_m: f64,
    pub force_tv_z_n: f64,
}

impl Outcome {
    fn new(index: u64, spec: &RunSpec, m: &Metrics, draw: &ScenarioDraw, t_f: f64) -> Self {
        let u = &m.uav;
        Self {
            index,
            seed: spec.seed,
            case: m.case,
            saturation: m.saturation,
            max_initial_error_m: draw.max_initial_error(),
            rho_z: draw.rho.z,
            t_f,
            nonfinite: m.nonfinite,
            usv_settle_s: m.usv.settle_time_s.m0_05,
            usv_steady_max_m: m.usv.steady_state_max_m,
            usv_rebound_m: m.usv.rebound_m,
            uav_settle_s: u.settle_time_s,
            samples_e_outside: u.samples_e_outside,
            samples_eps_outside: u.samples_eps_outside,
            clips: u.funnel_violations,
            reanchors: u.reanchors,
            max_ratio_e: u.max_ratio_e.iter().copied().fold(0.0, f64::max),
            rho_hat_z: u.final_.rho_hat[2],
            c_hat_z: u.final_.c_hat[2],
            d_hat_z: u.final_.d_hat[2],
            min_altitude_m: u.min_altitude_m.unwrap_or(f64::NAN),
            force_tv_z_n: u.force_total_variation_n[2],
        }
    }
}

/// The claims over a set of runs, in the order of [`CLAIMS`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ClaimSet {
    pub runs: usize,
    pub claims: serde_json::Map<String, serde_json::Value>,
}

/// `DIR/montecarlo.json`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    pub runs: u64,
    pub wall_s: f64,
    pub runs_per_s: f64,
    pub threads: usize,
    pub seed: u64,
    pub profile: &'static str,
    /// "1", "2", "3" or "cycled".
    pub case: String,
    /// "drawn", "on" or "off".
    pub saturation: &'static str,
    pub dt: f64,
    pub duration: f64,
    pub nonfinite_runs: usize,
    pub claims: serde_json::Map<String, serde_json::Value>,
    pub by_saturation: serde_json::Map<String, serde_json::Value>,
}

/// The plan of run `index`.
fn spec_of(
    args: &SimulateArgs,
    profile: Profile,
    case: Option<UavCase>,
    index: u64,
) -> Result<RunSpec> {
    let seed = run_seed(args.seed, index);
    let case = match case {
        Some(c) => c,
        None => case_of(1 + (index % 3) as u8)?,
    };
    let saturation = match args.saturation {
        Some(s) => s == OnOff::On,
        None => drawn_saturation(seed),
    };
    Ok(RunSpec {
        name: String::new(),
        scenario: ScenarioArg::Random,
        case,
        profile,
        saturation,
        initial_error_m: None,
        dt: args.dt,
        duration: args.duration,
        seed,
        out: args.out.clone(),
    })
}

fn claim_set(
    outcomes: &[Outcome],
    worst: usize,
    rerun: &dyn Fn(&Outcome) -> String,
) -> Result<serde_json::Map<String, serde_json::Value>> {
    let mut map = serde_json::Map::new();
    for c in CLAIMS {
        let s: ClaimStats = claims::stats(c, outcomes, worst, rerun);
        map.insert(c.to_string(), serde_json::to_value(s)?);
    }
    Ok(map)
}

/// Runs the Monte-Carlo of `args` (`--monte-carlo N`) and writes its outputs.
pub fn simulate(args: &SimulateArgs, n: u64) -> Result<Report> {
    let profile: Profile = args.profile.map_or(Profile::Improved, Into::into);
    let case = args.case.map(case_of).transpose()?;
    crate::plan::step_count(args.dt, args.duration)?;
    fs::create_dir_all(&args.out).with_context(|| format!("creating {}", args.out.display()))?;
    let t_f = controller::FormationConfig::paper(profile, UavCase::Case1)
        .funnel
        .t_f;

    let started = Instant::now();
    let outcomes: Vec<Outcome> = (0..n)
        .into_par_iter()
        .map(|i| {
            let spec = spec_of(args, profile, case, i)?;
            let (m, draw) = run_metrics(&spec).with_context(|| format!("run {i}"))?;
            let draw = draw.context("the random scenario has a draw")?;
            Ok(Outcome::new(i, &spec, &m, &draw, t_f))
        })
        .collect::<Result<_>>()?;
    let wall_s = started.elapsed().as_secs_f64();

    let rerun = |o: &Outcome| {
        let mut cmd = format!(
            "bridge simulate --scenario random --seed {} --case {} --profile {}",
            o.seed,
            o.case,
            profile_name(profile)
        );
        if let Some(s) = args.saturation {
            cmd.push_str(if s == OnOff::On {
                " --saturation on"
            } else {
                " --saturation off"
            });
        }
        cmd.push_str(&format!(
            " --dt {} --duration {} --out run-{}",
            args.dt, args.duration, o.seed
        ));
        cmd
    };
    let mut by_saturation = serde_json::Map::new();
    for (name, on) in [("off", false), ("on", true)] {
        let subset: Vec<Outcome> = outcomes
            .iter()
            .filter(|o| o.saturation == on)
            .cloned()
            .collect();
        let set = ClaimSet {
            runs: subset.len(),
            claims: claim_set(&subset, 0, &rerun)?,
        };
        by_saturation.insert(name.to_string(), serde_json::to_value(set)?);
    }
    let report = Report {
        runs: n,
        wall_s,
        runs_per_s: n as f64 / wall_s.max(1e-9),
        threads: rayon::current_num_threads(),
        seed: args.seed,
        profile: profile_name(profile),
        case: args
            .case
            .map_or_else(|| "cycled".to_string(), |c| c.to_string()),
        saturation: match args.saturation {
            None => "drawn",
            Some(OnOff::On) => "on",
            Some(OnOff::Off) => "off",
        },
        dt: args.dt,
        duration: args.duration,
        nonfinite_runs: outcomes.iter().filter(|o| o.nonfinite).count(),
        claims: claim_set(&outcomes, WORST_RUNS, &rerun)?,
        by_saturation,
    };
    let json = serde_json::to_string_pretty(&report)?;
    write_file(&args.out.join("montecarlo.json"), json.as_bytes())?;
    write_histograms(&args.out, &outcomes, n, profile)?;
    Ok(report)
}

fn write_histograms(dir: &Path, outcomes: &[Outcome], n: u64, profile: Profile) -> Result<()> {
    let of = |sat: bool, f: &dyn Fn(&Outcome) -> Option<f64>| -> Vec<f64> {
        outcomes
            .iter()
            .filter(|o| o.saturation == sat && !o.nonfinite)
            .filter_map(f)
            .collect()
    };
    let by_sat = |f: &dyn Fn(&Outcome) -> Option<f64>| {
        vec![
            HistogramGroup::new("saturation off", 0, of(false, f)),
            HistogramGroup::new("saturation on", 1, of(true, f)),
        ]
    };
    let title = |what: &str| format!("{what}, {n} runs, {} profile", profile_name(profile));
    histogram(
        &dir.join("hist_usv_settle.svg"),
        &title("Worst USV settle time to 0.05 m"),
        "settle time (s)",
        &by_sat(&|o| o.usv_settle_s),
        HISTOGRAM_BINS,
    )?;
    histogram(
        &dir.join("hist_usv_steady.svg"),
        &title("Worst USV steady-state max error"),
        "log10(error / m)",
        &by_sat(&|o| o.usv_steady_max_m.filter(|m| *m > 0.0).map(f64::log10)),
        HISTOGRAM_BINS,
    )?;
    histogram(
        &dir.join("hist_uav_settle.svg"),
        &title("UAV settle time below p_inf (slowest axis), Case 1"),
        "settle time (s)",
        &by_sat(&|o| {
            (o.case == 1)
                .then(|| claims::judge("3", o)?.settle_s)
                .flatten()
        }),
        HISTOGRAM_BINS,
    )?;
    histogram(
        &dir.join("hist_rho_error.svg"),
        &title("rhohat_z - rho_z at the end, Case 1"),
        "rhohat_z - rho_z",
        &by_sat(&|o| (o.case == 1).then_some(o.rho_hat_z - o.rho_z)),
        HISTOGRAM_BINS,
    )
}
