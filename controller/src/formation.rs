//! One controller for the whole formation: N USVs (index 0 the leader) and the UAV.
//!
//! Each step reads one consistent snapshot, builds every vehicle's desired point (eq 17 for
//! the followers, eq 30 for the UAV) and steps each vehicle's law.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::config::{CentreOf, FollowerTarget, FormationConfig};
use crate::reference::{heading_of, ReferenceSample};
use crate::status::FormationStatus;
use crate::types::{FormationCommand, FormationMeasurement};
use crate::uav::{UavController, UavTarget};
use crate::usv::{UsvController, UsvTarget};

/// A configuration the laws cannot run with.
#[derive(Debug, Clone, PartialEq)]
pub enum ConfigError {
    /// A named parameter is out of range; the string says which and why.
    Invalid(String),
}

impl std::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ConfigError::Invalid(s) => write!(f, "invalid controller configuration: {s}"),
        }
    }
}

impl std::error::Error for ConfigError {}

/// The formation controller: a pure struct, serialisable for replay.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Formation {
    config: FormationConfig,
    usvs: Vec<UsvController>,
    uav: UavController,
    status: FormationStatus,
    /// Last defined reference heading, held while the reference stands still.
    heading_hold: f64,
    /// The formation being approached (a change under way), if any.
    #[serde(default)]
    goal: Option<FormationGoal>,
}

/// A formation change under way: where the offsets and the altitude are going.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct FormationGoal {
    offsets: Vec<Vector2<f64>>,
    uav_offset: Vector2<f64>,
    altitude: f64,
}

/// Moves `cur` toward `goal` by at most `max` (as a vector); returns the step taken.
fn approach<const N: usize>(
    cur: &mut nalgebra::SVector<f64, N>,
    goal: &nalgebra::SVector<f64, N>,
    max: f64,
) -> nalgebra::SVector<f64, N> {
    let d = goal - *cur;
    let n = d.norm();
    let step = if n <= max { d } else { d * (max / n) };
    *cur += step;
    step
}

impl Formation {
    pub fn new(config: FormationConfig) -> Result<Self, ConfigError> {
        validate(&config)?;
        let n = config.offsets.len();
        let usvs = (0..n).map(|_| UsvController::new(&config)).collect();
        let uav = UavController::new(&config);
        Ok(Self {
            status: FormationStatus {
                usvs: vec![Default::default(); n],
                uav: Default::default(),
            },
            heading_hold: 0.0,
            goal: None,
            config,
            usvs,
            uav,
        })
    }

    pub fn config(&self) -> &FormationConfig {
        &self.config
    }

    pub fn usv_count(&self) -> usize {
        self.usvs.len()
    }

    /// The internal signals of the last step.
    /// The UAV's hover force (level, weight over the efficiency estimate): its command
    /// when the control step cannot run.
    pub fn uav_hold_force(&self) -> Vector3<f64> {
        self.uav.hold_force()
    }

    pub fn status(&self) -> &FormationStatus {
        &self.status
    }

    /// Restarts the UAV's funnel and path from the error at the next step (after a hold, or a
    /// change of offset or altitude), so that the commands do not jump.
    pub fn restart_uav(&mut self) {
        self.uav.restart();
    }

    /// Replaces the formation (offsets Delta_i, the UAV's horizontal offset and altitude)
    /// during a mission: validated first (nothing changes when refused), then approached at
    /// the rates of `slew` from the next step on (a ramp with its rate fed forward), and the
    /// UAV's funnel restarts from its error so that the change never violates it. The
    /// number of USVs cannot change.
    pub fn set_formation(
        &mut self,
        offsets: Vec<Vector2<f64>>,
        uav_offset: Vector2<f64>,
        altitude: f64,
    ) -> Result<(), ConfigError> {
        if offsets.len() != self.usvs.len() {
            return Err(ConfigError::Invalid(format!(
                "offsets: {} given for {} USVs",
                offsets.len(),
                self.usvs.len()
            )));
        }
        let mut next = self.config.clone();
        next.offsets = offsets.clone();
        next.uav_offset = uav_offset;
        next.altitude = altitude;
        if !uav_offset.iter().all(|x| x.is_finite()) {
            return Err(ConfigError::Invalid("uav_offset: must be finite".into()));
        }
        validate(&next)?;
        self.goal = Some(FormationGoal {
            offsets,
            uav_offset,
            altitude,
        });
        self.uav.restart();
        Ok(())
    }

    /// The formation the controller is going to (the one in force when no change is under
    /// way): offsets, UAV offset, altitude.
    pub fn goal(&self) -> (&[Vector2<f64>], Vector2<f64>, f64) {
        match &self.goal {
            Some(g) => (&g.offsets, g.uav_offset, g.altitude),
            None => (
                &self.config.offsets,
                self.config.uav_offset,
                self.config.altitude,
            ),
        }
    }

