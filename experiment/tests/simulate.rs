//! The offline experiment end to end, as `bridge simulate` runs it: the command line parsed by
//! clap, the run's files, and the argument errors.

use std::path::Path;

use clap::Parser;
use experiment::SimulateArgs;

const SVGS: [&str; 7] = [
    "uav_error.svg",
    "usv_error.svg",
    "usv_error_log.svg",
    "estimates.svg",
    "trajectory_2d.svg",
    "trajectory_3d.svg",
    "uav_force.svg",
];

/// The subcommand as a binary embeds it.
#[derive(Debug, Parser)]
#[command(name = "bridge")]
enum Cli {
    Simulate(SimulateArgs),
}

/// Parses `args` (the subcommand first) and runs the experiment; the error message if any.
fn simulate(args: &[&str]) -> Result<(), String> {
    let mut all = vec!["bridge"];
    all.extend_from_slice(args);
    let Cli::Simulate(a) = Cli::try_parse_from(all).map_err(|e| e.to_string())?;
    experiment::simulate(&a).map_err(|e| format!("{e:#}"))
}

/// The CSV header the experiment promises (USVs numbered from 1, the leader first).
fn expected_columns(n_usv: usize) -> Vec<String> {
    let usv = [
        "x",
        "y",
        "psi",
        "u",
        "v",
        "r",
        "p_d_x",
        "p_d_y",
        "e_p_x",
        "e_p_y",
        "e_p_norm",
        "e_psi",
        "dhat_p_x",
        "dhat_p_y",
        "dhat_v_u",
        "dhat_v_v",
        "dhat_v_r",
        "tau_u",
        "tau_v",
        "tau_r",
        "v_d_u",
        "v_d_v",
        "psi_d",
        "speed_cmd",
        "turn_rate_cmd",
    ];
    let uav = [
        "p", "v", "target", "e", "path", "eps", "funnel", "z", "s", "rho_hat", "c_hat", "d_hat",
        "force", "alpha_f",
    ];
    let mut cols = vec!["t".to_string()];
    for i in 1..=n_usv {
        cols.extend(usv.iter().map(|c| format!("usv{i}_{c}")));
    }
    for v in uav {
        cols.extend(["x", "y", "z"].iter().map(|a| format!("uav_{v}_{a}")));
    }
    cols.extend(["uav_clips".to_string(), "uav_reanchors".to_string()]);
    for v in ["true_rho", "true_c"] {
        cols.extend(["x", "y", "z"].iter().map(|a| format!("uav_{v}_{a}")));
    }
    cols
}

fn check_metrics(v: &serde_json::Value) {
    for k in [
        "scenario",
        "case",
        "profile",
        "dt",
        "duration",
        "initial_error_m",
        "nonfinite",
    ] {
        assert!(v.get(k).is_some(), "metrics.json misses {k}");
    }
    assert!(v["nonfinite"].is_boolean());
    let usv = &v["usv"];
    for k in ["0.05", "0.01", "0.001"] {
        let s = &usv["settle_time_s"][k];
        assert!(s.is_null() || s.is_number(), "usv.settle_time_s.{k} = {s}");
    }
    for k in [
        "steady_state_mean_m",
        "steady_state_max_m",
        "rebound_m",
        "peak_force_n",
    ] {
        assert!(usv.get(k).is_some(), "metrics.json misses usv.{k}");
    }
    let uav = &v["uav"];
    for k in [
        "max_ratio_e",
        "max_ratio_eps",
        "settle_time_s",
        "steady_state_max_m",
        "force_total_variation_n",
    ] {
        assert_eq!(
            uav[k].as_array().map(Vec::len),
            Some(3),
            "uav.{k} is not a 3-array"
        );
    }
    for k in ["funnel_violations", "samples_e_outside"] {
        assert!(uav[k].is_u64(), "uav.{k} is not a count");
    }
    assert!(uav.get("min_altitude_m").is_some());
    for k in ["rho_hat", "c_hat", "d_hat"] {
        assert_eq!(
            uav["final"][k].as_array().map(Vec::len),
            Some(3),
            "uav.final.{k}"
        );
    }
}

