//! The UAV: a translational point mass with an optional first-order attitude loop
//! (spec, "UAV", Plant).
//!
//! * Eq. (10) with docs/control.md's fault model: m dv/dt = rho ⊙ F + c + d_w(t) - n ⊙ v - m g e3,
//!   dp/dt = v, altitude up: p = [north, east, altitude], v = [vn, ve, climb].
//! * F is the force vector [north, east, up] (N). Gravity compensation is the controller's job.
//! * rho (efficiency per axis, 0 < rho <= 1) and c (bias per axis, N) are faults with onsets,
//!   applied by the rotors ([`crate::rotors`]): c only while the motors run, and under an
//!   attitude input the net force along the body up axis within [0, thrust max].
//! * Input [`UavInput::Force`] applies F directly (the offline experiment, eq 13).
//!   [`UavInput::Attitude`] is tracked by a first-order lag of time constant `attitude_tau_s`
//!   on roll, pitch, yaw and thrust (extra RK4 states); F follows from the lagged attitude.
//! * Ground contact (`ground: true`): after each step the altitude is clamped at 0; a vehicle
//!   on the ground neither sinks nor slides (our choice: its velocity is zeroed, vertical and
//!   horizontal, and a vehicle that was already resting keeps its horizontal position).

use controller::angle::wrap_angle;
use controller::types::UavMeasurement;
use nalgebra::{SVector, Vector3};
use serde::{Deserialize, Serialize};

use crate::environment::{EnvSample, Environment, Fault};
use crate::rk4::rk4_stages;
use crate::rotors::Rotors;

/// Point-mass and attitude-loop parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UavParams {
    /// Mass m (kg). Paper: 1.
    pub mass: f64,
    /// Gravity g (m/s^2). Paper: 9.8.
    pub gravity: f64,
    /// Linear drag n per axis (N s/m). Paper (not given, spec): 0.1.
    pub drag: Vector3<f64>,
    /// Time constant of the first-order attitude and thrust lag (s). Our choice: 0.05.
    /// RK4 on the lag is stable for dt < 2.78 tau; a value <= 0 means no lag (the attitude
    /// states jump to the target at the start of each step).
    pub attitude_tau_s: f64,
    /// Ground contact at altitude 0 (a copter on its pad).
    pub ground: bool,
}

impl Default for UavParams {
    fn default() -> Self {
        Self::paper()
    }
}

impl UavParams {
    /// The paper's UAV: m = 1, g = 9.8, n = 0.1 per axis; lag 0.05 s; no ground (airborne).
    pub fn paper() -> Self {
        Self {
            mass: 1.0,
            gravity: 9.8,
            drag: Vector3::repeat(0.1),
            attitude_tau_s: 0.05,
            ground: false,
        }
    }

    /// The force that hovers the healthy vehicle: [0, 0, m g].
    pub fn hover_force(&self) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, self.mass * self.gravity)
    }
}

/// What drives the UAV.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum UavInput {
    /// The force vector F = [north, east, up] (N), applied directly (eq 13).
    Force(Vector3<f64>),
    /// An attitude target, MAVLink convention: Euler ZYX in NED/FRD, roll right-wing-down
    /// positive, pitch nose-up positive, yaw from north to east (rad); thrust along the body
    /// up axis (N). Tracked by the first-order lag.
    Attitude {
        roll: f64,
        pitch: f64,
        yaw: f64,
        thrust: f64,
    },
}

impl Default for UavInput {
    fn default() -> Self {
        Self::Force(Vector3::zeros())
    }
}

/// The force [north, east, up] of thrust T at attitude (roll, pitch, yaw).
///
/// With R = Rz(yaw) Ry(pitch) Rx(roll) (body FRD to NED), thrust acts along -body_z, so
/// F_ned = -T R e3 and F_up = -F_ned.z:
/// F = T [-(cos r sin p cos y + sin r sin y), -(cos r sin p sin y - sin r cos y), cos r cos p].
///
/// This is the thrust term of Eq. (10) with the paper's angles (phi, theta) = (-roll, -pitch):
/// the paper's eq 10 is written for a z-up body axes, MAVLink's angles are NED/FRD. Whoever
/// inverts eq 12 for MAVLink must use the same sign flip.
pub fn attitude_force(roll: f64, pitch: f64, yaw: f64, thrust: f64) -> Vector3<f64> {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    let r_e3 = Vector3::new(cr * sp * cy + sr * sy, cr * sp * sy - sr * cy, cr * cp);
    let f_ned = -thrust * r_e3;
    Vector3::new(f_ned.x, f_ned.y, -f_ned.z)
}

