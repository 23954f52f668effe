//! One USV: 3-DOF surface vessel (spec, "USV i", Plant).
//!
//! State eta = [x, y, psi] (north m, east m, yaw rad, unwrapped), nu = [u, v, r] (surge m/s,
//! sway m/s, yaw rate rad/s).
//!
//! * Kinematics (the paper's eq 4 plus the current): d[x, y]/dt = R1(psi) [u, v] + V_c(t),
//!   dpsi/dt = r.
//! * Dynamics (eq 6): M dnu/dt = eff ⊙ tau + delta(t) - C(nu) nu - D nu, delta including the
//!   wave drift force rotated into the body axes (zero in the paper scenario).
//!
//! The input tau is held over a step (zero-order hold); delta and V_c are evaluated at the RK4
//! stage times.

use controller::types::UsvMeasurement;
use nalgebra::{Matrix2, SVector, Vector2, Vector3};
use serde::{Deserialize, Serialize};

use crate::environment::{EfficiencyFault, EnvSample, Environment};
use crate::rk4::rk4_stages;

/// R1(psi) = [[cos, -sin], [sin, cos]]: body (surge, sway) to inertial (north, east).
pub fn r1(psi: f64) -> Matrix2<f64> {
    r1_of(psi.sin_cos())
}

/// R1 from (sin psi, cos psi).
fn r1_of((s, c): (f64, f64)) -> Matrix2<f64> {
    Matrix2::new(c, -s, s, c)
}

/// Inertia and damping of one hull.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UsvParams {
    /// M = diag(m11, m22, m33) (kg, kg, kg m^2). Paper: diag(20, 15, 5).
    pub mass: Vector3<f64>,
    /// D = diag(d11, d22, d33) (N s/m, N s/m, N m s). Paper: diag(2, 1.5, 0.8).
    pub damping: Vector3<f64>,
}

impl Default for UsvParams {
    fn default() -> Self {
        Self::paper()
    }
}

impl UsvParams {
    /// The paper's hull: M = diag(20, 15, 5), D = diag(2, 1.5, 0.8).
    pub fn paper() -> Self {
        Self {
            mass: Vector3::new(20.0, 15.0, 5.0),
            damping: Vector3::new(2.0, 1.5, 0.8),
        }
    }

    /// Eq. (6) Coriolis term: C(nu) nu = [-m22 v r, m11 u r, (m22 - m11) u v].
    pub fn coriolis(&self, nu: &Vector3<f64>) -> Vector3<f64> {
        let (m11, m22) = (self.mass.x, self.mass.y);
        let (u, v, r) = (nu.x, nu.y, nu.z);
        Vector3::new(-m22 * v * r, m11 * u * r, (m22 - m11) * u * v)
    }

    /// Eq. (6): dnu/dt = M^-1 (tau_eff + delta - C(nu) nu - D nu), tau_eff the force after the
    /// efficiency fault.
    pub fn nu_dot(
        &self,
        nu: &Vector3<f64>,
        tau_eff: &Vector3<f64>,
        delta: &Vector3<f64>,
    ) -> Vector3<f64> {
        (tau_eff + delta - self.coriolis(nu) - self.damping.component_mul(nu))
            .component_div(&self.mass)
    }

    /// The force that holds nu constant without disturbance: tau = C(nu) nu + D nu.
    pub fn equilibrium_force(&self, nu: &Vector3<f64>) -> Vector3<f64> {
        self.coriolis(nu) + self.damping.component_mul(nu)
    }
}

/// The state of one USV.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct UsvState {
    /// eta = [x, y, psi] (m, m, rad; psi unwrapped).
    pub eta: Vector3<f64>,
    /// nu = [u, v, r] (m/s, m/s, rad/s).
    pub nu: Vector3<f64>,
}

impl UsvState {
    /// A state from pose and body velocity.
    pub fn new(eta: Vector3<f64>, nu: Vector3<f64>) -> Self {
        Self { eta, nu }
    }

    fn to_vector(self) -> SVector<f64, 6> {
        SVector::<f64, 6>::new(
            self.eta.x, self.eta.y, self.eta.z, self.nu.x, self.nu.y, self.nu.z,
        )
    }

    fn from_vector(x: &SVector<f64, 6>) -> Self {
        Self {
            eta: Vector3::new(x[0], x[1], x[2]),
            nu: Vector3::new(x[3], x[4], x[5]),
        }
    }
}

/// Injected USV faults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct UsvFaults {
    /// Thruster efficiency per axis (1 = healthy), tau_eff = eff ⊙ tau from the onset on.
    pub efficiency: EfficiencyFault,
}

impl Default for UsvFaults {
    fn default() -> Self {
        Self {
            efficiency: EfficiencyFault::healthy_efficiency(),
        }
    }
}

