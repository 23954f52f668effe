//! Measurements in and commands out: the only data that crosses the boundary between the
//! control laws and whatever moves the vehicles (the simulated plant or MAVLink).
//!
//! Frames (docs/control.md): horizontal x = north, y = east; yaw psi from north
//! towards east; the UAV's vertical coordinate is altitude *up* (h = -z_ned). Conversions to
//! and from MAVLink's NED live in the bridge, in one place.

use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};

/// What the controller reads of one USV each step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct UsvMeasurement {
    /// eta = [x, y, psi] (m, m, rad).
    pub eta: Vector3<f64>,
    /// nu = [u, v, r] body velocity (m/s, m/s, rad/s).
    pub nu: Vector3<f64>,
    /// Inertial (north, east) velocity over ground, current included (m/s).
    pub vel_ne: Vector2<f64>,
    /// Inertial (north, east) acceleration (m/s^2). Followers use the leader's as
    /// d^2 p_di/dt^2 (eq 17); a vehicle that cannot measure it reports zero.
    pub acc_ne: Vector2<f64>,
}

impl UsvMeasurement {
    /// Planar position [x, y].
    pub fn position(&self) -> Vector2<f64> {
        Vector2::new(self.eta.x, self.eta.y)
    }
}

/// What the controller reads of the UAV each step (altitude up).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct UavMeasurement {
    /// Position [north, east, altitude] (m).
    pub p: Vector3<f64>,
    /// Velocity [north, east, climb rate] (m/s).
    pub v: Vector3<f64>,
    /// Current yaw (rad), used by the force-to-attitude inversion (eq 12).
    pub yaw: f64,
}

/// One consistent snapshot of the whole formation, taken at time `t` (s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct FormationMeasurement {
    pub t: f64,
    /// USVs in formation order; index 0 is the leader.
    pub usvs: Vec<UsvMeasurement>,
    pub uav: UavMeasurement,
}

/// Command for one USV: the force of the `force` profile and the velocity of the `velocity`
/// profile; the actuation adapter uses the one its profile needs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct UsvCommand {
    /// tau = [tau_u, tau_v, tau_r] (N, N, N m), after the configured limits.
    pub tau: Vector3<f64>,
    /// Desired body velocity v_d = [u_d, v_d] (eq 21), after the speed limit (m/s).
    pub v_body: Vector2<f64>,
    /// The same desired velocity in the inertial axes, R1(psi) v_d (m/s).
    pub v_ne: Vector2<f64>,
    /// Desired heading psi_d (rad).
    pub psi_d: f64,
    /// [`crate::config::UsvOutput::SpeedTurnRate`]: forward speed (m/s, negative = reverse)
    /// after the speed limit; zero otherwise.
    #[serde(default)]
    pub speed: f64,
    /// [`crate::config::UsvOutput::SpeedTurnRate`]: turn rate (rad/s) after the yaw-rate
    /// limit; zero otherwise.
    #[serde(default)]
    pub turn_rate: f64,
}

/// Command for the UAV: the total force vector of eq 45 (gravity included), altitude up.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct UavCommand {
    /// F = [F_north, F_east, F_up] (N), after the configured limits.
    pub force: Vector3<f64>,
    /// The outer loop's desired velocity alpha_f (eq 42), for the `velocity` profile (m/s).
    pub velocity: Vector3<f64>,
}

/// The formation's commands of one step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
pub struct FormationCommand {
    pub usvs: Vec<UsvCommand>,
    pub uav: UavCommand,
}

/// eta_r and its first three time derivatives at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReferenceSample {
    pub p: Vector2<f64>,
    pub v: Vector2<f64>,
    pub a: Vector2<f64>,
    pub j: Vector2<f64>,
}
