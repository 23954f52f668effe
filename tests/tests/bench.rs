//! `bridge bench --quick` end to end (the paper's fleet against the built-in plant, ingest
//! on a UDP link, small fleets on one core, the loopback ping-pong): bench.json has every
//! figure, each finite and plausible (positive; p50 <= p99 <= max). A structural test: the
//! figures themselves are the bench's output (docs/performance.md), not asserted here.

use serde_json::Value;

fn number(v: &Value, path: &str) -> f64 {
    let mut at = v;
    for key in path.split('.') {
        at = at
            .get(key)
            .unwrap_or_else(|| panic!("bench.json has no `{path}`: {v:#}"));
    }
    let x = at
        .as_f64()
        .unwrap_or_else(|| panic!("`{path}` is not a number: {at}"));
    assert!(x.is_finite(), "`{path}` = {x}");
    x
}

fn ordered(v: &Value, path: &str, with_max: bool) {
    let p50 = number(v, &format!("{path}.p50"));
    let p99 = number(v, &format!("{path}.p99"));
    assert!(p50 > 0.0, "`{path}.p50` = {p50}");
    assert!(p50 <= p99, "`{path}`: p50 {p50} > p99 {p99}");
    if with_max {
        let max = number(v, &format!("{path}.max"));
        assert!(p99 <= max, "`{path}`: p99 {p99} > max {max}");
    }
}

#[test]
fn quick_bench_writes_every_figure() {
    let dir = tempfile::tempdir().expect("tempdir");
    let args = bridge::bench::BenchArgs {
        out: dir.path().to_path_buf(),
        quick: true,
        seconds: None,
        fleets: None,
        plant_exe: None,
    };
    let report = bridge::bench::main(&args).expect("bench");
    let text = std::fs::read_to_string(dir.path().join("bench.json")).expect("bench.json");
    let v: Value = serde_json::from_str(&text).expect("JSON");
    for hz in ["50", "100", "200"] {
        ordered(&v, &format!("tick_to_send_us.{hz}"), true);
    }
    ordered(&v, "sample_age_ms", false);
    let jitter = number(&v, "tick_jitter_us.p99");
    assert!(jitter >= 0.0, "tick jitter p99 {jitter}");
    assert!(number(&v, "ingest_lossless_fps") > 0.0, "{text}");
    let vehicles = number(&v, "vehicles_at_50hz_on_one_core");
    assert!(vehicles >= 0.0 && vehicles.fract() == 0.0, "{vehicles}");
    assert!(number(&v, "rss_mb_per_vehicle").abs() < 1000.0, "{text}");
    assert!(number(&v, "loopback_rtt_us.p50") > 0.0, "{text}");
    ordered(&v, "loopback_rtt", true);
    // Every rate was measured over ticks that sent the fleet's commands.
    assert_eq!(report.control.len(), 3);
    for r in &report.control {
        assert!(r.ticks > 0, "no tick at {} Hz", r.rate_hz);
    }
    assert!(report.scale.fleets.len() >= 2, "{:?}", report.scale.fleets);
}
