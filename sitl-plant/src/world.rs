//! The simulated world: N USVs, an optional UAV, the shared environment, one clock.
//!
//! Inputs are held between calls to [`World::step`] (zero-order hold). Every vehicle is
//! integrated by RK4 with the disturbances evaluated at the stage times. Scales to hundreds of
//! boats (plain loops, no per-step allocation).

use std::fmt;

use controller::experiment::{FormationPlant, PlantTruth};
use controller::types::{FormationCommand, FormationMeasurement, UavMeasurement, UsvMeasurement};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::environment::{EnvSample, Environment};
use crate::uav::{UavInput, UavSim};
use crate::usv::{UsvDisturbanceTruth, UsvSim};

/// Errors of the world's setters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlantError {
    /// No USV with this index.
    NoSuchUsv { index: usize, count: usize },
    /// The world has no UAV.
    NoUav,
}

impl fmt::Display for PlantError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NoSuchUsv { index, count } => {
                write!(f, "no USV with index {index} (the world has {count})")
            }
            Self::NoUav => write!(f, "the world has no UAV"),
        }
    }
}

impl std::error::Error for PlantError {}

/// All vehicles and their environment at time `t`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct World {
    /// Plant time (s).
    pub t: f64,
    /// USVs in formation order (index 0 is the leader).
    pub usvs: Vec<UsvSim>,
    pub uav: Option<UavSim>,
    pub env: Environment,
}

impl World {
    /// A world at t = 0.
    pub fn new(usvs: Vec<UsvSim>, uav: Option<UavSim>, env: Environment) -> Self {
        Self {
            t: 0.0,
            usvs,
            uav,
            env,
        }
    }

    /// Integrates every vehicle over dt with the held inputs and advances the clock.
    pub fn step(&mut self, dt: f64) {
        let now = self.env.sample(self.t);
        self.step_from(dt, now, |_, usv| usv.state.eta.z.sin_cos());
    }

    /// [`World::step`] from `now`, the environment sampled at `self.t`, and USV i's
    /// (sin psi, cos psi) at `self.t` given by `sin_cos(i, usv)`; returns the environment
    /// sampled at the new time (the values of [`Environment::stage_samples`]).
    pub(crate) fn step_from(
        &mut self,
        dt: f64,
        now: EnvSample,
        mut sin_cos: impl FnMut(usize, &UsvSim) -> (f64, f64),
    ) -> EnvSample {
        let t = self.t;
        let env = self.env.stage_samples_from(now, t, dt);
        for (i, usv) in self.usvs.iter_mut().enumerate() {
            let sc = sin_cos(i, usv);
            usv.step_rotated(t, dt, &env, sc);
        }
        if let Some(uav) = &mut self.uav {
            uav.step_sampled(t, dt, &env);
        }
        self.t = t + dt;
        env[2]
    }

    /// Holds `cmd` (each USV's tau, the UAV force); USVs without a command keep theirs.
    pub(crate) fn hold(&mut self, cmd: &FormationCommand) {
        for (usv, c) in self.usvs.iter_mut().zip(&cmd.usvs) {
            usv.tau = c.tau;
        }
        if let Some(uav) = &mut self.uav {
            uav.input = UavInput::Force(cmd.uav.force);
        }
    }

    /// [`FormationPlant::measure`] from `now`, the environment sampled at `self.t`, and USV
    /// i's (sin psi, cos psi) given by `sin_cos(i, usv)`.
    pub(crate) fn measure_from(
        &self,
        now: &EnvSample,
        sin_cos: impl Fn(usize, &UsvSim) -> (f64, f64),
        out: &mut FormationMeasurement,
    ) {
        out.t = self.t;
        out.usvs.resize(self.usvs.len(), UsvMeasurement::default());
        let current_rate = self.env.current_rate_at(self.t);
        for (i, (m, usv)) in out.usvs.iter_mut().zip(&self.usvs).enumerate() {
            *m = usv.measurement_rotated(self.t, now, &current_rate, sin_cos(i, usv));
        }
        out.uav = self.uav_measurement().unwrap_or_default();
    }

