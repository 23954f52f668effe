//! `bridge bench --quick` end to end (the paper's fleet against the built-in plant, ingest
//! on a UDP link, small fleets on one core, the loopback ping-pong): bench.json has every
//! figure, finite, and consistent with what was asked and with itself: percentiles ordered
//! (p50 <= p99 <= max), the headline figures equal to the detailed ones they come from,
//! the three rates and the quick plan's fleets (2 and 4 boats) and ingest steps measured,
//! the lossless ingest rate the best step that lost nothing, the fleet figure the largest
//! fleet that held. A structural test: the values themselves depend on the machine and are
//! the bench's output (docs/performance.md), not asserted here.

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

/// `a` (read back from bench.json) is `b` (the report), up to the JSON's decimal rounding.
fn same(a: f64, b: f64, what: &str) {
    assert!(
        (a - b).abs() <= 1e-9 * b.abs().max(1.0),
        "{what}: bench.json says {a}, the report {b}"
    );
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
        broker: None,
        broker_rounds: 3,
        broker_only: false,
    };
    let report = bridge::bench::main(&args).expect("bench");
    let text = std::fs::read_to_string(dir.path().join("bench.json")).expect("bench.json");
    let v: Value = serde_json::from_str(&text).expect("JSON");
    for hz in ["50", "100", "200"] {
        ordered(&v, &format!("tick_to_send_us.{hz}"), true);
    }
    ordered(&v, "sample_age_ms", false);
    // The headline figures are those of the detailed runs: the 200 Hz run for the sample
    // age and the jitter, each rate's own tick to send.
    let rates: Vec<f64> = report.control.iter().map(|r| r.rate_hz).collect();
    assert_eq!(rates, [50.0, 100.0, 200.0], "the rates measured");
    for (r, hz) in report.control.iter().zip(["50", "100", "200"]) {
        assert!(r.ticks > 0, "no tick at {hz} Hz");
        same(
            number(&v, &format!("tick_to_send_us.{hz}.p99")),
            r.tick_to_send_us.p99,
            &format!("tick to send at {hz} Hz"),
        );
        for (what, s) in [
            ("sample age", r.sample_age_ms),
            ("jitter", r.tick_jitter_us),
        ] {
            assert!(s.p50 <= s.p99 && s.p99 <= s.max, "{hz} Hz {what}: {s:?}");
        }
    }
    let top = &report.control[2];
    same(
        number(&v, "tick_jitter_us.p99"),
        top.tick_jitter_us.p99,
        "jitter",
    );
    same(
        number(&v, "sample_age_ms.p99"),
        top.sample_age_ms.p99,
        "sample age",
    );

    // Ingest: the quick plan's two steps; the figure is the best step that lost nothing.
    let targets: Vec<f64> = report.ingest_steps.iter().map(|s| s.target_fps).collect();
    assert_eq!(targets, [1_000.0, 10_000.0], "the ingest steps");
    for s in &report.ingest_steps {
        assert_eq!(s.lost, s.sent.saturating_sub(s.ingested), "{s:?}");
        assert!(s.socket_drops <= s.lost, "{s:?}");
        assert!(s.sent > 0 && s.sent_fps > 0.0, "nothing sent: {s:?}");
    }
    let best = report
        .ingest_steps
        .iter()
        .filter(|s| s.lost == 0)
        .map(|s| s.sent_fps)
        .fold(0.0, f64::max);
    same(number(&v, "ingest_lossless_fps"), best, "lossless ingest");

    // Boats on one core: the quick plan's fleets in order; the figure is the largest fleet
    // that held (0 when none did), and a fleet holds only with under 1 % of its ticks missed.
    let fleets: Vec<usize> = report.scale.fleets.iter().map(|f| f.vehicles).collect();
    assert_eq!(fleets, [2, 4], "the fleets measured");
    for f in &report.scale.fleets {
        if f.holds {
            assert!(f.ticks > 0 && f.miss_fraction < 0.01, "{f:?}");
        }
        if f.ticks > 0 {
            // Missed slots over all slots (ticks run and missed).
            let fraction = f.misses as f64 / (f.ticks + f.misses) as f64;
            same(f.miss_fraction, fraction, "miss fraction");
        }
    }
    let largest = report
        .scale
        .fleets
        .iter()
        .filter(|f| f.holds)
        .map(|f| f.vehicles)
        .max()
        .unwrap_or(0);
    same(
        number(&v, "vehicles_at_50hz_on_one_core"),
        largest as f64,
        "boats on one core",
    );
    assert!(number(&v, "rss_mb_per_vehicle").abs() < 1000.0, "{text}");
    assert!(number(&v, "loopback_rtt_us.p50") > 0.0, "{text}");
    ordered(&v, "loopback_rtt", true);
    same(
        number(&v, "loopback_rtt_us.p50"),
        report.loopback_rtt.p50,
        "round trip",
    );
    assert!(report.quick);
}