/// UAV state: translational plus the lagged attitude and thrust.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct UavState {
    /// Position [north, east, altitude] (m).
    pub p: Vector3<f64>,
    /// Velocity [vn, ve, climb] (m/s).
    pub v: Vector3<f64>,
    /// Lagged attitude [roll, pitch, yaw] (rad; yaw unwrapped). Frozen under a Force input.
    pub attitude: Vector3<f64>,
    /// Lagged thrust (N). Frozen under a Force input.
    pub thrust: f64,
}

impl UavState {
    /// A state at `p` with velocity `v`, level, zero thrust.
    pub fn new(p: Vector3<f64>, v: Vector3<f64>) -> Self {
        Self {
            p,
            v,
            ..Default::default()
        }
    }

    fn to_vector(self) -> SVector<f64, 10> {
        let mut x = SVector::<f64, 10>::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(&self.p);
        x.fixed_rows_mut::<3>(3).copy_from(&self.v);
        x.fixed_rows_mut::<3>(6).copy_from(&self.attitude);
        x[9] = self.thrust;
        x
    }

    fn from_vector(x: &SVector<f64, 10>) -> Self {
        Self {
            p: x.fixed_rows::<3>(0).into_owned(),
            v: x.fixed_rows::<3>(3).into_owned(),
            attitude: x.fixed_rows::<3>(6).into_owned(),
            thrust: x[9],
        }
    }
}

/// Injected UAV actuator faults (per axis, on the total force).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UavFaults {
    /// Efficiency rho per axis (healthy 1).
    pub efficiency: Fault<Vector3<f64>>,
    /// Bias c per axis (N, healthy 0).
    pub bias: Fault<Vector3<f64>>,
}

impl Default for UavFaults {
    fn default() -> Self {
        Self {
            efficiency: Fault::healthy_efficiency(),
            bias: Fault::healthy_bias(),
        }
    }
}

impl UavFaults {
    /// The paper's fault: rho = 0.9, c = 0.05 per axis, from t = 0 (onset not given).
    pub fn paper() -> Self {
        Self {
            efficiency: Fault::new(Vector3::repeat(0.9), 0.0),
            bias: Fault::new(Vector3::repeat(0.05), 0.0),
        }
    }

    /// rho in force at time t.
    pub fn rho_at(&self, t: f64) -> Vector3<f64> {
        self.efficiency.at(t, Vector3::repeat(1.0))
    }

    /// c in force at time t (N).
    pub fn bias_at(&self, t: f64) -> Vector3<f64> {
        self.bias.at(t, Vector3::zeros())
    }
}

/// The simulated UAV: parameters, state, held input and faults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct UavSim {
    pub params: UavParams,
    pub state: UavState,
    /// The held input.
    pub input: UavInput,
    pub faults: UavFaults,
    /// Whether the motors run and how much they can push (the autopilot's arming).
    #[serde(default)]
    pub rotors: Rotors,
}

impl UavSim {
    /// A UAV at `state`, zero force input, no fault.
    pub fn new(params: UavParams, state: UavState) -> Self {
        Self {
            params,
            state,
            input: UavInput::default(),
            faults: UavFaults::default(),
            rotors: Rotors::default(),
        }
    }

    /// The commanded force F (before faults) for `state` under the held input.
    pub fn commanded_force(&self, state: &UavState) -> Vector3<f64> {
        match self.input {
            UavInput::Force(f) => f,
            UavInput::Attitude { .. } => {
                let a = state.attitude;
                attitude_force(a.x, a.y, a.z, state.thrust)
            }
        }
    }

    /// The force actually applied at time t: rho(t) ⊙ F + c(t), as the rotors apply it
    /// ([`Rotors::applied`]; the body up axis is the lagged attitude's under an attitude
    /// input).
    pub fn applied_force(&self, t: f64, state: &UavState) -> Vector3<f64> {
        let body_up = match self.input {
            UavInput::Force(_) => None,
            UavInput::Attitude { .. } => {
                let a = state.attitude;
                Some(attitude_force(a.x, a.y, a.z, 1.0))
            }
        };
        self.rotors.applied(
            &self.commanded_force(state),
            &self.faults.rho_at(t),
            &self.faults.bias_at(t),
            body_up.as_ref(),
        )
    }

    /// Eq. (10): d/dt of the full state at time t under the held input.
    pub fn derivative(&self, t: f64, state: &UavState, env: &Environment) -> UavState {
        self.derivative_sampled(t, state, &env.sample(t))
    }