    /// Holds tau = [tau_u, tau_v, tau_r] on USV i from now on.
    pub fn set_usv_force(&mut self, i: usize, tau: Vector3<f64>) -> Result<(), PlantError> {
        let count = self.usvs.len();
        let usv = self
            .usvs
            .get_mut(i)
            .ok_or(PlantError::NoSuchUsv { index: i, count })?;
        usv.tau = tau;
        Ok(())
    }

    /// Holds `input` on the UAV from now on.
    pub fn set_uav_input(&mut self, input: UavInput) -> Result<(), PlantError> {
        let uav = self.uav.as_mut().ok_or(PlantError::NoUav)?;
        uav.input = input;
        Ok(())
    }

    /// Whether the UAV's motors run from now on (the bias of its actuators applies only then).
    pub fn set_uav_motors(&mut self, running: bool) -> Result<(), PlantError> {
        let uav = self.uav.as_mut().ok_or(PlantError::NoUav)?;
        uav.rotors.running = running;
        Ok(())
    }

    /// What the controller reads of USV i now (eta, nu, vel_ne = R1 nu + V_c, and acc_ne from
    /// the dynamics at the current state and held input).
    pub fn usv_measurement(&self, i: usize) -> Option<UsvMeasurement> {
        self.usvs.get(i).map(|u| u.measurement(self.t, &self.env))
    }

    /// What the controller reads of the UAV now.
    pub fn uav_measurement(&self) -> Option<UavMeasurement> {
        self.uav.as_ref().map(UavSim::measurement)
    }

    /// The true disturbances acting on USV i now (V_c and M^-1 delta).
    pub fn usv_true_disturbance(&self, i: usize) -> Option<UsvDisturbanceTruth> {
        self.usvs
            .get(i)
            .map(|u| u.true_disturbance(self.t, &self.env))
    }

    /// The UAV fault values applied now (healthy when there is no UAV).
    pub fn uav_truth(&self) -> PlantTruth {
        match &self.uav {
            Some(uav) => PlantTruth {
                uav_rho: uav.faults.rho_at(self.t),
                uav_bias: uav.faults.bias_at(self.t),
            },
            None => PlantTruth {
                uav_rho: Vector3::repeat(1.0),
                uav_bias: Vector3::zeros(),
            },
        }
    }

    /// Whether every state is finite.
    pub fn is_finite(&self) -> bool {
        let usvs = self.usvs.iter().all(|u| {
            u.state
                .eta
                .iter()
                .chain(u.state.nu.iter())
                .all(|x| x.is_finite())
        });
        let uav = self.uav.as_ref().is_none_or(|u| {
            let s = &u.state;
            s.p.iter()
                .chain(s.v.iter())
                .chain(s.attitude.iter())
                .all(|x| x.is_finite())
                && s.thrust.is_finite()
        });
        usvs && uav && self.t.is_finite()
    }
}

impl FormationPlant for World {
    fn usv_count(&self) -> usize {
        self.usvs.len()
    }

    /// Fills `out` (time, every USV, the UAV or a default if there is none), the same values
    /// as [`World::usv_measurement`]. Reuses `out`'s storage; it only reallocates when its
    /// USV count differs from the world's.
    fn measure(&self, out: &mut FormationMeasurement) {
        // The environment once for every boat (its sinusoids cost more than a boat).
        let now = self.env.sample(self.t);
        self.measure_from(&now, |_, usv| usv.state.eta.z.sin_cos(), out);
    }

    /// Sets each USV's tau from `cmd.usvs[i].tau` and the UAV force from `cmd.uav.force`, then
    /// integrates over dt. USVs without a command keep their previous input.
    fn step(&mut self, dt: f64, cmd: &FormationCommand) {
        self.hold(cmd);
        World::step(self, dt);
    }

    fn truth(&self) -> PlantTruth {
        self.uav_truth()
    }
}