    /// One step of a formation change: moves the offsets and the altitude toward the goal
    /// by at most their rate x dt; returns their rates (per USV, the UAV's offset, the
    /// altitude) for the feed-forward.
    fn slew(&mut self, dt: f64) -> (Vec<Vector2<f64>>, Vector2<f64>, f64) {
        let n = self.config.offsets.len();
        let Some(goal) = &self.goal else {
            return (vec![Vector2::zeros(); n], Vector2::zeros(), 0.0);
        };
        let dt = if dt.is_finite() && dt > 0.0 { dt } else { 0.0 };
        let s = self.config.slew;
        let max_o = s.offset_m_s.max(0.0) * dt;
        let max_h = s.altitude_m_s.max(0.0) * dt;
        let rate = |step: Vector2<f64>| if dt > 0.0 { step / dt } else { step * 0.0 };
        let usv_rates = self
            .config
            .offsets
            .iter_mut()
            .zip(&goal.offsets)
            .map(|(cur, g)| rate(approach(cur, g, max_o)))
            .collect();
        let uav_rate = rate(approach(
            &mut self.config.uav_offset,
            &goal.uav_offset,
            max_o,
        ));
        let mut h = nalgebra::Vector1::new(self.config.altitude);
        let dh = approach(&mut h, &nalgebra::Vector1::new(goal.altitude), max_h).x;
        self.config.altitude = h.x;
        let done = self.config.offsets == goal.offsets
            && self.config.uav_offset == goal.uav_offset
            && self.config.altitude == goal.altitude;
        if done {
            self.goal = None;
        }
        let alt_rate = if dt > 0.0 { dh / dt } else { 0.0 };
        (usv_rates, uav_rate, alt_rate)
    }

    /// Replaces the leader's reference trajectory (the UAV's funnel restarts).
    pub fn set_reference(&mut self, reference: crate::reference::Reference) {
        self.config.reference = reference;
        self.uav.restart();
    }

    /// One control step of `dt` seconds on the snapshot `m`; writes every command into `out`.
    /// A snapshot with another number of USVs than the formation is the caller's error, never
    /// a panic: the USVs get zero commands and the UAV the altitude-hold force.
    pub fn step(&mut self, dt: f64, m: &FormationMeasurement, out: &mut FormationCommand) {
        let n = self.usvs.len();
        out.usvs.resize(n, Default::default());
        self.status.usvs.resize(n, Default::default());
        if m.usvs.len() != n {
            out.usvs.iter_mut().for_each(|c| *c = Default::default());
            out.uav = crate::types::UavCommand {
                force: self.uav.hold_force(),
                velocity: Vector3::zeros(),
            };
            return;
        }

        let r = self.config.reference.sample(m.t);
        let h = heading_of(&r, self.heading_hold);
        self.heading_hold = h.psi;
        let (offset_rates, uav_offset_rate, altitude_rate) = self.slew(dt);

        let leader = m.usvs[0];
        for i in 0..n {
            let offset = self.config.offsets[i];
            let offset_rate = offset_rates[i];
            let point = if i == 0 || self.config.follower_target == FollowerTarget::Virtual {
                ReferenceSample {
                    p: r.p + offset,
                    v: r.v + offset_rate,
                    ..r
                }
            } else {
                ReferenceSample {
                    p: leader.position() + offset,
                    v: leader.vel_ne + offset_rate,
                    a: leader.acc_ne,
                    j: Vector2::zeros(),
                }
            };
            let target = UsvTarget { point, heading: h };
            self.usvs[i].step(
                dt,
                &m.usvs[i],
                &target,
                &mut out.usvs[i],
                &mut self.status.usvs[i],
            );
        }

        let (first, count) = match self.config.centre_of {
            CentreOf::All => (0, n),
            CentreOf::Followers if n > 1 => (1, n - 1),
            CentreOf::Followers => (0, n),
        };
        let k = count as f64;
        let sel = &m.usvs[first..first + count];
        let p_c: Vector2<f64> = sel.iter().map(|u| u.position()).sum::<Vector2<f64>>() / k;
        let v_c: Vector2<f64> = sel.iter().map(|u| u.vel_ne).sum::<Vector2<f64>>() / k;
        let a_c: Vector2<f64> = sel.iter().map(|u| u.acc_ne).sum::<Vector2<f64>>() / k;
        let o = self.config.uav_offset;
        let target = UavTarget {
            p: Vector3::new(p_c.x + o.x, p_c.y + o.y, self.config.altitude),
            v: Vector3::new(
                v_c.x + uav_offset_rate.x,
                v_c.y + uav_offset_rate.y,
                altitude_rate,
            ),
            a: Vector3::new(a_c.x, a_c.y, 0.0),
        };
        self.uav
            .step(dt, m.t, &m.uav, &target, &mut out.uav, &mut self.status.uav);
    }
}

