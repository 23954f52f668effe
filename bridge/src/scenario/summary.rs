//! The suite's distributions and targets (`summary.json`).
//!
//! A distribution is over what its figure is of: scenarios (formed, the run's RMS, the
//! copter, the separation), windows (120 s after the confirmed hold), changes, successions
//! or rejoins; p50 / p90 / p99 / max by nearest rank, with the number that never reached
//! the figure (`missing`: never formed, never in its slot before the run ended). A target
//! counts what meets it over the same population, the missing ones as not met, and names
//! the worst case (its value and scenario) so that a miss says by how much.
//!
//! The targets:
//!
//! * followers RMS <= 0.3 m and max <= 0.6 m in every 120-s window (corners included),
//!   over all windows and over the windows with no event in or within 30 s before them;
//! * the copter's horizontal RMS <= 0.1 m over the run after the confirmed hold;
//! * a formation change: every boat in its new slot within 40 s of the request;
//! * the separation of two boats never below the formation's `min_separation_m`;
//! * a successor leading within 10 s of the leader leaving;
//! * a boat back from a loss in its slot within 60 s of being back.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::generate::Kind;
use super::measure::Window;
use super::ScenarioResult;
use crate::model::FormationAxes;

pub const FOLLOWERS_RMS_M: f64 = 0.3;
pub const FOLLOWERS_MAX_M: f64 = 0.6;
pub const COPTER_RMS_M: f64 = 0.1;
pub const CHANGE_S: f64 = 40.0;
pub const SUCCESSOR_S: f64 = 10.0;
pub const REJOIN_S: f64 = 60.0;

/// Percentiles of one figure.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Distribution {
    /// Values measured, and cases that never reached the figure.
    pub n: usize,
    pub missing: usize,
    pub p50: Option<f64>,
    pub p90: Option<f64>,
    pub p99: Option<f64>,
    pub max: Option<f64>,
}

/// One target over its population.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Target {
    pub target: String,
    pub met: usize,
    pub of: usize,
    pub fraction: Option<f64>,
    /// The worst case: its figure (none: never reached) and scenario.
    pub worst: Option<f64>,
    pub worst_scenario: Option<u64>,
}

/// The refusals of one reason.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Reason {
    pub count: usize,
    /// By stage: `mission`, `change 1`, ...
    pub stages: BTreeMap<String, usize>,
    /// The first scenarios refused so (at most 5) and one message.
    pub scenarios: Vec<u64>,
    pub example: String,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub seed: u64,
    pub scenarios: usize,
    pub flown: usize,
    pub refused: usize,
    pub failed: usize,
    /// Refused before flying, by reason.
    pub refusals: BTreeMap<String, Reason>,
    /// Refused while flying: changes and rejoins the planner refused then, by reason.
    pub refused_in_flight: BTreeMap<String, usize>,
    /// Why scenarios failed (their preparation), and which.
    pub failures: Vec<(u64, String)>,
    /// The missions the divergence guard would have held, and the others.
    pub guard_held: usize,
    pub guard_first_breach: BTreeMap<String, usize>,
    pub distributions: BTreeMap<String, Distribution>,
    pub targets: Vec<Target>,
    /// The window target (all windows) by reference, axes and speed.
    pub windows_by: BTreeMap<String, Target>,
}

/// The value at quantile `q` of `sorted` by nearest rank.
fn quantile(sorted: &[f64], q: f64) -> Option<f64> {
    if sorted.is_empty() {
        return None;
    }
    let rank = (q * sorted.len() as f64).ceil() as usize;
    sorted.get(rank.clamp(1, sorted.len()) - 1).copied()
}

/// The distribution of `values` (none: never reached).
pub fn distribution(values: impl IntoIterator<Item = Option<f64>>) -> Distribution {
    let mut v = Vec::new();
    let mut missing = 0;
    for x in values {
        match x {
            Some(x) if x.is_finite() => v.push(x),
            _ => missing += 1,
        }
    }
    v.sort_by(f64::total_cmp);
    Distribution {
        n: v.len(),
        missing,
        p50: quantile(&v, 0.5),
        p90: quantile(&v, 0.9),
        p99: quantile(&v, 0.99),
        max: v.last().copied(),
    }
}