/// One simulated USV: parameters, state, held input and faults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct UsvSim {
    pub params: UsvParams,
    pub state: UsvState,
    /// Commanded tau = [tau_u, tau_v, tau_r] (N, N, N m), held over each step.
    pub tau: Vector3<f64>,
    pub faults: UsvFaults,
}

impl UsvSim {
    /// A USV at rest-or-moving `state` with zero input and no fault.
    pub fn new(params: UsvParams, state: UsvState) -> Self {
        Self {
            params,
            state,
            tau: Vector3::zeros(),
            faults: UsvFaults::default(),
        }
    }

    /// The force actually applied at time t: eff(t) ⊙ tau.
    pub fn applied_force(&self, t: f64) -> Vector3<f64> {
        self.faults
            .efficiency
            .at(t, Vector3::repeat(1.0))
            .component_mul(&self.tau)
    }

    /// Eq. (4) + Eq. (6): d[eta; nu]/dt at time t for `state` with the held input.
    pub fn derivative(&self, t: f64, state: &UsvState, env: &Environment) -> UsvState {
        self.derivative_sampled(t, state, &env.sample(t))
    }

    /// [`Self::derivative`] with the environment already sampled at `t`.
    pub fn derivative_sampled(&self, t: f64, state: &UsvState, env: &EnvSample) -> UsvState {
        self.derivative_rotated(t, state, env, &r1(state.eta.z))
    }

    /// [`Self::derivative_sampled`] with `rot` = R1(psi) of `state` already computed (one
    /// sin_cos per evaluation).
    fn derivative_rotated(
        &self,
        t: f64,
        state: &UsvState,
        env: &EnvSample,
        rot: &Matrix2<f64>,
    ) -> UsvState {
        let uv = Vector2::new(state.nu.x, state.nu.y);
        let p_dot = rot * uv + env.current;
        let drift = rot.transpose() * env.usv_drift;
        let delta = env.usv_force + Vector3::new(drift.x, drift.y, 0.0);
        let nu_dot = self
            .params
            .nu_dot(&state.nu, &self.applied_force(t), &delta);
        UsvState {
            eta: Vector3::new(p_dot.x, p_dot.y, state.nu.z),
            nu: nu_dot,
        }
    }

    /// Integrates from t over dt (RK4, input held).
    pub fn step(&mut self, t: f64, dt: f64, env: &Environment) {
        self.step_sampled(t, dt, &env.stage_samples(t, dt));
    }

    /// [`Self::step`] with the environment sampled at the RK4 stage times
    /// ([`Environment::stage_samples`]).
    pub fn step_sampled(&mut self, t: f64, dt: f64, env: &[EnvSample; 3]) {
        self.step_rotated(t, dt, env, self.state.eta.z.sin_cos());
    }

    /// [`Self::step_sampled`] with `sin_cos` = (sin psi, cos psi) of the current state given:
    /// RK4's first stage evaluates the derivative at the current state itself, so its R1 is
    /// built from these instead of a sin_cos of its own (the same values).
    pub fn step_rotated(&mut self, t: f64, dt: f64, env: &[EnvSample; 3], sin_cos: (f64, f64)) {
        let x = self.state.to_vector();
        let next = rk4_stages(t, &x, dt, |k, ts, xs| {
            let state = UsvState::from_vector(xs);
            let sc = if k == 0 {
                sin_cos
            } else {
                state.eta.z.sin_cos()
            };
            self.derivative_rotated(ts, &state, &env[k], &r1_of(sc))
                .to_vector()
        });
        self.state = UsvState::from_vector(&next);
    }

    /// Inertial (north, east) velocity over ground: R1(psi) [u, v] + V_c(t).
    pub fn velocity_ne(&self, t: f64, env: &Environment) -> Vector2<f64> {
        r1(self.state.eta.z) * Vector2::new(self.state.nu.x, self.state.nu.y) + env.current_at(t)
    }

    /// Inertial acceleration d/dt (R1(psi) [u, v] + V_c) from the dynamics at the current state
    /// and held input: r R1'(psi) [u, v] + R1(psi) [du/dt, dv/dt] + dV_c/dt, with
    /// R1' = dR1/dpsi = [[-sin, -cos], [cos, -sin]].
    pub fn acceleration_ne(&self, t: f64, env: &Environment) -> Vector2<f64> {
        let d = self.derivative(t, &self.state, env);
        let psi = self.state.eta.z;
        let (s, c) = psi.sin_cos();
        let dr1 = Matrix2::new(-s, -c, c, -s);
        let uv = Vector2::new(self.state.nu.x, self.state.nu.y);
        let uv_dot = Vector2::new(d.nu.x, d.nu.y);
        dr1 * uv * self.state.nu.z + r1(psi) * uv_dot + env.current_rate_at(t)
    }

