//! `bridge simulate`: the binary still embeds the offline experiment (the `experiment` crate,
//! whose own tests check the outputs and the argument errors).
#![cfg(feature = "plant")]

use std::process::{Command, Output};

fn bridge(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bridge"))
        .args(args)
        .output()
        .expect("run the bridge binary")
}

#[test]
fn simulate_runs_a_short_case() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("run");
    let o = bridge(&[
        "simulate",
        "--case",
        "1",
        "--profile",
        "improved",
        "--duration",
        "0.5",
        "--out",
        out.to_str().expect("utf-8 path"),
    ]);
    assert!(
        o.status.success(),
        "simulate failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).expect("timeseries.csv");
    // A header and 0.5 s at the default dt of 0.005 s.
    assert_eq!(csv.lines().count(), 1 + 100);
    assert!(
        csv.starts_with("t,usv1_x,"),
        "{}",
        &csv[..40.min(csv.len())]
    );
    for f in ["metrics.json", "usv_error.svg", "trajectory_2d.svg"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
}

#[test]
fn simulate_argument_errors_exit_without_panic() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("x");
    let o = bridge(&[
        "simulate",
        "--case",
        "1",
        "--profile",
        "improved",
        "--dt",
        "1",
        "--duration",
        "0.1",
        "--out",
        out.to_str().expect("utf-8 path"),
    ]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert_ne!(o.status.code(), Some(101), "panicked: {stderr}");
    assert!(stderr.contains("--duration"), "{stderr}");
    assert!(!out.exists());
}

#[test]
fn help_lists_the_subcommands() {
    // Without a subcommand the binary runs the service (the embedded default), so the
    // command-line reference is `--help`.
    let o = bridge(&["--help"]);
    assert_eq!(o.status.code(), Some(0));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("simulate"), "{out}");
    assert!(out.contains("serve"), "{out}");
}
