//! The experiment's figures of merit, accumulated online.
//!
//! [`MetricsAccumulator::push`] sees every step's [`Sample`] of an offline run and keeps only
//! fixed-size running figures (no allocation per push); [`MetricsAccumulator::finish`] turns
//! them into [`Metrics`], which serialises to the `metrics.json` of the experiment command.
//!
//! Definitions (the claims of docs/results.md are judged against them):
//!
//! * USV figures are over the *worst vehicle*: at each sample the error is
//!   `max_i |e_p,i|` (`status.usvs[i].e_p`). A NaN in any vehicle's error makes the worst
//!   error NaN (never "good").
//! * A *settle time* for a threshold is the time of the first sample of the final run of
//!   samples whose error is below the threshold (strictly): 0 (the first sample's time) if the
//!   error is always below, `None` (JSON null) if the last sample is not below.
//! * *Steady state* is over the samples with `t >= 2/3 duration` (the last third).
//! * `rebound_m`: after the worst-vehicle error first drops below 0.05 m, the largest
//!   worst-vehicle error reached at a sample where the error *rises* (is larger than at the
//!   previous sample). 0.0 when it never rises again after the drop, and also 0.0 when it never
//!   drops below 0.05 m (then `rebound_from_s` is null and the 0.05 m settle time is null, which
//!   is what tells the two apart).
//! * `peak_force_n`: max over samples and vehicles of |[tau_u, tau_v]| of the command.
//! * UAV ratios: per axis, max over samples of |e_k| / p_k (and |eps_k| / p_k), samples with
//!   p_k <= 0 or non-finite skipped. Case 3 reports against the same funnel, which it does not
//!   use.
//! * `funnel_violations`: the controller's own count of guard clips (`status.uav.clips` at the
//!   last sample). `samples_e_outside` / `samples_eps_outside`: the number of samples at which
//!   any axis has |e_k| >= p_k (resp. |eps_k| >= p_k).
//! * UAV settle time per axis: the settle definition above with |e_k| < p_inf,k as good.
//! * `force_total_variation_n`: per axis, the sum over samples with t >= 2 s of
//!   |F_k(t) - F_k(t - dt)| (the previous sample's force, which may lie before 2 s).
//! * `nonfinite`: any NaN or infinity in any measurement, command or status field.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::config::{FormationConfig, Profile, UavCase};
use crate::experiment::Sample;
use crate::sig::all_finite;
use crate::status::{FormationStatus, UavStatus, UsvStatus};
use crate::types::{FormationCommand, FormationMeasurement};

/// The USV settle thresholds (m), in the order of [`SettleTimes`].
pub const USV_SETTLE_THRESHOLDS: [f64; 3] = [0.05, 0.01, 0.001];

/// The threshold (m) below which the USV error counts as "arrived" for `rebound_m`.
pub const REBOUND_THRESHOLD: f64 = 0.05;

/// Force total variation starts at this time (s).
pub const TOTAL_VARIATION_FROM: f64 = 2.0;

/// What a run is, copied into its metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    pub scenario: String,
    pub case: UavCase,
    pub profile: Profile,
    /// Whether the actuator limits were on.
    pub saturation: bool,
    /// Control/integration step (s).
    pub dt: f64,
    /// Run length (s); the steady state is its last third.
    pub duration: f64,
    /// The `--initial-error` placement, if any (m).
    pub initial_error_m: Option<f64>,
    /// The funnel's final width p_inf per axis (m), the UAV's settle thresholds.
    pub p_inf: Vector3<f64>,
}

impl RunInfo {
    /// A run of `config` (case, profile, saturation and p_inf taken from it).
    pub fn new(
        scenario: impl Into<String>,
        config: &FormationConfig,
        dt: f64,
        duration: f64,
        initial_error_m: Option<f64>,
    ) -> Self {
        Self {
            scenario: scenario.into(),
            case: config.case,
            profile: config.profile,
            saturation: config.saturation,
            dt,
            duration,
            initial_error_m,
            p_inf: config.funnel.p_inf,
        }
    }
}

/// The case as the number of the paper's section 5 (1, 2 or 3).
pub fn case_number(case: UavCase) -> u8 {
    match case {
        UavCase::Case1 => 1,
        UavCase::Case2 => 2,
        UavCase::Case3 => 3,
    }
}