    /// What the controller reads at time t.
    pub fn measurement(&self, t: f64, env: &Environment) -> UsvMeasurement {
        self.measurement_sampled(t, &env.sample(t), &env.current_rate_at(t))
    }

    /// [`Self::measurement`] with the environment already sampled at `t` (`env`, and
    /// `current_rate` = dV_c/dt): [`Self::velocity_ne`] and [`Self::acceleration_ne`] with one
    /// sin_cos of psi, the same operations in the same order.
    pub fn measurement_sampled(
        &self,
        t: f64,
        env: &EnvSample,
        current_rate: &Vector2<f64>,
    ) -> UsvMeasurement {
        self.measurement_rotated(t, env, current_rate, self.state.eta.z.sin_cos())
    }

    /// [`Self::measurement_sampled`] with (sin psi, cos psi) of the current state given.
    pub fn measurement_rotated(
        &self,
        t: f64,
        env: &EnvSample,
        current_rate: &Vector2<f64>,
        (s, c): (f64, f64),
    ) -> UsvMeasurement {
        let rot = r1_of((s, c));
        let uv = Vector2::new(self.state.nu.x, self.state.nu.y);
        let d = self.derivative_rotated(t, &self.state, env, &rot);
        let dr1 = Matrix2::new(-s, -c, c, -s);
        let uv_dot = Vector2::new(d.nu.x, d.nu.y);
        UsvMeasurement {
            eta: self.state.eta,
            nu: self.state.nu,
            vel_ne: rot * uv + env.current,
            acc_ne: dr1 * uv * self.state.nu.z + rot * uv_dot + current_rate,
        }
    }

    /// The true disturbances at time t, for plots against the observers' estimates.
    pub fn true_disturbance(&self, t: f64, env: &Environment) -> UsvDisturbanceTruth {
        let delta = env.usv_force_at(t);
        UsvDisturbanceTruth {
            current_ne: env.current_at(t),
            delta,
            accel_body: delta.component_div(&self.params.mass),
        }
    }
}

