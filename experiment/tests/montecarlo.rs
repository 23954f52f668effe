//! `--monte-carlo`: the same seed gives the same claims, and a worst run's printed command,
//! rerun as a single `simulate`, reproduces that run's figures.

use std::fs;
use std::path::Path;

use clap::Parser;
use experiment::SimulateArgs;
use serde_json::Value;

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    args: SimulateArgs,
}

fn simulate(argv: &[&str]) {
    let mut all = vec!["simulate"];
    all.extend_from_slice(argv);
    let cli = Cli::try_parse_from(all).expect("valid arguments");
    experiment::simulate(&cli.args).expect("simulate runs");
}

fn read_json(path: &Path) -> Value {
    let text = fs::read_to_string(path).expect("written");
    serde_json::from_str(&text).expect("valid JSON")
}

fn monte_carlo(dir: &Path) -> Value {
    let out = dir.to_str().expect("utf-8 path");
    // 8 runs of 5 s: every case twice or more, both saturations likely; debug build.
    simulate(&[
        "--monte-carlo",
        "8",
        "--seed",
        "11",
        "--duration",
        "5",
        "--out",
        out,
    ]);
    read_json(&dir.join("montecarlo.json"))
}

#[test]
fn same_seed_same_claims_and_worst_runs_rerun_alone() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let a = monte_carlo(&tmp.path().join("a"));
    let b = monte_carlo(&tmp.path().join("b"));
    assert_eq!(a["runs"], 8);
    assert!(a["wall_s"].as_f64().is_some_and(|w| w > 0.0));
    assert_eq!(a["claims"], b["claims"], "same seed, same claims");
    assert_eq!(a["by_saturation"], b["by_saturation"]);
    for c in ["1", "2", "3", "4", "5a", "5b"] {
        assert!(a["claims"][c]["runs"].as_u64().is_some(), "claim {c}");
    }
    // Claims 1 and 2 apply to every run (2: saturation off only); 3-5 split the cases.
    assert_eq!(a["claims"]["1"]["runs"], 8);
    let per_case: u64 = ["3", "5a", "5b"]
        .iter()
        .map(|c| a["claims"][c]["runs"].as_u64().unwrap_or(0))
        .sum();
    assert_eq!(per_case, 8);
    for f in [
        "hist_usv_settle.svg",
        "hist_usv_steady.svg",
        "hist_uav_settle.svg",
        "hist_rho_error.svg",
    ] {
        let svg = fs::read_to_string(tmp.path().join("a").join(f)).expect("histogram written");
        assert!(svg.contains("<svg"), "{f}");
    }

    // The worst run of claim 1, rerun alone from its printed command.
    let worst = &a["claims"]["1"]["worst"][0];
    let cmd = worst["rerun"].as_str().expect("a command");
    let single = tmp.path().join("single");
    let single_out = single.to_str().expect("utf-8 path");
    let mut argv: Vec<&str> = cmd.split_whitespace().skip(2).collect();
    let out_at = argv.iter().position(|a| *a == "--out").expect("--out") + 1;
    argv[out_at] = single_out;
    simulate(&argv);
    let m = read_json(&single.join("metrics.json"));
    assert_eq!(m["seed"], worst["seed"]);
    assert_eq!(m["scenario"], "random");
    assert_eq!(m["usv"]["settle_time_s"]["0.05"], worst["settle_s"]);
    let steady = m["usv"]["steady_state_max_m"].as_f64();
    assert_eq!(steady, worst["figure"].as_f64());
    assert!(single.join("timeseries.csv").exists());
}
