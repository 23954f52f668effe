//! `bridge scenarios`: a few generated missions flown through the binary. The same seed
//! gives the same files whatever `--jobs`; every scenario is flown or refused with a
//! reason; on a calm sea the figures are finite and within what a working control loop
//! gives.
#![cfg(feature = "plant")]

use std::path::Path;
use std::process::Command;

use serde_json::Value;

fn scenarios(out: &Path, jobs: &str, count: &str) -> Value {
    let o = Command::new(env!("CARGO_BIN_EXE_bridge"))
        .args([
            "scenarios",
            "--count",
            count,
            "--seed",
            "7",
            "--sea",
            "calm",
        ])
        .args(["--duration", "90", "--jobs", jobs, "--out"])
        .arg(out)
        .output()
        .expect("run the bridge binary");
    assert!(
        o.status.success(),
        "scenarios failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let text = std::fs::read_to_string(out.join("summary.json")).expect("summary.json");
    serde_json::from_str(&text).expect("summary.json is JSON")
}

fn num(v: &Value, what: &str) -> f64 {
    v.as_f64()
        .unwrap_or_else(|| panic!("{what} is not a number: {v}"))
}

#[test]
fn the_same_seed_gives_the_same_bytes_and_sane_figures() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let summary = scenarios(&a, "1", "3");
    scenarios(&b, "2", "3");
    for f in ["scenarios.json", "summary.json"] {
        let x = std::fs::read(a.join(f)).expect("first run");
        let y = std::fs::read(b.join(f)).expect("second run");
        assert!(x == y, "{f} differs between --jobs 1 and --jobs 2");
    }
    let text = std::fs::read_to_string(a.join("scenarios.json")).expect("scenarios.json");
    let all: Value = serde_json::from_str(&text).expect("scenarios.json is JSON");
    let list = all["scenarios"].as_array().expect("a list of scenarios");
    assert_eq!(list.len(), 3);
    assert_eq!(summary["scenarios"], 3);
    let (mut flown, mut formed_ones) = (0, 0);
    for (k, s) in list.iter().enumerate() {
        assert_eq!(s["index"], k);
        assert!(s["rerun"]
            .as_str()
            .is_some_and(|r| r.contains(&format!("--only {k}"))));
        if let Some(r) = s["refused"].as_object() {
            let reason = r["reason"].as_str().unwrap_or("");
            assert!(
                !reason.is_empty(),
                "scenario {k} refused without a reason: {s}"
            );
            assert!(s["figures"].is_null());
            continue;
        }
        assert!(
            s["failed"].is_null(),
            "scenario {k} failed: {}",
            s["failed"]
        );
        let f = &s["figures"];
        assert!(f.is_object(), "scenario {k}: neither flown nor refused");
        flown += 1;
        let duration = num(&s["definition"]["duration_s"], "duration_s");
        let flown_s = num(&f["flown_s"], "flown_s");
        assert!(
            (duration - 0.1..duration + 0.1).contains(&flown_s),
            "scenario {k}: flown {flown_s} s of {duration} s"
        );
        // Prepared (armed, the copter up) in well under the 120-s limit.
        let running = num(&f["running_after_s"], "running_after_s");
        assert!(
            (1.0..60.0).contains(&running),
            "scenario {k}: running after {running} s"
        );
        // A boat's link cut is found by the link-loss failsafe within seconds, never before.
        for r in f["rejoins"].as_array().expect("rejoins") {
            let cut = num(&r["cut_at_s"], "cut_at_s");
            if cut + 5.0 < flown_s {
                let lost = num(&r["lost_at_s"], "lost_at_s") - cut;
                assert!(
                    (1.0..5.0).contains(&lost),
                    "scenario {k}: lost {lost} s after the cut"
                );
            }
        }
        // Every control tick at 50 Hz counted once: stepped, paused or skipped.
        let ticks = ["ticks_stepped", "ticks_paused", "ticks_skipped"]
            .iter()
            .map(|n| num(&f[*n], n))
            .sum::<f64>();
        assert!(
            (ticks - 50.0 * flown_s).abs() < 2.0,
            "scenario {k}: {ticks} ticks in {flown_s} s"
        );
        assert!(num(&f["ticks_stepped"], "stepped") > 0.9 * ticks);
        // The separation is from the true positions, over the whole run.
        let sep = num(&f["separation"]["min_m"], "separation");
        assert!(
            (0.0..30.0).contains(&sep),
            "scenario {k}: separation {sep} m"
        );
        // Once formed, the followers stay within metres of their slots, the copter too.
        if f["formed_s"].is_null() {
            continue;
        }
        let formed = num(&f["formed_s"], "formed_s");
        assert!(
            (0.0..flown_s).contains(&formed),
            "scenario {k}: formed at {formed} s"
        );
        for (name, bound) in [
            ("followers_rms_m", 3.0),
            ("followers_max_m", 10.0),
            ("copter_rms_m", 2.0),
            ("copter_max_m", 5.0),
        ] {
            let x = num(&f[name], name);
            assert!((0.0..bound).contains(&x), "scenario {k}: {name} {x}");
        }
        let (rms, max) = (
            num(&f["followers_rms_m"], "rms"),
            num(&f["followers_max_m"], "max"),
        );
        assert!(
            0.0 < rms && rms <= max,
            "scenario {k}: RMS {rms} m, max {max} m"
        );
        formed_ones += 1;
    }
    assert!(formed_ones > 0, "no scenario formed up on a calm sea");
    assert_eq!(summary["flown"], flown);
    assert_eq!(
        num(&summary["refused"], "refused") + num(&summary["flown"], "flown"),
        3.0
    );
}

/// The summary piped into a reader that has gone (`| head -1`, closed before the summary is
/// written): the files are written and the run succeeds, with no panic on the broken pipe.
#[test]
fn a_closed_stdout_is_no_failure() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let out = tmp.path().join("c");
    let mut child = Command::new(env!("CARGO_BIN_EXE_bridge"))
        .args(["scenarios", "--count", "1", "--seed", "7", "--sea", "calm"])
        .args(["--duration", "30", "--jobs", "1", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run the bridge binary");
    drop(child.stdout.take());
    let o = child.wait_with_output().expect("the run ends");
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "failed: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    assert!(out.join("summary.json").is_file());
}
