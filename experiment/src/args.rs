//! The command line of `bridge simulate` ([`SimulateArgs`], a clap `Args` so that any binary
//! can embed it as a subcommand) and the checks of its numbers.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use controller::Profile;

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ScenarioArg {
    /// The paper's experiment (section 5): 4 USVs on a circle, the UAV above their centre.
    Paper,
    /// The paper's experiment with its initial errors, disturbances, current, UAV faults and
    /// (unless --saturation is given) actuator limits drawn from --seed (`experiment::draw`).
    Random,
}

impl ScenarioArg {
    /// The name in `metrics.json` and the summary.
    pub fn name(self) -> &'static str {
        match self {
            ScenarioArg::Paper => "paper",
            ScenarioArg::Random => "random",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ProfileArg {
    /// The paper's laws as written plus the repairs needed to make them well defined.
    Paper,
    /// The paper's structure plus docs/control.md's improvements.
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
    bridge simulate --all --out runs\n  \
    bridge simulate --monte-carlo 10000 --seed 1 --profile improved --out runs/mc\n  \
    bridge simulate --scenario random --seed 123456 --case 1 --profile improved --out runs/r")]
pub struct SimulateArgs {
    /// Scenario to fly.
    #[arg(long, value_enum, default_value = "paper")]
    pub scenario: ScenarioArg,
    /// UAV law: 1 = PPC with fault compensation, 2 = without compensation, 3 = sliding mode.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=3),
          required_unless_present_any = ["all", "monte_carlo"], conflicts_with = "all")]
    pub case: Option<u8>,
    /// Controller profile (with --monte-carlo: improved unless given).
    #[arg(
        long,
        value_enum,
        required_unless_present_any = ["all", "monte_carlo"],
        conflicts_with = "all"
    )]
    pub profile: Option<ProfileArg>,
    /// Start every USV this many metres from its desired point (along its paper initial error).
    #[arg(long, value_name = "E", value_parser = non_negative_finite,
          allow_negative_numbers = true, conflicts_with_all = ["all", "monte_carlo"])]
    pub initial_error: Option<f64>,
    /// Actuator and speed limits of the controller: off unless given, except in the random
    /// scenario and --monte-carlo, where the seed draws them unless given.
    #[arg(long, value_enum)]
    pub saturation: Option<OnOff>,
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
    /// Fly N random scenarios (`--scenario random`, run i's seed derived from --seed and i)
    /// with --profile (improved unless given) and --case (cycling 1, 2, 3 over the runs
    /// unless given) on all cores, keeping only each run's metrics; write
    /// DIR/montecarlo.json (the claims of docs/results.md as fractions and percentiles, the
    /// worst runs' seeds) and its histograms.
    #[arg(long, value_name = "N", conflicts_with_all = ["all", "initial_error"],
          value_parser = clap::value_parser!(u64).range(1..=MAX_MONTE_CARLO_RUNS))]
    pub monte_carlo: Option<u64>,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// Largest --monte-carlo N (a typo guard: 10^7 runs take hours on 2 cores).
pub const MAX_MONTE_CARLO_RUNS: u64 = 10_000_000;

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn number_checks() {
        assert_eq!(positive_finite(" 0.5 "), Ok(0.5));
        assert!(positive_finite("0").is_err());
        assert!(positive_finite("inf").is_err());
        assert_eq!(non_negative_finite("0"), Ok(0.0));
        assert!(non_negative_finite("-1").is_err());
        assert!(non_negative_finite("x").is_err());
    }
}