/// A target over `cases`: (scenario, figure, met); the worst is the largest figure, or a
/// case that never reached it.
fn target(name: &str, cases: &[(u64, Option<f64>, bool)]) -> Target {
    let met = cases.iter().filter(|c| c.2).count();
    let worst = cases
        .iter()
        .filter(|c| !c.2)
        .max_by(|a, b| match (a.1, b.1) {
            (None, None) => std::cmp::Ordering::Equal,
            (None, _) => std::cmp::Ordering::Greater,
            (_, None) => std::cmp::Ordering::Less,
            (Some(x), Some(y)) => x.total_cmp(&y),
        })
        .or_else(|| {
            cases
                .iter()
                .max_by(|a, b| a.1.unwrap_or(f64::NAN).total_cmp(&b.1.unwrap_or(f64::NAN)))
        });
    Target {
        target: name.into(),
        met,
        of: cases.len(),
        fraction: (!cases.is_empty()).then(|| met as f64 / cases.len() as f64),
        worst: worst.and_then(|w| w.1),
        worst_scenario: worst.map(|w| w.0),
    }
}

fn window_ok(w: &Window) -> bool {
    w.followers_rms_m.is_some_and(|r| r <= FOLLOWERS_RMS_M)
        && w.followers_max_m.is_some_and(|m| m <= FOLLOWERS_MAX_M)
}

/// A window's figure for the target: its max over the max's bound, or its RMS over the
/// RMS's bound, whichever is the larger (1 at the bound).
fn window_figure(w: &Window) -> Option<f64> {
    Some((w.followers_max_m? / FOLLOWERS_MAX_M).max(w.followers_rms_m? / FOLLOWERS_RMS_M))
}

fn speed_band(v: f64) -> &'static str {
    if v < 0.7 {
        "speed below 0.7 m/s"
    } else if v < 1.1 {
        "speed 0.7-1.1 m/s"
    } else {
        "speed from 1.1 m/s"
    }
}

/// The suite's summary.
pub fn summarise(seed: u64, results: &[ScenarioResult]) -> Summary {
    let mut s = Summary {
        seed,
        scenarios: results.len(),
        flown: 0,
        refused: 0,
        failed: 0,
        refusals: BTreeMap::new(),
        refused_in_flight: BTreeMap::new(),
        failures: Vec::new(),
        guard_held: 0,
        guard_first_breach: BTreeMap::new(),
        distributions: BTreeMap::new(),
        targets: Vec::new(),
        windows_by: BTreeMap::new(),
    };
    for r in results {
        if let Some(f) = &r.refused {
            s.refused += 1;
            let e = s
                .refusals
                .entry(f.reason.clone())
                .or_insert_with(|| Reason {
                    count: 0,
                    stages: BTreeMap::new(),
                    scenarios: Vec::new(),
                    example: f.message.clone(),
                });
            e.count += 1;
            *e.stages.entry(f.stage.clone()).or_default() += 1;
            if e.scenarios.len() < 5 {
                e.scenarios.push(r.index);
            }
        }
        if let Some(why) = &r.failed {
            s.failed += 1;
            s.failures.push((r.index, why.clone()));
        }
    }
    let flown: Vec<(&ScenarioResult, &super::measure::Figures)> = results
        .iter()
        .filter_map(|r| r.figures.as_ref().map(|f| (r, f)))
        .collect();
    s.flown = flown.len();
    for (_, f) in &flown {
        let refusals = f.changes.iter().filter_map(|c| c.refused.as_deref());
        let rejoins = f.rejoins.iter().filter_map(|c| c.refused.as_deref());
        for why in refusals.chain(rejoins) {
            let key = why.split(':').next().unwrap_or(why).to_string();
            *s.refused_in_flight.entry(key).or_default() += 1;
        }
        if f.guard.held {
            s.guard_held += 1;
            let id = f.guard.first_id.as_deref().unwrap_or("?");
            // vehicle.N.what -> what
            let what = id.rsplit('.').next().unwrap_or(id).to_string();
            *s.guard_first_breach.entry(what).or_default() += 1;
        }
    }
    distributions(&mut s, &flown);
    targets(&mut s, &flown);
    s
}