/// True disturbance values of one USV at one time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct UsvDisturbanceTruth {
    /// Position-loop disturbance: the current V_c (north, east), m/s (what dhat_p estimates).
    pub current_ne: Vector2<f64>,
    /// delta (waves included), body axes (N, N, N m).
    pub delta: Vector3<f64>,
    /// M^-1 delta (m/s^2, m/s^2, rad/s^2): what dhat_v (first two) and dhat_r estimate.
    pub accel_body: Vector3<f64>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::environment::{EnvironmentConfig, Fault, Signal2};

    fn close(a: &Vector3<f64>, b: &Vector3<f64>, tol: f64) -> bool {
        (a - b).amax() <= tol
    }

    #[test]
    fn coriolis_hand_computed() {
        let p = UsvParams::paper();
        let nu = Vector3::new(0.5, -0.2, 0.1);
        // [-15 * -0.2 * 0.1, 20 * 0.5 * 0.1, (15 - 20) * 0.5 * -0.2] = [0.3, 1.0, 0.5]
        assert!(close(&p.coriolis(&nu), &Vector3::new(0.3, 1.0, 0.5), 1e-15));
    }

    #[test]
    fn derivative_hand_computed() {
        let env = Environment::calm();
        let mut usv = UsvSim::new(
            UsvParams::paper(),
            UsvState::new(
                Vector3::new(1.0, 2.0, std::f64::consts::FRAC_PI_2),
                Vector3::new(0.5, -0.2, 0.1),
            ),
        );
        usv.tau = Vector3::new(4.0, 3.0, 1.0);
        let d = usv.derivative(0.0, &usv.state, &env);
        // psi = pi/2: R1 [u, v] = [-v, u] = [0.2, 0.5]
        assert!(close(&d.eta, &Vector3::new(0.2, 0.5, 0.1), 1e-15));
        // (tau - C nu - D nu) / M:
        // surge: (4 - 0.3 - 2 * 0.5) / 20 = 0.135
        // sway:  (3 - 1.0 - 1.5 * -0.2) / 15 = 2.3 / 15
        // yaw:   (1 - 0.5 - 0.8 * 0.1) / 5 = 0.084
        assert!(close(&d.nu, &Vector3::new(0.135, 2.3 / 15.0, 0.084), 1e-15));
    }

    #[test]
    fn equilibrium_force_keeps_velocity_constant() {
        let env = Environment::calm();
        let nu0 = Vector3::new(0.5, 0.1, 0.0); // r = 0 keeps C nu constant along the motion
        let mut usv = UsvSim::new(UsvParams::paper(), UsvState::new(Vector3::zeros(), nu0));
        usv.tau = usv.params.equilibrium_force(&nu0);
        let dt = 0.005;
        for i in 0..2000 {
            usv.step(i as f64 * dt, dt, &env);
        }
        assert!(close(&usv.state.nu, &nu0, 1e-12), "{}", usv.state.nu);
        // Straight line at [u, v] after 10 s.
        assert!((usv.state.eta.x - 5.0).abs() < 1e-9);
        assert!((usv.state.eta.y - 1.0).abs() < 1e-9);
    }

    #[test]
    fn equilibrium_force_with_turn_keeps_body_velocity() {
        // With r != 0 the body velocity is still an equilibrium: C(nu) nu depends on nu only.
        let env = Environment::calm();
        let nu0 = Vector3::new(0.5, 0.1, 0.2);
        let mut usv = UsvSim::new(UsvParams::paper(), UsvState::new(Vector3::zeros(), nu0));
        usv.tau = usv.params.equilibrium_force(&nu0);
        for i in 0..2000 {
            usv.step(i as f64 * 0.005, 0.005, &env);
        }
        assert!(close(&usv.state.nu, &nu0, 1e-12));
        assert!((usv.state.eta.z - 2.0).abs() < 1e-12);
    }

    #[test]
    fn current_drifts_motionless_boat() {
        let env = Environment::new(
            &EnvironmentConfig {
                current: Signal2::constant(Vector2::new(0.1, -0.05)),
                ..Default::default()
            },
            0,
        );
        let mut usv = UsvSim::new(UsvParams::paper(), UsvState::default());
        for i in 0..1000 {
            usv.step(i as f64 * 0.01, 0.01, &env);
        }
        assert!((usv.state.eta.x - 1.0).abs() < 1e-12);
        assert!((usv.state.eta.y + 0.5).abs() < 1e-12);
        assert_eq!(usv.state.nu, Vector3::zeros());
        let m = usv.measurement(10.0, &env);
        assert!((m.vel_ne - Vector2::new(0.1, -0.05)).norm() < 1e-15);
        assert!(m.acc_ne.norm() < 1e-15);
    }

    #[test]
    fn measurement_is_velocity_and_acceleration_bit_for_bit() {
        let env = Environment::new(&EnvironmentConfig::paper(), 3);
        let mut usv = UsvSim::new(
            UsvParams::paper(),
            UsvState::new(Vector3::new(1.0, -2.0, 2.4), Vector3::new(0.7, -0.3, 0.25)),
        );
        usv.tau = Vector3::new(5.0, -2.0, 0.4);
        for t in [0.0, 0.37, 12.5] {
            let m = usv.measurement(t, &env);
            assert_eq!(m.vel_ne, usv.velocity_ne(t, &env));
            assert_eq!(m.acc_ne, usv.acceleration_ne(t, &env));
        }
    }

    #[test]
    fn acceleration_matches_finite_difference() {
        let env = Environment::new(&EnvironmentConfig::paper(), 3);
        let mut usv = UsvSim::new(
            UsvParams::paper(),
            UsvState::new(Vector3::new(0.0, 0.0, 0.4), Vector3::new(0.5, -0.1, 0.2)),
        );
        usv.tau = Vector3::new(2.0, -1.0, 0.3);
        let t = 1.0;
        let a = usv.acceleration_ne(t, &env);
        let v0 = usv.velocity_ne(t, &env);
        let h = 1e-5;
        usv.step(t, h, &env);
        let v1 = usv.velocity_ne(t + h, &env);
        let fd = (v1 - v0) / h;
        assert!((fd - a).norm() < 1e-4, "{fd} vs {a}");
    }

    #[test]
    fn efficiency_fault_scales_force_after_onset() {
        let mut usv = UsvSim::new(UsvParams::paper(), UsvState::default());
        usv.tau = Vector3::new(10.0, 10.0, 10.0);
        usv.faults.efficiency = Fault::new(Vector3::new(0.5, 1.0, 0.8), 1.0);
        assert_eq!(usv.applied_force(0.5), Vector3::new(10.0, 10.0, 10.0));
        assert_eq!(usv.applied_force(1.0), Vector3::new(5.0, 10.0, 8.0));
    }

    #[test]
    fn true_disturbance_is_m_inverse_delta() {
        let env = Environment::new(&EnvironmentConfig::paper(), 0);
        let usv = UsvSim::new(UsvParams::paper(), UsvState::default());
        let d = usv.true_disturbance(0.0, &env);
        assert!(close(
            &d.accel_body,
            &Vector3::new(0.6 / 20.0, -0.3 / 15.0, 0.0),
            1e-15
        ));
        assert_eq!(d.current_ne, Vector2::new(0.1, -0.05));
    }
}
