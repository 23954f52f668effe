//! `--monte-carlo`: `montecarlo.json` holds what it must (every claim's counts equal to the
//! runs it applies to, fractions in [0, 1] and equal to holds / runs, percentiles ordered,
//! the saturation split adding up, every worst run with its rerun command), the same seed
//! gives the same claims, and a worst run's printed command, rerun as a single `simulate`,
//! reproduces that run's figures.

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

/// The worst runs listed per claim (`experiment::montecarlo::WORST_RUNS`).
const WORST_RUNS: u64 = 5;

fn count(v: &Value, what: &str) -> u64 {
    v.as_u64()
        .unwrap_or_else(|| panic!("{what} is not a count: {v}"))
}

/// p50 <= p90 <= p99 <= max over `count` values, all absent when there are none.
fn ordered_percentiles(p: &Value, what: &str) -> u64 {
    let n = count(&p["count"], &format!("{what}.count"));
    let keys = ["p50", "p90", "p99", "max"];
    if n == 0 {
        for k in keys {
            assert!(p[k].is_null(), "{what}.{k} without values: {p}");
        }
        return n;
    }
    let xs: Vec<f64> = keys
        .iter()
        .map(|k| {
            p[k].as_f64()
                .unwrap_or_else(|| panic!("{what}.{k} missing: {p}"))
        })
        .collect();
    assert!(
        xs.windows(2).all(|w| w[0] <= w[1]),
        "{what}: percentiles out of order {xs:?}"
    );
    n
}

/// One claim's summary over `applies` runs: counts, fraction, percentiles, worst runs.
fn check_claim(c: &Value, id: &str, applies: u64, worst_listed: bool) {
    let runs = count(&c["runs"], &format!("claim {id} runs"));
    assert_eq!(runs, applies, "claim {id}: runs");
    let holds = count(&c["holds"], &format!("claim {id} holds"));
    assert!(holds <= runs, "claim {id}: {holds} of {runs} hold");
    if runs == 0 {
        assert!(c["fraction"].is_null(), "claim {id}: a fraction of no run");
    } else {
        let f = c["fraction"].as_f64().expect("a fraction");
        assert!((0.0..=1.0).contains(&f), "claim {id}: fraction {f}");
        assert!(
            (f - holds as f64 / runs as f64).abs() < 1e-12,
            "claim {id}: fraction {f} for {holds} of {runs}"
        );
    }
    let settled = ordered_percentiles(&c["settle_s"], &format!("claim {id} settle_s"));
    let not_settled = count(&c["settle_s"]["not_settled"], "not_settled");
    assert_eq!(settled + not_settled, runs, "claim {id}: settled + not");
    let figures = ordered_percentiles(&c["figure"], &format!("claim {id} figure"));
    assert!(
        figures <= runs,
        "claim {id}: {figures} figures of {runs} runs"
    );
    let worst = c["worst"].as_array().map_or(&[][..], |w| w.as_slice());
    if !worst_listed {
        assert!(worst.is_empty(), "claim {id}: worst runs in a subset");
        return;
    }
    assert_eq!(
        worst.len() as u64,
        runs.min(WORST_RUNS),
        "claim {id}: worst runs listed"
    );
    // Worst first: every failing run before any that holds.
    let holding: Vec<bool> = worst.iter().map(|w| w["holds"] == true).collect();
    assert!(
        holding.windows(2).all(|w| w[0] <= w[1]),
        "claim {id}: worst runs out of order {holding:?}"
    );
    for w in worst {
        let seed = count(&w["seed"], "seed");
        let case = count(&w["case"], "case");
        let cmd = w["rerun"].as_str().expect("a rerun command");
        for part in [
            "bridge simulate --scenario random".to_string(),
            format!("--seed {seed} "),
            format!("--case {case} "),
            "--out ".to_string(),
        ] {
            assert!(cmd.contains(&part), "claim {id}: `{cmd}` lacks `{part}`");
        }
    }
}

#[test]
fn same_seed_same_claims_and_worst_runs_rerun_alone() {
    let tmp = tempfile::tempdir().expect("temp dir");
    let a = monte_carlo(&tmp.path().join("a"));
    let b = monte_carlo(&tmp.path().join("b"));
    assert_eq!(a["runs"], 8);
    let wall = a["wall_s"].as_f64().expect("wall_s");
    let rate = a["runs_per_s"].as_f64().expect("runs_per_s");
    assert!(
        (rate * wall - 8.0).abs() < 1e-6,
        "runs_per_s {rate} over wall_s {wall} is not 8 runs"
    );
    assert_eq!(a["seed"], 11);
    assert_eq!(a["duration"], 5.0);
    assert_eq!(a["case"], "cycled");
    assert_eq!(a["saturation"], "drawn");
    assert!(count(&a["nonfinite_runs"], "nonfinite_runs") <= 8);

    // Every claim over the runs it applies to: 1 over all, 2 over the unsaturated ones,
    // 3 and 4 over Case 1, 5a over Case 2 and 5b over Case 3 (cases cycle 1, 2, 3).
    let off = count(&a["by_saturation"]["off"]["runs"], "off runs");
    let on = count(&a["by_saturation"]["on"]["runs"], "on runs");
    assert_eq!(off + on, 8, "the saturation split");
    let per_case = |case: u64| (0..8u64).filter(|i| i % 3 + 1 == case).count() as u64;
    let applies = |c: &str, all: u64, unsaturated: u64| match c {
        "1" => all,
        "2" => unsaturated,
        "3" | "4" => per_case(1),
        "5a" => per_case(2),
        _ => per_case(3),
    };
    for c in ["1", "2", "3", "4", "5a", "5b"] {
        check_claim(&a["claims"][c], c, applies(c, 8, off), true);
        // The saturation subsets add up to the whole.
        let (so, sn) = (
            &a["by_saturation"]["off"]["claims"][c],
            &a["by_saturation"]["on"]["claims"][c],
        );
        for k in ["runs", "holds"] {
            assert_eq!(
                count(&so[k], k) + count(&sn[k], k),
                count(&a["claims"][c][k], k),
                "claim {c}: {k} off + on"
            );
        }
        check_claim(so, c, count(&so["runs"], "runs"), false);
        check_claim(sn, c, count(&sn["runs"], "runs"), false);
    }
    assert_eq!(
        count(&a["by_saturation"]["on"]["claims"]["2"]["runs"], "runs"),
        0
    );
    // Claim 2's bands of the largest initial error cover its runs.
    let bands = a["claims"]["2"]["settle_by_initial_error"]
        .as_array()
        .expect("claim 2 bands");
    let in_bands: u64 = bands.iter().map(|b| count(&b["runs"], "band runs")).sum();
    assert_eq!(in_bands, off, "claim 2: runs in the bands");
    assert_eq!(a["claims"], b["claims"], "same seed, same claims");
    assert_eq!(a["by_saturation"], b["by_saturation"]);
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