fn distributions(s: &mut Summary, flown: &[(&ScenarioResult, &super::measure::Figures)]) {
    let d = &mut s.distributions;
    let windows = || flown.iter().flat_map(|(_, f)| f.windows.iter());
    let steady = || windows().filter(|w| w.events.is_empty());
    let mut put = |name: &str, v: Distribution| {
        d.insert(name.into(), v);
    };
    put(
        "running_after_s",
        distribution(flown.iter().map(|(_, f)| Some(f.running_after_s))),
    );
    put(
        "formed_s",
        distribution(flown.iter().map(|(_, f)| f.formed_s)),
    );
    put(
        "window_followers_rms_m",
        distribution(windows().map(|w| w.followers_rms_m)),
    );
    put(
        "window_followers_max_m",
        distribution(windows().map(|w| w.followers_max_m)),
    );
    put(
        "steady_window_followers_rms_m",
        distribution(steady().map(|w| w.followers_rms_m)),
    );
    put(
        "steady_window_followers_max_m",
        distribution(steady().map(|w| w.followers_max_m)),
    );
    put(
        "window_leader_rms_m",
        distribution(windows().map(|w| w.leader_rms_m)),
    );
    put(
        "window_copter_rms_m",
        distribution(windows().map(|w| w.copter_rms_m)),
    );
    put(
        "run_followers_rms_m",
        distribution(flown.iter().map(|(_, f)| f.followers_rms_m)),
    );
    put(
        "run_followers_max_m",
        distribution(flown.iter().map(|(_, f)| f.followers_max_m)),
    );
    put(
        "run_copter_rms_m",
        distribution(flown.iter().map(|(_, f)| f.copter_rms_m)),
    );
    put(
        "run_copter_max_m",
        distribution(flown.iter().map(|(_, f)| f.copter_max_m)),
    );
    put(
        "separation_min_m",
        distribution(
            flown
                .iter()
                .map(|(_, f)| f.separation.as_ref().map(|x| x.min_m)),
        ),
    );
    put(
        "separation_margin_m",
        distribution(flown.iter().map(|(r, f)| {
            let min = r.definition.formation.min_separation_m;
            f.separation.as_ref().map(|x| x.min_m - min)
        })),
    );
    put(
        "separation_in_formation_margin_m",
        distribution(flown.iter().map(|(r, f)| {
            let min = r.definition.formation.min_separation_m;
            f.separation_in_formation.as_ref().map(|x| x.min_m - min)
        })),
    );
    let changes = || {
        flown
            .iter()
            .flat_map(|(_, f)| f.changes.iter())
            .filter(|c| c.refused.is_none())
    };
    put(
        "change_in_slot_s",
        distribution(changes().map(|c| c.in_slot_s)),
    );
    put(
        "change_largest_move_m",
        distribution(changes().map(|c| Some(c.largest_move_m))),
    );
    let successions = || flown.iter().flat_map(|(_, f)| f.successions.iter());
    put(
        "successor_leading_s",
        distribution(successions().map(|c| c.leading_s)),
    );
    put(
        "leader_left_after_cut_s",
        distribution(successions().map(|c| Some(c.left_at_s - c.cut_at_s))),
    );
    let rejoins = || flown.iter().flat_map(|(_, f)| f.rejoins.iter());
    put(
        "lost_after_cut_s",
        distribution(rejoins().map(|r| r.lost_at_s.map(|l| l - r.cut_at_s))),
    );
    put(
        "rejoin_prepared_s",
        distribution(rejoins().map(|r| Some(r.rejoined_at_s? - r.back_at_s?))),
    );
    put(
        "rejoin_in_slot_s",
        distribution(rejoins().map(|r| r.in_slot_s)),
    );
    put(
        "guard_usv_error_max_m",
        distribution(flown.iter().map(|(_, f)| Some(f.guard.usv_error_max_m))),
    );
    put(
        "guard_uav_error_max_m",
        distribution(flown.iter().map(|(_, f)| Some(f.guard.uav_error_max_m))),
    );
    put(
        "ticks_paused",
        distribution(flown.iter().map(|(_, f)| Some(f.ticks_paused as f64))),
    );
}