fn check_run_dir(dir: &Path, steps: usize) {
    let text = std::fs::read_to_string(dir.join("metrics.json")).expect("metrics.json");
    let v: serde_json::Value = serde_json::from_str(&text).expect("metrics.json parses");
    check_metrics(&v);

    let csv = std::fs::read_to_string(dir.join("timeseries.csv")).expect("timeseries.csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    assert_eq!(header, expected_columns(4));
    let rows: Vec<&str> = lines.collect();
    assert_eq!(rows.len(), steps, "one row per step");
    for row in [rows[0], rows[rows.len() - 1]] {
        let fields: Vec<&str> = row.split(',').collect();
        assert_eq!(fields.len(), header.len());
        assert!(fields.iter().all(|f| f.parse::<f64>().is_ok()), "{row}");
    }

    for svg in SVGS {
        let text = std::fs::read_to_string(dir.join(svg)).unwrap_or_else(|_| panic!("{svg}"));
        assert!(text.len() > 1000, "{svg} is nearly empty");
        assert!(text.starts_with("<svg"), "{svg} does not start with <svg");
        assert!(text.trim_end().ends_with("</svg>"), "{svg} is cut");
    }
}

#[test]
fn simulate_case1_writes_every_output() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("run");
    let o = simulate(&[
        "simulate",
        "--case",
        "1",
        "--profile",
        "improved",
        "--duration",
        "2",
        "--out",
        out.to_str().expect("utf-8 path"),
    ]);
    if let Err(e) = o {
        panic!("simulate failed: {e}");
    }
    // 2 s at the default dt of 0.005 s.
    check_run_dir(&out, 400);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(v["case"], 1);
    assert_eq!(v["profile"], "improved");
    assert_eq!(v["scenario"], "paper");
    assert_eq!(v["dt"], 0.005);
    assert_eq!(v["duration"], 2.0);
    assert!(v["initial_error_m"].is_null());
}

#[test]
fn simulate_with_initial_error_and_options() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("e5");
    let o = simulate(&[
        "simulate",
        "--scenario",
        "paper",
        "--case",
        "3",
        "--profile",
        "paper",
        "--initial-error",
        "5",
        "--saturation",
        "on",
        "--dt",
        "0.01",
        "--duration",
        "0.5",
        "--seed",
        "7",
        "--out",
        out.to_str().expect("utf-8 path"),
    ]);
    if let Err(e) = o {
        panic!("simulate failed: {e}");
    }
    check_run_dir(&out, 50);
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(v["case"], 3);
    assert_eq!(v["profile"], "paper");
    assert_eq!(v["initial_error_m"], 5.0);
    assert_eq!(v["saturation"], true);
    assert_eq!(v["seed"], 7);
    // Every USV starts 5 m from its desired point.
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let first: Vec<f64> = lines
        .next()
        .unwrap()
        .split(',')
        .map(|f| f.parse().unwrap())
        .collect();
    for i in 1..=4 {
        let col = header
            .iter()
            .position(|h| *h == format!("usv{i}_e_p_norm"))
            .unwrap();
        assert!(
            (first[col] - 5.0).abs() < 1e-9,
            "usv{i} starts {} m off",
            first[col]
        );
    }
}

fn assert_rejected(args: &[&str], expect_in_message: &str) {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("x");
    let mut all = vec!["simulate"];
    all.extend_from_slice(args);
    all.extend_from_slice(&["--out", out.to_str().expect("utf-8 path")]);
    let Err(message) = simulate(&all) else {
        panic!("{args:?} was accepted");
    };
    assert!(
        message.contains(expect_in_message),
        "{args:?}: message does not mention {expect_in_message:?}: {message}"
    );
    assert!(!out.exists(), "{args:?} still wrote output");
}

#[test]
fn argument_errors_are_reported_without_panic() {
    let run = ["--case", "1", "--profile", "improved"];
    assert_rejected(&["--case", "7", "--profile", "improved"], "--case");
    assert_rejected(&[&run[..], &["--dt", "-1"]].concat(), "--dt");
    assert_rejected(&[&run[..], &["--dt", "nan"]].concat(), "--dt");
    assert_rejected(&[&run[..], &["--dt", "0"]].concat(), "--dt");
    assert_rejected(&[&run[..], &["--duration", "0"]].concat(), "--duration");
    assert_rejected(&[&run[..], &["--duration", "inf"]].concat(), "--duration");
    assert_rejected(
        &[&run[..], &["--dt", "1", "--duration", "0.1"]].concat(),
        "--duration",
    );
    assert_rejected(
        &[&run[..], &["--initial-error", "-3"]].concat(),
        "--initial-error",
    );
    assert_rejected(
        &[&run[..], &["--saturation", "maybe"]].concat(),
        "--saturation",
    );
    assert_rejected(&["--profile", "improved"], "--case");
    assert_rejected(&["--case", "1", "--profile", "best"], "--profile");
    assert_rejected(&["--all", "--case", "1"], "--case");
}
