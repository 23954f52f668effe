//! The paper's experiment in closed loop against the real plant (sitl-plant), checked against
//! the claims of docs/results.md that the improved profile makes hold.

use controller::experiment::run;
use controller::metrics::{Metrics, MetricsAccumulator, RunInfo};
use controller::{Formation, FormationConfig, Profile, UavCase};
use sitl_plant::scenario::PaperScenario;

const DT: f64 = 0.005;

fn simulate(
    profile: Profile,
    case: UavCase,
    initial_error: Option<f64>,
    dt: f64,
    duration: f64,
) -> Metrics {
    let config = FormationConfig::paper(profile, case);
    let info = RunInfo::new("paper", &config, dt, duration, initial_error);
    let mut formation = Formation::new(config).expect("paper configuration is valid");
    let scenario = match initial_error {
        Some(e) => PaperScenario::with_initial_error(1, e),
        None => PaperScenario::paper(1),
    };
    let mut plant = scenario.build();
    let mut acc = MetricsAccumulator::new(info);
    let steps = (duration / dt).round() as usize;
    run(&mut plant, &mut formation, dt, steps, |s| acc.push(s));
    acc.finish()
}

fn bounded(v: &[f64; 3], lim: f64) -> bool {
    v.iter().all(|x| x.is_finite() && x.abs() < lim)
}

/// Case 1, both profiles: the UAV error never leaves the funnel, the estimates stay bounded,
/// nothing is non-finite.
#[test]
fn case1_stays_in_the_funnel_in_both_profiles() {
    for profile in [Profile::Paper, Profile::Improved] {
        let m = simulate(profile, UavCase::Case1, None, DT, 30.0);
        assert!(
            !m.nonfinite,
            "{profile:?}: non-finite at {:?}",
            m.first_nonfinite_s
        );
        assert_eq!(m.uav.funnel_violations, 0, "{profile:?}: guard clips");
        assert_eq!(m.uav.samples_e_outside, 0, "{profile:?}: e outside p(t)");
        assert_eq!(
            m.uav.samples_eps_outside, 0,
            "{profile:?}: eps outside p(t)"
        );
        assert!(
            m.uav.max_ratio_e.iter().all(|r| *r < 1.0),
            "{profile:?}: {:?}",
            m.uav.max_ratio_e
        );
        let f = &m.uav.final_;
        assert!(
            f.rho_hat.iter().all(|r| (0.2..=2.0).contains(r)),
            "{profile:?}: {:?}",
            f.rho_hat
        );
        assert!(
            bounded(&f.c_hat, 1.0) && bounded(&f.d_hat, 1.0),
            "{profile:?}: {f:?}"
        );
        // Every axis reaches p_inf by T_f and stays there.
        for (k, t) in m.uav.settle_time_s.iter().enumerate() {
            let t = t.unwrap_or(f64::INFINITY);
            assert!(t <= 3.0, "{profile:?}: axis {k} settles at {t}");
        }
    }
}

/// Claim 1 in the improved profile: every USV below 0.05 m within 3 s, no rebound above
/// 0.05 m, 1e-3 m or better in steady state.
#[test]
fn improved_usv_formation_settles_within_3s_without_rebound() {
    let m = simulate(Profile::Improved, UavCase::Case1, None, DT, 30.0);
    let t = m.usv.settle_time_s.m0_05.unwrap_or(f64::INFINITY);
    assert!(t <= 3.0, "settles below 0.05 m at {t} s");
    assert!(m.usv.rebound_m < 0.05, "rebound {}", m.usv.rebound_m);
    let ss = m.usv.steady_state_max_m.unwrap_or(f64::INFINITY);
    assert!(ss < 1e-3, "steady-state max {ss}");
}

/// Claim 2 in the improved profile, saturation off: the settling time stays below 3 s for
/// initial errors of 1, 5 and 20 m at the paper's dt. (At 100 m the loop sampled at 5 ms
/// diverges; see docs/results.md and the test below at 1 ms.)
#[test]
fn improved_settling_time_is_bounded_over_initial_errors() {
    for e in [1.0, 5.0, 20.0] {
        let m = simulate(Profile::Improved, UavCase::Case1, Some(e), DT, 10.0);
        assert!(!m.nonfinite, "E = {e}");
        let t = m.usv.settle_time_s.m0_05.unwrap_or(f64::INFINITY);
        assert!(t <= 3.0, "E = {e} m: settles at {t} s");
        assert!(
            m.usv.rebound_m < 0.05,
            "E = {e} m: rebound {}",
            m.usv.rebound_m
        );
    }
}

#[test]
fn improved_settles_from_100m_when_sampled_at_1ms() {
    let m = simulate(Profile::Improved, UavCase::Case1, Some(100.0), 0.001, 5.0);
    assert!(!m.nonfinite);
    let t = m.usv.settle_time_s.m0_05.unwrap_or(f64::INFINITY);
    assert!(t <= 3.0, "settles at {t} s");
}

/// The paper profile's finding: its observers integrate the tracking error and wind up, so
/// its settling time grows with the initial error (docs/control.md, the USVs' **I**).
#[test]
fn paper_settling_time_grows_with_the_initial_error() {
    let t = |e: f64| {
        simulate(Profile::Paper, UavCase::Case1, Some(e), DT, 30.0)
            .usv
            .settle_time_s
            .m0_05
            .unwrap_or(f64::INFINITY)
    };
    let (t1, t20) = (t(1.0), t(20.0));
    assert!(t20 > t1 + 1.0, "1 m: {t1} s, 20 m: {t20} s");
}

/// Case 2 keeps the estimates at their nominal values; Case 3 chatters (its force total
/// variation is an order of magnitude above Case 1's).
#[test]
fn case2_holds_estimates_and_case3_chatters() {
    let m2 = simulate(Profile::Paper, UavCase::Case2, None, DT, 30.0);
    assert_eq!(m2.uav.final_.rho_hat, [1.0; 3]);
    assert_eq!(m2.uav.final_.c_hat, [0.0; 3]);
    let m1 = simulate(Profile::Paper, UavCase::Case1, None, DT, 30.0);
    let m3 = simulate(Profile::Paper, UavCase::Case3, None, DT, 30.0);
    assert!(!m3.nonfinite);
    assert!(m3.uav.force_total_variation_n[2] > 10.0 * m1.uav.force_total_variation_n[2]);
}

/// Determinism: the same seed gives bit-identical metrics.
#[test]
fn runs_are_deterministic() {
    let a = simulate(Profile::Improved, UavCase::Case1, None, DT, 5.0);
    let b = simulate(Profile::Improved, UavCase::Case1, None, DT, 5.0);
    assert_eq!(
        serde_json::to_string(&a).ok(),
        serde_json::to_string(&b).ok()
    );
}