fn validate(c: &FormationConfig) -> Result<(), ConfigError> {
    let bad = |s: &str| Err(ConfigError::Invalid(s.to_string()));
    if c.offsets.is_empty() {
        return bad("offsets: at least one USV (the leader) is needed");
    }
    if c.offsets.iter().any(|o| !o.iter().all(|x| x.is_finite())) {
        return bad("offsets: every offset must be finite");
    }
    let positive = |x: f64| x.is_finite() && x > 0.0;
    let pos = |v: &[f64]| v.iter().all(|x| positive(*x));
    if !pos(c.usv_model.mass.as_slice()) {
        return bad("usv_model.mass: every entry must be finite and > 0");
    }
    if !positive(c.uav_model.mass) {
        return bad("uav_model.mass: must be finite and > 0");
    }
    let f = &c.funnel;
    if !pos(f.p_inf.as_slice()) || !positive(f.p0_min) || !positive(f.t_f) || !positive(f.t_c) {
        return bad("funnel: p_inf, p0_min, t_f and t_c must be > 0");
    }
    if !(f.delta > 0.0 && f.delta <= 1.0) || f.n < 2 {
        return bad("funnel: delta must be in (0, 1] and n >= 2");
    }
    if !positive(c.uav_gains.tau_f) {
        return bad("uav_gains.tau_f: must be > 0");
    }
    let g = &c.uav_gains;
    if !(positive(g.rho_min) && g.rho_min < g.rho_max) {
        return bad("uav_gains: need 0 < rho_min < rho_max");
    }
    if !(c.usv_gains.mu > 0.0 && c.usv_gains.mu < 1.0) {
        return bad("usv_gains.mu: must be in (0, 1)");
    }
    if !positive(c.altitude) {
        return bad("altitude: must be finite and > 0");
    }
    let la = &c.lookahead;
    if !positive(la.distance) || !positive(la.crab_min_speed) {
        return bad("lookahead: distance and crab_min_speed must be finite and > 0");
    }
    if !(la.crab_filter_s.is_finite() && la.crab_filter_s >= 0.0) {
        return bad("lookahead.crab_filter_s: must be finite and >= 0");
    }
    if !(la.crab_max >= 0.0 && la.crab_max < std::f64::consts::FRAC_PI_2) {
        return bad("lookahead.crab_max: must be in [0, pi/2)");
    }
    if la.gains.is_some_and(|k| !k.iter().all(|x| positive(*x))) {
        return bad("lookahead.gains: both must be finite and > 0");
    }
    let s = c.slew;
    if !positive(s.offset_m_s) || !positive(s.altitude_m_s) {
        return bad("slew: offset_m_s and altitude_m_s must be finite and > 0");
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Profile, UavCase};
    use crate::types::{UavMeasurement, UsvMeasurement};

    fn snapshot(t: f64) -> FormationMeasurement {
        FormationMeasurement {
            t,
            usvs: (0..4)
                .map(|i| UsvMeasurement {
                    eta: Vector3::new(i as f64, 1.0, 0.2),
                    nu: Vector3::new(0.5, 0.0, 0.0),
                    vel_ne: Vector2::new(0.5, 0.1),
                    acc_ne: Vector2::zeros(),
                })
                .collect(),
            uav: UavMeasurement {
                p: Vector3::new(2.0, 2.0, 5.0),
                v: Vector3::new(0.0, 0.0, -0.5),
                yaw: 0.0,
            },
        }
    }

    #[test]
    fn invalid_configurations_are_refused_with_the_field() {
        let mut c = FormationConfig::paper(Profile::Paper, UavCase::Case1);
        c.offsets.clear();
        let e = Formation::new(c)
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains("offsets"), "{e}");
        let mut c = FormationConfig::paper(Profile::Paper, UavCase::Case1);
        c.altitude = f64::NAN;
        assert!(Formation::new(c).is_err());
        let mut c = FormationConfig::paper(Profile::Paper, UavCase::Case1);
        c.funnel.delta = 1.5;
        assert!(Formation::new(c).is_err());
    }

    /// Followers track the measured leader plus their offset (eq 17); the UAV targets the
    /// centre of all USVs at H_d (eq 30).
    #[test]
    fn desired_points_follow_eq_17_and_eq_30() {
        let mut f = Formation::new(FormationConfig::paper(Profile::Improved, UavCase::Case1))
            .expect("valid");
        let mut cmd = FormationCommand::default();
        f.step(0.005, &snapshot(0.0), &mut cmd);
        let st = f.status();
        assert_eq!(st.usvs[0].p_d, Vector2::new(5.0, 0.0));
        assert_eq!(st.usvs[1].p_d, Vector2::new(1.5, 1.0));
        assert_eq!(st.usvs[3].p_d, Vector2::new(0.0, 2.0));
        assert_eq!(st.uav.target, Vector3::new(1.5, 1.0, 5.0));
    }

    /// The controller's state serialises for replay: a copy restored from JSON mid-run gives
    /// bit-identical commands.
    #[test]
    fn state_round_trips_for_replay() {
        let mut a =
            Formation::new(FormationConfig::paper(Profile::Paper, UavCase::Case1)).expect("valid");
        let mut cmd = FormationCommand::default();
        for k in 0..50 {
            a.step(0.005, &snapshot(k as f64 * 0.005), &mut cmd);
        }
        let json = serde_json::to_string(&a).expect("serialise");
        let mut b: Formation = serde_json::from_str(&json).expect("deserialise");
        let (mut ca, mut cb) = (FormationCommand::default(), FormationCommand::default());
        for k in 50..100 {
            let m = snapshot(k as f64 * 0.005);
            a.step(0.005, &m, &mut ca);
            b.step(0.005, &m, &mut cb);
            assert_eq!(ca, cb);
        }
    }

    #[test]
    fn set_formation_validates_and_restarts_the_funnel() {
        let mut f = Formation::new(FormationConfig::paper(Profile::Improved, UavCase::Case1))
            .expect("valid");
        let mut cmd = FormationCommand::default();
        for k in 0..700 {
            f.step(0.005, &snapshot(k as f64 * 0.005), &mut cmd);
        }
        let before = f.config().clone();
        assert!(f
            .set_formation(vec![Vector2::zeros(); 3], Vector2::zeros(), 5.0)
            .is_err());
        assert!(f
            .set_formation(vec![Vector2::zeros(); 4], Vector2::zeros(), -1.0)
            .is_err());
        assert_eq!(f.config(), &before);
        let offsets = vec![
            Vector2::new(0.0, 0.0),
            Vector2::new(3.0, 0.0),
            Vector2::new(-3.0, 0.0),
            Vector2::new(0.0, 2.0),
        ];
        f.set_formation(offsets.clone(), Vector2::new(1.0, 0.0), 8.0)
            .expect("valid formation");
        assert_eq!(f.goal().0, &offsets[..]);
        assert_eq!(f.config().offsets, before.offsets, "not applied at once");
        f.step(0.005, &snapshot(3.5), &mut cmd);
        assert_eq!(f.status().uav.t_funnel, 0.0);
        // A ramp at 0.5 m/s: 2.5 mm per 5 ms step, the rate fed forward to the UAV.
        let z = f.status().uav.target.z;
        assert!((z - (5.0 + 0.0025)).abs() < 1e-12, "{z}");
        // 3 m of altitude at 0.5 m/s: there after 6 s, not before.
        for k in 1..1199 {
            f.step(0.005, &snapshot(3.5 + k as f64 * 0.005), &mut cmd);
        }
        assert!(f.status().uav.target.z < 8.0);
        for k in 1199..1300 {
            f.step(0.005, &snapshot(3.5 + k as f64 * 0.005), &mut cmd);
        }
        assert_eq!(f.status().uav.target.z, 8.0);
        assert_eq!(f.config().offsets, offsets);
        assert_eq!(f.config().uav_offset, Vector2::new(1.0, 0.0));
    }

    #[test]
    fn a_snapshot_of_the_wrong_size_gets_zero_commands() {
        let mut f =
            Formation::new(FormationConfig::paper(Profile::Paper, UavCase::Case1)).expect("valid");
        let mut cmd = FormationCommand::default();
        let mut m = snapshot(0.0);
        m.usvs.truncate(2);
        f.step(0.005, &m, &mut cmd);
        assert_eq!(cmd.usvs.len(), 4);
        assert!(cmd.usvs.iter().all(|c| c.tau == Vector3::zeros()));
        m.usvs.clear();
        f.step(0.005, &m, &mut cmd);
        assert_eq!(cmd.uav.force, Vector3::new(0.0, 0.0, 9.8));
    }

    /// After a restart the funnel starts again from the current error.
    #[test]
    fn restart_uav_restarts_the_funnel() {
        // The snapshot is static (nothing moves), so the improved profile would re-anchor by
        // itself once the funnel shrinks onto the error; the paper profile keeps its funnel.
        let mut f =
            Formation::new(FormationConfig::paper(Profile::Paper, UavCase::Case1)).expect("valid");
        let mut cmd = FormationCommand::default();
        for k in 0..800 {
            f.step(0.005, &snapshot(k as f64 * 0.005), &mut cmd);
        }
        assert!(f.status().uav.t_funnel > 3.0);
        f.restart_uav();
        f.step(0.005, &snapshot(4.0), &mut cmd);
        assert_eq!(f.status().uav.t_funnel, 0.0);
        assert_eq!(f.status().uav.eps, Vector3::zeros());
    }
}