    /// [`Self::derivative`] with the environment already sampled at `t`.
    pub fn derivative_sampled(&self, t: f64, state: &UavState, env: &EnvSample) -> UavState {
        let p = &self.params;
        let force = self.applied_force(t, state) + env.wind
            - p.drag.component_mul(&state.v)
            - Vector3::new(0.0, 0.0, p.mass * p.gravity);
        let (attitude_dot, thrust_dot) = match self.input {
            UavInput::Force(_) => (Vector3::zeros(), 0.0),
            UavInput::Attitude { .. } if p.attitude_tau_s <= 0.0 => (Vector3::zeros(), 0.0),
            UavInput::Attitude {
                roll,
                pitch,
                yaw,
                thrust,
            } => {
                let k = 1.0 / p.attitude_tau_s;
                let a = state.attitude;
                (
                    Vector3::new(
                        (roll - a.x) * k,
                        (pitch - a.y) * k,
                        wrap_angle(yaw - a.z) * k,
                    ),
                    (thrust - state.thrust) * k,
                )
            }
        };
        UavState {
            p: state.v,
            v: force / p.mass,
            attitude: attitude_dot,
            thrust: thrust_dot,
        }
    }

    /// Integrates from t over dt (RK4, input held), then applies the ground clamp.
    pub fn step(&mut self, t: f64, dt: f64, env: &Environment) {
        self.step_sampled(t, dt, &env.stage_samples(t, dt));
    }

    /// [`Self::step`] with the environment sampled at the RK4 stage times.
    pub fn step_sampled(&mut self, t: f64, dt: f64, env: &[EnvSample; 3]) {
        let was_on_ground = self.on_ground();
        let before = self.state.p;
        if let UavInput::Attitude {
            roll,
            pitch,
            yaw,
            thrust,
        } = self.input
        {
            if self.params.attitude_tau_s <= 0.0 {
                let a = &mut self.state.attitude;
                a.x = roll;
                a.y = pitch;
                a.z += wrap_angle(yaw - a.z);
                self.state.thrust = thrust;
            }
        }
        let x = self.state.to_vector();
        let next = rk4_stages(t, &x, dt, |k, ts, xs| {
            self.derivative_sampled(ts, &UavState::from_vector(xs), &env[k])
                .to_vector()
        });
        self.state = UavState::from_vector(&next);
        if self.params.ground && self.state.p.z <= 0.0 {
            // On the pad: no sinking, and (ground friction) no sliding.
            self.state.p.z = 0.0;
            self.state.v = Vector3::zeros();
            if was_on_ground {
                self.state.p.x = before.x;
                self.state.p.y = before.y;
            }
        }
    }

    /// Whether the vehicle sits on the ground (ground contact enabled and altitude 0).
    pub fn on_ground(&self) -> bool {
        self.params.ground && self.state.p.z <= 0.0
    }

    /// Acceleration [north, east, up] at time t from the dynamics (m/s^2).
    pub fn acceleration(&self, t: f64, env: &Environment) -> Vector3<f64> {
        self.derivative(t, &self.state, env).v
    }

    /// Current yaw: the attitude yaw state (0 unless driven by attitude inputs).
    pub fn yaw(&self) -> f64 {
        self.state.attitude.z
    }