/// USV settle times per threshold (s), null where the error does not stay below.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SettleTimes {
    #[serde(rename = "0.05")]
    pub m0_05: Option<f64>,
    #[serde(rename = "0.01")]
    pub m0_01: Option<f64>,
    #[serde(rename = "0.001")]
    pub m0_001: Option<f64>,
}

/// The USV formation's figures (worst vehicle).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UsvMetrics {
    pub settle_time_s: SettleTimes,
    /// Mean of the worst-vehicle error over the last third (m); null if no sample there.
    pub steady_state_mean_m: Option<f64>,
    /// Max of the worst-vehicle error over the last third (m); null if no sample there.
    pub steady_state_max_m: Option<f64>,
    /// See the module doc (m).
    pub rebound_m: f64,
    /// Time of the first sample with the worst-vehicle error below 0.05 m (s).
    pub rebound_from_s: Option<f64>,
    /// Largest |[tau_u, tau_v]| commanded to any vehicle (N).
    pub peak_force_n: f64,
    /// Largest worst-vehicle error of the run (m).
    pub max_error_m: f64,
    /// Worst-vehicle error at the last sample (m).
    pub final_error_m: f64,
    /// Number of samples at which any USV command was clipped by a limit.
    pub saturated_samples: u64,
}

/// The UAV's last estimates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UavFinal {
    pub rho_hat: [f64; 3],
    pub c_hat: [f64; 3],
    pub d_hat: [f64; 3],
    /// c_hat + d_hat, the identifiable sum (docs/control.md, "The paper's defects that stay").
    pub c_plus_d_hat: [f64; 3],
}

/// The UAV's figures, per axis [x, y, z] where arrays.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UavMetrics {
    pub max_ratio_e: [f64; 3],
    pub max_ratio_eps: [f64; 3],
    /// The controller's guard-clip count at the last sample.
    pub funnel_violations: u64,
    /// Improved profile: funnel re-anchors at the last sample (0 in the paper's scenarios).
    #[serde(default)]
    pub reanchors: u64,
    /// Samples at which any |e_k| >= p_k.
    pub samples_e_outside: u64,
    /// Samples at which any |eps_k| >= p_k.
    pub samples_eps_outside: u64,
    pub settle_time_s: [Option<f64>; 3],
    pub steady_state_max_m: [Option<f64>; 3],
    /// Lowest measured altitude (m); null if no sample.
    pub min_altitude_m: Option<f64>,
    #[serde(rename = "final")]
    pub final_: UavFinal,
    pub force_total_variation_n: [f64; 3],
    /// Largest |F| commanded (N).
    pub peak_force_n: f64,
    /// Number of samples at which the UAV command was clipped by a limit.
    pub saturated_samples: u64,
}

/// The figures of one run: the `metrics.json` of the experiment command.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    pub scenario: String,
    /// 1, 2 or 3.
    pub case: u8,
    pub profile: Profile,
    pub saturation: bool,
    pub dt: f64,
    pub duration: f64,
    pub initial_error_m: Option<f64>,
    pub nonfinite: bool,
    /// Time of the first sample with a non-finite field (s).
    pub first_nonfinite_s: Option<f64>,
    /// Number of samples pushed.
    pub samples: u64,
    pub usv: UsvMetrics,
    pub uav: UavMetrics,
}

/// Settle-time tracker: the start of the current run of good samples.
#[derive(Debug, Clone, Copy, Default)]
struct Settle {
    since: Option<f64>,
}

impl Settle {
    fn push(&mut self, t: f64, good: bool) {
        if !good {
            self.since = None;
        } else if self.since.is_none() {
            self.since = Some(t);
        }
    }
}