fn targets(s: &mut Summary, flown: &[(&ScenarioResult, &super::measure::Figures)]) {
    let window_cases = |steady_only: bool| -> Vec<(u64, Option<f64>, bool)> {
        flown
            .iter()
            .flat_map(|(r, f)| f.windows.iter().map(move |w| (r.index, w)))
            .filter(|(_, w)| !steady_only || w.events.is_empty())
            .map(|(k, w)| (k, window_figure(w), window_ok(w)))
            .collect()
    };
    let followers = format!(
        "followers RMS <= {FOLLOWERS_RMS_M} m and max <= {FOLLOWERS_MAX_M} m per 120-s window (figure: the larger of max / {FOLLOWERS_MAX_M} and RMS / {FOLLOWERS_RMS_M})"
    );
    s.targets.push(target(&followers, &window_cases(false)));
    s.targets.push(target(
        &format!("{followers}, windows with no event"),
        &window_cases(true),
    ));
    let copter: Vec<_> = flown
        .iter()
        .map(|(r, f)| {
            let ok = f.copter_rms_m.is_some_and(|x| x <= COPTER_RMS_M);
            (r.index, f.copter_rms_m, ok)
        })
        .collect();
    s.targets.push(target(
        &format!("the copter's horizontal RMS <= {COPTER_RMS_M} m over the run"),
        &copter,
    ));
    let changes: Vec<_> = flown
        .iter()
        .flat_map(|(r, f)| f.changes.iter().map(move |c| (r.index, c)))
        .map(|(k, c)| (k, c.in_slot_s, c.in_slot_s.is_some_and(|x| x <= CHANGE_S)))
        .collect();
    s.targets.push(target(
        &format!("a formation change in its new slots within {CHANGE_S} s"),
        &changes,
    ));
    let separation = |members: bool| -> Vec<(u64, Option<f64>, bool)> {
        flown
            .iter()
            .map(|(r, f)| {
                let min = r.definition.formation.min_separation_m;
                let sep = if members {
                    &f.separation_in_formation
                } else {
                    &f.separation
                };
                // The figure: how far below the minimum (m; negative: above it).
                let below = sep.as_ref().map(|x| min - x.min_m);
                (r.index, below, below.is_some_and(|b| b <= 0.0))
            })
            .collect()
    };
    let sep = "two boats never closer than min_separation_m (figure: how far below it, m)";
    s.targets
        .push(target(&format!("{sep}, every pair"), &separation(false)));
    s.targets.push(target(
        &format!("{sep}, pairs both in the formation"),
        &separation(true),
    ));
    let successions: Vec<_> = flown
        .iter()
        .flat_map(|(r, f)| f.successions.iter().map(move |c| (r.index, c)))
        .map(|(k, c)| {
            (
                k,
                c.leading_s,
                c.leading_s.is_some_and(|x| x <= SUCCESSOR_S),
            )
        })
        .collect();
    s.targets.push(target(
        &format!("a successor leading within {SUCCESSOR_S} s"),
        &successions,
    ));
    let rejoins: Vec<_> = flown
        .iter()
        .flat_map(|(r, f)| f.rejoins.iter().map(move |c| (r.index, c)))
        .map(|(k, c)| (k, c.in_slot_s, c.in_slot_s.is_some_and(|x| x <= REJOIN_S)))
        .collect();
    s.targets.push(target(
        &format!("a boat back in its slot within {REJOIN_S} s"),
        &rejoins,
    ));
    let mut by: BTreeMap<String, Vec<(u64, Option<f64>, bool)>> = BTreeMap::new();
    for (r, f) in flown {
        let d = &r.definition;
        let kind = match d.kind {
            Kind::Circle => "reference circle",
            Kind::Line => "reference line",
            Kind::Polygon => "reference polygon",
        };
        let axes = match d.formation.axes {
            FormationAxes::Earth => "axes earth",
            FormationAxes::Leader => "axes leader",
        };
        for w in &f.windows {
            let case = (r.index, window_figure(w), window_ok(w));
            for key in [kind, axes, speed_band(d.speed_m_s)] {
                by.entry(key.into()).or_default().push(case);
            }
        }
    }
    s.windows_by = by
        .into_iter()
        .map(|(k, cases)| {
            let t = target(&k, &cases);
            (k, t)
        })
        .collect();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_and_missing_cases() {
        let d = distribution((1..=100).map(|x| Some(f64::from(x))).chain([None]));
        assert_eq!((d.n, d.missing), (100, 1));
        assert_eq!(
            (d.p50, d.p90, d.p99, d.max),
            (Some(50.0), Some(90.0), Some(99.0), Some(100.0))
        );
        let t = target(
            "t",
            &[
                (1, Some(0.5), true),
                (2, None, false),
                (3, Some(9.0), false),
            ],
        );
        assert_eq!((t.met, t.of), (1, 3));
        // Never reached is the worst.
        assert_eq!((t.worst, t.worst_scenario), (None, Some(2)));
        let t = target("t", &[(1, Some(0.5), true), (4, Some(0.7), true)]);
        assert_eq!(
            (t.worst, t.worst_scenario, t.fraction),
            (Some(0.7), Some(4), Some(1.0))
        );
    }

    fn window(rms: f64, max: f64, events: &[&str]) -> Window {
        Window {
            t0_s: 0.0,
            followers_rms_m: Some(rms),
            followers_max_m: Some(max),
            leader_rms_m: Some(0.05),
            copter_rms_m: Some(0.05),
            copter_max_m: Some(0.1),
            events: events.iter().map(|e| (*e).to_string()).collect(),
        }
    }

    #[test]
    fn a_suite_counts_refusals_and_judges_each_target_over_its_population() {
        use super::super::admit::Refusal;
        use super::super::generate::{generate, Bounds};
        use super::super::measure::{tests::figures, ChangeFigures, Separation};
        let b = Bounds {
            speed_max: 1.5,
            altitude: 10.0,
        };
        let refused = ScenarioResult {
            index: 0,
            rerun: String::new(),
            definition: generate(1, 0, &b),
            refused: Some(Refusal {
                stage: "change 1".into(),
                reason: "route.inner_slot".into(),
                message: "a turn of radius 8 m".into(),
            }),
            failed: None,
            figures: None,
        };
        let definition = generate(1, 1, &b);
        let min_sep = definition.formation.min_separation_m;
        let mut f = figures();
        // One window within both bounds, one 0.01 m over the RMS bound after a change.
        f.windows = vec![window(0.2, 0.5, &[]), window(0.31, 0.5, &["change"])];
        f.copter_rms_m = Some(0.12);
        let change = |in_slot_s| ChangeFigures {
            at_s: 80.0,
            largest_move_m: 12.0,
            refused: None,
            in_slot_s,
        };
        f.changes = vec![change(Some(35.0)), change(None)];
        f.separation = Some(Separation {
            min_m: min_sep - 0.25,
            pair: [0, 1],
            at_s: 3.0,
        });
        let flown = ScenarioResult {
            index: 1,
            rerun: String::new(),
            definition,
            refused: None,
            failed: None,
            figures: Some(f),
        };
        let s = summarise(1, &[refused, flown]);
        assert_eq!((s.scenarios, s.flown, s.refused, s.failed), (2, 1, 1, 0));
        let r = &s.refusals["route.inner_slot"];
        assert_eq!((r.count, r.scenarios.clone()), (1, vec![0]));
        assert_eq!(r.stages.get("change 1"), Some(&1));
        let t = &s.targets;
        assert_eq!((t[0].met, t[0].of, t[0].worst_scenario), (1, 2, Some(1)));
        assert!(t[0].worst.is_some_and(|w| (w - 0.31 / 0.3).abs() < 1e-12));
        // The window after the change is not a steady one.
        assert_eq!((t[1].met, t[1].of), (1, 1));
        assert_eq!((t[2].met, t[2].of, t[2].worst), (0, 1, Some(0.12)));
        // A change never in its slots is the worst.
        assert_eq!((t[3].met, t[3].of, t[3].worst), (1, 2, None));
        assert_eq!((t[4].met, t[4].of), (0, 1));
        assert!(t[4].worst.is_some_and(|w| (w - 0.25).abs() < 1e-9));
        let d = &s.distributions["window_followers_rms_m"];
        assert_eq!((d.n, d.p50, d.max), (2, Some(0.2), Some(0.31)));
        assert_eq!(s.distributions["change_in_slot_s"].missing, 1);
    }
}