    /// What the controller reads.
    pub fn measurement(&self) -> UavMeasurement {
        UavMeasurement {
            p: self.state.p,
            v: self.state.v,
            yaw: self.yaw(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::environment::Signal3;
    use std::f64::consts::{FRAC_PI_2, PI};

    fn calm_uav() -> UavSim {
        let mut params = UavParams::paper();
        params.drag = Vector3::zeros();
        UavSim::new(
            params,
            UavState::new(Vector3::new(0.0, 0.0, 5.0), Vector3::zeros()),
        )
    }

    #[test]
    fn attitude_force_signs() {
        let t = 10.0;
        let level = attitude_force(0.0, 0.0, 0.0, t);
        assert!((level - Vector3::new(0.0, 0.0, t)).norm() < 1e-12);
        let nose_down = attitude_force(0.0, -0.2, 0.0, t);
        assert!(nose_down.x > 0.0 && nose_down.y.abs() < 1e-12);
        assert!((nose_down.x - t * 0.2f64.sin()).abs() < 1e-12);
        let roll_right = attitude_force(0.2, 0.0, 0.0, t);
        assert!(roll_right.y > 0.0 && roll_right.x.abs() < 1e-12);
        assert!((roll_right.y - t * 0.2f64.sin()).abs() < 1e-12);
        // Facing east, nose down pushes east.
        let east = attitude_force(0.0, -0.2, FRAC_PI_2, t);
        assert!(east.y > 0.0 && east.x.abs() < 1e-12);
        // The magnitude is always the thrust.
        assert!((attitude_force(0.3, -0.4, 1.1, t).norm() - t).abs() < 1e-12);
    }

    #[test]
    fn attitude_force_is_eq_10_with_flipped_roll_and_pitch() {
        let (r, p, y, t): (f64, f64, f64, f64) = (0.3, -0.2, 1.1, 9.0);
        let (phi, theta) = (-r, -p);
        let paper = t * Vector3::new(
            phi.cos() * theta.sin() * y.cos() + phi.sin() * y.sin(),
            phi.cos() * theta.sin() * y.sin() - phi.sin() * y.cos(),
            theta.cos() * phi.cos(),
        );
        assert!((attitude_force(r, p, y, t) - paper).norm() < 1e-12);
    }

    #[test]
    fn hover_with_fault_compensation_keeps_velocity_zero() {
        let mut uav = calm_uav();
        uav.faults = UavFaults::paper();
        let env = Environment::calm();
        // rho ⊙ F + c = m g e3  <=>  F = (m g e3 - c) ⊘ rho, per axis.
        let f = (uav.params.hover_force() - uav.faults.bias_at(0.0))
            .component_div(&uav.faults.rho_at(0.0));
        uav.input = UavInput::Force(f);
        for i in 0..2000 {
            uav.step(i as f64 * 0.005, 0.005, &env);
        }
        assert!(uav.state.v.norm() < 1e-12, "{}", uav.state.v);
        assert!((uav.state.p - Vector3::new(0.0, 0.0, 5.0)).norm() < 1e-11);
    }

    #[test]
    fn fault_onset_before_healthy_after_applied() {
        let mut uav = calm_uav();
        uav.faults.efficiency = Fault::new(Vector3::repeat(0.9), 1.0);
        uav.faults.bias = Fault::new(Vector3::repeat(0.05), 1.0);
        uav.input = UavInput::Force(Vector3::new(1.0, 2.0, 9.8));
        let s = uav.state;
        assert_eq!(uav.applied_force(0.99, &s), Vector3::new(1.0, 2.0, 9.8));
        let after = uav.applied_force(1.0, &s);
        assert!((after - Vector3::new(0.95, 1.85, 0.9 * 9.8 + 0.05)).norm() < 1e-12);
        // Dynamically: hover force is exact before the onset, then the vehicle sinks.
        uav.input = UavInput::Force(uav.params.hover_force());
        let env = Environment::calm();
        let dt = 0.01;
        let mut t = 0.0;
        // 99 steps end at 0.99 s: every RK4 stage lies before the onset.
        for _ in 0..99 {
            uav.step(t, dt, &env);
            t += dt;
        }
        assert!(uav.state.v.norm() < 1e-12);
        for _ in 0..101 {
            uav.step(t, dt, &env);
            t += dt;
        }
        // After ~1 s of az = -0.1 * 9.8 + 0.05 = -0.93 m/s^2.
        assert!((uav.state.v.z + 0.93).abs() < 0.02, "{}", uav.state.v.z);
    }

    #[test]
    fn attitude_lag_reaches_63_percent_at_one_time_constant() {
        let mut uav = calm_uav();
        let tau = uav.params.attitude_tau_s;
        uav.input = UavInput::Attitude {
            roll: 0.2,
            pitch: -0.1,
            yaw: 1.0,
            thrust: 10.0,
        };
        let env = Environment::calm();
        let dt = tau / 50.0;
        for i in 0..50 {
            uav.step(i as f64 * dt, dt, &env);
        }
        let want = 1.0 - (-1.0f64).exp();
        for (got, target) in [
            (uav.state.attitude.x, 0.2),
            (uav.state.attitude.y, -0.1),
            (uav.state.attitude.z, 1.0),
            (uav.state.thrust, 10.0),
        ] {
            let frac = got / target;
            assert!((frac - want).abs() < 0.02 * want, "fraction {frac}");
        }
        assert!((uav.yaw() - uav.state.attitude.z).abs() == 0.0);
    }

    #[test]
    fn zero_time_constant_means_no_lag() {
        let mut uav = calm_uav();
        uav.params.attitude_tau_s = 0.0;
        uav.input = UavInput::Attitude {
            roll: 0.1,
            pitch: 0.2,
            yaw: 0.3,
            thrust: 9.8,
        };
        uav.step(0.0, 0.01, &Environment::calm());
        assert_eq!(uav.state.attitude, Vector3::new(0.1, 0.2, 0.3));
        assert_eq!(uav.state.thrust, 9.8);
        assert!(uav.state.p.iter().all(|x| x.is_finite()));
    }

    #[test]
    fn yaw_lag_takes_the_short_way_round() {
        let mut uav = calm_uav();
        uav.state.attitude.z = PI - 0.1;
        uav.input = UavInput::Attitude {
            roll: 0.0,
            pitch: 0.0,
            yaw: -PI + 0.1,
            thrust: 9.8,
        };
        let env = Environment::calm();
        for i in 0..200 {
            uav.step(i as f64 * 0.005, 0.005, &env);
        }
        // Unwrapped: converges to pi + 0.1, not to -pi + 0.1.
        assert!((uav.yaw() - (PI + 0.1)).abs() < 1e-3, "{}", uav.yaw());
    }

    #[test]
    fn ground_clamp() {
        let mut params = UavParams::paper();
        params.ground = true;
        let mut uav = UavSim::new(params, UavState::default());
        let env = Environment::new(
            &crate::environment::EnvironmentConfig {
                wind: Signal3::constant(Vector3::new(0.05, -0.05, -0.05)),
                ..Default::default()
            },
            0,
        );
        // No thrust: stays on the pad, does not slide in the wind.
        for i in 0..200 {
            uav.step(i as f64 * 0.005, 0.005, &env);
            assert_eq!(uav.state.p.z, 0.0);
            assert!(uav.state.v.z >= 0.0);
        }
        assert!(uav.on_ground());
        assert_eq!(uav.state.p, Vector3::zeros());
        // Thrust above weight lifts off.
        uav.input = UavInput::Force(Vector3::new(0.0, 0.0, 12.0));
        for i in 0..200 {
            uav.step(1.0 + i as f64 * 0.005, 0.005, &env);
        }
        assert!(uav.state.p.z > 0.5 && uav.state.v.z > 0.0);
        assert!(!uav.on_ground());
        // Cut thrust: falls back and is clamped at 0 with no negative climb rate.
        uav.input = UavInput::Force(Vector3::zeros());
        for i in 0..1000 {
            uav.step(2.0 + i as f64 * 0.005, 0.005, &env);
            assert!(uav.state.p.z >= 0.0);
        }
        assert_eq!(uav.state.p.z, 0.0);
        assert_eq!(uav.state.v.z, 0.0);
    }

    #[test]
    fn stopped_motors_apply_no_bias_force() {
        let mut params = UavParams::paper();
        params.ground = true;
        let mut uav = UavSim::new(params, UavState::default());
        uav.faults.bias = Fault::new(Vector3::new(20.0, 20.0, 20.0), 0.0);
        uav.input = UavInput::Attitude {
            roll: 0.0,
            pitch: 0.0,
            yaw: 0.0,
            thrust: 0.0,
        };
        uav.rotors.running = false;
        let env = Environment::calm();
        let s = uav.state;
        assert_eq!(uav.applied_force(0.0, &s), Vector3::zeros());
        // Disarmed on the pad with a bias twice the weight: it stays there.
        for i in 0..400 {
            uav.step(i as f64 * 0.005, 0.005, &env);
        }
        assert!(uav.on_ground() && uav.state.p == Vector3::zeros());
        // In the air, stopped: it falls as if healthy and unpowered.
        uav.state = UavState::new(Vector3::new(0.0, 0.0, 50.0), Vector3::zeros());
        let a = uav.acceleration(0.0, &env);
        assert!((a - Vector3::new(0.0, 0.0, -9.8)).norm() < 1e-12, "{a}");
        // Running (armed), the same bias lifts it off.
        uav.rotors.running = true;
        let a = uav.acceleration(0.0, &env);
        assert!((a - Vector3::new(20.0, 20.0, 10.2)).norm() < 1e-12, "{a}");
    }

    #[test]
    fn force_input_leaves_yaw_zero() {
        let mut uav = calm_uav();
        uav.input = UavInput::Force(Vector3::new(1.0, 1.0, 9.8));
        for i in 0..100 {
            uav.step(i as f64 * 0.01, 0.01, &Environment::calm());
        }
        assert_eq!(uav.measurement().yaw, 0.0);
    }
}