/// Max that lets NaN win, so that a NaN error is never hidden.
fn max_nan(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

fn finite2(v: &Vector2<f64>) -> bool {
    all_finite(&[v.x, v.y])
}

fn finite3(v: &Vector3<f64>) -> bool {
    all_finite(&[v.x, v.y, v.z])
}

fn measurement_finite(m: &FormationMeasurement) -> bool {
    m.t.is_finite()
        && m.usvs
            .iter()
            .all(|u| finite3(&u.eta) && finite3(&u.nu) && finite2(&u.vel_ne) && finite2(&u.acc_ne))
        && finite3(&m.uav.p)
        && finite3(&m.uav.v)
        && m.uav.yaw.is_finite()
}

fn command_finite(c: &FormationCommand) -> bool {
    c.usvs
        .iter()
        .all(|u| finite3(&u.tau) && finite2(&u.v_body) && finite2(&u.v_ne) && u.psi_d.is_finite())
        && finite3(&c.uav.force)
        && finite3(&c.uav.velocity)
}

fn usv_status_finite(s: &UsvStatus) -> bool {
    finite2(&s.p_d)
        && finite2(&s.e_p)
        && finite2(&s.e_v)
        && s.e_psi.is_finite()
        && finite2(&s.d_hat_p)
        && finite3(&s.d_hat_v)
        && finite3(&s.tau_unsat)
}

fn uav_status_finite(s: &UavStatus) -> bool {
    s.t_funnel.is_finite()
        && [
            &s.target,
            &s.e,
            &s.path,
            &s.eps,
            &s.funnel,
            &s.z,
            &s.s,
            &s.rho_hat,
            &s.c_hat,
            &s.d_hat,
            &s.force_unsat,
        ]
        .into_iter()
        .all(finite3)
}

fn status_finite(s: &FormationStatus) -> bool {
    s.usvs.iter().all(usv_status_finite) && uav_status_finite(&s.uav)
}

/// Accumulates a run's [`Metrics`] one sample at a time.
#[derive(Debug, Clone)]
pub struct MetricsAccumulator {
    info: RunInfo,
    steady_from: f64,
    samples: u64,
    nonfinite: bool,
    first_nonfinite: Option<f64>,
    // USV
    usv_settle: [Settle; 3],
    usv_ss_sum: f64,
    usv_ss_count: u64,
    usv_ss_max: Option<f64>,
    usv_dropped_at: Option<f64>,
    usv_prev_worst: f64,
    rebound: f64,
    usv_peak_force: f64,
    usv_max_error: f64,
    usv_final_error: f64,
    usv_saturated: u64,
    // UAV
    ratio_e: [f64; 3],
    ratio_eps: [f64; 3],
    clips: u64,
    reanchors: u64,
    e_outside: u64,
    eps_outside: u64,
    uav_settle: [Settle; 3],
    uav_ss_max: [Option<f64>; 3],
    min_altitude: Option<f64>,
    last_estimates: (Vector3<f64>, Vector3<f64>, Vector3<f64>),
    prev_force: Option<Vector3<f64>>,
    force_tv: [f64; 3],
    uav_peak_force: f64,
    uav_saturated: u64,
}

impl MetricsAccumulator {
    pub fn new(info: RunInfo) -> Self {
        Self {
            steady_from: info.duration * 2.0 / 3.0,
            info,
            samples: 0,
            nonfinite: false,
            first_nonfinite: None,
            usv_settle: [Settle::default(); 3],
            usv_ss_sum: 0.0,
            usv_ss_count: 0,
            usv_ss_max: None,
            usv_dropped_at: None,
            usv_prev_worst: f64::NAN,
            rebound: 0.0,
            usv_peak_force: 0.0,
            usv_max_error: 0.0,
            usv_final_error: f64::NAN,
            usv_saturated: 0,
            ratio_e: [0.0; 3],
            ratio_eps: [0.0; 3],
            clips: 0,
            reanchors: 0,
            e_outside: 0,
            eps_outside: 0,
            uav_settle: [Settle::default(); 3],
            uav_ss_max: [None; 3],
            min_altitude: None,
            last_estimates: (Vector3::zeros(), Vector3::zeros(), Vector3::zeros()),
            prev_force: None,
            force_tv: [0.0; 3],
            uav_peak_force: 0.0,
            uav_saturated: 0,
        }
    }

    pub fn info(&self) -> &RunInfo {
        &self.info
    }

    /// Folds one step's sample in. Allocates nothing.
    pub fn push(&mut self, sample: &Sample<'_>) {
        let m = sample.measurement;
        let c = sample.command;
        let st = sample.status;
        let t = m.t;
        self.samples += 1;

        if !(measurement_finite(m) && command_finite(c) && status_finite(st)) {
            self.nonfinite = true;
            if self.first_nonfinite.is_none() {
                self.first_nonfinite = Some(t);
            }
        }
        // A tiny tolerance so that t = k dt accumulated in floating point still counts.
        let steady = t >= self.steady_from - 1e-9 * self.info.duration.abs().max(1.0);

        // ---- USVs (worst vehicle) ----
        let worst = st.usvs.iter().map(|u| u.e_p.norm()).fold(0.0, max_nan);
        for (settle, thr) in self.usv_settle.iter_mut().zip(USV_SETTLE_THRESHOLDS) {
            settle.push(t, worst < thr);
        }
        if steady {
            self.usv_ss_sum += worst;
            self.usv_ss_count += 1;
            self.usv_ss_max = Some(self.usv_ss_max.map_or(worst, |x| max_nan(x, worst)));
        }
        if self.usv_dropped_at.is_some() {
            if worst > self.usv_prev_worst || worst.is_nan() {
                self.rebound = max_nan(self.rebound, worst);
            }
        } else if worst < REBOUND_THRESHOLD {
            self.usv_dropped_at = Some(t);
        }
        self.usv_prev_worst = worst;
        self.usv_max_error = max_nan(self.usv_max_error, worst);
        self.usv_final_error = worst;
        for u in &c.usvs {
            let f = Vector2::new(u.tau.x, u.tau.y).norm();
            self.usv_peak_force = max_nan(self.usv_peak_force, f);
        }
        if st.usvs.iter().any(|u| u.saturated) {
            self.usv_saturated += 1;
        }

        // ---- UAV ----
        let u = &st.uav;
        let mut e_out = false;
        let mut eps_out = false;
        for k in 0..3 {
            let p = u.funnel[k];
            let e = u.e[k].abs();
            let eps = u.eps[k].abs();
            if p.is_finite() && p > 0.0 {
                self.ratio_e[k] = max_nan(self.ratio_e[k], e / p);
                self.ratio_eps[k] = max_nan(self.ratio_eps[k], eps / p);
            }
            // NaN counts as outside.
            let nan = p.is_nan();
            e_out |= e >= p || e.is_nan() || nan;
            eps_out |= eps >= p || eps.is_nan() || nan;
            self.uav_settle[k].push(t, e < self.info.p_inf[k]);
            if steady {
                self.uav_ss_max[k] = Some(self.uav_ss_max[k].map_or(e, |x| max_nan(x, e)));
            }
        }
        self.e_outside += u64::from(e_out);
        self.eps_outside += u64::from(eps_out);
        self.clips = u.clips;
        self.reanchors = u.reanchors;
        let alt = m.uav.p.z;
        self.min_altitude = Some(self.min_altitude.map_or(alt, |x| x.min(alt)));
        if alt.is_nan() {
            self.min_altitude = Some(f64::NAN);
        }
        self.last_estimates = (u.rho_hat, u.c_hat, u.d_hat);
        let f = c.uav.force;
        if let Some(prev) = self.prev_force {
            if t >= TOTAL_VARIATION_FROM - 1e-9 {
                for k in 0..3 {
                    self.force_tv[k] += (f[k] - prev[k]).abs();
                }
            }
        }
        self.prev_force = Some(f);
        self.uav_peak_force = max_nan(self.uav_peak_force, f.norm());
        self.uav_saturated += u64::from(u.saturated);
    }

    pub fn finish(self) -> Metrics {
        let [s0, s1, s2] = self.usv_settle.map(|s| s.since);
        let (rho, c, d) = self.last_estimates;
        let arr = |v: Vector3<f64>| [v.x, v.y, v.z];
        Metrics {
            scenario: self.info.scenario,
            case: case_number(self.info.case),
            profile: self.info.profile,
            saturation: self.info.saturation,
            dt: self.info.dt,
            duration: self.info.duration,
            initial_error_m: self.info.initial_error_m,
            nonfinite: self.nonfinite,
            first_nonfinite_s: self.first_nonfinite,
            samples: self.samples,
            usv: UsvMetrics {
                settle_time_s: SettleTimes {
                    m0_05: s0,
                    m0_01: s1,
                    m0_001: s2,
                },
                steady_state_mean_m: (self.usv_ss_count > 0)
                    .then(|| self.usv_ss_sum / self.usv_ss_count as f64),
                steady_state_max_m: self.usv_ss_max,
                rebound_m: self.rebound,
                rebound_from_s: self.usv_dropped_at,
                peak_force_n: self.usv_peak_force,
                max_error_m: self.usv_max_error,
                final_error_m: self.usv_final_error,
                saturated_samples: self.usv_saturated,
            },
            uav: UavMetrics {
                max_ratio_e: self.ratio_e,
                max_ratio_eps: self.ratio_eps,
                funnel_violations: self.clips,
                reanchors: self.reanchors,
                samples_e_outside: self.e_outside,
                samples_eps_outside: self.eps_outside,
                settle_time_s: self.uav_settle.map(|s| s.since),
                steady_state_max_m: self.uav_ss_max,
                min_altitude_m: self.min_altitude,
                final_: UavFinal {
                    rho_hat: arr(rho),
                    c_hat: arr(c),
                    d_hat: arr(d),
                    c_plus_d_hat: arr(c + d),
                },
                force_total_variation_n: self.force_tv,
                peak_force_n: self.uav_peak_force,
                saturated_samples: self.uav_saturated,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::PlantTruth;
    use crate::types::{UavCommand, UsvCommand, UsvMeasurement};

    const DT: f64 = 0.5;

    fn info(duration: f64) -> RunInfo {
        let cfg = FormationConfig::paper(Profile::Improved, UavCase::Case1);
        RunInfo::new("test", &cfg, DT, duration, None)
    }

    /// One hand-made step: USV errors (x components), UAV e, eps, funnel, force.
    struct Step {
        usv_err: Vec<f64>,
        usv_tau: Vec<(f64, f64)>,
        e: Vector3<f64>,
        eps: Vector3<f64>,
        funnel: Vector3<f64>,
        force: Vector3<f64>,
        alt: f64,
        clips: u64,
    }

    impl Default for Step {
        fn default() -> Self {
            Self {
                usv_err: vec![0.0, 0.0],
                usv_tau: vec![(0.0, 0.0), (0.0, 0.0)],
                e: Vector3::zeros(),
                eps: Vector3::zeros(),
                funnel: Vector3::new(1.0, 1.0, 1.0),
                force: Vector3::new(0.0, 0.0, 9.8),
                alt: 5.0,
                clips: 0,
            }
        }
    }

    fn push(acc: &mut MetricsAccumulator, t: f64, s: &Step) {
        let n = s.usv_err.len();
        let mut m = FormationMeasurement {
            t,
            usvs: vec![UsvMeasurement::default(); n],
            uav: Default::default(),
        };
        m.uav.p.z = s.alt;
        let mut c = FormationCommand {
            usvs: vec![UsvCommand::default(); n],
            uav: UavCommand {
                force: s.force,
                velocity: Vector3::zeros(),
            },
        };
        for (u, &(a, b)) in c.usvs.iter_mut().zip(&s.usv_tau) {
            u.tau = Vector3::new(a, b, 100.0);
        }
        let mut st = FormationStatus {
            usvs: vec![UsvStatus::default(); n],
            uav: Default::default(),
        };
        for (u, &err) in st.usvs.iter_mut().zip(&s.usv_err) {
            u.e_p = Vector2::new(err, 0.0);
        }
        st.uav.e = s.e;
        st.uav.eps = s.eps;
        st.uav.funnel = s.funnel;
        st.uav.clips = s.clips;
        st.uav.rho_hat = Vector3::new(0.9, 0.8, 0.7);
        st.uav.c_hat = Vector3::new(0.1, 0.2, 0.3);
        st.uav.d_hat = Vector3::new(-0.1, 0.0, 0.1);
        acc.push(&Sample {
            measurement: &m,
            command: &c,
            status: &st,
            truth: PlantTruth::default(),
        });
    }

    /// Runs a sequence of worst-vehicle errors (vehicle 1 carries it, vehicle 0 half of it).
    fn run_usv(errs: &[f64]) -> Metrics {
        let mut acc = MetricsAccumulator::new(info(DT * errs.len() as f64));
        for (i, &e) in errs.iter().enumerate() {
            let s = Step {
                usv_err: vec![0.5 * e, e],
                ..Default::default()
            };
            push(&mut acc, i as f64 * DT, &s);
        }
        acc.finish()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn settle_always_below_is_zero() {
        let m = run_usv(&[1e-4, 2e-4, 5e-4, 1e-4]);
        assert_eq!(m.usv.settle_time_s.m0_05, Some(0.0));
        assert_eq!(m.usv.settle_time_s.m0_01, Some(0.0));
        assert_eq!(m.usv.settle_time_s.m0_001, Some(0.0));
    }

    #[test]
    fn settle_never_below_is_null() {
        let m = run_usv(&[1.0, 0.5, 0.2, 0.1]);
        assert_eq!(m.usv.settle_time_s.m0_05, None);
        assert_eq!(m.usv.settle_time_s.m0_001, None);
        // Below for a while, but not at the last sample: null as well.
        let m = run_usv(&[1.0, 0.02, 0.02, 0.1]);
        assert_eq!(m.usv.settle_time_s.m0_05, None);
    }

    #[test]
    fn settle_crossing_twice_takes_the_final_run() {
        // Below 0.05 at t = 1.0, back above at 1.5, below again from 2.0 on.
        let m = run_usv(&[1.0, 0.1, 0.04, 0.06, 0.03, 0.02, 0.005]);
        assert_eq!(m.usv.settle_time_s.m0_05, Some(2.0));
        assert_eq!(m.usv.settle_time_s.m0_01, Some(3.0));
        assert_eq!(m.usv.settle_time_s.m0_001, None);
        // Threshold is strict: exactly 0.05 is not below.
        let m = run_usv(&[0.04, 0.05, 0.04]);
        assert_eq!(m.usv.settle_time_s.m0_05, Some(1.0));
    }

    #[test]
    fn nan_error_is_never_good() {
        let m = run_usv(&[0.01, f64::NAN, 0.01]);
        assert_eq!(m.usv.settle_time_s.m0_05, Some(1.0));
        let m = run_usv(&[0.01, 0.01, f64::NAN]);
        assert_eq!(m.usv.settle_time_s.m0_05, None);
        assert!(m.nonfinite);
    }

    #[test]
    fn rebound_after_first_drop() {
        // Drops below 0.05 at t = 1.0, rises to 0.08 and 0.07, settles.
        let m = run_usv(&[1.0, 0.2, 0.04, 0.06, 0.08, 0.03, 0.07, 0.01]);
        assert_eq!(m.usv.rebound_from_s, Some(1.0));
        assert!(close(m.usv.rebound_m, 0.08), "{}", m.usv.rebound_m);
        assert!(close(m.usv.max_error_m, 1.0));
        assert!(close(m.usv.final_error_m, 0.01));
    }

    #[test]
    fn rebound_zero_when_monotone_or_never_dropping() {
        let m = run_usv(&[1.0, 0.1, 0.04, 0.01, 0.001]);
        assert_eq!(m.usv.rebound_m, 0.0);
        assert_eq!(m.usv.rebound_from_s, Some(1.0));
        let m = run_usv(&[1.0, 0.9, 1.1, 0.5]);
        assert_eq!(m.usv.rebound_m, 0.0);
        assert_eq!(m.usv.rebound_from_s, None);
    }

    #[test]
    fn steady_state_is_the_last_third() {
        // 6 samples over 3 s: the last third is t >= 2.0, samples 4 and 5.
        let m = run_usv(&[1.0, 0.5, 0.2, 0.1, 0.004, 0.002]);
        assert!(close(m.usv.steady_state_mean_m.unwrap(), 0.003));
        assert!(close(m.usv.steady_state_max_m.unwrap(), 0.004));
    }

    #[test]
    fn peak_force_is_the_planar_norm_over_vehicles() {
        let mut acc = MetricsAccumulator::new(info(1.0));
        let s = Step {
            usv_tau: vec![(3.0, 4.0), (-1.0, 0.0)],
            ..Default::default()
        };
        push(&mut acc, 0.0, &s);
        let s = Step {
            usv_tau: vec![(0.0, 0.0), (6.0, -8.0)],
            ..Default::default()
        };
        push(&mut acc, 0.5, &s);
        let m = acc.finish();
        // tau_r = 100 is not counted.
        assert!(close(m.usv.peak_force_n, 10.0));
        assert!(!m.nonfinite);
    }

    #[test]
    fn uav_ratios_outside_counts_and_violations() {
        let mut acc = MetricsAccumulator::new(info(1.5));
        let steps = [
            Step {
                e: Vector3::new(0.5, -0.2, 0.0),
                eps: Vector3::new(0.1, 0.0, 0.0),
                funnel: Vector3::new(2.0, 1.0, 1.0),
                ..Default::default()
            },
            Step {
                e: Vector3::new(0.5, -1.0, 0.3),
                eps: Vector3::new(0.0, -0.6, 1.2),
                funnel: Vector3::new(1.0, 1.0, 1.0),
                clips: 2,
                ..Default::default()
            },
            Step {
                e: Vector3::new(0.1, 0.1, 0.1),
                // A zero funnel is skipped by the ratios but counts as outside.
                funnel: Vector3::new(1.0, 1.0, 0.0),
                clips: 3,
                ..Default::default()
            },
        ];
        for (i, s) in steps.iter().enumerate() {
            push(&mut acc, i as f64 * DT, s);
        }
        let m = acc.finish();
        assert_eq!(m.uav.max_ratio_e, [0.5, 1.0, 0.3]);
        assert_eq!(m.uav.max_ratio_eps, [0.05, 0.6, 1.2]);
        assert_eq!(m.uav.funnel_violations, 3);
        // Sample 1 (|e_y| = p_y) and sample 2 (p_z = 0).
        assert_eq!(m.uav.samples_e_outside, 2);
        // Sample 1 (|eps_z| > p_z) and sample 2.
        assert_eq!(m.uav.samples_eps_outside, 2);
        assert_eq!(m.uav.final_.rho_hat, [0.9, 0.8, 0.7]);
        assert_eq!(m.uav.final_.c_plus_d_hat[0], 0.0);
    }

    #[test]
    fn uav_settle_steady_state_and_altitude() {
        // p_inf = [0.05, 0.05, 0.1]; 6 samples over 3 s.
        let es = [
            Vector3::new(1.0, 0.01, 0.5),
            Vector3::new(0.04, 0.01, 0.2),
            Vector3::new(0.06, 0.01, 0.09),
            Vector3::new(0.03, 0.01, 0.11),
            Vector3::new(0.02, 0.01, 0.09),
            Vector3::new(-0.01, 0.01, 0.2),
        ];
        let mut acc = MetricsAccumulator::new(info(3.0));
        for (i, e) in es.iter().enumerate() {
            let s = Step {
                e: *e,
                alt: 5.0 - i as f64 * 0.1 + if i == 5 { 0.5 } else { 0.0 },
                ..Default::default()
            };
            push(&mut acc, i as f64 * DT, &s);
        }
        let m = acc.finish();
        assert_eq!(m.uav.settle_time_s, [Some(1.5), Some(0.0), None]);
        let ss = m.uav.steady_state_max_m;
        assert!(close(ss[0].unwrap(), 0.02) && close(ss[1].unwrap(), 0.01));
        assert!(close(ss[2].unwrap(), 0.2));
        assert!(close(m.uav.min_altitude_m.unwrap(), 4.6));
    }

    #[test]
    fn force_total_variation_from_two_seconds() {
        let forces = [
            (0.0, Vector3::new(0.0, 0.0, 0.0)),
            (1.5, Vector3::new(5.0, 5.0, 5.0)),
            // The jump into t = 2.0 counts (against the 1.5 s force).
            (2.0, Vector3::new(6.0, 3.0, 5.0)),
            (2.5, Vector3::new(4.0, 3.0, 5.5)),
            (3.0, Vector3::new(5.0, 3.0, 5.0)),
        ];
        let mut acc = MetricsAccumulator::new(info(3.0));
        for (t, f) in forces {
            let s = Step {
                force: f,
                ..Default::default()
            };
            push(&mut acc, t, &s);
        }
        let m = acc.finish();
        let tv = m.uav.force_total_variation_n;
        assert!(close(tv[0], 1.0 + 2.0 + 1.0), "{tv:?}");
        assert!(close(tv[1], 2.0));
        assert!(close(tv[2], 1.0));
        assert!(close(m.uav.peak_force_n, 75f64.sqrt()));
    }

    #[test]
    fn nonfinite_in_any_field_is_flagged() {
        // Clean run.
        let m = run_usv(&[0.1, 0.01]);
        assert!(!m.nonfinite);
        assert_eq!(m.first_nonfinite_s, None);
        // Infinite UAV force command at the second sample.
        let mut acc = MetricsAccumulator::new(info(1.5));
        push(&mut acc, 0.0, &Step::default());
        let s = Step {
            force: Vector3::new(0.0, f64::INFINITY, 0.0),
            ..Default::default()
        };
        push(&mut acc, 0.5, &s);
        push(&mut acc, 1.0, &Step::default());
        let m = acc.finish();
        assert!(m.nonfinite);
        assert_eq!(m.first_nonfinite_s, Some(0.5));
        // NaN measured altitude.
        let mut acc = MetricsAccumulator::new(info(1.0));
        let s = Step {
            alt: f64::NAN,
            ..Default::default()
        };
        push(&mut acc, 0.0, &s);
        let m = acc.finish();
        assert!(m.nonfinite);
        assert!(m.uav.min_altitude_m.unwrap().is_nan());
        // NaN in a USV's measured yaw rate.
        let mut acc = MetricsAccumulator::new(info(1.0));
        let s = Step {
            usv_tau: vec![(0.0, 0.0), (0.0, 0.0)],
            ..Default::default()
        };
        push(&mut acc, 0.0, &s);
        let mut m0 = FormationMeasurement {
            t: 0.5,
            usvs: vec![UsvMeasurement::default(); 1],
            uav: Default::default(),
        };
        m0.usvs[0].nu.z = f64::NAN;
        let c = FormationCommand {
            usvs: vec![UsvCommand::default(); 1],
            uav: Default::default(),
        };
        let st = FormationStatus {
            usvs: vec![UsvStatus::default(); 1],
            uav: Default::default(),
        };
        acc.push(&Sample {
            measurement: &m0,
            command: &c,
            status: &st,
            truth: PlantTruth::default(),
        });
        let m = acc.finish();
        assert!(m.nonfinite);
        assert_eq!(m.first_nonfinite_s, Some(0.5));
    }

    #[test]
    fn json_has_the_required_keys() {
        let m = run_usv(&[1.0, 0.01]);
        let v = serde_json::to_value(&m).unwrap();
        for k in [
            "scenario",
            "case",
            "profile",
            "dt",
            "duration",
            "initial_error_m",
            "nonfinite",
        ] {
            assert!(v.get(k).is_some(), "missing {k}");
        }
        assert_eq!(v["case"], 1);
        assert_eq!(v["profile"], "improved");
        let usv = &v["usv"];
        for k in ["0.05", "0.01", "0.001"] {
            assert!(usv["settle_time_s"].get(k).is_some(), "missing settle {k}");
        }
        for k in [
            "steady_state_mean_m",
            "steady_state_max_m",
            "rebound_m",
            "peak_force_n",
        ] {
            assert!(usv.get(k).is_some(), "missing usv.{k}");
        }
        let uav = &v["uav"];
        for k in [
            "max_ratio_e",
            "max_ratio_eps",
            "funnel_violations",
            "samples_e_outside",
            "settle_time_s",
            "steady_state_max_m",
            "min_altitude_m",
            "force_total_variation_n",
        ] {
            assert!(uav.get(k).is_some(), "missing uav.{k}");
        }
        for k in ["rho_hat", "c_hat", "d_hat"] {
            assert_eq!(uav["final"][k].as_array().map(|a| a.len()), Some(3));
        }
        let back: Metrics = serde_json::from_value(v).unwrap();
        assert_eq!(back.usv.settle_time_s, m.usv.settle_time_s);
    }
}
