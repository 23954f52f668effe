//! The runs an invocation asks for: one [`RunSpec`] per output directory, in the order of
//! `summary.json`.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{bail, Result};
use controller::{Profile, UavCase};

use crate::args::{OnOff, ScenarioArg, SimulateArgs};

/// The initial errors (m) of the `--all` sweep.
pub const SWEEP_ERRORS_M: [f64; 4] = [1.0, 5.0, 20.0, 100.0];

/// Largest number of steps of one run (a typo guard: 1e7 steps is 14 hours at 200 Hz).
pub const MAX_STEPS: usize = 10_000_000;

/// dt of the fine-sampled initial-error sweep of `--all` (s).
const FINE_SWEEP_DT_S: f64 = 0.001;
/// Longest duration of the fine-sampled sweep (s).
const FINE_SWEEP_DURATION_S: f64 = 10.0;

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
    /// The run in words, for the plots' captions and the log.
    pub fn title(&self) -> String {
        let mut s = format!(
            "Case {}, {} profile, saturation {}",
            controller::metrics::case_number(self.case),
            profile_name(self.profile),
            if self.saturation { "on" } else { "off" }
        );
        if let Some(e) = self.initial_error_m {
            let _ = write!(s, ", initial error {e} m");
        }
        if self.scenario == ScenarioArg::Random {
            let _ = write!(s, ", random scenario of seed {}", self.seed);
        }
        s
    }
}

pub(crate) fn case_of(n: u8) -> Result<UavCase> {
    Ok(match n {
        1 => UavCase::Case1,
        2 => UavCase::Case2,
        3 => UavCase::Case3,
        _ => bail!("--case must be 1, 2 or 3, got {n}"),
    })
}

/// The profile's name in directory names and tables.
pub fn profile_name(p: Profile) -> &'static str {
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
    let saturation = match (args.saturation, args.scenario) {
        (Some(s), _) => s == OnOff::On,
        (None, ScenarioArg::Random) => crate::draw::drawn_saturation(args.seed),
        (None, ScenarioArg::Paper) => false,
    };
    if args.monte_carlo.is_some() {
        bail!("--monte-carlo runs are planned by `montecarlo::plan`");
    }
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
    if args.scenario == ScenarioArg::Random {
        bail!("--all flies the paper scenario; random scenarios are flown by --monte-carlo");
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

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: SimulateArgs,
    }

    fn args(cmd: &[&str]) -> SimulateArgs {
        let mut all = vec!["simulate"];
        all.extend_from_slice(cmd);
        Cli::try_parse_from(all).expect("valid arguments").args
    }

    #[test]
    fn step_count_rounds_and_rejects() {
        assert_eq!(step_count(0.005, 30.0).unwrap(), 6000);
        assert_eq!(step_count(0.005, 2.0).unwrap(), 400);
        assert!(step_count(1.0, 0.1).is_err());
        assert!(step_count(f64::NAN, 1.0).is_err());
        assert!(step_count(1e-9, 1e6).is_err());
    }

    #[test]
    fn all_plans_every_run_once() {
        let runs = plan(&args(&["--all", "--out", "o"])).unwrap();
        assert_eq!(runs.len(), 6 + 8 + 8 + 2);
        assert_eq!(runs[0].name, "case1-paper");
        assert_eq!(runs[0].out, PathBuf::from("o/case1-paper"));
        let mut names: Vec<&str> = runs.iter().map(|r| r.name.as_str()).collect();
        names.sort_unstable();
        names.dedup();
        assert_eq!(names.len(), runs.len());
        let fine = runs
            .iter()
            .find(|r| r.name == "sweep-paper-e5-dt1ms")
            .unwrap();
        assert_eq!((fine.dt, fine.duration), (0.001, 10.0));
    }

    #[test]
    fn one_run_into_out() {
        let runs = plan(&args(&["--case", "2", "--profile", "paper", "--out", "o"])).unwrap();
        assert_eq!(runs.len(), 1);
        assert_eq!(runs[0].case, UavCase::Case2);
        assert_eq!(runs[0].out, PathBuf::from("o"));
        assert_eq!(runs[0].title(), "Case 2, paper profile, saturation off");
    }
}
