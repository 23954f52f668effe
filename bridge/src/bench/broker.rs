//! The control path with the broker on and off, side by side in one run (`bridge bench
//! --broker ENDPOINT`): at each control rate, rounds of one run without the broker and one
//! with it (the service publishing on the router as formation `bench`), alternated so that
//! the machine's load falls on both alike; per rate the medians over the rounds of tick
//! jitter and tick to send, and their ratio on/off.
//!
//! Layout: [`compare`] runs the rounds ([`super::control::measure`] does each run);
//! [`side_by_side`] is the sans-IO summary of the runs.

use std::path::Path;
use std::time::Duration;

use serde::Serialize;

use super::control::{self, ControlError, RateFigures};

/// One figure, without and with the broker: medians over the rounds and on/off.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct OffOn {
    pub off: f64,
    pub on: f64,
    pub ratio: f64,
}

/// One control rate's comparison.
#[derive(Debug, Clone, Serialize)]
pub struct RateComparison {
    pub rate_hz: f64,
    pub rounds: usize,
    /// Medians over the rounds of each run's p50 and p99 (us).
    pub tick_jitter_p50_us: OffOn,
    pub tick_jitter_p99_us: OffOn,
    pub tick_to_send_p50_us: OffOn,
    pub tick_to_send_p99_us: OffOn,
    /// Every run in full.
    pub off: Vec<RateFigures>,
    pub on: Vec<RateFigures>,
}

/// The broker's comparison in bench.json.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub endpoint: String,
    pub rates: Vec<RateComparison>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.retain(|x| x.is_finite());
    v.sort_by(f64::total_cmp);
    match v.len() {
        0 => f64::NAN,
        n if n % 2 == 1 => v[n / 2],
        n => (v[n / 2 - 1] + v[n / 2]) / 2.0,
    }
}

fn off_on(off: &[RateFigures], on: &[RateFigures], f: fn(&RateFigures) -> f64) -> OffOn {
    let off = median(off.iter().map(f).collect());
    let on = median(on.iter().map(f).collect());
    OffOn {
        off,
        on,
        ratio: on / off,
    }
}

/// The summary of one rate's runs.
pub fn side_by_side(rate_hz: f64, off: Vec<RateFigures>, on: Vec<RateFigures>) -> RateComparison {
    RateComparison {
        rate_hz,
        rounds: off.len().min(on.len()),
        tick_jitter_p50_us: off_on(&off, &on, |r| r.tick_jitter_us.p50),
        tick_jitter_p99_us: off_on(&off, &on, |r| r.tick_jitter_us.p99),
        tick_to_send_p50_us: off_on(&off, &on, |r| r.tick_to_send_us.p50),
        tick_to_send_p99_us: off_on(&off, &on, |r| r.tick_to_send_us.p99),
        off,
        on,
    }
}

/// `rounds` of off then on at each of `rates`, each run `span` long.
pub async fn compare(
    rates: &[f64],
    rounds: usize,
    span: Duration,
    recording: &Path,
    endpoint: &str,
) -> Result<Comparison, ControlError> {
    let mut out = Vec::new();
    for &hz in rates {
        let (mut off, mut on) = (Vec::new(), Vec::new());
        for round in 0..rounds.max(1) {
            eprintln!("bench: broker off/on at {hz} Hz, round {}", round + 1);
            off.push(control::measure(hz, span, recording, None).await?);
            on.push(control::measure(hz, span, recording, Some(endpoint)).await?);
        }
        out.push(side_by_side(hz, off, on));
    }
    Ok(Comparison {
        endpoint: endpoint.to_string(),
        rates: out,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::stats::Spread;

    fn run(jitter_p99: f64, send_p50: f64) -> RateFigures {
        let s = |p50, p99| Spread { p50, p99, max: p99 };
        RateFigures {
            rate_hz: 100.0,
            ticks: 100,
            misses: 0,
            unmatched: 0,
            tick_to_send_us: s(send_p50, send_p50 * 2.0),
            sample_age_ms: s(1.0, 2.0),
            tick_jitter_us: s(jitter_p99 / 4.0, jitter_p99),
        }
    }

    #[test]
    fn medians_over_the_rounds_and_their_ratio() {
        let off = vec![run(100.0, 50.0), run(300.0, 70.0), run(200.0, 60.0)];
        let on = vec![run(250.0, 90.0), run(210.0, 60.0), run(900.0, 66.0)];
        let c = side_by_side(100.0, off, on);
        assert_eq!(c.rounds, 3);
        assert_eq!(
            (c.tick_jitter_p99_us.off, c.tick_jitter_p99_us.on),
            (200.0, 250.0)
        );
        assert!((c.tick_jitter_p99_us.ratio - 1.25).abs() < 1e-12);
        assert_eq!(
            (c.tick_to_send_p50_us.off, c.tick_to_send_p50_us.on),
            (60.0, 66.0)
        );
        assert_eq!(median(vec![1.0, 4.0]), 2.5);
        assert!(median(vec![]).is_nan());
    }
}
